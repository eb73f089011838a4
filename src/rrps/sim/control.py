"""Control laws for running a planned motion on a (simulated) robot.

A controller is called at each control instant with the time and what a robot measures
(leg lengths q and rates q-dot; the platform pose where the law needs it) and returns the
actuator forces tau (3,), N. Every law follows a :class:`Reference`: the planned motion
x(t) and its feedforward forces (the plan's, exact near each t_s). Gains follow one rule:
error dynamics e-ddot + 2 zeta omega e-dot + omega^2 e = 0, natural frequency ``omega``
(rad/s) and damping ``zeta``, in the output coordinates x for the computed-force laws;
for ``pd``, in actuator space, the matrices are scaled by the inertia M_q = d tau /
d q-ddot of the model along the reference (scheduled on a grid of SCHEDULE_POINTS
instants).

Laws (``CONTROLLERS``):

* ``ff``: the reference forces, open loop.
* ``pd``: the reference forces plus K_p (q_ref - q) + K_d (q-dot_ref - q-dot).
* ``computed``: computed force with the model: tau = ID(x, x-dot, x-ddot_ref +
  2 zeta omega (x-dot_ref - x-dot) + omega^2 (x_ref - x)), x from the measured pose and
  x-dot = (dq/dx)^-1 q-dot. Ill-defined at a physical singularity (dq/dx and det A vanish
  there): it is expected to fail through t_s, which is what the literature reports of
  computed-torque control at Type-2 singularities.
* ``crossing``: computed force made robust at Type-2 singularities by damped least
  squares (Nakamura and Hanafusa 1986, "Inverse kinematic solutions with singularity
  robustness for robot manipulator control", J. Dyn. Syst. Meas. Control 108:163-171;
  Wampler 1986, IEEE Trans. SMC 16:93-101), applied here to the force solve of the
  inverse dynamics, which is rrps' own use of it. The feedforward multipliers lambda_ff =
  tau_ref / 2q (exact through t_s, from the plan's series) are kept, and only the
  feedback's residual W_a(x, x-dot, x-ddot_cmd) - A^T lambda_ff is solved for, by
  (A A^T + mu^2 I)^-1 A with mu = DAMPING sigma_max(A): away from a singularity this is
  ``computed`` (to (DAMPING sigma_max / sigma)^2 relative in the direction of each
  singular value sigma of A); at t_s the feedback along the direction the actuators
  cannot push in is dropped (its force would be unbounded) while the planned forces
  still carry the crossing. x-dot is estimated the same way: the part q-dot sees,
  by the damped solve of (dq/dx) x-dot = q-dot (damping VELOCITY_DAMPING), the rest from
  the reference.

The numeric core only: no MuJoCo here (:func:`rrps.sim.verify.closed_loop` runs it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rrps._doc import shared
from rrps.crossing import evaluate
from rrps.errors import BadValue
from rrps.protocol import MechanismModel, simulated, skeleton, tau_jacobian
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Mechanism

__all__ = [
    "CONTROLLERS",
    "Controller",
    "DAMPING",
    "Frames",
    "Gains",
    "Reference",
    "VELOCITY_DAMPING",
    "actuator_inertia",
    "frames",
    "make",
    "reference_from_motion",
    "reference_from_plan",
]

CONTROLLERS = ("ff", "pd", "computed", "crossing")


@dataclass(frozen=True)
class Reference:
    """What the controller tracks: ``motion(t)`` -> (x, xd, xdd) (N, 3) for times t (N,);
    ``forces(t)`` -> tau (N, 3), N; the planned crossings' times ``t_s`` (s) and the
    duration, s. ``mech`` is the model the controller believes in (a
    :class:`~rrps.rrps3.model.Mechanism` given is held as its model, ``as_model``)."""

    mech: MechanismModel
    motion: Callable
    forces: Callable
    t_s: tuple = ()
    duration: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mech", as_model(self.mech))


@dataclass(frozen=True)
class Gains:
    """omega (rad/s) and zeta of the error dynamics; the default 60 rad/s is well above
    the open-loop growth rates (about 25 1/s, see rrps.protocol.open_loop_rates)."""

    omega: float = 60.0
    zeta: float = 1.0

    def __post_init__(self):
        if not (self.omega > 0 and np.isfinite(self.omega)):
            raise BadValue("omega", self.omega, "a natural frequency > 0 rad/s")
        if not (self.zeta > 0 and np.isfinite(self.zeta)):
            raise BadValue("zeta", self.zeta, "a damping ratio > 0")


@shared
def actuator_inertia(mech: Mechanism, x, xd, xdd, h: float = 1e-6) -> np.ndarray:
    """The actuator-space inertia M_q = d tau / d q-ddot of the model.

    @@mech_only
        The model.
    x, xd, xdd : array_like, shape (3,) or (N, 3)
        States (rad, m; per s; per s^2).
    h : float
        Step of the central differences in x-ddot.

    Returns
    -------
    ndarray, shape (3, 3) or (N, 3, 3)
        M_q, kg: d tau / d x-ddot (central differences of the inverse dynamics) times
        (dq/dx)^-1.
    """
    single = np.ndim(x) == 1
    x, xd, xdd = (np.atleast_2d(np.asarray(a, float)) for a in (x, xd, xdd))
    model = as_model(mech)
    T = tau_jacobian(model, x, xd, xdd, wrt=("xdd",), h=h)  # T[k,i,j] = dtau_i/dxdd_j
    q = model.inverse_kinematics(x)
    Jq = model.jacobian_A(x) / model.force_factor(x, q)[..., None]  # dq/dx = -B^-1 A
    M = T @ np.linalg.inv(Jq)
    return M[0] if single else M


#: grid of the gain schedule, instants over the duration; and the largest condition
#: number of dq/dx at which M_q is trusted (nearer a singularity the schedule holds the
#: nearest trusted value)
SCHEDULE_POINTS = 801
SCHEDULE_COND = 1e6
#: the gains at t use the softest M_q within this many grid instants of t: M_q grows
#: without bound towards a physical singularity, and gains stiffer than the local inertia
#: go unstable at a 1 ms control period
SCHEDULE_SPREAD = 3


def _inertia_schedule(ref: Reference):
    """(t (K,), M_q (K, 3, 3)) along the reference, singular instants left out."""
    t = np.linspace(0.0, ref.duration, SCHEDULE_POINTS)
    x, xd, xdd = ref.motion(t)
    model = ref.mech
    q = model.inverse_kinematics(x)
    keep = np.linalg.cond(model.jacobian_A(x) / (2 * q[..., None])) <= SCHEDULE_COND
    return t[keep], actuator_inertia(ref.mech, x[keep], xd[keep], xdd[keep])


#: the crossing law's damping: mu = DAMPING sigma_max in its least-squares solves.
#: Measured on the reproduction's crossings (nominal model, 1 ms): 0.01 tracks every one
#: within 0.1 mm and 0.1 deg at t_s; 0.05 puts Config III 0.22 deg off at t_s, 0.2 loses
#: II_30_30 after its crossing, 0.003 loses II_45_45
DAMPING = 0.01
#: the damping of the x-dot estimate's solve (dq/dx) x-dot = q-dot in the crossing law.
#: Past t_s, as sigma_min / sigma_max of dq/dx grows through DAMPING, the estimate starts
#: trusting q-dot along the direction that was blind, amplified by 1/sigma. Closed-loop
#: peak over the plan's (nominal model, 1 ms): at 0.01, the mixed configuration (0, 90,
#: 90 deg, crossing at 4.2 rad/s) chattered there to 13 x, II_30_30 1.46 x, I_54.7 1.21 x;
#: at 0.02 they are 1.01, 1.02 and 1.56 x (I_60, II_45_45, III 1.00 x); at 0.03, 1.02,
#: 1.02 and 1.88 x; 0.1 loses the mixed crossing after t_s (11 mm)
VELOCITY_DAMPING = 0.02


def _damped_solve(M: np.ndarray, r: np.ndarray, damping: float) -> np.ndarray:
    """argmin_v |M v - r|^2 + mu^2 |v|^2 with mu = damping sigma_max(M), by the SVD."""
    U, S, Vt = np.linalg.svd(M)
    mu = damping * S[0]
    return Vt.T @ (S / (S * S + mu * mu) * (U.T @ r))


def _state_terms(mech: MechanismModel, x, xd, xdd):
    """(W_a (3,), A (3, 3), q (3,), q-dot (3,)) at one state, from the compiled kernel
    (:func:`rrps.crossing.evaluate`)."""
    Wa, _, _, q, qd, _, A = evaluate(mech, x[None], xd[None], xdd[None], with_A=True)
    return Wa[0], A[0], q[0], qd[0]


@dataclass
class Controller:
    """A law of ``CONTROLLERS`` bound to a reference; call it as
    ``controller(t, q, qd, pose=(R, p))`` -> tau (3,), N."""

    law: str
    ref: Reference
    gains: Gains = field(default_factory=Gains)
    damping: float = DAMPING
    control_dt: float = 1e-3
    Kp: np.ndarray = field(init=False)
    Kd: np.ndarray = field(init=False)

    def __post_init__(self):
        if self.law not in CONTROLLERS:
            raise BadValue("controller", self.law, f"one of {', '.join(CONTROLLERS)}")
        if not (0 < self.damping < 1):
            raise BadValue("damping", self.damping, "a fraction in (0, 1)")
        if self.law == "pd":  # the law with feedback on q
            self._t, self._M = _inertia_schedule(self.ref)
            self._K = {}  # the gains per schedule instant, as they are first needed
            self._gains_at(0.0)
        else:
            dof = len(self.ref.mech.coordinate_names)
            self.Kp = self.Kd = np.zeros((dof, dof))

    def _gains_at(self, t: float) -> None:
        """K_p = omega^2 M, K_d = 2 zeta omega M with M the start pose's M_q, scaled down
        where the reference's local M_q (the softest within SCHEDULE_SPREAD grid instants)
        is so much lighter that K_d dt / M_local would exceed 1 at the control period dt.
        Measured on the Configuration III plan, 20 draws at 5 % model error: following
        M_q(t) itself gave 38 % success and median peaks of 540 N (it grows without bound
        towards t_s); capping it at the start's norm 15 %; the start's gains 94 %, but they
        go unstable after I_60's crossing at 1 ms, which this limit prevents."""
        k = int(np.argmin(np.abs(self._t - t)))
        if k in self._K:
            self.Kp, self.Kd = self._K[k]
            return
        near = self._M[max(0, k - SCHEDULE_SPREAD) : k + SCHEDULE_SPREAD + 1]
        local = min(near, key=lambda m: np.linalg.norm(m, 2))  # the softest nearby
        w, z = self.gains.omega, self.gains.zeta
        ratio = np.linalg.norm(np.linalg.solve(local, self._M[0]), 2)
        limit = 1.0 / (2 * z * w * self.control_dt)  # K_d dt / M_local <= 1
        M = self._M[0] * min(1.0, limit / ratio)
        self.Kp, self.Kd = self._K[k] = w * w * M, 2 * z * w * M

    def __call__(self, t: float, q, qd, pose=None) -> np.ndarray:
        x, xd, xdd = (a[0] for a in self.ref.motion(np.array([t])))
        ff = self.ref.forces(np.array([t]))[0]
        if self.law == "ff":
            return ff
        if self.law == "pd":
            self._gains_at(t)
            _, _, q_ref, qd_ref = _state_terms(self.ref.mech, x, xd, xdd)
            return ff + self.Kp @ (q_ref - q) + self.Kd @ (qd_ref - qd)
        xm = simulated(self.ref.mech).x_from_pose(pose[0], pose[1], near=x)
        if xm is None:
            return np.full(len(x), np.nan)
        if self.law == "computed":
            return self._computed(x, xd, xdd, xm, qd)
        return self._crossing(x, xd, xdd, xm, qd, ff)

    def _command(self, x, xd, xdd, xm, xdm) -> np.ndarray:
        """The commanded x-ddot of the computed-force laws."""
        w, z = self.gains.omega, self.gains.zeta
        return xdd + 2 * z * w * (xd - xdm) + w * w * (x - xm)

    def _computed(self, x, xd, xdd, xm, qd) -> np.ndarray:
        model = self.ref.mech
        qm = model.inverse_kinematics(xm)
        Jq = model.jacobian_A(xm) / model.force_factor(xm, qm)[:, None]
        try:
            xdm = np.linalg.solve(Jq, qd)
        except np.linalg.LinAlgError:
            return np.full(len(x), np.nan)
        cmd = self._command(x, xd, xdd, xm, xdm)
        return model.inverse_dynamics(xm[None], xdm[None], cmd[None]).tau[0]

    def _crossing(self, x, xd, xdd, xm, qd, ff) -> np.ndarray:
        """The damped least-squares computed force (see the module): tau = beta lambda
        (beta = 2 q for the 3-(rR)PS), lambda = lambda_ff + the damped solve of
        A^T d lambda = W_a(cmd) - A^T lambda_ff."""
        mech = self.ref.mech
        _, A, qm, _ = _state_terms(mech, xm, xd, xdd)
        beta = mech.force_factor(xm, qm)
        Jq = A / beta[:, None]
        xdm = xd + _damped_solve(Jq, qd - Jq @ xd, VELOCITY_DAMPING)
        Wa = _state_terms(mech, xm, xdm, self._command(x, xd, xdd, xm, xdm))[0]
        lam_ff = ff / beta
        return beta * (lam_ff + _damped_solve(A.T, Wa - A.T @ lam_ff, self.damping))


