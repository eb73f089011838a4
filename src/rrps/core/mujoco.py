"""A mechanism's MuJoCo model, loaded: the constraint settings every rrps model uses and the
record of where rrps' quantities are in the compiled model (:class:`Loaded`), for the
3-(rR)PS (:mod:`rrps.rrps3.mjcf`) and described mechanisms (:mod:`rrps.described.generic`)
alike."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Closure", "Loaded", "SOLIMP", "SOLREF", "TIMESTEP", "load"]

#: connect constraints: time constant 0.5 ms, critical damping (and solimp near 1)
SOLREF = (0.0005, 1.0)
SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
TIMESTEP = 1e-4


@dataclass(frozen=True)
class Closure:
    """A connect equality of a loaded model (ids): the point ``point`` (m, in ``body1``'s
    frame) of ``body1`` is held on the site ``site`` of ``body2``."""

    body1: int
    point: np.ndarray
    body2: int
    site: int


@dataclass(frozen=True)
class Loaded:
    """A mechanism's MuJoCo model, loaded, and where rrps' quantities are in it.

    ``model`` the ``mujoco.MjModel``; ``binding`` the :class:`rrps.protocol.SimulationBinding`
    that made it; ``x_ref`` (n,) the pose it was assembled at; ``actuated_qpos``,
    ``actuated_dof`` (n,) the actuated joints' addresses; ``q_offset`` (n,): q =
    qpos[actuated_qpos] + q_offset (m or rad); ``closures`` the loop-closure connects;
    ``output_body`` the body whose pose the checks compare; ``extra`` the binding's own.
    """

    model: Any  # a mujoco.MjModel (mujoco is imported where a model is compiled)
    binding: Any  # the SimulationBinding
    x_ref: np.ndarray
    actuated_qpos: np.ndarray
    actuated_dof: np.ndarray
    q_offset: np.ndarray
    closures: tuple
    output_body: int
    extra: dict

    def state(self, x, xd, xdd):
        """(qpos (N, nq), qvel (N, nv), qacc (N, nv)) of the tree for motion samples."""
        return self.binding.state(self, x, xd, xdd)

    def output_pose(self, x):
        """The planned pose of the output body: p (N, 3) m, R (N, 3, 3)."""
        return self.binding.output_pose(x)

    def q_of(self, data) -> np.ndarray:
        """The actuated coordinates q (n,) of a ``mujoco.MjData``."""
        return data.qpos[self.actuated_qpos] + self.q_offset


def load(
    binding,
    text: str,
    x_ref,
    q_offset,
    actuated,
    closures,
    output_body: str,
    extra: dict | None = None,
) -> Loaded:
    """Compile MJCF text and resolve the names a binding gives into a :class:`Loaded`.

    Parameters
    ----------
    binding : rrps.protocol.SimulationBinding
    text : str
        The MJCF.
    x_ref : array_like, shape (n,)
        The pose it is assembled at.
    q_offset : array_like, shape (n,)
        q at qpos = 0 of each actuated joint (m or rad).
    actuated : sequence of str
        The actuated joints, in the order of q.
    closures : sequence of (str, array_like, str, str)
        (body1, point in body1's frame (m), body2, site on body2) per connect equality.
    output_body : str
    extra : dict, optional

    Returns
    -------
    Loaded
    """
    import mujoco

    model = mujoco.MjModel.from_xml_string(text)

    def oid(kind, name):
        return mujoco.mj_name2id(model, kind, name)

    jnt = [oid(mujoco.mjtObj.mjOBJ_JOINT, j) for j in actuated]
    body, site = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE
    cl = tuple(
        Closure(oid(body, b1), np.asarray(p, float), oid(body, b2), oid(site, s))
        for b1, p, b2, s in closures
    )
    return Loaded(
        model,
        binding,
        np.asarray(x_ref, float),
        np.array([model.jnt_qposadr[j] for j in jnt]),
        np.array([model.jnt_dofadr[j] for j in jnt]),
        np.asarray(q_offset, float),
        cl,
        oid(body, output_body),
        extra or {},
    )
