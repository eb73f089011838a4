"""Independent check of the forces and the motion in MuJoCo (``mujoco==4.0.1``).

Every check here works on any mechanism through its :class:`rrps.protocol.SimulationBinding`
(``model.mujoco()``; :mod:`rrps.rrps3.mjcf` has the 3-(rR)PS's): an open tree closed by
``<connect>`` equalities with an explicit stiff ``solref``. The checks:

* :func:`mujoco_inverse`: per sample, the tree's full state (positions, velocities,
  accelerations of every joint) is set from rrps' kinematics; ``mj_inverse`` with
  constraints disabled gives the generalised forces the motion needs; these are split into
  actuator forces (on the actuated joints) and loop-closure forces (the connect Jacobian,
  from ``mj_jac``) by solving  qfrc = S tau + J_c^T f  (exactly where the system is square,
  as the 3-(rR)PS's 12 equations in 12 unknowns; by least squares where a planar
  mechanism's connects repeat the out-of-plane equations).
* :func:`mujoco_forward`: the actuated joints are driven with rrps' tau(t) (motors, gear
  1), the model is integrated with RK4, and the drift from the plan is measured.
* :func:`closed_loop` and :func:`study`: a controller in the loop, with model errors.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass
from enum import Enum

import numpy as np

from rrps._doc import shared
from rrps.core.mujoco import TIMESTEP, Loaded
from rrps.defaults import TOLERANCES
from rrps.errors import BadValue
from rrps.protocol import (
    InverseDynamics,
    MechanismModel,
    SimulatedModel,
    actuator_units,
    open_loop_rates,
    simulated,
)
from rrps.rrps3.builtin import as_model
from rrps.rrps3.mjcf import build_mjcf, default_reference, jax_second_order, tree_state
from rrps.rrps3.model import Mechanism
from rrps.tables import csv_text, plotting

__all__ = [
    "build_mjcf",
    "check_motion",
    "closed_loop",
    "ClosedLoopResult",
    "default_reference",
    "FAILURES",
    "forces_csv",
    "Failure",
    "ForwardResult",
    "InverseCheck",
    "jax_second_order",
    "MotionCheck",
    "MotionStatus",
    "mujoco_forward",
    "mujoco_inverse",
    "mujoco_open_loop_rates",
    "rotation_angle",
    "study",
    "Study",
    "StudyLevel",
    "StudyStatus",
    "tree_state",
    "VERIFY_TOL_Q",
    "VERIFY_TOL_R",
    "wilson_interval",
]


@dataclass(frozen=True)
class InverseCheck:
    """rrps against MuJoCo's inverse dynamics. tau_rrps, tau_mujoco (N, 3), N; closure
    (N, 9) loop-closure forces, N; mae, max_err (3,) per leg, N, over the samples where
    both are finite (NaN if there is none); residual: the largest |qpos constraint
    violation| of the state handed to MuJoCo, m; undetermined: how many samples MuJoCo's
    split leaves undetermined (on or next to a Type-2 singularity: tau_mujoco NaN there)
    or rrps gives no finite tau for, left out of mae and max_err."""

    tau_rrps: np.ndarray
    tau_mujoco: np.ndarray
    closure: np.ndarray
    mae: np.ndarray
    max_err: np.ndarray
    residual: float
    undetermined: int = 0


def forces_csv(t, tau, tau_mujoco) -> str:
    """CSV of rrps' and MuJoCo's forces, for any number of actuators.

    Parameters
    ----------
    t : array_like, shape (N,)
        s.
    tau, tau_mujoco : array_like, shape (N, n)
        rrps' and MuJoCo's forces, N or N m (NaN where MuJoCo's split is undetermined).

    Returns
    -------
    str
        Columns t, tau<i>, tau<i>_mujoco; a non-finite value is an empty cell.
    """
    n = np.shape(tau)[1]
    cols = ["t", *(f"tau{i + 1}" for i in range(n)), *(f"tau{i + 1}_mujoco" for i in range(n))]
    return csv_text(cols, np.column_stack([t, tau, tau_mujoco]), 15)


@shared
def mujoco_inverse(mech: Mechanism | MechanismModel, x, xd, xdd, tau_rrps=None) -> InverseCheck:
    """Actuator forces from MuJoCo's inverse dynamics for each sample (see the module).

    @@model
    x, xd, xdd : array_like, shape (N, n)
        A motion's samples (the model's units; per s; per s^2).
    tau_rrps : ndarray, shape (N, n), optional
        rrps' forces to compare with (default: computed).

    Returns
    -------
    InverseCheck
        MuJoCo's tau (N or N m), NaN on samples where the split is not determined (a
        Type-2 singularity); the per-actuator mean and largest differences over the
        others, and how many were left out.
    """
    import mujoco

    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, xd, xdd))
    model = simulated(as_model(mech))
    L = model.mujoco().load()
    mj = L.model
    mj.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    data = mujoco.MjData(mj)
    qpos, qvel, qacc = L.state(x, xd, xdd)
    if tau_rrps is None:
        tau_rrps = model.inverse_dynamics(x, xd, xdd).tau
    n, nc = len(L.actuated_dof), len(L.closures)
    out, closure = np.zeros((len(x), n)), np.zeros((len(x), 3 * nc))
    worst = 0.0
    for k in range(len(x)):
        data.qpos[:], data.qvel[:], data.qacc[:] = qpos[k], qvel[k], qacc[k]
        mujoco.mj_inverse(mj, data)
        G, gap = _split_matrix(L, data)
        worst = max(worst, gap)
        sol = _split(G, data.qfrc_inverse, n)
        out[k], closure[k] = sol[:n], sol[n:]
    err = np.abs(out - tau_rrps)
    ok = np.all(np.isfinite(err), axis=1)
    mae, top = (
        (err[ok].mean(axis=0), err[ok].max(axis=0))
        if ok.any()
        else (np.full(n, np.nan), np.full(n, np.nan))
    )
    return InverseCheck(
        np.asarray(tau_rrps), out, closure, mae, top, worst, int(np.count_nonzero(~ok))
    )


def _split_matrix(L: Loaded, data) -> tuple[np.ndarray, float]:
    """G = [S, J_c^T] (nv, n + 3 n_c) of qfrc = S tau + J_c^T f at ``data``'s state, and the
    largest connect gap, m."""
    import mujoco

    mj = L.model
    n = len(L.actuated_dof)
    G = np.zeros((mj.nv, n + 3 * len(L.closures)))
    G[L.actuated_dof, np.arange(n)] = 1.0
    jp1, jp2 = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    worst = 0.0
    for i, c in enumerate(L.closures):
        tip = data.site_xpos[c.site].copy()
        mujoco.mj_jac(mj, data, jp1, None, tip, c.body1)
        mujoco.mj_jac(mj, data, jp2, None, tip, c.body2)
        G[:, n + 3 * i : n + 3 + 3 * i] = (jp1 - jp2).T
        anchor = data.xpos[c.body1] + data.xmat[c.body1].reshape(3, 3) @ c.point
        worst = max(worst, float(np.max(np.abs(anchor - tip))))
    return G, worst


def _split(G: np.ndarray, qfrc: np.ndarray, n: int) -> np.ndarray:
    """(tau, f) with G (tau, f) = qfrc: solved exactly when G is square, else by least
    squares (redundant connect rows); NaN where tau is not determined (the actuated
    columns depend on the connect columns: a Type-2 singularity)."""
    if G.shape[0] == G.shape[1]:
        try:
            return np.linalg.solve(G, qfrc)
        except np.linalg.LinAlgError:
            return np.full(G.shape[1], np.nan)
    tol = TOLERANCES.rank * np.max(np.abs(G))
    if np.linalg.matrix_rank(G, tol) < n + np.linalg.matrix_rank(G[:, n:], tol):
        return np.full(G.shape[1], np.nan)
    return np.linalg.lstsq(G, qfrc, rcond=None)[0]


@dataclass(frozen=True)
class ForwardResult:
    """Forward simulation driven by rrps' forces. t (M,) s; x_sim (M, 3) the platform's
    chart coordinates; q_sim (M, 3) m; drift_q, drift_p: max |q_sim - q_plan| and
    max |p_sim - p_plan|, m; drift_R: largest rotation angle between R_sim and R_plan, rad;
    integrator, timestep; q_plan (M, 3) m and angle (M,) rad, the planned leg lengths and
    the rotation angle between R_sim and R_plan at each recorded instant."""

    t: np.ndarray
    q_sim: np.ndarray
    p_sim: np.ndarray
    drift_q: float
    drift_p: float
    drift_R: float
    integrator: str
    timestep: float
    q_plan: np.ndarray | None = None
    angle: np.ndarray | None = None


@shared
def mujoco_forward(
    mech: Mechanism | MechanismModel,
    traj,
    t_end: float,
    timestep: float = TIMESTEP,
    record_every: int = 10,
    tau_fn=None,
    kp: float = 0.0,
    kd: float = 0.0,
) -> ForwardResult:
    """Integrate MuJoCo from the planned state at t = 0 with the motors set to rrps' tau.

    @@model
    traj : callable
        t (N,) -> (x, xd, xdd), each (N, n).
    t_end : float
        s.
    timestep : float
        s (RK4).
    record_every : int
        Steps between records.
    tau_fn : callable, optional
        t (N,) -> tau (N, n), N or N m (e.g. a planned crossing's forces, exact near
        t_s); default the inverse dynamics of ``traj``. Evaluated at each step's midpoint.
    kp, kd : float
        An optional PD on the actuated coordinates (N/m and N s/m for legs), added to the
        feedforward; 0 (the default) is open loop.

    Returns
    -------
    ForwardResult
        Simulated against planned q and pose, and the drifts.
    """
    import mujoco

    model = simulated(as_model(mech))
    L, data = _start(model, traj, timestep)
    steps = int(round(t_end / timestep))
    tm = (np.arange(steps) + 0.5) * timestep
    x, xd, xdd = traj(tm)
    tau = model.inverse_dynamics(x, xd, xdd).tau if tau_fn is None else tau_fn(tm)
    if kp or kd:
        xs, xds, _ = traj(np.arange(steps) * timestep)
        q_ref, qd_ref = model.inverse_kinematics(xs), model.q_velocity(xs, xds)
    act, dof, out = L.actuated_qpos, L.actuated_dof, L.output_body
    rec: dict[str, list] = {"t": [], "q": [], "p": [], "R": []}
    for k in range(steps):
        u = tau[k]
        if kp or kd:
            u = (
                u
                + kp * (q_ref[k] - data.qpos[act] - L.q_offset)
                + kd * (qd_ref[k] - data.qvel[dof])
            )
        data.ctrl[:] = u
        mujoco.mj_step(L.model, data)
        if (k + 1) % record_every == 0 or k == steps - 1:
            rec["t"].append(data.time)
            rec["q"].append(L.q_of(data))
            rec["p"].append(data.xpos[out].copy())
            rec["R"].append(data.xmat[out].reshape(3, 3).copy())
    ts, qs, ps, Rs = (np.array(rec[k]) for k in ("t", "q", "p", "R"))
    xp = traj(ts)[0]
    p_plan, R_plan = L.output_pose(xp)
    qplan = model.inverse_kinematics(xp)
    angle = rotation_angle(Rs, R_plan)
    return ForwardResult(
        ts,
        qs,
        ps,
        float(np.max(np.abs(qs - qplan))),
        float(np.max(np.abs(ps - p_plan))),
        float(np.max(angle)),
        "RK4",
        timestep,
        qplan,
        angle,
    )


def rotation_angle(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """The angle of R1^T R2.

    Parameters
    ----------
    R1, R2 : ndarray, shape (N, 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (N,)
        rad.
    """
    cosang = (np.einsum("nij,nij->n", R1, R2) - 1) / 2
    return np.arccos(np.clip(cosang, -1, 1))


@shared
def mujoco_open_loop_rates(mech: Mechanism | MechanismModel, x, xd, xdd) -> np.ndarray:
    """Growth rates of MuJoCo's own linearisation about each state of a motion.

    @@model,motion

    Returns
    -------
    ndarray, shape (N, 2 nv)
        1/s, sorted: log|mu| / dt for the eigenvalues mu of ``mjd_transitionFD``'s
        transition matrix (implicit integrator, centred differences), with the motors at
        rrps' forces.

    Notes
    -----
    The independent reference for :func:`rrps.protocol.open_loop_rates`: the
    mechanism's modes appear at the same rates; the stiff connect-constraint modes decay.
    """
    import mujoco

    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, xd, xdd))
    mdl = simulated(as_model(mech))
    L = mdl.mujoco().load(x_ref=x[0])
    model = L.model
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICIT  # FD does not take RK4
    data = mujoco.MjData(model)
    qpos, qvel, _ = L.state(x, xd, xdd)
    tau = mdl.inverse_dynamics(x, xd, xdd).tau
    n = 2 * model.nv + model.na
    out = np.empty((len(x), n))
    for k in range(len(x)):
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos[k], qvel[k], tau[k]
        mujoco.mj_forward(model, data)
        A = np.zeros((n, n))
        mujoco.mjd_transitionFD(model, data, 1e-6, True, A, None, None, None)
        out[k] = np.sort(np.log(np.abs(np.linalg.eigvals(A))) / model.opt.timestep)
    return out


# --------------------------------------------------------------------------- closed loop
#: defaults of a closed-loop run: control period, s; success tolerances: leg tracking, m;
#: platform off its planned branch (position m, rotation rad); connect-constraint gap, m
CONTROL_DT = 1e-3
TRACK_TOL_Q = TOLERANCES.track_q
BRANCH_TOL_P = TOLERANCES.branch_p
BRANCH_TOL_R = TOLERANCES.branch_r
GAP_TOL = TOLERANCES.gap
#: MuJoCo integrators a closed-loop run may use. 'rk4' is the model's own (as the
#: open-loop checks use). 'euler' (MuJoCo's semi-implicit Euler) costs 5.1 us a step
#: against 19 for RK4 on the 3-(rR)PS (0.1 ms steps). On the Configuration III plan,
#: 32 draws (the four laws at 5 % and 10 % model error) gave the same verdict with
#: each, and RMS leg errors and force peaks within 1 % (the computed-force law, which
#: fails at the singularity either way, excepted; tested on two draws)
INTEGRATORS = ("rk4", "euler")


class Failure(str, Enum):
    """What a closed-loop run failed first (:attr:`ClosedLoopResult.failure`), in the order
    the checks are judged; ``NONE`` when it crossed. A str: its value is what JSON and the
    study's tables hold."""

    NONE = ""
    NON_FINITE = "a force or state became non-finite"
    TRACKING = "leg tracking error"
    BRANCH = "platform off its planned branch"
    JOINT = "a joint opened"
    FORCE = "forces far above the plan's"


#: the checks of a closed-loop verdict, in the order they are judged (Failure's values)
FAILURES = tuple(f.value for f in Failure if f is not Failure.NONE)


@dataclass(frozen=True)
class ClosedLoopResult:
    """One closed-loop MuJoCo run. t (M,) s at each control instant; q_ref, q_sim (M, 3) m;
    p_err (M,) m and R_err (M,) rad, the platform's distance from its planned pose; tau
    (M, 3) N applied; gap (M,) m, the largest connect-constraint violation. ``success``:
    every value finite, leg tracking within ``tol_q``, the platform on its planned branch
    (within BRANCH_TOL_P, BRANCH_TOL_R), the joints closed (gap within GAP_TOL)
    throughout, and the applied forces' peak within TOLERANCES.force_ratio times the
    plan's; ``reason`` says what failed first, with its numbers, and ``failure`` names
    that check alone (:class:`Failure`; ``Failure.NONE`` on success). rms_error,
    error_at_ts (m, the leg tracking error), peak_tau and planned_peak (N, the plan's
    over the same instants). For its figure and table: tol_q (m) and tol_R (rad), the
    tracking and branch tolerances judged; t_s (s) the planned crossings; units, the
    actuated coordinate's and the force's; name, the mechanism's."""

    t: np.ndarray
    q_ref: np.ndarray
    q_sim: np.ndarray
    p_err: np.ndarray
    R_err: np.ndarray
    tau: np.ndarray
    gap: np.ndarray
    success: bool
    reason: str
    rms_error: float
    error_at_ts: float | None
    peak_tau: float
    failure: Failure = Failure.NONE
    planned_peak: float = float("nan")
    tol_q: float = TRACK_TOL_Q
    tol_R: float = BRANCH_TOL_R
    t_s: tuple = ()
    units: tuple = ("m", "N")
    name: str = ""

    def to_csv(self) -> str:
        """The run at each control instant: t (s); q<i>_ref, q<i>_sim (the actuated
        coordinates' units); tau<i> (N or N m) applied; p_err (m), R_err (rad), gap (m);
        one column per actuator, for any number of them."""
        m, n = len(self.t), np.shape(self.q_ref)[-1]
        cols = [np.reshape(np.asarray(a, float), (m, -1)) for a in (self.q_ref, self.q_sim)]
        names = ["t", *(f"q{i + 1}_{k}" for k in ("ref", "sim") for i in range(n))]
        names += [f"tau{i + 1}" for i in range(n)] + ["p_err", "R_err", "gap"]
        table = np.column_stack(
            [self.t, *cols, np.reshape(self.tau, (m, n)), self.p_err, self.R_err, self.gap]
        )
        return csv_text(names, table, 15)

    def plot(self, title: str | None = None):
        """The simulated against the planned actuated coordinates, and the platform's
        rotation error, with the tolerances and the planned crossings
        (:func:`rrps.plotting.plot_tracking`).

        Parameters
        ----------
        title : str, optional
            Default: the mechanism's name and the verdict.

        Returns
        -------
        matplotlib.figure.Figure
        """
        if title is None:
            title = f"{self.name}: closed loop in MuJoCo: {self.reason}"
        return plotting().plot_tracking(
            self.t,
            self.q_ref,
            self.q_sim,
            self.R_err,
            title,
            tol_q=self.tol_q,
            tol_R=self.tol_R,
            t_s=self.t_s,
            units=self.units,
        )

    def to_dict(self) -> dict:
        ratio = self.peak_tau / self.planned_peak if self.planned_peak > 0 else None
        return {
            "success": self.success,
            "reason": self.reason,
            "failure": Failure(self.failure).value,
            "rms_error": self.rms_error,
            "error_at_ts": self.error_at_ts,
            "peak_tau": self.peak_tau,
            "planned_peak_tau": self.planned_peak,
            "peak_over_plan": ratio if ratio is not None and np.isfinite(ratio) else None,
            "max_error": float(np.max(np.abs(self.q_sim - self.q_ref)))
            if np.all(np.isfinite(self.q_sim))
            else None,
        }


def _measure(L: Loaded, data, rng, noise) -> tuple:
    """(q, q-dot, (R, p)) as sensors give them: the actuated coordinates and rates with
    Gaussian noise of std ``noise`` = (m, m/s; rad, rad/s for revolute actuators), and the
    output body's pose."""
    q = L.q_of(data)
    qd = data.qvel[L.actuated_dof].copy()
    if noise[0] or noise[1]:
        q = q + rng.normal(0, noise[0], len(q))
        qd = qd + rng.normal(0, noise[1], len(q))
    out = L.output_body
    return q, qd, (data.xmat[out].reshape(3, 3).copy(), data.xpos[out].copy())


def _start(model: SimulatedModel, traj, timestep: float, integrator: str = "rk4"):
    """(Loaded, data): MuJoCo's model at the planned state of ``traj`` at t = 0, with
    ``integrator`` (one of INTEGRATORS)."""
    import mujoco

    if integrator not in INTEGRATORS:
        raise BadValue("integrator", integrator, f"one of {', '.join(INTEGRATORS)}")
    x0, xd0, xdd0 = traj(np.array([0.0]))
    L = model.mujoco().load(x_ref=x0[0], timestep=timestep)
    L.model.opt.integrator = (
        mujoco.mjtIntegrator.mjINT_RK4 if integrator == "rk4" else mujoco.mjtIntegrator.mjINT_EULER
    )
    data = mujoco.MjData(L.model)
    qpos, qvel, _ = L.state(x0, xd0, xdd0)
    data.qpos[:], data.qvel[:] = qpos[0], qvel[0]
    mujoco.mj_forward(L.model, data)
    return L, data


def closed_loop(
    controller,
    true_mech=None,
    control_dt: float = CONTROL_DT,
    noise=(0.0, 0.0),
    delay: int = 0,
    tau_limit: float | None = None,
    tol_q: float = TRACK_TOL_Q,
    seed: int = 0,
    timestep: float = TIMESTEP,
    stop_on_failure: bool = False,
    tol=None,
    integrator: str = "rk4",
) -> ClosedLoopResult:
    """Run a controller on MuJoCo's model of a (possibly different) mechanism.

    Parameters
    ----------
    controller : rrps.sim.control.Controller
        The law and the reference it tracks (left unchanged).
    true_mech : Mechanism or MechanismModel, optional
        The simulated mechanism (default: the controller's own model); its
        ``mujoco()`` binding is run.
    control_dt : float
        The control period, s; forces are held between updates.
    noise : (float, float)
        Gaussian noise std on the measured q (m) and q-dot (m/s).
    delay : int
        Control periods of delay.
    tau_limit : float, optional
        Forces clipped to +-tau_limit, N.
    tol_q : float
        The leg tracking tolerance, m.
    seed : int
        Seed of the noise.
    timestep : float
        MuJoCo's timestep, s.
    stop_on_failure : bool
        End the run at the first instant the legs are more than ``tol_q`` off (the
        verdict is the same; the record stops there).
    tol : Tolerances, optional
        ``branch_p``, ``branch_r`` and ``gap`` of the verdict (default TOLERANCES).
    integrator : {'rk4', 'euler'}
        MuJoCo's integrator (see INTEGRATORS).

    Returns
    -------
    ClosedLoopResult
        The record and the verdict (``success``, ``reason``).

    Notes
    -----
    The run starts from the planned state at t = 0; the controller sees the measured q,
    q-dot and the platform pose.
    """
    import copy

    ref = controller.ref
    true_model = ref.mech if true_mech is None else as_model(true_mech)
    L, data = _start(simulated(true_model), ref.motion, timestep, integrator)
    rng = np.random.default_rng(seed)
    n_sub = max(1, int(round(control_dt / timestep)))
    controller = copy.copy(controller)  # a run of its own: the caller's is left as it was
    controller.ref = _on_grid(ref, n_sub * timestep)  # the reference, evaluated once
    q_stop = None
    if stop_on_failure:
        q_stop = (ref.mech.inverse_kinematics(controller.ref.motion.values[0]), tol_q)
    with _quiet_mujoco():
        rec = _run_loop(controller, L, data, rng, n_sub, noise, delay, tau_limit, timestep, q_stop)
    return _judge(controller.ref, rec, tol_q, tol or TOLERANCES)  # looked up on its grid


class _Grid:
    """``f(t)`` looked up on a grid of control instants (computed in one batch), and
    computed at any other t."""

    def __init__(self, f, grid: np.ndarray):
        self.f, self.grid, self.dt = f, grid, float(grid[1] - grid[0]) if len(grid) > 1 else 1.0
        self.values = f(grid)

    def __call__(self, t):
        t = np.asarray(t, float)
        if t.shape == (1,):  # the control loop's call: the same lookup without array work
            k = round(float(t[0]) / self.dt)  # half to even, as np.rint
            if 0 <= k < len(self.grid) and abs(self.grid[k] - t[0]) <= 1e-9:
                v = self.values
                return tuple(a[[k]] for a in v) if isinstance(v, tuple) else v[[k]]
            return self.f(t)
        k = np.rint(t / self.dt).astype(int)
        if k.min() >= 0 and k.max() < len(self.grid) and np.abs(self.grid[k] - t).max() <= 1e-9:
            v = self.values
            return tuple(a[k] for a in v) if isinstance(v, tuple) else v[k]
        return self.f(t)


def _on_grid(ref, dt: float):
    """``ref`` with its motion and forces precomputed at the control instants."""
    from dataclasses import replace

    grid = np.arange(int(round(ref.duration / dt)) + 1) * dt
    return replace(ref, motion=_Grid(ref.motion, grid), forces=_Grid(ref.forces, grid))


@contextmanager
def _quiet_mujoco():
    """MuJoCo's warnings (printed by its C library) kept off stderr; the run records
    divergence itself (data.warning)."""
    import mujoco

    old = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda msg: None)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(old)


