"""Independent check of the forces in MuJoCo (``mujoco==4.0.1``).

:func:`build_mjcf` writes the mechanism as an open tree (three legs: a hinge about t_i and a
slide along u_i; a free platform) closed by three ``<connect>`` equalities (the spherical
joints) with an explicit stiff ``solref``. Two checks:

* :func:`mujoco_inverse`: per sample, the tree's full state (positions, velocities,
  accelerations of every joint) is set from rrps' kinematics; ``mj_inverse`` with
  constraints disabled gives the generalised forces the motion needs; these are split into
  actuator forces (on the slides) and loop-closure forces (the connect Jacobian, from
  ``mj_jac``) by solving  qfrc = S tau + J_c^T f  exactly (12 equations, 12 unknowns).
* :func:`mujoco_forward`: the slides are driven with rrps' tau(t) (motors, gear 1), the
  model is integrated with RK4, and the platform's drift from the planned x(t) is measured.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from rrps import dynamics as dyn
from rrps import kinematics as kin
from rrps import mechanics as core
from rrps.model import Mechanism
from rrps.config import TOLERANCES
from rrps._doc import shared

__all__ = ["build_mjcf", "check_motion", "closed_loop", "ClosedLoopResult", "default_reference",
           "FAILURES", "ForwardResult", "InverseCheck", "jax_second_order", "MotionCheck",
           "mujoco_forward", "mujoco_inverse", "mujoco_open_loop_rates", "study",
           "tree_state", "VERIFY_TOL_Q", "VERIFY_TOL_R"]

#: connect constraints: time constant 0.5 ms, critical damping (and solimp near 1)
SOLREF = (0.0005, 1.0)
SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
TIMESTEP = 1e-4


def _fmt(v) -> str:
    return " ".join(f"{float(c):.17g}" for c in np.ravel(v))


def _leg_frames(mech: Mechanism, x_ref: np.ndarray):
    """Per leg the body frame at the reference pose: x along t_i (the hinge), z along u_i."""
    L = kin.pose(mech, x_ref).B - mech.base_points
    q = np.linalg.norm(L, axis=1)
    frames = []
    for i in range(3):
        t = mech.t_axes[i]
        z = L[i] / q[i]
        y = np.cross(z, t)
        frames.append(np.stack([t, y, z], axis=1))
    return frames, q


def _quat(R: np.ndarray) -> np.ndarray:
    import mujoco

    qv = np.zeros(4)
    mujoco.mju_mat2Quat(qv, np.ascontiguousarray(R).ravel())
    return qv


@shared
def default_reference(mech: Mechanism) -> np.ndarray:
    """The pose the MuJoCo model is assembled at by default.

    @@mech

    Returns
    -------
    ndarray, shape (3,)
        theta = 0.3 rad (Config III: z = 0.3 m).
    """
    return np.array([0.0, 0.3, 0.3]) if mech.config.name == "III" else np.array([0.0, 0.3, 0.0])


@shared
def build_mjcf(mech: Mechanism, x_ref=None, timestep: float = TIMESTEP) -> str:
    """MJCF text of the mechanism, assembled at a reference pose.

    @@mech
    x_ref : array_like, shape (3,), optional
        The pose (rad, m; default :func:`default_reference`).
    timestep : float
        MuJoCo's timestep, s (RK4).

    Returns
    -------
    str
        The model: the spec's masses and inertias (:func:`rrps.dynamics.inertia_parameters`),
        slides driven by motors (gear 1), connect constraints with an explicit solref;
        geoms are visual only.
    """
    x_ref = default_reference(mech) if x_ref is None else np.asarray(x_ref, dtype=float)
    ip = dyn.inertia_parameters(mech)
    frames, q_ref = _leg_frames(mech, x_ref)
    P = kin.pose(mech, x_ref)
    p = mech.params
    legs = []
    for i in range(3):
        legs.append(f"""
    <body name="lower{i + 1}" pos="{_fmt(mech.base_points[i])}" quat="{_fmt(_quat(frames[i]))}">
      <joint name="hinge{i + 1}" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 {p.e_1:.17g}" mass="{p.m_1:.17g}" diaginertia="{ip['I1_perp']:.17g} {ip['I1_perp']:.17g} {ip['I1_axial']:.17g}"/>
      <geom type="capsule" fromto="0 0 0 0 0 {2 * p.e_1:.17g}" size="{p.d_1 / 2:.17g}" rgba="0.3 0.3 0.8 1"/>
      <body name="upper{i + 1}">
        <joint name="slide{i + 1}" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 {q_ref[i] - p.e_2:.17g}" mass="{p.m_2:.17g}" diaginertia="{ip['I2_perp']:.17g} {ip['I2_perp']:.17g} {ip['I2_axial']:.17g}"/>
        <geom type="capsule" fromto="0 0 {q_ref[i] - 2 * p.e_2:.17g} 0 0 {q_ref[i]:.17g}" size="{p.d_2 / 2:.17g}" rgba="0.8 0.5 0.2 1"/>
        <site name="tip{i + 1}" pos="0 0 {q_ref[i]:.17g}" size="0.006"/>
      </body>
    </body>""")
    tri = " ".join(_fmt(mech.platform_points[i]) for i in range(3))
    eq = "\n".join(
        f'    <connect name="sphere{i + 1}" body1="platform" body2="upper{i + 1}" '
        f'anchor="{_fmt(mech.platform_points[i])}" solref="{SOLREF[0]:g} {SOLREF[1]:g}" '
        f'solimp="{_fmt(SOLIMP)}"/>' for i in range(3))
    act = "\n".join(f'    <motor name="motor{i + 1}" joint="slide{i + 1}" gear="1"/>'
                    for i in range(3))
    return f"""<mujoco model="rrps 3-(rR)PS, {mech.config.label()}">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{timestep:g}" gravity="0 0 {-p.g:.17g}" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom type="cylinder" pos="0 0 -0.005" size="{p.a:.17g} 0.005" rgba="0.7 0.7 0.7 0.5"/>{''.join(legs)}
    <body name="platform" pos="{_fmt(P.p)}" quat="{_fmt(_quat(P.R))}">
      <freejoint name="platform"/>
      <inertial pos="0 0 0" mass="{p.m_p:.17g}" diaginertia="{ip['I_u']:.17g} {ip['I_u']:.17g} {ip['I_w']:.17g}"/>
      <geom type="mesh" mesh="plate" rgba="0.2 0.7 0.3 1"/>
    </body>
  </worldbody>
  <asset>
    <mesh name="plate" vertex="{tri} {_fmt(mech.platform_points[0] + [0, 0, p.t_p])} {_fmt(mech.platform_points[1] + [0, 0, p.t_p])} {_fmt(mech.platform_points[2] + [0, 0, p.t_p])}"/>
  </asset>
  <equality>
{eq}
  </equality>
  <actuator>
{act}
  </actuator>
