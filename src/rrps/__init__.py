"""rrps: the 3-(rR)PS metamorphic parallel mechanism, from kinematics to singularity crossing.

Pipeline (one module per stage, data flowing one way): :mod:`rrps.model` (parameters,
configuration) -> :mod:`rrps.kinematics` -> :mod:`rrps.singularity` (and
:mod:`rrps.symbolic` for closed forms) -> :mod:`rrps.dynamics` -> :mod:`rrps.crossing`
-> :mod:`rrps.planning` -> :mod:`rrps.control` / :mod:`rrps.verify` -> :mod:`rrps.report`
/ :mod:`rrps.plotting` -> :mod:`rrps.cli`. SI units and radians in the Python API.

Importing rrps sets nothing process-wide: :func:`rrps.configure` (JAX float64 and its
compilation cache) is called by the command line, and otherwise by the first kernel that
is compiled.
"""

from rrps.config import configure
from rrps.model import BETA_ORTHOGONAL, Configuration, InputError, Mechanism, Params

__all__ = ["BETA_ORTHOGONAL", "Configuration", "InputError", "Mechanism", "Params",
           "configure"]
__version__ = "0.1.0"