def _run_loop(
    controller, L: Loaded, data, rng, n_sub, noise, delay, tau_limit, timestep, q_stop=None
):
    """The control loop of :func:`closed_loop` (``n_sub`` steps per control period);
    returns the record. ``q_stop``: (q_ref at each control instant, tol): stop once the
    legs are further off than tol."""
    import mujoco

    ref = controller.ref
    bad = mujoco.mjtWarning.mjWARN_BADQACC
    n = int(round(ref.duration / (n_sub * timestep)))
    rec: dict[str, list] = {k: [] for k in ("t", "q", "pose", "tau", "gap")}
    queue = []
    for k in range(n):
        q, qd, pose = _measure(L, data, rng, noise)
        rec["t"].append(data.time)
        rec["q"].append(L.q_of(data))
        rec["pose"].append(pose)
        rec["gap"].append(float(np.max(np.abs(data.efc_pos[: data.nefc]))) if data.nefc else 0.0)
        if q_stop is not None and np.max(np.abs(rec["q"][-1] - q_stop[0][k])) > q_stop[1]:
            rec["tau"].append(rec["tau"][-1] if rec["tau"] else np.zeros(len(q)))  # stop
            break
        queue.append(controller(data.time, q, qd, pose))
        u = queue.pop(0) if len(queue) > delay else ref.forces(np.array([data.time]))[0]
        u = u if tau_limit is None else np.clip(u, -tau_limit, tau_limit)
        rec["tau"].append(u)
        if not np.all(np.isfinite(u)):
            break
        data.ctrl[:] = u
        mujoco.mj_step(L.model, data, nstep=n_sub)  # the control period's steps, in C
        if data.warning[bad].number:
            rec["tau"][-1] = np.full(len(q), np.nan)  # MuJoCo reset a diverged state
            break
    return rec