</mujoco>
"""


@dataclass(frozen=True)
class _Model:
    model: object
    q_ref: np.ndarray
    frames: list
    x_ref: np.ndarray


def _load(mech: Mechanism, x_ref=None, timestep: float = TIMESTEP) -> _Model:
    import mujoco

    x_ref = default_reference(mech) if x_ref is None else np.asarray(x_ref, dtype=float)
    model = mujoco.MjModel.from_xml_string(build_mjcf(mech, x_ref, timestep))
    frames, q_ref = _leg_frames(mech, np.asarray(x_ref, float))
    return _Model(model, q_ref, frames, np.asarray(x_ref, float))


def _rows(flat: np.ndarray):
    """Rows of (N, 9) row-major matrices as component arrays (:mod:`rrps.mechanics`)."""
    return [[flat[:, 3 * i + j] for j in range(3)] for i in range(3)]


@shared
def tree_state(mech: Mechanism, m: _Model, x, xd, xdd):
    """MuJoCo's state of its tree for the motion samples.

    @@mech
    m : _Model
        The loaded model (:func:`build_mjcf`).
    @motion

    Returns
    -------
    qpos : ndarray, shape (N, nq)
    qvel, qacc : ndarray, shape (N, nv)
    """
    import mujoco

    model = m.model
    f = jax_second_order(mech)
    N = len(x)
    c, cd, cdd = kin.batched(f, [np.asarray(a, float) for a in (x, xd, xdd)],
                             kin.geom_arrays(mech))
    qpos = np.zeros((N, model.nq))
    qvel = np.zeros((N, model.nv))
    qacc = np.zeros((N, model.nv))
    R, Rd, Rdd = (_rows(a[:, 3:12]) for a in (c, cd, cdd))
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "platform")
    qa, va = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
    qpos[:, qa:qa + 3] = c[:, 0:3]
    Rn = c[:, 3:12].reshape(N, 3, 3)
    for n in range(N):
        mujoco.mju_mat2Quat(qpos[n, qa + 3:qa + 7], np.ascontiguousarray(Rn[n]).ravel())
    # MuJoCo's free-joint angular velocity is in the local (body) frame
    qvel[:, va:va + 3] = cd[:, 0:3]
    qvel[:, va + 3:va + 6] = np.stack(core.vee_RtM(R, Rd), axis=1)
    qacc[:, va:va + 3] = cdd[:, 0:3]
    qacc[:, va + 3:va + 6] = np.stack(core.vee_RtM(R, Rdd), axis=1)
    for i in range(3):
        sl = slice(12 + 3 * i, 15 + 3 * i)
        L, Ld, Ldd = c[:, sl].T, cd[:, sl].T, cdd[:, sl].T
        q = np.sqrt(core.dot(L, L))
        mo = core.leg_motion(L, Ld, Ldd, q, 0.0, 0.0)
        qd, qdd = mo.qd, mo.qdd
        u, w, al = (np.stack(v, axis=1) for v in (mo.u, mo.omega, mo.alpha))
        t = mech.t_axes[i]
        u0 = m.frames[i][:, 2]
        ang = np.arctan2(np.cross(u0, u) @ t, u @ u0)
        h = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"hinge{i + 1}")
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i + 1}")
        qpos[:, model.jnt_qposadr[h]] = ang
        qvel[:, model.jnt_dofadr[h]] = w @ t
        qacc[:, model.jnt_dofadr[h]] = al @ t
        qpos[:, model.jnt_qposadr[s]] = q - m.q_ref[i]
        qvel[:, model.jnt_dofadr[s]] = qd
        qacc[:, model.jnt_dofadr[s]] = qdd
    return qpos, qvel, qacc


@shared
def jax_second_order(mech: Mechanism):
    """The configuration vector and its first two time derivatives, compiled.

    @@mech

    Returns
    -------
    callable
        (geom, x, xd, xdd) -> (c, c-dot, c-ddot).
    """
    return _second_order_fn(mech.config.kernel)


@lru_cache(maxsize=None)
def _second_order_fn(kind: str):
    from rrps.config import jit

    return jit(lambda g, x, xd, xdd: dyn.second_order(
        lambda y: dyn.config_vector(g, y, kind), x, xd, xdd))


@dataclass(frozen=True)
class InverseCheck:
    """rrps against MuJoCo's inverse dynamics. tau_rrps, tau_mujoco (N, 3), N; closure
    (N, 9) loop-closure forces, N; mae, max_err (3,) per leg, N; residual: the largest
    |qpos constraint violation| of the state handed to MuJoCo, m."""

    tau_rrps: np.ndarray
    tau_mujoco: np.ndarray
    closure: np.ndarray
    mae: np.ndarray
    max_err: np.ndarray
    residual: float


@shared
def mujoco_inverse(mech: Mechanism, x, xd, xdd, tau_rrps=None) -> InverseCheck:
    """Actuator forces from MuJoCo's inverse dynamics for each sample (see the module).

    @@mech,motion
    tau_rrps : ndarray, shape (N, 3), optional
        rrps' forces to compare with (default: computed).

    Returns
    -------
    InverseCheck
        MuJoCo's tau, N, and the per-leg mean and largest differences.
    """
    import mujoco

    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, xd, xdd))
    m = _load(mech)
    model = m.model
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    data = mujoco.MjData(model)
    qpos, qvel, qacc = tree_state(mech, m, x, xd, xdd)
    if tau_rrps is None:
        tau_rrps = dyn.inverse_dynamics(mech, x, xd, xdd).tau
    nv = model.nv
    slides = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i + 1}")]
              for i in range(3)]
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "platform")
    uid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"upper{i + 1}") for i in range(3)]
    sid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"tip{i + 1}") for i in range(3)]
    out = np.zeros((len(x), 3))
    closure = np.zeros((len(x), 9))
    worst = 0.0
    jp1, jp2 = np.zeros((3, nv)), np.zeros((3, nv))
    for n in range(len(x)):
        data.qpos[:], data.qvel[:], data.qacc[:] = qpos[n], qvel[n], qacc[n]
        mujoco.mj_inverse(model, data)
        G = np.zeros((nv, 12))
        for i in range(3):
            G[slides[i], i] = 1.0
            tip = data.site_xpos[sid[i]].copy()
            mujoco.mj_jac(model, data, jp1, None, tip, pid)
            mujoco.mj_jac(model, data, jp2, None, tip, uid[i])
            G[:, 3 + 3 * i:6 + 3 * i] = (jp1 - jp2).T
            anchor = data.xpos[pid] + data.xmat[pid].reshape(3, 3) @ mech.platform_points[i]
            worst = max(worst, float(np.max(np.abs(anchor - tip))))
        try:
            sol = np.linalg.solve(G, data.qfrc_inverse)
        except np.linalg.LinAlgError:  # a Type-2 singularity: the forces are not determined
            sol = np.full(12, np.nan)
        out[n] = sol[:3]
        closure[n] = sol[3:]
    err = np.abs(out - tau_rrps)
    return InverseCheck(np.asarray(tau_rrps), out, closure, err.mean(axis=0), err.max(axis=0),
                        worst)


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
def mujoco_forward(mech: Mechanism, traj, t_end: float, timestep: float = TIMESTEP,
                   record_every: int = 10, tau_fn=None, kp: float = 0.0,
                   kd: float = 0.0) -> ForwardResult:
    """Integrate MuJoCo from the planned state at t = 0 with the motors set to rrps' tau.

    @@mech
    traj : callable
        t (N,) -> (x, xd, xdd), each (N, 3).
    t_end : float
        s.
    timestep : float
        s (RK4).
    record_every : int
        Steps between records.
    tau_fn : callable, optional
        t (N,) -> tau (N, 3), N (e.g. a planned crossing's forces, exact near t_s);
        default the inverse dynamics of ``traj``. Evaluated at each step's midpoint.
    kp, kd : float
        An optional PD on the leg lengths, N/m and N s/m, added to the feedforward;
        0 (the default) is open loop.

    Returns
    -------
    ForwardResult
        Simulated against planned q and pose, and the drifts.
    """
    import mujoco

    m, data = _start(mech, traj, timestep)
    model = m.model
    steps = int(round(t_end / timestep))
    tm = (np.arange(steps) + 0.5) * timestep
    x, xd, xdd = traj(tm)
    tau = dyn.inverse_dynamics(mech, x, xd, xdd).tau if tau_fn is None else tau_fn(tm)
    if kp or kd:
        t_start = np.arange(steps) * timestep
        xs, xds, _ = traj(t_start)
        q_ref = kin.inverse_kinematics(mech, xs)
        qd_ref = kin.q_velocity(mech, xs, xds)
    slides, dslides, pid = _ids(model)
    ts, qs, ps, Rs = [], [], [], []
    for k in range(steps):
        u = tau[k]
        if kp or kd:
            u = u + kp * (q_ref[k] - data.qpos[slides] - m.q_ref) + kd * (
                qd_ref[k] - data.qvel[dslides])
        data.ctrl[:] = u
        mujoco.mj_step(model, data)
        if (k + 1) % record_every == 0 or k == steps - 1:
            ts.append(data.time)
            qs.append(data.qpos[slides] + m.q_ref)
            ps.append(data.xpos[pid].copy())
            Rs.append(data.xmat[pid].reshape(3, 3).copy())
    ts = np.array(ts)
    xp = traj(ts)[0]
    P = kin.pose(mech, xp)
    qplan = kin.inverse_kinematics(mech, xp)
    qs, ps, Rs = np.array(qs), np.array(ps), np.array(Rs)
    cosang = (np.einsum("nij,nij->n", Rs, P.R) - 1) / 2
    angle = np.arccos(np.clip(cosang, -1, 1))
    return ForwardResult(ts, qs, ps, float(np.max(np.abs(qs - qplan))),
                         float(np.max(np.abs(ps - P.p))), float(np.max(angle)), "RK4", timestep,
                         qplan, angle)


@shared
def mujoco_open_loop_rates(mech: Mechanism, x, xd, xdd) -> np.ndarray:
    """Growth rates of MuJoCo's own linearisation about each state of a motion.

    @@mech,motion

    Returns
    -------
    ndarray, shape (N, 2 nv)
        1/s, sorted: log|mu| / dt for the eigenvalues mu of ``mjd_transitionFD``'s
        transition matrix (implicit integrator, centred differences), with the motors at
        rrps' forces.

    Notes
    -----
    The independent reference for :func:`rrps.dynamics.open_loop_rates`: the
    mechanism's modes appear at the same rates; the stiff connect-constraint modes decay.
    """
    import mujoco

    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, xd, xdd))
    m = _load(mech, x_ref=x[0])
    model = m.model
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICIT  # FD does not take RK4
    data = mujoco.MjData(model)
    qpos, qvel, _ = tree_state(mech, m, x, xd, xdd)
    tau = dyn.inverse_dynamics(mech, x, xd, xdd).tau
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
#: the checks of a closed-loop verdict, in the order they are judged
FAILURES = ("a force or state became non-finite", "leg tracking error",
            "platform off its planned branch", "a joint opened")


@dataclass(frozen=True)
class ClosedLoopResult:
    """One closed-loop MuJoCo run. t (M,) s at each control instant; q_ref, q_sim (M, 3) m;
    p_err (M,) m and R_err (M,) rad, the platform's distance from its planned pose; tau
    (M, 3) N applied; gap (M,) m, the largest connect-constraint violation. ``success``:
    every value finite, leg tracking within ``tol_q``, the platform on its planned branch
    (within BRANCH_TOL_P, BRANCH_TOL_R) and the joints closed (gap within GAP_TOL)
    throughout; ``reason`` says what failed first, with its numbers, and ``failure`` names
    that check alone (FAILURES; '' on success). rms_error, error_at_ts (m, the leg
    tracking error), peak_tau (N)."""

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
    failure: str = ""

    def to_dict(self) -> dict:
        return {"success": self.success, "reason": self.reason, "failure": self.failure,
                "rms_error": self.rms_error,
                "error_at_ts": self.error_at_ts, "peak_tau": self.peak_tau,
                "max_error": float(np.max(np.abs(self.q_sim - self.q_ref)))
                if np.all(np.isfinite(self.q_sim)) else None}


def _measure(m: _Model, data, ids, rng, noise) -> tuple:
    """(q, q-dot, (R, p)) as sensors give them: leg lengths and rates with Gaussian noise
    of std ``noise`` = (m, m/s), and the platform pose."""
    slides, dslides, pid = ids
    q = data.qpos[slides] + m.q_ref
    qd = data.qvel[dslides].copy()
    if noise[0] or noise[1]:
        q = q + rng.normal(0, noise[0], 3)
        qd = qd + rng.normal(0, noise[1], 3)
    return q, qd, (data.xmat[pid].reshape(3, 3).copy(), data.xpos[pid].copy())


def _start(mech: Mechanism, traj, timestep: float):
    """(model, data): MuJoCo's model of ``mech`` at the planned state of ``traj`` at t = 0."""
    import mujoco

    x0, xd0, xdd0 = traj(np.array([0.0]))
    m = _load(mech, x_ref=x0[0], timestep=timestep)
    data = mujoco.MjData(m.model)
    qpos, qvel, _ = tree_state(mech, m, x0, xd0, xdd0)
    data.qpos[:], data.qvel[:] = qpos[0], qvel[0]
    mujoco.mj_forward(m.model, data)
    return m, data


def _ids(model):
    import mujoco

    jnt = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i + 1}") for i in range(3)]
    return ([model.jnt_qposadr[j] for j in jnt], [model.jnt_dofadr[j] for j in jnt],
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "platform"))


