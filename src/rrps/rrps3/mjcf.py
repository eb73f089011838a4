"""The mechanism in MuJoCo: MJCF text, and the map from rrps' motion to MuJoCo's tree.

A :class:`rrps.protocol.SimulationBinding` is what :mod:`rrps.sim.verify` needs of a mechanism
to check it in MuJoCo: the MJCF at a reference pose, the loaded model's addresses
(:class:`Loaded`: the actuated joints, the loop-closure connects, the output body), the
tree's full state along a motion, and the output body's planned pose.
:class:`ThreeRRPSBinding` is the 3-(rR)PS's: an open tree (three legs: a hinge about t_i
and a slide along u_i; a free platform) closed by three ``<connect>`` equalities (the
spherical joints) with an explicit stiff ``solref``.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from rrps._doc import shared
from rrps.core import mechanics as core
from rrps.core.jets import second_order
from rrps.core.mujoco import SOLIMP, SOLREF, TIMESTEP, Loaded, load
from rrps.rrps3 import dynamics as dyn
from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import Mechanism

__all__ = ["build_mjcf", "default_reference", "jax_second_order", "ThreeRRPSBinding",
           "tree_state"]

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
        The model: the spec's masses and inertias (:func:`rrps.rrps3.dynamics.inertia_parameters`),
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


def _rows(flat: np.ndarray):
    """Rows of (N, 9) row-major matrices as component arrays (:mod:`rrps.core.mechanics`)."""
    return [[flat[:, 3 * i + j] for j in range(3)] for i in range(3)]


@shared
def tree_state(mech: Mechanism, m: Loaded, x, xd, xdd):
    """MuJoCo's state of its tree for the motion samples.

    @@mech
    m : Loaded
        The loaded model (:meth:`ThreeRRPSBinding.load`).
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
        u0 = m.extra["frames"][i][:, 2]
        ang = np.arctan2(np.cross(u0, u) @ t, u @ u0)
        h = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"hinge{i + 1}")
        s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"slide{i + 1}")
        qpos[:, model.jnt_qposadr[h]] = ang
        qvel[:, model.jnt_dofadr[h]] = w @ t
        qacc[:, model.jnt_dofadr[h]] = al @ t
        qpos[:, model.jnt_qposadr[s]] = q - m.q_offset[i]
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


@cache
def _second_order_fn(kind: str):
    from rrps.runtime import jit

    return jit(lambda g, x, xd, xdd: second_order(
        lambda y: dyn.config_vector(g, y, kind), x, xd, xdd), key=f"mjcf.second_order.{kind}")


class ThreeRRPSBinding:
    """The 3-(rR)PS's :class:`rrps.protocol.SimulationBinding`.

    Parameters
    ----------
    mech : Mechanism
    """

    def __init__(self, mech: Mechanism):
        self.mech = mech

    def default_reference(self) -> np.ndarray:
        """:func:`default_reference`."""
        return default_reference(self.mech)

    def mjcf(self, x_ref=None, timestep: float = TIMESTEP) -> str:
        """:func:`build_mjcf`."""
        return build_mjcf(self.mech, x_ref, timestep)

    def load(self, x_ref=None, timestep: float = TIMESTEP) -> Loaded:
        """The compiled model: slides actuated, platform output, sphere connects."""
        mech = self.mech
        x_ref = default_reference(mech) if x_ref is None else np.asarray(x_ref, dtype=float)
        frames, q_ref = _leg_frames(mech, np.asarray(x_ref, float))
        closures = [("platform", mech.platform_points[i], f"upper{i + 1}", f"tip{i + 1}")
                    for i in range(3)]
        return load(self, build_mjcf(mech, x_ref, timestep), x_ref, q_ref,
                    [f"slide{i + 1}" for i in range(3)], closures, "platform",
                    {"frames": frames})

    def state(self, loaded: Loaded, x, xd, xdd):
        """:func:`tree_state`."""
        return tree_state(self.mech, loaded, x, xd, xdd)

    def output_pose(self, x):
        """The platform's planned pose (p (N, 3), R (N, 3, 3)), :func:`rrps.rrps3.kinematics.pose`."""
        P = kin.pose(self.mech, x)
        return P.p, P.R
