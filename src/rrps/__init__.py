"""rrps: the 3-(rR)PS metamorphic parallel mechanism, from kinematics to singularity crossing.

Pipeline (one module per stage, data flowing one way): :mod:`rrps.rrps3.model` (parameters,
configuration) -> :mod:`rrps.rrps3.kinematics` -> :mod:`rrps.singularity` (and
:mod:`rrps.rrps3.symbolic` for closed forms) -> :mod:`rrps.rrps3.dynamics` -> :mod:`rrps.crossing`
-> :mod:`rrps.planning` -> :mod:`rrps.sim.control` / :mod:`rrps.sim.verify` -> :mod:`rrps.report`
/ :mod:`rrps.plotting` -> :mod:`rrps.cli`. SI units and radians in the Python API.

Importing rrps sets nothing process-wide: :func:`rrps.configure` (JAX float64 and its
compilation cache) is called by the command line, and otherwise by the first kernel that
is compiled.
"""

from rrps.rrps3.model import BETA_ORTHOGONAL, Configuration, InputError, Mechanism, Params
from rrps.runtime import configure

__all__ = ["BETA_ORTHOGONAL", "Configuration", "InputError", "Mechanism", "Params", "configure"]
__version__ = "0.1.0"