def closed_loop(controller, true_mech: Mechanism | None = None, control_dt: float = CONTROL_DT,
                noise=(0.0, 0.0), delay: int = 0, tau_limit: float | None = None,
                tol_q: float = TRACK_TOL_Q, seed: int = 0, timestep: float = TIMESTEP,
                stop_on_failure: bool = False, tol=None) -> ClosedLoopResult:
    """Run a controller on MuJoCo's model of a (possibly different) mechanism.

    Parameters
    ----------
    controller : rrps.control.Controller
        The law and the reference it tracks (left unchanged).
    true_mech : Mechanism, optional
        The simulated mechanism (default: the controller's own model).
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
        MuJoCo's timestep, s (RK4).
    stop_on_failure : bool
        End the run at the first instant the legs are more than ``tol_q`` off (the
        verdict is the same; the record stops there).
    tol : Tolerances, optional
        ``branch_p``, ``branch_r`` and ``gap`` of the verdict (default TOLERANCES).

    Returns
    -------
    ClosedLoopResult
        The record and the verdict (``success``, ``reason``).

    Notes
    -----
    The run starts from the planned state at t = 0; the controller sees the measured q,
    q-dot and the platform pose.
    """
    import mujoco

    import copy

    ref = controller.ref
    m, data = _start(true_mech or ref.mech, ref.motion, timestep)
    ids, rng = _ids(m.model), np.random.default_rng(seed)
    n_sub = max(1, int(round(control_dt / timestep)))
    controller = copy.copy(controller)  # a run of its own: the caller's is left as it was
    controller.ref = _on_grid(ref, n_sub * timestep)  # the reference, evaluated once
    q_stop = None
    if stop_on_failure:
        q_stop = (kin.inverse_kinematics(ref.mech, controller.ref.motion.values[0]), tol_q)
    with _quiet_mujoco():
        rec = _run_loop(controller, m, data, ids, rng, n_sub, noise, delay, tau_limit,
                        timestep, q_stop)
    return _judge(ref, rec, tol_q, tol or TOLERANCES)


