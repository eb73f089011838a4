"""Planning motions that cross Type-2 singularities with bounded actuator forces.

Paper Section 4.2 and Section 5, as stages (each a module):

1. :mod:`~rrps.planning.knots`: the user's knots; singular ones snapped onto det A = 0
   and classified (physical or chart);
2. :mod:`~rrps.planning.conditions`: the crossing conditions at each physical singular
   knot, eliminated (dependent values solved, the rest left to choose);
3. :mod:`~rrps.planning.families`: the trajectory families (``spline``, ``polynomial``),
   linear in their entries;
4. :mod:`~rrps.planning.timelaw` and :mod:`~rrps.planning.convex` (the default for the
   spline family): the best time law along the knots' path as a convex program, its
   certificate (a lower bound no monotone motion along the path beats), a turning point
   searched where the bounds allow one, and the C^3 spline through it;
5. :mod:`~rrps.planning.problem` and :mod:`~rrps.planning.solve`: the NLP over the
   family's shape (constraints, objective, exact gradients) and multi-start SLSQP, for
   the paper's polynomial and what the convex core cannot take;
6. :mod:`~rrps.planning.result` and :mod:`~rrps.planning.finish`: the checked
   :class:`Plan` with its status;

with :func:`plan` (:mod:`~rrps.planning.planner`) putting them together, and the timing
search (``free_ts``, ``max_duration``, ``objective='time'``). Units: s, rad (m for
Config III's z), N. Settings: :mod:`~rrps.planning.settings`.
"""

from rrps.planning.families import FAMILIES
from rrps.planning.knots import (
    KNOT_LIMITS,
    TIME_MAX_S,
    Knot,
    knot_kind,
    path_knots,
    physical_knots,
    single_dof_knots,
)
from rrps.planning.planner import OBJECTIVES, plan
from rrps.planning.problem import Limits
from rrps.planning.result import (
    CrossingResult,
    OtherCrossing,
    Plan,
    PlanStatus,
    forces,
    series_force,
)
from rrps.planning.settings import PlannerSettings
from rrps.planning.solve import SOLVERS

__all__ = [
    "FAMILIES",
    "KNOT_LIMITS",
    "OBJECTIVES",
    "SOLVERS",
    "TIME_MAX_S",
    "CrossingResult",
    "Knot",
    "Limits",
    "OtherCrossing",
    "Plan",
    "PlanStatus",
    "PlannerSettings",
    "forces",
    "knot_kind",
    "path_knots",
    "physical_knots",
    "plan",
    "series_force",
    "single_dof_knots",
]