def _judge(ref, rec, tol_q, tol) -> ClosedLoopResult:
    """The record of a closed-loop run against the reference, and its verdict."""
    t = np.array(rec["t"])
    xr = ref.motion(t)[0]
    model = simulated(ref.mech)
    p_plan, R_plan = model.mujoco().output_pose(xr)
    q_ref = model.inverse_kinematics(xr)
    q = np.array(rec["q"])
    R = np.array([r for r, _ in rec["pose"]])
    p = np.array([v for _, v in rec["pose"]])
    p_err = np.linalg.norm(p - p_plan, axis=1)
    R_err = rotation_angle(R, R_plan)
    tau, gap = np.array(rec["tau"]), np.array(rec["gap"])
    err = np.max(np.abs(q - q_ref), axis=1)
    finite, tracking, branch, joint, force = (f.value for f in list(Failure)[1:])
    fin = np.isfinite(tau)
    peak = float(np.max(np.abs(tau[fin]))) if fin.any() else float("nan")
    planned = float(np.max(np.abs(ref.forces(t)))) if len(t) else float("nan")
    checks = [
        (
            np.all(np.isfinite(tau)) and np.all(np.isfinite(q)) and len(t) > 0,
            finite,
            f"{finite} (the law is undefined there)",
        ),
        (np.all(err <= tol_q), tracking, f"{tracking} {np.max(err):.3g} m > {tol_q:g} m"),
        (
            np.all(p_err <= tol.branch_p) and np.all(R_err <= tol.branch_r),
            branch,
            f"{branch} (up to {np.max(p_err):.3g} m, {np.max(R_err):.3g} rad)",
        ),
        (np.all(gap <= tol.gap), joint, f"{joint} ({np.max(gap):.3g} m)"),
        (
            not peak > tol.force_ratio * planned,
            force,
            f"{force}: peak |tau| {peak:.4g} > {tol.force_ratio:g} x the planned "
            f"{planned:.4g} (N or N m)",
        ),
    ]
    failed = [(name, why) for ok, name, why in checks if not ok]
    at_ts = None
    if ref.t_s and len(t):
        at_ts = float(max(err[np.argmin(np.abs(t - ts))] for ts in ref.t_s))
    return ClosedLoopResult(
        t,
        q_ref,
        q,
        p_err,
        R_err,
        tau,
        gap,
        not failed,
        failed[0][1] if failed else "crossed",
        float(np.sqrt(np.mean(err**2))),
        at_ts,
        peak,
        Failure(failed[0][0]) if failed else Failure.NONE,
        planned,
        tol_q,
        tol.branch_r,
        tuple(ref.t_s or ()),
        actuator_units(model),
        model.describe()["mechanism"],
    )


