"""The 3-(rR)PS as a :class:`rrps.protocol.MechanismModel`: the one implementation rrps
ships, in all three configurations.

Each member delegates to the modules that define it: the compiled kernel
(:mod:`rrps.rrps3._fast`) for the generalised forces, the JAX kernels (:mod:`rrps.rrps3.kinematics`,
:mod:`rrps.rrps3.dynamics`) for the kinematics and the inverse dynamics, and the twist Jacobian
with omega scaled by b (:func:`rrps.rrps3.kinematics.scaled_twist_jacobian`) for the physical
test. :func:`as_model` is how the later stages accept either a
:class:`~rrps.rrps3.model.Mechanism` or any other model.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from rrps.protocol import KernelTerms, KernelTermsA, MechanismModel
from rrps.rrps3 import dynamics as dyn
from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import ChartKind, Mechanism, moving_mass

__all__ = ["ThreeRRPS", "as_model"]


class ThreeRRPS:
    """A :class:`~rrps.rrps3.model.Mechanism` seen through the protocol.

    Parameters
    ----------
    mech : Mechanism
        Parameters and configuration.
    """

    def __init__(self, mech: Mechanism):
        self.mech = mech
        self.coordinate_names = tuple(mech.config.coordinate_names)
        self.coordinate_units: tuple[str, ...] = (
            ("rad", "rad", "m")
            if mech.config.chart_kind is ChartKind.TILT
            else ("rad", "rad", "rad")
        )
        self.stroke = (float(mech.params.q_min), float(mech.params.q_max))
        self.length_scale = float(mech.params.b)
        self._ip = dyn.inertia_parameters(mech)

    def __repr__(self) -> str:
        return f"ThreeRRPS({self.mech.config.label()})"

    def weight_force(self) -> float:
        """The whole mechanism's weight, N (:func:`rrps.rrps3.model.moving_mass` times g)."""
        return moving_mass(self.mech.params) * self._ip["g"]

    def terms(self, x, xd, xdd, with_A: bool = False):
        """W_a, sigma, delta, q and its rates (and A) from the compiled kernel
        (:func:`rrps.rrps3._fast.run`); complex samples give the holomorphic extension."""
        from rrps.rrps3._fast import run

        out = run(dyn.kernel_inputs(self.mech), x, xd, xdd, with_A)
        return KernelTermsA(*out) if with_A else KernelTerms(*out)

    def inverse_kinematics(self, x) -> np.ndarray:
        """q(x), m (:func:`rrps.rrps3.kinematics.inverse_kinematics`)."""
        return kin.inverse_kinematics(self.mech, x)

    def check_stroke(self, x, what: str = "x is unreachable") -> np.ndarray:
        """q(x), refusing poses outside the stroke (:func:`rrps.rrps3.kinematics.check_stroke`)."""
        return kin.check_stroke(self.mech, x, what)

    def jacobian_A(self, x) -> np.ndarray:
        """A = dg/dx (paper Eq. 7; :func:`rrps.rrps3.kinematics.jacobian_A`)."""
        return kin.jacobian_A(self.mech, x)

    def det_A(self, x) -> np.ndarray:
        """det A, real or complex x."""
        x = np.asarray(x)
        return kin.det_A_complex(self.mech, x) if np.iscomplexobj(x) else kin.det_A(self.mech, x)

    def det_A_derivative(self, x, e) -> np.ndarray:
        """d(det A)/ds along x + s e."""
        return kin.det_A_derivative(self.mech, x, e)

    def inverse_dynamics(self, x, xd, xdd, t=None):
        """:func:`rrps.rrps3.dynamics.inverse_dynamics` (compiled, chart-free at chart zeros)."""
        return dyn.inverse_dynamics(self.mech, x, xd, xdd, t=t)

    def physical_jacobian(self, x) -> np.ndarray:
        """The 6x6 chart-free twist Jacobian, omega scaled by b (dimensionless)."""
        return kin.scaled_twist_jacobian(self.mech, x)

    def force_factor(self, x, q) -> np.ndarray:
        """beta = -dg_i/dq_i = 2 q (g_i = h_i(x) - q_i^2), m: tau = beta sigma / delta."""
        return 2 * q

    def x_from_pose(self, R, p, near=None):
        """x of a measured platform pose (:func:`rrps.rrps3.kinematics.x_from_pose`), or None."""
        return kin.x_from_pose(self.mech, R, p, near=near, tol=None)

    def q_velocity(self, x, xd) -> np.ndarray:
        """q-dot, m/s (:func:`rrps.rrps3.kinematics.q_velocity`)."""
        return kin.q_velocity(self.mech, x, xd)

    def mujoco(self):
        """The MuJoCo binding (:class:`rrps.rrps3.mjcf.ThreeRRPSBinding`)."""
        from rrps.rrps3.mjcf import ThreeRRPSBinding

        return ThreeRRPSBinding(self.mech)

    def perturbed(self, rng, rel: float, geometry: float) -> ThreeRRPS:
        """The same configuration with perturbed parameters (:func:`rrps.rrps3.model.perturbed`)."""
        from rrps.rrps3.model import perturbed

        return ThreeRRPS(
            Mechanism(perturbed(self.mech.params, rng, rel, geometry), self.mech.config)
        )

    def describe(self) -> dict:
        """:meth:`rrps.rrps3.model.Mechanism.describe`."""
        return self.mech.describe()


#: classes whose instances passed the protocol check (their members are the class's own)
_MODEL_TYPES: set = set()


@lru_cache(maxsize=64)
def _wrapped(mech: Mechanism) -> ThreeRRPS:
    return ThreeRRPS(mech)


def as_model(mech) -> MechanismModel:
    """The protocol view of a mechanism.

    Parameters
    ----------
    mech : Mechanism or MechanismModel
        A :class:`~rrps.rrps3.model.Mechanism` (wrapped in :class:`ThreeRRPS`, once per
        mechanism) or any object with the protocol's members (returned as it is).

    Returns
    -------
    MechanismModel

    Raises
    ------
    TypeError
        Neither.
    """
    if isinstance(mech, Mechanism):
        return _wrapped(mech)
    if type(mech) in _MODEL_TYPES:
        return mech
    if isinstance(mech, MechanismModel):  # a runtime Protocol check: 70 to 140 us a call
        _MODEL_TYPES.add(type(mech))
        return mech
    missing = [
        n
        for n in ("terms", "physical_jacobian", "inverse_dynamics", "describe")
        if not hasattr(mech, n)
    ]
    raise TypeError(
        f"{type(mech).__name__} is not a mechanism: it lacks {', '.join(missing)} "
        "(see rrps.protocol.MechanismModel)"
    )