def make(
    law: str,
    ref: Reference,
    omega: float = 60.0,
    zeta: float = 1.0,
    damping: float = DAMPING,
    control_dt: float = 1e-3,
) -> Controller:
    """A controller of law ``law`` tracking ``ref``, with gains from the rule.

    Parameters
    ----------
    law : {'ff', 'pd', 'computed', 'crossing'}
        See the module.
    ref : Reference
        The motion, its forces and its crossings.
    omega : float
        Natural frequency of the error dynamics, rad/s.
    zeta : float
        Their damping ratio.
    damping : float
        The crossing law's damping, a fraction of sigma_max (DAMPING).
    control_dt : float
        The control period the pd gains are limited for, s.

    Returns
    -------
    Controller

    Raises
    ------
    rrps.errors.BadValue
        An unknown law, or a gain or damping out of range.
    """
    return Controller(law, ref, Gains(omega, zeta), damping, control_dt)


def reference_from_plan(plan) -> Reference:
    """The :class:`Reference` of a planned crossing.

    Parameters
    ----------
    plan : rrps.planning.Plan

    Returns
    -------
    Reference
        The plan's motion, its forces (exact near each t_s) and its crossings.
    """
    return Reference(
        plan.mech, plan.motion, plan.forces_at, tuple(c.t for c in plan.crossings), plan.duration
    )