def _draw(controller, true_model, seed: int, run_kw: dict) -> ClosedLoopResult:
    """One draw of :func:`study`: ``controller`` on the perturbed ``true_model`` (a task
    that runs in the caller's process or on a Dask worker)."""
    return closed_loop(controller, true_model, seed=seed, **run_kw)


class StudyStatus(str, Enum):
    """The verdict of a study (:attr:`Study.status`). A str: its value is what JSON holds."""

    ALL_CROSSED = "every draw crossed"
    SOME_FAILED = "some draws failed"
    NONE_CROSSED = "no draw crossed"


@dataclass(frozen=True)
class StudyLevel:
    """One model-error level of a study: ``rel`` (the relative error of masses, inertias
    and centres of mass), ``geometry`` (m) and its closed-loop ``runs``."""

    rel: float
    geometry: float
    runs: tuple[ClosedLoopResult, ...]

    @property
    def successes(self) -> int:
        return sum(bool(r.success) for r in self.runs)

    @property
    def success_rate(self) -> float:
        return self.successes / len(self.runs)

    @property
    def interval95(self) -> tuple[float, float]:
        """The success rate's 95 % Wilson interval (:func:`wilson_interval`)."""
        return wilson_interval(self.successes, len(self.runs))

    def to_dict(self) -> dict:
        """rel, geometry, success_rate, successes, interval95 (JSON-ready)."""
        return {
            "rel": self.rel,
            "geometry": self.geometry,
            "success_rate": self.success_rate,
            "successes": self.successes,
            "interval95": self.interval95,
        }