class _Grid:
    """``f(t)`` looked up on a grid of control instants (computed in one batch), and
    computed at any other t."""

    def __init__(self, f, grid: np.ndarray):
        self.f, self.grid, self.dt = f, grid, float(grid[1] - grid[0]) if len(grid) > 1 else 1.0
        self.values = f(grid)

    def __call__(self, t):
        t = np.asarray(t, float)
        k = np.rint(t / self.dt).astype(int)
        if k.min() >= 0 and k.max() < len(self.grid) and np.abs(
                self.grid[k] - t).max() <= 1e-9:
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


def _run_loop(controller, m, data, ids, rng, n_sub, noise, delay, tau_limit, timestep,
              q_stop=None):
    """The control loop of :func:`closed_loop` (``n_sub`` steps per control period);
    returns the record. ``q_stop``: (q_ref at each control instant, tol): stop once the
    legs are further off than tol."""
    import mujoco

    ref = controller.ref
    bad = mujoco.mjtWarning.mjWARN_BADQACC
    n = int(round(ref.duration / (n_sub * timestep)))
    rec = {k: [] for k in ("t", "q", "pose", "tau", "gap")}
    queue = []
    for k in range(n):
        q, qd, pose = _measure(m, data, ids, rng, noise)
        rec["t"].append(data.time)
        rec["q"].append(data.qpos[ids[0]] + m.q_ref)
        rec["pose"].append(pose)
        rec["gap"].append(float(np.max(np.abs(data.efc_pos[:data.nefc]))) if data.nefc else 0.0)
        if q_stop is not None and np.max(np.abs(rec["q"][-1] - q_stop[0][k])) > q_stop[1]:
            rec["tau"].append(rec["tau"][-1] if rec["tau"] else np.zeros(3))  # failed: stop
            break
        queue.append(controller(data.time, q, qd, pose))
        u = queue.pop(0) if len(queue) > delay else ref.forces(np.array([data.time]))[0]
        u = u if tau_limit is None else np.clip(u, -tau_limit, tau_limit)
        rec["tau"].append(u)
        if not np.all(np.isfinite(u)):
            break
        data.ctrl[:] = u
        for _ in range(n_sub):
            mujoco.mj_step(m.model, data)
        if data.warning[bad].number:
            rec["tau"][-1] = np.full(3, np.nan)  # MuJoCo reset a diverged state
            break
    return rec