@shared
def reference_from_motion(mech: Mechanism, motion, duration: float) -> Reference:
    """The :class:`Reference` of a motion with no planned crossing.

    @@mech_only
        The model the controller believes in.
    motion : callable
        t (N,) -> (x, xd, xdd), each (N, 3).
    duration : float
        s.

    Returns
    -------
    Reference
        With the forces from the inverse dynamics.
    """

    model = as_model(mech)

    def forces(t):
        return model.inverse_dynamics(*motion(np.asarray(t, float))).tau

    return Reference(model, motion, forces, (), float(duration))


@dataclass(frozen=True)
class Frames:
    """A reference sampled for an animation (:func:`frames`): times t (N,) s, the
    mechanism at each (``skeletons``: one :class:`rrps.protocol.Skeleton` per frame, m),
    the planned forces tau (N, n), N or N m, the crossings t_s, s, and the forces on a fine
    grid for the force plot (t_fine, tau_fine)."""

    t: np.ndarray
    skeletons: tuple
    tau: np.ndarray
    t_s: tuple
    t_fine: np.ndarray
    tau_fine: np.ndarray
    #: per frame, frames per second of motion time there (more near t_s in slow motion)
    density: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _frame_times(T: float, dt: float, t_s: list, slow: float, window: float):
    """Frame times on [0, T], dt apart, and ``slow`` times closer within ``window`` of each
    t_s (centred on it, so t_s is a frame); (times, the slow-down of each)."""
    if slow <= 1:
        t = np.unique(np.concatenate([np.linspace(0.0, T, int(round(T / dt)) + 1), t_s]))
        return t, np.ones(len(t))
    h = dt / slow
    k = int(round(window / h))
    edges, parts, marks = 0.0, [], []
    for ts in t_s:
        a, b = max(ts - k * h, edges), min(ts + k * h, T)
        seg = np.linspace(edges, a, max(int(round((a - edges) / dt)), 1) + 1)
        win = ts + h * np.arange(-int(round((ts - a) / h)), int(round((b - ts) / h)) + 1)
        parts += [seg, win]
        marks += [np.ones(len(seg)), np.full(len(win), slow)]
        edges = b
    parts.append(np.linspace(edges, T, max(int(round((T - edges) / dt)), 1) + 1))
    marks.append(np.ones(len(parts[-1])))
    t, i = np.unique(np.concatenate(parts), return_index=True)
    return t, np.concatenate(marks)[i]