@dataclass(frozen=True)
class Study:
    """A Monte-Carlo robustness study (:func:`study`): ``controller`` (the law's name)
    run at each of ``levels``; ``name`` and ``configuration``, the mechanism's (for
    titles; its short name); ``status`` the verdict over every draw."""

    controller: str
    levels: tuple[StudyLevel, ...]
    name: str = ""
    configuration: str = ""

    @property
    def draws(self) -> int:
        """Runs per level."""
        return len(self.levels[0].runs)

    @property
    def level_runs(self) -> list[tuple[StudyLevel, ClosedLoopResult]]:
        """Every run with its level, in order."""
        return [(lv, r) for lv in self.levels for r in lv.runs]

    @property
    def status(self) -> StudyStatus:
        k = sum(bool(r.success) for _, r in self.level_runs)
        if k == len(self.level_runs):
            return StudyStatus.ALL_CROSSED
        return StudyStatus.SOME_FAILED if k else StudyStatus.NONE_CROSSED

    def to_dict(self) -> dict:
        """controller, configuration, status, perturb, geometry_m, draws, success_rate
        (all draws), levels (:meth:`StudyLevel.to_dict`), per_draw (each run's
        :meth:`ClosedLoopResult.to_dict` with its level's rel and geometry)."""
        per = [dict(r.to_dict(), rel=lv.rel, geometry=lv.geometry) for lv, r in self.level_runs]
        return {
            "controller": self.controller,
            "configuration": self.configuration,
            "status": self.status.value,
            "perturb": [lv.rel for lv in self.levels],
            "geometry_m": [lv.geometry for lv in self.levels],
            "draws": self.draws,
            "success_rate": float(np.mean([p["success"] for p in per])),
            "levels": [lv.to_dict() for lv in self.levels],
            "per_draw": per,
        }

    def to_csv(self) -> str:
        """One row per draw: rel, geometry (m), success (1 or 0), rms_error, max_error,
        error_at_ts (m; empty without a t_s), peak_tau, planned_peak_tau (N or N m)."""
        cols = ("rel", "geometry", "success", "rms_error", "max_error", "error_at_ts")
        rows = []
        for lv, r in self.level_runs:
            d = r.to_dict()
            rows.append(
                [lv.rel, lv.geometry, float(r.success), r.rms_error]
                + [math.nan if d[k] is None else d[k] for k in ("max_error", "error_at_ts")]
                + [r.peak_tau, r.planned_peak]
            )
        return csv_text((*cols, "peak_tau", "planned_peak_tau"), rows, 15)

    def plot(self, which: str = "bands"):
        """A figure of the study.

        Parameters
        ----------
        which : {'bands', 'success'}
            'bands': per level, the median and range over the draws of the tracking
            error and the forces against t (:func:`rrps.plotting.plot_study_bands`);
            'success': the success rate against the model error, with its 95 %
            intervals (:func:`rrps.plotting.plot_success`).

        Returns
        -------
        matplotlib.figure.Figure
        """
        pl = plotting()
        if which == "bands":
            return pl.plot_study_bands(self.levels, self.name)
        if which != "success":
            raise BadValue("which", which, "'bands' or 'success'")
        return pl.plot_success({self.controller: [lv.to_dict() for lv in self.levels]})