def _judge(ref, rec, tol_q, tol) -> ClosedLoopResult:
    """The record of a closed-loop run against the reference, and its verdict."""
    t = np.array(rec["t"])
    xr = ref.motion(t)[0]
    P = kin.pose(ref.mech, xr)
    q_ref = kin.inverse_kinematics(ref.mech, xr)
    q = np.array(rec["q"])
    R = np.array([r for r, _ in rec["pose"]])
    p = np.array([v for _, v in rec["pose"]])
    p_err = np.linalg.norm(p - P.p, axis=1)
    R_err = np.arccos(np.clip((np.einsum("nij,nij->n", R, P.R) - 1) / 2, -1, 1))
    tau, gap = np.array(rec["tau"]), np.array(rec["gap"])
    err = np.max(np.abs(q - q_ref), axis=1)
    finite, tracking, branch, joint = FAILURES
    checks = [(np.all(np.isfinite(tau)) and np.all(np.isfinite(q)) and len(t) > 0, finite,
               f"{finite} (the law is undefined there)"),
              (np.all(err <= tol_q), tracking, f"{tracking} {np.max(err):.3g} m > {tol_q:g} m"),
              (np.all(p_err <= tol.branch_p) and np.all(R_err <= tol.branch_r), branch,
               f"{branch} (up to {np.max(p_err):.3g} m, {np.max(R_err):.3g} rad)"),
              (np.all(gap <= tol.gap), joint, f"{joint} ({np.max(gap):.3g} m)")]
    failed = [(name, why) for ok, name, why in checks if not ok]
    at_ts = None
    if ref.t_s and len(t):
        at_ts = float(max(err[np.argmin(np.abs(t - ts))] for ts in ref.t_s))
    fin = np.isfinite(tau)
    return ClosedLoopResult(t, q_ref, q, p_err, R_err, tau, gap, not failed,
                            failed[0][1] if failed else "crossed",
                            float(np.sqrt(np.mean(err ** 2))), at_ts,
                            float(np.max(np.abs(tau[fin]))) if fin.any() else float("nan"),
                            failed[0][0] if failed else "")