def frames(
    ref: Reference,
    fps: float = 25.0,
    seconds: float | None = None,
    slow: float = 1.0,
    window: float = 0.0,
) -> Frames:
    """A reference at ``fps`` frames per second of its own time (or ``seconds`` long),
    ``slow`` times as many within ``window`` s of each crossing (slow motion there).

    Parameters
    ----------
    ref : Reference
    fps : float
        Frames per second of motion time.
    seconds : float, optional
        The whole motion in this many frames / fps instead.
    slow : float
        The slow-down around each t_s (1: none).
    window : float
        s either side of each t_s.

    Returns
    -------
    Frames
        Every t_s is one of the frames; ``density`` per frame.
    """
    T = ref.duration
    n = max(int(round((seconds or T) * fps)), 2)
    dt = T / (n - 1)
    t, factor = _frame_times(T, dt, sorted(ref.t_s), slow if window > 0 else 1.0, window)
    factor = factor * fps  # frames per second of motion time, nominal
    x = ref.motion(t)[0]
    fine = np.unique(np.concatenate([np.linspace(0.0, ref.duration, 1001), list(ref.t_s)]))
    model = ref.mech
    return Frames(
        t,
        tuple(skeleton(model, xk) for xk in x),
        np.asarray(ref.forces(t)),
        tuple(ref.t_s),
        fine,
        np.asarray(ref.forces(fine)),
        factor,
    )