def study(controller, levels, draws: int, seed: int = 0, progress=None, client=None, **run_kw):
    """A Monte-Carlo robustness study over perturbed mechanisms.

    Parameters
    ----------
    controller : rrps.sim.control.Controller
    levels : sequence of (float, float)
        (relative error of masses, inertias and centres of mass; geometry error, m)
        (the model's ``perturbed``; the 3-(rR)PS: :func:`rrps.rrps3.model.perturbed`).
    draws : int
        Runs per level.
    seed : int
        Seed of the perturbations and of each run's noise.
    progress : callable, optional
        Called after each run.
    client : distributed.Client, optional
        Run the draws on its workers (default: one after another in this process).
    **run_kw
        Passed to :func:`closed_loop`.

    Returns
    -------
    Study
        Per level its runs (:class:`StudyLevel`), and the verdict.

    Notes
    -----
    The perturbations and each run's seed are drawn here, in order, so the result does
    not depend on where the runs go.
    """
    model = simulated(controller.ref.mech)
    tasks = []
    for li, (rel, geo) in enumerate(levels):
        rng = np.random.default_rng([seed, li])
        for _ in range(draws):
            p = model.perturbed(rng, rel, geo)
            tasks.append((li, p, int(rng.integers(2**31))))
    if client is None:
        runs = []
        for _, p, s in tasks:
            runs.append(_draw(controller, p, s, run_kw))
            if progress:
                progress()
    else:
        runs = _on_cluster(client, controller, tasks, run_kw, progress)
    out = tuple(
        StudyLevel(rel, geo, tuple(r for (lj, _, _), r in zip(tasks, runs) if lj == li))
        for li, (rel, geo) in enumerate(levels)
    )
    d = model.describe()
    short = d.get("configuration", {}).get("name", d["mechanism"])
    return Study(controller.law, out, d["mechanism"], short)