def _draw(controller, params, config, seed: int, run_kw: dict) -> ClosedLoopResult:
    """One draw of :func:`study`: ``controller`` on the mechanism ``params`` (a task that
    runs in the caller's process or on a Dask worker)."""
    return closed_loop(controller, Mechanism(params, config), seed=seed, **run_kw)


def study(controller, levels, draws: int, seed: int = 0, progress=None, client=None,
          **run_kw) -> list:
    """A Monte-Carlo robustness study over perturbed mechanisms.

    Parameters
    ----------
    controller : rrps.control.Controller
    levels : sequence of (float, float)
        (relative error of masses, inertias and centres of mass; geometry error, m)
        (:func:`rrps.model.perturbed`).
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
    list of dict
        Per level: 'rel', 'geometry', 'success_rate', 'runs' (ClosedLoopResult).

    Notes
    -----
    The perturbations and each run's seed are drawn here, in order, so the result does
    not depend on where the runs go.
    """
    from rrps.model import perturbed

    tasks = []
    for li, (rel, geo) in enumerate(levels):
        rng = np.random.default_rng([seed, li])
        for _ in range(draws):
            p = perturbed(controller.ref.mech.params, rng, rel, geo)
            tasks.append((li, p, int(rng.integers(2 ** 31))))
    config = controller.ref.mech.config
    if client is None:
        runs = []
        for _, p, s in tasks:
            runs.append(_draw(controller, p, config, s, run_kw))
            if progress:
                progress()
    else:
        runs = _on_cluster(client, controller, config, tasks, run_kw, progress)
    out = []
    for li, (rel, geo) in enumerate(levels):
        mine = [r for (lj, _, _), r in zip(tasks, runs) if lj == li]
        out.append({"rel": rel, "geometry": geo, "runs": mine,
                    "success_rate": float(np.mean([r.success for r in mine]))})
    return out


