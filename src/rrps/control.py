"""Control laws for running a planned motion on a (simulated) robot (issue 10).

A controller is called at each control instant with the time and what a robot measures
(leg lengths q and rates q-dot; the platform pose where the law needs it) and returns the
actuator forces tau (3,), N. Every law follows a :class:`Reference`: the planned motion
x(t) and its feedforward forces (the plan's, exact near each t_s). Gains follow one rule:
error dynamics e-ddot + 2 zeta omega e-dot + omega^2 e = 0, natural frequency ``omega``
(rad/s) and damping ``zeta``; in actuator space the matrices are scaled by the inertia
M_q = d tau / d q-ddot of the model along the reference (scheduled on a grid of
SCHEDULE_POINTS instants), so the rule holds per mode wherever the robot is.

Laws (``CONTROLLERS``):

* ``ff``: the reference forces, open loop.
* ``pd``: the reference forces plus K_p (q_ref - q) + K_d (q-dot_ref - q-dot).
* ``computed``: computed force with the model: tau = ID(x, x-dot, x-ddot_ref +
  2 zeta omega (x-dot_ref - x-dot) + omega^2 (x_ref - x)), x from the measured pose and
  x-dot = (dq/dx)^-1 q-dot. Ill-defined at a physical singularity (dq/dx and det A vanish
  there): it is expected to fail through t_s, which is what the literature reports of
  computed-torque control at Type-2 singularities.
* ``crossing``: ``computed`` away from every planned crossing, and within a window of
  ``window`` (fraction of the duration) around each t_s the reference forces (the exact
  series limit) plus the ``pd`` feedback, which stay well-defined through t_s. A switched
  law, rrps' own; it uses nothing but the plan and the model.

The numeric core only: no MuJoCo here (:func:`rrps.verify.closed_loop` runs it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from rrps import kinematics as kin
from rrps.dynamics import inverse_dynamics
from rrps.errors import BadValue
from rrps.model import Mechanism

__all__ = ["CONTROLLERS", "Controller", "Gains", "Reference", "actuator_inertia", "make",
           "reference_from_motion", "reference_from_plan"]

CONTROLLERS = ("ff", "pd", "computed", "crossing")


@dataclass(frozen=True)
class Reference:
    """What the controller tracks: ``motion(t)`` -> (x, xd, xdd) (N, 3) for times t (N,);
    ``forces(t)`` -> tau (N, 3), N; the planned crossings' times ``t_s`` (s) and the
    duration, s. ``mech`` is the model the controller believes in."""

    mech: Mechanism
    motion: Callable
    forces: Callable
    t_s: tuple = ()
    duration: float = 1.0


@dataclass(frozen=True)
class Gains:
    """omega (rad/s) and zeta of the error dynamics; the default 60 rad/s is well above
    the open-loop growth rates (about 25 1/s, see rrps.dynamics.open_loop_rates)."""

    omega: float = 60.0
    zeta: float = 1.0

    def __post_init__(self):
        if not (self.omega > 0 and np.isfinite(self.omega)):
            raise BadValue("omega", self.omega, "a natural frequency > 0 rad/s")
        if not (self.zeta > 0 and np.isfinite(self.zeta)):
            raise BadValue("zeta", self.zeta, "a damping ratio > 0")


def actuator_inertia(mech: Mechanism, x, xd, xdd, h: float = 1e-6) -> np.ndarray:
    """M_q = d tau / d q-ddot (3, 3), kg, at one state: d tau / d x-ddot (central
    differences of the inverse dynamics) times (dq/dx)^-1."""
    x, xd, xdd = (np.asarray(a, float) for a in (x, xd, xdd))
    e = np.eye(3) * h
    s = np.concatenate([xdd + e, xdd - e])
    tau = inverse_dynamics(mech, np.tile(x, (6, 1)), np.tile(xd, (6, 1)), s).tau
    T = ((tau[:3] - tau[3:]) / (2 * h)).T
    q = kin.inverse_kinematics(mech, x)
    Jq = kin.jacobian_A(mech, x) / (2 * q[:, None])  # dq/dx
    return T @ np.linalg.inv(Jq)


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
    keep, Ms = [], []
    for k in range(len(t)):
        q = kin.inverse_kinematics(ref.mech, x[k])
        if np.linalg.cond(kin.jacobian_A(ref.mech, x[k]) / (2 * q[:, None])) > SCHEDULE_COND:
            continue
        keep.append(t[k])
        Ms.append(actuator_inertia(ref.mech, x[k], xd[k], xdd[k]))
    return np.array(keep), np.array(Ms)


@dataclass
class Controller:
    """A law of ``CONTROLLERS`` bound to a reference; call it as
    ``controller(t, q, qd, pose=(R, p))`` -> tau (3,), N."""

    law: str
    ref: Reference
    gains: Gains = field(default_factory=Gains)
    window: float = 0.05
    control_dt: float = 1e-3
    Kp: np.ndarray = field(init=False)
    Kd: np.ndarray = field(init=False)

    def __post_init__(self):
        if self.law not in CONTROLLERS:
            raise BadValue("controller", self.law, f"one of {', '.join(CONTROLLERS)}")
        if self.law in ("pd", "crossing"):  # the laws with feedback on q
            self._t, self._M = _inertia_schedule(self.ref)
            self._gains_at(0.0)
        else:
            self.Kp = self.Kd = np.zeros((3, 3))

    def _gains_at(self, t: float) -> None:
        """K_p = omega^2 M, K_d = 2 zeta omega M with M the start pose's M_q, scaled down
        where the reference's local M_q (the softest within SCHEDULE_SPREAD grid instants)
        is so much lighter that K_d dt / M_local would exceed 1 at the control period dt.
        Measured on the Configuration III plan, 20 draws at 5 % model error: following
        M_q(t) itself gave 38 % success and median peaks of 540 N (it grows without bound
        towards t_s); capping it at the start's norm 15 %; the start's gains 94 %, but they
        go unstable after I_60's crossing at 1 ms, which this limit prevents."""
        k = int(np.argmin(np.abs(self._t - t)))
        near = self._M[max(0, k - SCHEDULE_SPREAD):k + SCHEDULE_SPREAD + 1]
        local = min(near, key=lambda m: np.linalg.norm(m, 2))  # the softest nearby
        w, z = self.gains.omega, self.gains.zeta
        ratio = np.linalg.norm(np.linalg.solve(local, self._M[0]), 2)
        limit = 1.0 / (2 * z * w * self.control_dt)  # K_d dt / M_local <= 1
        M = self._M[0] * min(1.0, limit / ratio)
        self.Kp, self.Kd = w * w * M, 2 * z * w * M

    def _near_crossing(self, t: float) -> bool:
        return any(abs(t - ts) < self.window * self.ref.duration for ts in self.ref.t_s)

    def __call__(self, t: float, q, qd, pose=None) -> np.ndarray:
        x, xd, xdd = (a[0] for a in self.ref.motion(np.array([t])))
        if self.law == "ff":
            return self.ref.forces(np.array([t]))[0]
        if self.law == "pd" or (self.law == "crossing" and self._near_crossing(t)):
            self._gains_at(t)
            mech = self.ref.mech
            q_ref = kin.inverse_kinematics(mech, x)
            qd_ref = kin.q_velocity(mech, x, xd)
            ff = self.ref.forces(np.array([t]))[0]
            return ff + self.Kp @ (q_ref - q) + self.Kd @ (qd_ref - qd)
        return self._computed(x, xd, xdd, q, qd, pose)

    def _computed(self, x, xd, xdd, q, qd, pose) -> np.ndarray:
        mech = self.ref.mech
        xm = kin.x_from_pose(mech, pose[0], pose[1], near=x, tol=None)
        if xm is None:
            return np.full(3, np.nan)
        qm = kin.inverse_kinematics(mech, xm)
        Jq = kin.jacobian_A(mech, xm) / (2 * qm[:, None])
        try:
            xdm = np.linalg.solve(Jq, qd)
        except np.linalg.LinAlgError:
            return np.full(3, np.nan)
        w, z = self.gains.omega, self.gains.zeta
        cmd = xdd + 2 * z * w * (xd - xdm) + w * w * (x - xm)
        return inverse_dynamics(mech, xm[None], xdm[None], cmd[None]).tau[0]


def make(law: str, ref: Reference, omega: float = 60.0, zeta: float = 1.0,
         window: float = 0.05) -> Controller:
    """A controller ``law`` tracking ``ref`` with the gain rule (omega rad/s, zeta)."""
    return Controller(law, ref, Gains(omega, zeta), window)


def reference_from_plan(plan) -> Reference:
    """The :class:`Reference` of a :class:`rrps.planning.Plan`: its motion, its forces
    (exact near each t_s) and its crossings."""
    return Reference(plan.mech, plan.motion, plan.forces_at,
                     tuple(c.t for c in plan.crossings), plan.duration)


def reference_from_motion(mech: Mechanism, motion, duration: float) -> Reference:
    """The :class:`Reference` of a motion with no planned crossing (forces from the
    inverse dynamics)."""
    def forces(t):
        return inverse_dynamics(mech, *motion(np.asarray(t, float))).tau

    return Reference(mech, motion, forces, (), float(duration))