def wilson_interval(successes: int, draws: int, confidence: float = 0.95) -> tuple:
    """The Wilson score interval of a success rate (SciPy's ``binomtest``).

    Parameters
    ----------
    successes, draws : int
    confidence : float

    Returns
    -------
    (float, float)
        Its lower and upper ends, fractions in [0, 1].
    """
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(draws)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _on_cluster(client, controller, tasks, run_kw, progress) -> list:
    """The draws of :func:`study` on a Dask client's workers, in task order."""
    from distributed import as_completed

    ctl = client.scatter(controller, broadcast=True)
    futs = [client.submit(_draw, ctl, p, s, run_kw, pure=False) for _, p, s in tasks]
    for _ in as_completed(futs):
        if progress:
            progress()
    return client.gather(futs)


#: default tolerances of the forward check (rrps verify): leg drift, m; rotation, rad
VERIFY_TOL_Q = 1e-3
VERIFY_TOL_R = 0.01


class MotionStatus(str, Enum):
    """The verdict of :func:`check_motion`'s forward check (:attr:`MotionCheck.status`),
    judged in this order. A str: its value is what JSON holds."""

    PASSED = "passed"
    NON_FINITE = "the open-loop run became non-finite"
    LEG_DRIFT = "the legs drifted beyond tol_q"
    ROTATION_DRIFT = "the platform turned beyond tol_R"


