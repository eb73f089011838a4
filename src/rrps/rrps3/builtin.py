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

from rrps.protocol import KernelTerms, KernelTermsA, MechanismModel, Skeleton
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
        # the height z has no neutral value (0 is the base's plane): a path must fix it
        self.coordinate_defaults: tuple[float | None, ...] = (
            (0.0, 0.0, None) if mech.config.chart_kind is ChartKind.TILT else (0.0, 0.0, 0.0)
        )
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

    def chart_measure(self, x) -> float:
        """sigma_min / sigma_max of the chart's Jacobian E (omega rows times b, in m like
        the v rows) at one pose x (3,): 0 where the ZXZ or tilt chart degenerates."""
        E = kin.chart_jacobian(self.mech, x).copy()
        E[:3] *= self.mech.params.b
        s = np.linalg.svd(E, compute_uv=False)
        return float(s[-1] / s[0])

    def pose_details(self, x) -> dict:
        """The platform's pose (p, m; R) and the largest leg-plane residual (m, 0 on a
        valid pose) at one x (3,), JSON-ready (the configuration is :meth:`describe`'s)."""
        P = kin.pose(self.mech, x)
        return {
            "p": np.asarray(P.p).tolist(),
            "R": np.asarray(P.R).tolist(),
            "leg_plane_residual": float(np.max(np.abs(kin.leg_plane_residual(self.mech, x)))),
        }

    def skeleton(self, x) -> Skeleton:
        """The mechanism at one pose x (3,) as lines (:class:`rrps.protocol.Skeleton`), m:
        the legs A_i B_i, the platform B, the base A (a plate) and each metamorphic joint's
        revolute axis t_i through A_i (1.2 b long)."""
        m = self.mech
        P = kin.pose(m, np.asarray(x, float))
        A, B = np.asarray(m.base_points), np.asarray(P.B)
        t = np.asarray(m.t_axes) * 0.6 * float(m.params.b)
        return Skeleton(
            np.stack([A, B], axis=1),
            np.arange(3),
            B,
            A,
            np.asarray(P.p),
            np.stack([A - t, A + t], axis=1),
            base_outline=True,
        )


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
