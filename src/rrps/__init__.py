"""rrps: the 3-(rR)PS metamorphic parallel mechanism, from kinematics to singularity crossing.

Pipeline (one module per stage, data flowing one way): :mod:`rrps.model` (parameters,
configuration) -> :mod:`rrps.kinematics` -> :mod:`rrps.singularity` (and
:mod:`rrps.symbolic` for closed forms) -> :mod:`rrps.report` / :mod:`rrps.plotting` ->
:mod:`rrps.cli`. SI units and radians in the Python API.
"""

from rrps.model import BETA_ORTHOGONAL, Configuration, InputError, Mechanism, Params

__all__ = ["BETA_ORTHOGONAL", "Configuration", "InputError", "Mechanism", "Params"]
__version__ = "0.1.0"
