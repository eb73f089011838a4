"""Numerical settings of the planner, in one place (SI units: s, rad or m, N).

Each is a module constant so a user can read it; :class:`PlannerSettings` holds the ones a
call may override (``plan(..., settings=PlannerSettings(starts=8))``).
"""

from __future__ import annotations

from dataclasses import dataclass

from rrps.defaults import TOLERANCES, Tolerances
from rrps.protocol import COMPLEX_STEP

__all__ = [
    "BOUND_REL",
    "COMPLEX_STEP",
    "FEASIBLE",
    "FINAL_REL",
    "GN_STOP",
    "MAX_LOCATED",
    "PlannerSettings",
    "RANK_REL",
    "REPORT_SAMPLES",
    "RESCUE",
    "SERIES_ORDER",
    "SERIES_WINDOW",
    "SNAP",
    "STALLED",
]

#: a knot within this distance (rad, or m) of a zero of det A along its line is snapped to it
SNAP = TOLERANCES.snap
#: samples of the final plan (plus t_s and t_s +/- 1e-6 s at each crossing)
REPORT_SAMPLES = 4001
#: the neighbourhood of t_s (fraction of the Cauchy radius) where forces come from the series
SERIES_WINDOW = 0.125
SERIES_ORDER = 20
#: the condition solve stops at residuals this fraction of their tolerances
GN_STOP = 1e-3
#: a free value counts as determined by the conditions when its column of their Jacobian
#: is independent of the others to this relative level (finite differences, step 1e-6)
RANK_REL = 1e-5
#: other zeros of det A located and classified one by one (the rest: grid interval only)
MAX_LOCATED = 24
#: COMPLEX_STEP (imported above): the complex step for the derivatives of the compiled
#: kernel, the same as the twist kernel's in :mod:`rrps.singularity` (exact to rounding)
#: constraint rows count as met down to this (scaled, dimensionless) violation
FEASIBLE = 1e-6
#: limits and strokes on the final 4001-sample check: met within this fraction
FINAL_REL = 1e-6
#: the other short runs also run on to convergence while the best final run misses
#: feasibility by less than this (scaled violation): measured, the multi-DOF plan of
#: tests/cli/test_cli_plan.py missed by 0.00215 and its third start was feasible; the
#: reproduction's hopeless cases (the single polynomial where no bounded plan exists)
#: miss by 0.99 to 3.5e3 and cost 9 s more when they ran on too
RESCUE = 0.1
#: the moving coordinates' bounds on the final check: an overshoot below this fraction of
#: the bound range counts as none (1e-4 of 60 deg is 0.006 deg, below an encoder's count)
BOUND_REL = 1e-4
#: a spline plan whose first-order optimality residual (relative, rrps.planning.solve.
#: optimality) exceeds this stopped short of a local optimum (SLSQP: "Positive directional
#: derivative for linesearch"), and the plain Hermite pieces are tried too: converged NLP
#: plans end well below it, stalled ones near 1
STALLED = 0.1


@dataclass(frozen=True)
class PlannerSettings:
    """What a call to :func:`rrps.planning.plan` may override.

    * samples: uniform samples of the motion in the NLP (plus PIECE_SAMPLES inside every
      spline piece and two beside each knot on det A = 0);
    * window: samples closer than window * T to a singular knot are left out of the NLP
      (the final 4001-sample check holds them, with the series force);
    * clearance: the margin on the chart-free distance to a physical singularity, as a
      fraction of |det J| at the knots (signed det J must keep its side by this much away
      from the planned crossings, growing linearly from 0 at t_s over funnel * T);
    * candidates: starts over the free boundary values screened by one evaluation each
      (shared among the layouts); starts: short SLSQP runs (probe_iter iterations) from the
      best of them, of which the best ``finals`` run on to convergence (maxiter
      iterations; ftol, SLSQP's tolerance on the objective, peak / static force), and
      the others too, in order, while the best final run misses feasibility by less
      than RESCUE (a plan found from the third start is no longer lost: on
      Configuration III's theta-z crossing in tests/cli/test_cli_plan.py the two best
      starts both ended just infeasible once BLAS ran on one thread);
    * smooth_slack: the final tie-break keeps the peak within this fraction of the best
      found while minimising the integral of |x-ddot|^2 (0: off); a tuple of fractions
      is tried in order until one finds a point (its SLSQP run can end infeasible);
    * breaks: extra spline breakpoints per interval between knots (free shape); windows:
      the crossing windows tried (the extra breakpoints next to a physical singular knot
      lie within this fraction of the interval from it; one layout each);
    * limit_margin: the NLP imposes each actuator limit reduced by this fraction, so that
      what happens between its samples stays within the limit (the final check holds the
      limit itself);
    * outer: evaluations of the timing search (``free_ts``, ``max_duration``);
      time_steps: bisection steps for ``objective='time'``;
    * tol: the numerical tolerances of this call (:class:`rrps.defaults.Tolerances`:
      ``snap``, ``cluster``, ``rank``, ``met_rel``); None: :data:`rrps.defaults.TOLERANCES`;
    * method: 'convex' (the spline family along the knots' path, certified:
      :mod:`rrps.planning.convex`) or 'multistart' (the NLP over the spline's shape,
      :mod:`rrps.planning.solve`; what the convex core cannot take falls back to it);
      peak_slack: the convex plan's second stage keeps the peak within this fraction of
      its optimum while it smooths the forces (0: no second stage, except between two
      crossings, whose stretch it must bring to its time: there within 1e-6).
    """

    samples: int = 61
    window: float = 1e-3
    clearance: float = 1e-2
    funnel: float = 0.05
    candidates: int = 144
    starts: int = 5
    probe_iter: int = 10
    finals: int = 2
    maxiter: int = 100
    ftol: float = 1e-7
    smooth_slack: float | tuple[float, ...] = 0.02
    breaks: int = 2
    windows: tuple = (0.5, 0.2, 0.08)
    limit_margin: float = 0.01
    outer: int = 10
    time_steps: int = 5
    tol: Tolerances | None = None
    method: str = "convex"
    peak_slack: float = 0.01

    @property
    def tolerances(self) -> Tolerances:
        """``tol``, or the defaults."""
        return self.tol or TOLERANCES