def _on_cluster(client, controller, config, tasks, run_kw, progress) -> list:
    """The draws of :func:`study` on a Dask client's workers, in task order."""
    from distributed import as_completed

    ctl = client.scatter(controller, broadcast=True)
    futs = [client.submit(_draw, ctl, p, config, s, run_kw, pure=False) for _, p, s in tasks]
    for _ in as_completed(futs):
        if progress:
            progress()
    return client.gather(futs)


#: default tolerances of the forward check (rrps verify): leg drift, m; rotation, rad
VERIFY_TOL_Q = 1e-3
VERIFY_TOL_R = 0.01


@dataclass(frozen=True)
class MotionCheck:
    """MuJoCo's inverse and forward checks of one motion (:func:`check_motion`).

    ``res`` rrps' inverse dynamics, ``inverse`` MuJoCo's (:class:`InverseCheck`),
    ``forward`` the open-loop run (:class:`ForwardResult`), ``growth_rate`` the largest
    growth rate of the open-loop dynamics along the motion (1/s, None if undefined),
    ``passed``: the run within ``tol_q`` (m) and ``tol_R`` (rad) of the plan.
    """

    t: np.ndarray
    res: object
    inverse: "InverseCheck"
    forward: "ForwardResult"
    growth_rate: float | None
    tol_q: float
    tol_R: float
    passed: bool

    def summary(self, mech: Mechanism) -> dict:
        """JSON-ready: the inverse check and ``forward`` (drifts, tolerances, ``passed``
        and ``open_loop_growth_rate_1_s``)."""
        chk, fw, t = self.inverse, self.forward, self.t
        return {
            "configuration": mech.config.name,
            "samples": int(len(t)),
            "inverse": {"mae_N": chk.mae.tolist(), "max_N": chk.max_err.tolist(),
                        "closure_residual_m": chk.residual},
            "forward": {"integrator": fw.integrator, "timestep_s": fw.timestep,
                        "duration_s": float(t[-1] - t[0]), "drift_q_m": fw.drift_q,
                        "drift_p_m": fw.drift_p, "drift_R_rad": fw.drift_R,
                        "drive": "open loop: motors set to rrps' tau at each step's midpoint",
                        "tolerance_q_m": self.tol_q, "tolerance_R_rad": self.tol_R,
                        "passed": self.passed, "open_loop_growth_rate_1_s": self.growth_rate},
        }