@dataclass(frozen=True)
class MotionCheck:
    """MuJoCo's inverse and forward checks of one motion (:func:`check_motion`).

    ``res`` rrps' inverse dynamics, ``inverse`` MuJoCo's (:class:`InverseCheck`),
    ``forward`` the open-loop run (:class:`ForwardResult`), ``growth_rate`` the largest
    growth rate of the open-loop dynamics along the motion (1/s, None if undefined),
    ``passed``: the run within ``tol_q`` (the actuated coordinate's unit) and ``tol_R``
    (rad) of the plan, ``status`` which check failed (:class:`MotionStatus`); ``name``
    the mechanism's (for titles), ``configuration`` its short name (the 3-(rR)PS's
    configuration), ``units`` its actuated coordinate's and force's.
    """

    t: np.ndarray
    res: InverseDynamics
    inverse: InverseCheck
    forward: ForwardResult
    growth_rate: float | None
    tol_q: float
    tol_R: float
    passed: bool
    name: str = ""
    configuration: str = ""
    units: tuple = ("m", "N")

    @property
    def status(self) -> MotionStatus:
        fw = self.forward
        if not (np.isfinite(fw.drift_q) and np.isfinite(fw.drift_R)):
            return MotionStatus.NON_FINITE
        if fw.drift_q > self.tol_q:
            return MotionStatus.LEG_DRIFT
        return MotionStatus.ROTATION_DRIFT if fw.drift_R > self.tol_R else MotionStatus.PASSED

    def to_dict(self) -> dict:
        """JSON-ready: the inverse check and ``forward`` (drifts, tolerances, ``passed``,
        ``status`` and ``open_loop_growth_rate_1_s``)."""
        chk, fw, t = self.inverse, self.forward, self.t
        return {
            "configuration": self.configuration,
            "samples": int(len(t)),
            "inverse": {
                "mae_N": chk.mae.tolist(),
                "max_N": chk.max_err.tolist(),
                "undetermined": chk.undetermined,
                "closure_residual_m": chk.residual,
            },
            "forward": {
                "integrator": fw.integrator,
                "timestep_s": fw.timestep,
                "duration_s": float(t[-1] - t[0]),
                "drift_q_m": fw.drift_q,
                "drift_p_m": fw.drift_p,
                "drift_R_rad": fw.drift_R,
                "drive": "open loop: motors set to rrps' tau at each step's midpoint",
                "tolerance_q_m": self.tol_q,
                "tolerance_R_rad": self.tol_R,
                "passed": self.passed,
                "status": self.status.value,
                "open_loop_growth_rate_1_s": self.growth_rate,
            },
        }

    def to_csv(self) -> str:
        """rrps' and MuJoCo's forces at each sample: t (s), tau<i>, tau<i>_mujoco (N or
        N m; empty where MuJoCo's split is undetermined), for any number of actuators."""
        return forces_csv(self.t, self.res.tau, self.inverse.tau_mujoco)

    def plot(self, which: str = "forces", title: str | None = None):
        """A figure of the check.

        Parameters
        ----------
        which : {'forces', 'tracking'}
            'forces': rrps' (solid) and MuJoCo's (dashed) actuator forces
            (:func:`rrps.plotting.plot_forces`); 'tracking': the open-loop run against the
            plan, with the tolerances (:func:`rrps.plotting.plot_tracking`).
        title : str, optional
            Default: the mechanism and the check's result.

        Returns
        -------
        matplotlib.figure.Figure
        """
        pl, chk, fw, u = plotting(), self.inverse, self.forward, self.units
        if which == "forces":
            mae = np.array2string(chk.mae, precision=2)
            title = title or f"{self.name}: rrps (solid) and MuJoCo (dashed); MAE {mae} {u[1]}"
            return pl.plot_forces(
                self.t,
                self.res.tau,
                title,
                reference=chk.tau_mujoco,
                units=u,
            )
        if which != "tracking":
            raise BadValue("which", which, "'forces' or 'tracking'")
        rate = "undefined" if self.growth_rate is None else f"{self.growth_rate:.3g} 1/s"
        verdict = "pass" if self.passed else "FAIL"
        title = title or (
            f"{self.name}\nopen-loop MuJoCo run against the plan: {verdict} (growth rate {rate})"
        )
        t = fw.t + float(self.t[0])
        return pl.plot_tracking(
            t, fw.q_plan, fw.q_sim, fw.angle, title, self.tol_q, self.tol_R, units=u
        )


@shared
def check_motion(
    mech: Mechanism | MechanismModel,
    t,
    x,
    xd,
    xdd,
    tol_q: float = VERIFY_TOL_Q,
    tol_R: float = VERIFY_TOL_R,
) -> MotionCheck:
    """MuJoCo inverse and forward checks of one motion (``rrps verify``).

    @@model
    t : array_like, shape (N,)
        s.
    x, xd, xdd : array_like, shape (N, n)
    tol_q, tol_R : float
        The forward check passes when the open-loop run stays within tol_q (m) of the
        planned leg lengths and tol_R (rad) of the planned rotation.

    Returns
    -------
    MotionCheck
        With the growth rate of the open-loop dynamics
        (:func:`rrps.protocol.open_loop_rates`), which says whether a miss is physics.
    """
    from rrps.trajectory import hermite_motion

    t = np.asarray(t, float)
    mech = as_model(mech)
    res = mech.inverse_dynamics(x, xd, xdd, t=t)
    chk = mujoco_inverse(mech, x, xd, xdd, tau_rrps=res.tau)
    t0 = float(t[0])
    fw = mujoco_forward(mech, hermite_motion(t - t0, x, xd, xdd), float(t[-1] - t0))
    idx = np.unique(np.linspace(0, len(t) - 1, 7).round().astype(int))
    rates = open_loop_rates(mech, x[idx], xd[idx], xdd[idx]).real
    rate = float(np.max(rates[np.isfinite(rates)])) if np.isfinite(rates).any() else None
    passed = bool(fw.drift_q <= tol_q and fw.drift_R <= tol_R)
    d = mech.describe()
    short = d.get("configuration", {}).get("name", d["mechanism"])
    units = actuator_units(mech)
    return MotionCheck(t, res, chk, fw, rate, tol_q, tol_R, passed, d["mechanism"], short, units)
