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

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from rrps import dynamics as dyn
from rrps import kinematics as kin
from rrps.model import Mechanism

__all__ = ["ForwardResult", "InverseCheck", "build_mjcf", "default_reference", "mujoco_forward",
           "mujoco_inverse", "tree_state"]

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


def default_reference(mech: Mechanism) -> np.ndarray:
    """The pose the MuJoCo model is assembled at: theta = 0.3 rad (Config III: z = 0.3 m)."""
    return np.array([0.0, 0.3, 0.3]) if mech.config.name == "III" else np.array([0.0, 0.3, 0.0])


def build_mjcf(mech: Mechanism, x_ref=None, timestep: float = TIMESTEP) -> str:
    """MJCF text of the mechanism, assembled at the reference pose ``x_ref`` (rad, m;
    default: theta = 0.3 rad, or Config III at z = 0.3 m). Bodies follow the spec's masses
    and inertias (:func:`rrps.dynamics.inertia_parameters`); geoms are visual only."""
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


def tree_state(mech: Mechanism, m: _Model, x, xd, xdd):
    """qpos (N, nq), qvel (N, nv), qacc (N, nv) of the MuJoCo tree for the motion samples."""
    import mujoco

    model = m.model
    f = jax_second_order(mech)
    N = len(x)
    c, cd, cdd = kin.batched(f, [np.asarray(a, float) for a in (x, xd, xdd)],
                             kin._geom(mech))
    qpos = np.zeros((N, model.nq))
    qvel = np.zeros((N, model.nv))
    qacc = np.zeros((N, model.nv))
    R = c[:, 3:12].reshape(N, 3, 3)
    Rd = cd[:, 3:12].reshape(N, 3, 3)
    Rdd = cdd[:, 3:12].reshape(N, 3, 3)

    def vee(W):
        return 0.5 * np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0],
                               W[:, 1, 0] - W[:, 0, 1]], axis=1)

    RT = np.swapaxes(R, 1, 2)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "platform")
    qa, va = model.jnt_qposadr[jid], model.jnt_dofadr[jid]
    qpos[:, qa:qa + 3] = c[:, 0:3]
    for n in range(N):
        mujoco.mju_mat2Quat(qpos[n, qa + 3:qa + 7], np.ascontiguousarray(R[n]).ravel())
    qvel[:, va:va + 3] = cd[:, 0:3]
    qvel[:, va + 3:va + 6] = vee(RT @ Rd)  # MuJoCo: free-joint angular velocity, local frame
    qacc[:, va:va + 3] = cdd[:, 0:3]
    qacc[:, va + 3:va + 6] = vee(RT @ Rdd)
    for i in range(3):
        sl = slice(12 + 3 * i, 15 + 3 * i)
        L, Ld, Ldd = c[:, sl], cd[:, sl], cdd[:, sl]
        q = np.linalg.norm(L, axis=1)
        u = L / q[:, None]
        qd = np.sum(u * Ld, axis=1)
        qdd = (np.sum(Ld * Ld, axis=1) - qd ** 2 + np.sum(L * Ldd, axis=1)) / q
        w = np.cross(L, Ld) / (q ** 2)[:, None]
        al = np.cross(L, Ldd) / (q ** 2)[:, None] - 2 * (qd / q)[:, None] * w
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


def jax_second_order(mech: Mechanism):
    """Jitted (geom, x, xd, xdd) -> (c, c-dot, c-ddot) of the configuration vector."""
    return _second_order_fn(mech.config.kernel)


@lru_cache(maxsize=None)
def _second_order_fn(kind: str):
    import jax

    return jax.jit(lambda g, x, xd, xdd: dyn._second_order(
        lambda y: dyn._config_vector(g, y, kind), x, xd, xdd))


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


def mujoco_inverse(mech: Mechanism, x, xd, xdd, tau_rrps=None) -> InverseCheck:
    """Actuator forces from MuJoCo for each sample (see the module docstring)."""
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


def mujoco_forward(mech: Mechanism, traj, t_end: float, timestep: float = TIMESTEP,
                   record_every: int = 10, tau_fn=None, kp: float = 0.0,
                   kd: float = 0.0) -> ForwardResult:
    """Integrate MuJoCo from the planned state at t = 0 with the motors set to rrps' tau.

    ``traj(t)`` returns (x, xd, xdd) as arrays (len(t), 3) for an array of times. The motor
    force over each step is tau at the step's midpoint (RK4 holds ctrl constant in a step):
    ``tau_fn(t)`` (N, 3) if given (e.g. a planned crossing's forces, exact near t_s), else
    the inverse dynamics of ``traj``. ``kp`` (N/m), ``kd`` (N s/m): an optional PD on the
    leg lengths added to that feedforward, ctrl = tau + kp (q_plan - q) + kd (q-dot_plan -
    q-dot), evaluated at the start of each step; 0 (the default) is open loop.
    """
    import mujoco

    m = _load(mech, x_ref=traj(np.array([0.0]))[0][0])
    model = m.model
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    steps = int(round(t_end / timestep))
    tm = (np.arange(steps) + 0.5) * timestep
    x, xd, xdd = traj(tm)
    tau = dyn.inverse_dynamics(mech, x, xd, xdd).tau if tau_fn is None else tau_fn(tm)
    if kp or kd:
        t_start = np.arange(steps) * timestep
        xs, xds, _ = traj(t_start)
        q_ref = kin.inverse_kinematics(mech, xs)
        qd_ref = kin.q_velocity(mech, xs, xds)
    x0, xd0, xdd0 = traj(np.array([0.0]))
    qpos, qvel, _ = tree_state(mech, m, x0, xd0, xdd0)
    data.qpos[:] = qpos[0]
    data.qvel[:] = qvel[0]
    mujoco.mj_forward(model, data)
    slides = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i + 1}")]
              for i in range(3)]
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "platform")
    ts, qs, ps, Rs = [], [], [], []
    dslides = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                                  f"slide{i + 1}")] for i in range(3)]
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


def mujoco_open_loop_rates(mech: Mechanism, x, xd, xdd) -> np.ndarray:
    """Growth rates (N, 2 nv), 1/s, sorted, of MuJoCo's own linearisation about each state
    of a motion with the motors at rrps' forces: log|mu| / dt for the eigenvalues mu of
    ``mjd_transitionFD``'s transition matrix (implicit integrator, centred differences).
    The independent reference for :func:`rrps.dynamics.open_loop_rates`: the mechanism's
    modes appear at the same rates; the stiff connect-constraint modes decay."""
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