@shared
def check_motion(mech: Mechanism, t, x, xd, xdd, tol_q: float = VERIFY_TOL_Q,
                 tol_R: float = VERIFY_TOL_R) -> MotionCheck:
    """MuJoCo inverse and forward checks of one motion (``rrps verify``).

    @@mech
    t : array_like, shape (N,)
        s.
    x, xd, xdd : array_like, shape (N, 3)
    tol_q, tol_R : float
        The forward check passes when the open-loop run stays within tol_q (m) of the
        planned leg lengths and tol_R (rad) of the planned rotation.

    Returns
    -------
    MotionCheck
        With the growth rate of the open-loop dynamics
        (:func:`rrps.dynamics.open_loop_rates`), which says whether a miss is physics.
    """
    from rrps.trajectory import hermite_motion

    t = np.asarray(t, float)
    res = dyn.inverse_dynamics(mech, x, xd, xdd, t=t)
    chk = mujoco_inverse(mech, x, xd, xdd, tau_rrps=res.tau)
    t0 = float(t[0])
    fw = mujoco_forward(mech, hermite_motion(t - t0, x, xd, xdd), float(t[-1] - t0))
    idx = np.unique(np.linspace(0, len(t) - 1, 7).round().astype(int))
    rates = dyn.open_loop_rates(mech, x[idx], xd[idx], xdd[idx]).real
    rate = float(np.max(rates[np.isfinite(rates)])) if np.isfinite(rates).any() else None
    passed = bool(fw.drift_q <= tol_q and fw.drift_R <= tol_R)
    return MotionCheck(t, res, chk, fw, rate, tol_q, tol_R, passed)

