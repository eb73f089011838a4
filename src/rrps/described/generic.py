"""Any mechanism from a description: rrps derives the rest.

A user describes a parallel mechanism with n output coordinates x and n actuated joint
coordinates q in a :class:`Description`, with JAX-traceable Python functions and plain
records, without touching rrps' code:

* ``closure(x, q)`` -> g (n,): the closure equations g(x, q) = 0, one per actuated joint,
  g_i depending on q through q_i only (so that B = dg/dq is diagonal, the paper's form);
* ``inverse(x)`` -> q (n,): the inverse kinematics on the working mode the user means;
* ``poses(x, q)`` -> one (p (3,) m, R (3, 3)) per :class:`Body`: the pose of each body's
  frame;
* the bodies (:class:`Body`: mass, centre of mass, principal inertias, and, for MuJoCo, the
  joint to its parent), the loop closures (:class:`Loop`), gravity, the stroke of q.

Every function must be holomorphic in x (jnp.sin, jnp.sqrt, products; for an angle from a
direction use :func:`angle` or :func:`planar_rotation`, not arctan2): the Taylor machinery of
:mod:`rrps.crossing` evaluates them at complex times.

:class:`GenericModel` derives from it the members of :class:`rrps.protocol.MechanismModel`
(A = dg/dx, B, det A, W_a by the principle of virtual work over the bodies, sigma, q and
its rates, the chart-free Jacobian), and :class:`GenericBinding` the MuJoCo model of
:mod:`rrps.sim.verify`: the bodies as a tree of the given joints, the loops as ``<connect>``
equalities, a motor on each actuated joint.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from rrps.core import mechanics as core
from rrps.core.batching import pad_rows
from rrps.core.lazy import lazy_module
from rrps.core.mujoco import SOLIMP, SOLREF, TIMESTEP, load
from rrps.errors import InputError, Unreachable
from rrps.protocol import KernelTerms, KernelTermsA, Skeleton

jax = lazy_module("jax")
jnp = lazy_module("jax.numpy")

__all__ = [
    "angle",
    "Body",
    "Description",
    "fingerprint",
    "GenericBinding",
    "GenericModel",
    "JOINTS",
    "Loop",
    "SHARED_MODELS",
    "shared_kernel",
    "planar_rotation",
    "rotation_z",
]

#: the joint types of :class:`Body` (MJCF names, and 'universal': two hinges): R, P, S, a
#: free body and U
JOINTS = ("hinge", "slide", "ball", "free", "universal")


@dataclass(frozen=True)
class Body:
    """One rigid body of a described mechanism.

    name: unique; mass, kg; inertia: principal moments about the centre of mass, kg m^2,
    along the body frame's axes; com: the centre of mass in the body frame, m; parent: the
    body it hangs from in MuJoCo's tree ('world' for the base); joint: its joint to the
    parent (:data:`JOINTS`), at ``anchor`` (body frame, m) about or along ``axis`` (body
    frame); actuated: its index in q if that joint is actuated, else None. A 'universal'
    joint turns about ``axis``, fixed in the parent's frame (given in that frame), then
    about ``axis2``, fixed in the body's frame (normal to ``axis``); it is not actuated.
    """

    name: str
    mass: float
    inertia: tuple = (0.0, 0.0, 0.0)
    com: tuple = (0.0, 0.0, 0.0)
    parent: str = "world"
    joint: str = "hinge"
    axis: tuple = (0.0, 0.0, 1.0)
    anchor: tuple = (0.0, 0.0, 0.0)
    actuated: int | None = None
    axis2: tuple = (0.0, 1.0, 0.0)


@dataclass(frozen=True)
class Loop:
    """A loop closure: the point ``point1`` of ``body1`` and ``point2`` of ``body2`` (each in
    its body's frame, m) coincide (a spherical joint; in a planar mechanism, a revolute)."""

    body1: str
    point1: tuple
    body2: str
    point2: tuple


@dataclass(frozen=True)
class Description:
    """A parallel mechanism, described (see the module).

    name; x_names, x_units ('m' or 'rad' each) and q_names, q_units, n each; closure,
    inverse, poses: JAX-traceable functions; bodies; loops; stroke (q_min, q_max) of every
    actuated coordinate (m or rad); reference: a pose x (n,) inside the workspace (MuJoCo's
    model is assembled there by default); output_body: the body whose pose the MuJoCo
    checks compare; length_scale, m (turns rad columns of A into m ones); gravity, m/s^2;
    twist: optionally x -> a dimensionless chart-free Jacobian (m, m) (default: A with
    its rad columns divided by length_scale, the rates of g against (v, L omega), and unit
    rows: every zero of det A is physical);
    params: the numbers behind it, for ``describe``; perturb_geometry: optionally
    (rng, geometry) -> this Description with each point of its geometry moved by up to
    ``geometry`` m (for :meth:`GenericModel.perturbed`).
    """

    name: str
    x_names: tuple
    x_units: tuple
    q_names: tuple
    q_units: tuple
    closure: Callable
    inverse: Callable
    poses: Callable
    bodies: tuple
    loops: tuple
    stroke: tuple
    reference: tuple
    output_body: str
    length_scale: float = 1.0
    gravity: tuple = (0.0, 0.0, -9.81)
    twist: Callable | None = None
    params: dict = field(default_factory=dict)
    taylor_scale: float = 1.0
    perturb_geometry: Callable | None = None


def angle(c, s):
    """The angle of the direction (c, s), rad: arctan2(s, c) on real input, and its
    holomorphic extension 2 arctan(s / (c + sqrt(c^2 + s^2))) on complex input (the branch
    cut is at +-pi: keep described angles away from it).

    The half-angle form is -i log((c + i s) / sqrt(c^2 + s^2)) without that form's
    rounding: there the real part of the log, log 1 = 0 on real input, came out as
    about 1e-16, an imaginary part of the angle that a complex step of 1e-20
    (:data:`rrps.protocol.COMPLEX_STEP`) read as a derivative of about 1e4 (the
    five-bar's d theta_i / dx came out 942 rad/m where it is -11.5).

    Parameters
    ----------
    c, s : scalar
        A direction's components (any length).

    Returns
    -------
    scalar
        rad, in (-pi, pi] for real input.
    """

    if jnp.iscomplexobj(c) or jnp.iscomplexobj(s):
        return 2.0 * jnp.arctan(s / (c + jnp.sqrt(c * c + s * s)))
    return jnp.arctan2(s, c)


def rotation_z(theta):
    """R_z(theta) (3, 3), holomorphic in theta (rad).

    Parameters
    ----------
    theta : scalar
        rad.

    Returns
    -------
    jax.Array, shape (3, 3)
    """

    return planar_rotation(jnp.cos(theta), jnp.sin(theta))


def planar_rotation(c, s):
    """The rotation about z whose first column is (c, s, 0): a direction (unit, or scaled
    by its length) made into a body frame without an angle (holomorphic).

    Parameters
    ----------
    c, s : scalar
        cos and sin of the angle (or a unit direction's components).

    Returns
    -------
    jax.Array, shape (3, 3)
    """

    z, o = 0.0 * c, 1.0 + 0.0 * c
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])


def _cofactor(A):
    """The cofactor matrix of A (n, n) (adj(A)^T): exact and holomorphic where A is singular
    (no inverse). Explicit minors up to n = 3; beyond, Faddeev-LeVerrier (adj(A) is a
    polynomial in A: n matrix products, where minors would take n^2 (n - 1)! products and
    XLA minutes to compile at n = 6)."""

    n = A.shape[0]
    if n == 1:
        return jnp.ones_like(A)
    if n == 2:
        return jnp.stack([jnp.stack([A[1, 1], -A[1, 0]]), jnp.stack([-A[0, 1], A[0, 0]])])
    if n > 3:
        M, _ = _leverrier(A)
        return (-1) ** (n + 1) * M.T
    rows = []
    for i in range(n):
        ri = [k for k in range(n) if k != i]
        rows.append(
            jnp.stack(
                [
                    (-1) ** (i + j)
                    * _det(A[jnp.array(ri)][:, jnp.array([k for k in range(n) if k != j])])
                    for j in range(n)
                ]
            )
        )
    return jnp.stack(rows)


def _leverrier(A):
    """Faddeev-LeVerrier: (M_n, c_0) with adj(A) = (-1)^(n+1) M_n, det A = (-1)^n c_0
    (M_k = A M_(k-1) + c_(n-k+1) I, c_(n-k) = -tr(A M_k) / k, M_0 = 0, c_n = 1)."""

    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    M, c = jnp.zeros_like(A), 1.0 + 0.0 * A[0, 0]
    for k in range(1, n + 1):
        M = A @ M + c * eye
        c = -jnp.trace(A @ M) / k
    return M, c


def _det(A):
    """det A: explicit up to n = 3, Faddeev-LeVerrier beyond (holomorphic, no pivoting)."""
    n = A.shape[0]
    if n == 1:
        return A[0, 0]
    if n == 2:
        return A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    if n > 3:
        return (-1) ** n * _leverrier(A)[1]
    return (
        A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
        - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
        + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0])
    )


def _partials(f, x, n):
    """The n directional derivatives of f at x along the unit vectors (forward mode; each
    (len f(x),)), complex x allowed.

    One jvp batched over the directions (jax.vmap), not n copies of it: the traced graph
    is n times smaller, so XLA compiles it faster; the values are the same to rounding."""

    cols = jax.vmap(lambda v: jax.jvp(f, (x,), (v,))[1])(jnp.eye(n, dtype=x.dtype))
    return [cols[j] for j in range(n)]


def _virtual_work(desc: Description, x, xd, xdd):
    """W_a (n,): sum over the bodies of the d'Alembert force and torque, each on the virtual
    displacement of its body for x-dot = e_j (paper Eq. 10 by the principle of virtual
    work: the same generalised forces as Lagrange's equations of a holonomic system)."""

    from rrps.core.jets import second_order

    n = x.shape[0]
    coms = [jnp.asarray(b.com, float) for b in desc.bodies]

    def frames(y):
        out = []
        for com, (p, R) in zip(coms, desc.poses(y, desc.inverse(y))):
            out += [jnp.asarray(p) + jnp.asarray(R) @ com, jnp.reshape(jnp.asarray(R), (9,))]
        return jnp.concatenate(out)

    c, cd, cdd = second_order(frames, x, xd, xdd)
    dc = _partials(frames, x, n)
    g = jnp.asarray(desc.gravity, float)
    Wa = [0.0] * n
    for k, b in enumerate(desc.bodies):
        o = 12 * k
        R, Rd, Rdd = (v[o + 3 : o + 12].reshape(3, 3) for v in (c, cd, cdd))
        force = b.mass * (cdd[o : o + 3] - g)
        torque = jnp.stack(core.euler_torque(b.inertia, core.vee_RtM(R, Rd), core.vee_RtM(R, Rdd)))
        for j in range(n):
            rot = jnp.stack(core.vee_RtM(R, dc[j][o + 3 : o + 12].reshape(3, 3)))
            Wa[j] = Wa[j] + dc[j][o : o + 3] @ force + rot @ torque
    return jnp.stack(Wa)


def _jacobians(desc: Description, x, q=None):
    """(A = dg/dx (n, n), beta = -dg_i/dq_i (n,)) at one pose, q = inverse(x) by default."""

    n = x.shape[0]
    q = desc.inverse(x) if q is None else q
    A = jnp.stack(_partials(lambda y: desc.closure(y, q), x, n), axis=1)
    B = _partials(lambda r: desc.closure(x, r), q, n)
    return A, -jnp.stack([B[i][i] for i in range(n)])


def _sample_terms(desc: Description, x, xd, xdd):
    """(W_a, sigma, delta, q, q-dot, q-ddot, A, beta) at one sample."""
    from rrps.core.jets import second_order

    q, qd, qdd = second_order(desc.inverse, x, xd, xdd)
    A, beta = _jacobians(desc, x, q)
    Wa = _virtual_work(desc, x, xd, xdd)
    return Wa, _cofactor(A) @ Wa, _det(A), q, qd, qdd, A, beta


#: rows per call of a compiled generic kernel: one shape per dtype, so one compilation
#: (a described mechanism's kernels are large; each new shape would cost seconds)
GENERIC_CHUNK = 256


#: described models whose compiled kernels are kept for equal models made later (a
#: trace of a described mechanism's kernels costs seconds; each command of a session, or
#: each closed-loop run of a study, builds its model again)
SHARED_MODELS = 32
_SHARED: dict = {}


def fingerprint(obj, depth: int = 0):
    """A hashable stand-in for what a function computes: its code, and what its closure
    holds (numbers, strings, arrays, containers, records, modules and other functions,
    recursively); anything else by identity. Two closures a factory made with equal
    arguments have equal fingerprints; a function replaced by another has another.

    Parameters
    ----------
    obj : object
    depth : int
        The recursion's depth (beyond 8: by identity).

    Returns
    -------
    tuple
        Hashable.
    """
    if isinstance(obj, (bool, int, float, complex, str, bytes, type(None))):
        return (type(obj).__name__, obj)
    if depth > 8:
        return ("id", id(obj))
    if isinstance(obj, np.ndarray):
        return ("array", obj.shape, obj.dtype.str, obj.tobytes())
    if isinstance(obj, (tuple, list)):
        return (type(obj).__name__,) + tuple(fingerprint(v, depth + 1) for v in obj)
    if isinstance(obj, dict):
        return ("dict",) + tuple(
            sorted((repr(k), fingerprint(v, depth + 1)) for k, v in obj.items())
        )
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return ("record", type(obj)) + tuple(
            fingerprint(getattr(obj, f.name), depth + 1) for f in dataclasses.fields(obj)
        )
    if isinstance(obj, types.ModuleType):
        return ("module", obj.__name__)
    code = getattr(obj, "__code__", None)
    if code is not None:
        cells = tuple(fingerprint(c.cell_contents, depth + 1) for c in obj.__closure__ or ())
        return ("fn", code, cells, fingerprint(obj.__defaults__, depth + 1))
    return ("id", id(obj))


def shared_kernel(model, name: str, build):
    """``build()`` once per equal described model (:attr:`GenericModel.trace_key`), the
    last SHARED_MODELS models kept.

    Parameters
    ----------
    model : GenericModel
    name : str
        Which kernel.
    build : callable
        () -> the compiled kernel.

    Returns
    -------
    object
        What ``build`` returned for the first equal model.
    """
    key = model.trace_key
    slot = _SHARED.pop(key, None) or {}
    _SHARED[key] = slot  # the most recent last
    while len(_SHARED) > SHARED_MODELS:
        del _SHARED[next(iter(_SHARED))]
    if name not in slot:
        slot[name] = build()
    return slot[name]


def _jit(fn):
    """:func:`rrps.runtime.jit` with XLA's default options (see rrps.defaults.XLA_OPTIONS)."""
    from rrps.runtime import jit

    return jit(fn, options=None)


def _chunked(fn, arrays):
    """fn on GENERIC_CHUNK-row slices of the (m, n) ``arrays`` (the last padded), outputs
    (a tuple or one array with leading m) concatenated."""

    m = len(arrays[0])
    outs = []
    for lo in range(0, max(m, 1), GENERIC_CHUNK):
        part = [
            a[lo : lo + GENERIC_CHUNK] if m else np.zeros((1,) + a.shape[1:], a.dtype)
            for a in arrays
        ]
        k = len(part[0]) if m else 0
        res = fn(*[pad_rows(a, GENERIC_CHUNK) for a in part])
        outs.append(jax.tree_util.tree_map(lambda o, k=k: np.asarray(o)[:k], res))
    if len(outs) == 1:
        return outs[0]
    return jax.tree_util.tree_map(lambda *o: np.concatenate(o, axis=0), *outs)


def _leg_of(bodies, k: int, names: list) -> int:
    """The actuated index on body k's chain: its own, an ancestor's, or a descendant's."""
    j = k
    while True:  # up to the world
        if bodies[j].actuated is not None:
            return int(bodies[j].actuated)
        if bodies[j].parent == "world":
            break
        j = names.index(bodies[j].parent)
    kids = [i for i, b in enumerate(bodies) if b.parent == bodies[k].name]
    while kids:  # down the first child
        i = kids[0]
        if bodies[i].actuated is not None:
            return int(bodies[i].actuated)
        kids = [c for c, b in enumerate(bodies) if b.parent == bodies[i].name]
    return -1


class GenericModel:
    """A :class:`Description` as a :class:`rrps.protocol.MechanismModel`.

    Parameters
    ----------
    desc : Description

    Raises
    ------
    InputError
        The description is inconsistent: sizes, units, a body or joint that does not exist,
        g(x_ref, q(x_ref)) != 0, or a B that is not diagonal.
    """

    def __init__(self, desc: Description):
        self.desc = desc
        self.coordinate_names, self.coordinate_units = tuple(desc.x_names), tuple(desc.x_units)
        self.stroke = (float(desc.stroke[0]), float(desc.stroke[1]))
        self.length_scale = float(desc.length_scale)
        self.taylor_scale = float(desc.taylor_scale)
        qu = set(desc.q_units)
        self.actuator_units = (
            ("rad", "N m")
            if qu == {"rad"}
            else (("m", "N") if qu == {"m"} else ("m or rad", "N or N m"))
        )
        _validate(desc)
        self._check_reference()

    def __repr__(self) -> str:
        return f"GenericModel({self.desc.name})"

    @cached_property
    def trace_key(self):
        """What the compiled kernels depend on, hashable: the description's functions
        (:func:`fingerprint`) and records."""
        d = self.desc
        return (
            fingerprint((d.closure, d.inverse, d.poses, d.twist)),
            d.x_names,
            d.x_units,
            d.q_names,
            d.q_units,
            d.bodies,
            d.loops,
            tuple(d.gravity),
            d.output_body,
            d.length_scale,
        )

    @cached_property
    def _fns(self):
        return shared_kernel(self, "fns", self._build_fns)

    def _build_fns(self):

        d = self.desc
        terms = _jit(jax.vmap(lambda x, xd, xdd: _sample_terms(d, x, xd, xdd)))
        return {
            "terms": terms,
            "inverse": _jit(jax.vmap(d.inverse)),
            "A": _jit(jax.vmap(lambda x: _jacobians(d, x)[0])),
            "beta": _jit(jax.vmap(lambda x: _jacobians(d, x)[1])),
            "closure_A": _jit(jax.vmap(lambda x, q: (d.closure(x, q), _jacobians(d, x, q)[0]))),
            "det": _jit(jax.vmap(lambda x: _det(_jacobians(d, x)[0]))),
            "qd": _jit(jax.vmap(lambda x, xd: jax.jvp(d.inverse, (x,), (xd,))[1])),
            "twist": _jit(jax.vmap(d.twist or self._default_twist)),
        }

    def _default_twist(self, x):

        A = _jacobians(self.desc, x)[0]
        # the rates of g against (v, L omega): an angle's column over L (m, like the rest)
        s = jnp.asarray([1.0 / self.length_scale if u == "rad" else 1.0 for u in self.desc.x_units])
        J = A * s[None, :]
        return J / jnp.sqrt(jnp.sum(J * J, axis=1))[:, None]

    def _call(self, name, *arrays):
        """A compiled function on samples (..., n) of each array, reshaped back."""
        n = len(self.coordinate_names)
        arr = [np.asarray(a, np.result_type(*arrays, float)) for a in arrays]
        lead = np.broadcast_shapes(*(a.shape for a in arr))[:-1]
        if any(a.shape[-1:] != (n,) for a in arr):
            raise InputError(
                f"x has shape {arr[0].shape}: expected ({n},) or (N, {n}) "
                f"({', '.join(self.coordinate_names)})",
                "x",
            )
        flat = [np.broadcast_to(a, lead + (n,)).reshape(-1, n) for a in arr]
        out = _chunked(self._fns[name], flat)
        if isinstance(out, tuple):
            return tuple(np.asarray(o).reshape(lead + o.shape[1:]) for o in out)
        return np.asarray(out).reshape(lead + out.shape[1:])

    def weight_force(self) -> float:
        """The whole mechanism's weight, N."""
        return float(sum(b.mass for b in self.desc.bodies) * np.linalg.norm(self.desc.gravity))

    def terms(self, x, xd, xdd, with_A: bool = False):
        """:class:`rrps.protocol.KernelTerms` (and A) from the description, by JAX."""
        x, xd, xdd = (np.atleast_2d(v) for v in (x, xd, xdd))
        Wa, sig, dlt, q, qd, qdd, A, _ = self._call("terms", x, xd, xdd)
        return (
            KernelTermsA(Wa, sig, dlt, q, qd, qdd, A)
            if with_A
            else KernelTerms(Wa, sig, dlt, q, qd, qdd)
        )

    def force_factor(self, x, q=None) -> np.ndarray:
        """beta = -dg_i/dq_i (..., n) at q = inverse(x): tau = beta sigma / delta; real or
        complex x (``q`` is the protocol's and not needed)."""
        return self._call("beta", np.asarray(x))

    def x_from_pose(self, R, p, near=None, iterations: int = 20):
        """x of a measured pose (R, p) of the output body, by Gauss-Newton from ``near``
        (default the reference) on the output pose (p, and R scaled by length_scale);
        None if it does not converge to 1e-9 m."""
        b = self.mujoco()
        x = np.asarray(self.desc.reference if near is None else near, float)
        want = np.concatenate(
            [np.asarray(p, float), self.length_scale * np.asarray(R, float).ravel()]
        )
        for _ in range(iterations):
            v, J = (np.asarray(a) for a in b.output_vector_and_jacobian(x))
            res = v - want
            if np.max(np.abs(res)) < 1e-9:
                return x
            x = x - np.linalg.lstsq(J, res, rcond=None)[0]
        return None

    def perturbed(self, rng, rel: float, geometry: float) -> GenericModel:
        """The mechanism as built, not as modelled (for :func:`rrps.sim.verify.study`).

        Parameters
        ----------
        rng : numpy.random.Generator
        rel : float
            Each body's mass, inertias (one factor for the three) and centre of mass are
            multiplied by (1 + rel u), u uniform in [-1, 1], independent.
        geometry : float
            m: the description's ``perturb_geometry`` moves its points by up to this
            (a mechanism from a file of joints and links has one).

        Returns
        -------
        GenericModel

        Raises
        ------
        rrps.errors.BadValue
            geometry > 0 for a description without ``perturb_geometry``.
        """
        from dataclasses import replace

        from rrps.errors import BadValue

        d = self.desc
        if geometry:
            if d.perturb_geometry is None:
                raise BadValue(
                    "geometry",
                    geometry,
                    f"0 for {d.name}: its geometry is in "
                    "its Python functions (a mechanism from a file of joints and "
                    "links takes geometry errors)",
                )
            d = d.perturb_geometry(rng, geometry)

        def scaled(v):
            return tuple(float(c) for c in np.asarray(v, float) * (1 + rel * rng.uniform(-1, 1)))

        bodies = tuple(
            replace(b, mass=scaled([b.mass])[0], inertia=scaled(b.inertia), com=scaled(b.com))
            for b in d.bodies
        )
        return GenericModel(replace(d, bodies=bodies))

    def skeleton(self, x) -> Skeleton:
        """The mechanism at one pose as line segments, for drawing (``rrps view``,
        ``rrps animate``).

        Parameters
        ----------
        x : array_like, shape (n,)

        Returns
        -------
        rrps.protocol.Skeleton
            Each body but the output one as the segment from its frame's origin to twice
            its centre of mass (a uniform link's far end), m; ``leg``: the index of the
            actuated joint on its chain (-1 for none); the output body as the polygon of
            its loop points; the base: the world anchors of the bodies hung from the world.
        """
        d = self.desc
        x = np.asarray(x, float)
        frames = [
            (np.asarray(p, float), np.asarray(R, float))
            for p, R in d.poses(x, np.asarray(d.inverse(x)))
        ]
        names = [b.name for b in d.bodies]
        segs, legs = [], []
        for k, b in enumerate(d.bodies):
            if b.name == d.output_body and b.joint == "free":
                continue
            p, R = frames[k]
            segs.append((p, p + R @ (2 * np.asarray(b.com, float))))
            legs.append(_leg_of(d.bodies, k, names))
        out = names.index(d.output_body)
        po, Ro = frames[out]
        plate = [
            po + Ro @ np.asarray(lp.point1 if lp.body1 == d.output_body else lp.point2)
            for lp in d.loops
            if d.output_body in (lp.body1, lp.body2)
        ]
        base = [
            frames[k][0] + frames[k][1] @ np.asarray(b.anchor, float)
            for k, b in enumerate(d.bodies)
            if b.parent == "world" and b.joint != "free"
        ]
        return Skeleton(
            np.array(segs).reshape(-1, 2, 3),
            np.array(legs, int),
            np.array(plate).reshape(-1, 3),
            np.array(base).reshape(-1, 3),
            po,
        )

    def inverse_kinematics(self, x) -> np.ndarray:
        """q(x) (..., n) from the description's ``inverse``; NaN where it has no real
        solution."""
        return self._call("inverse", np.asarray(x))

    def check_stroke(self, x, what: str = "x is unreachable") -> np.ndarray:
        """q(x), refusing poses with no assembly or outside the stroke."""
        q = self.inverse_kinematics(x)
        d = self.desc
        bad = np.argwhere(~np.isfinite(q))
        if len(bad):
            i = int(bad[0][-1])
            raise InputError(
                f"{what}: the inverse kinematics of {d.name} has no real "
                f"solution for joint {i + 1} ({d.q_names[i]}) there",
                "x",
            )
        bad = np.argwhere((q < self.stroke[0]) | (q > self.stroke[1]))
        if len(bad):
            i = int(bad[0][-1])
            raise Unreachable(
                what, i + 1, float(q[tuple(bad[0])]), *self.stroke, unit=d.q_units[i], joint="joint"
            )
        return q

    def jacobian_A(self, x) -> np.ndarray:
        """A = dg/dx (..., n, n)."""
        return self._call("A", np.asarray(x))

    def det_A(self, x) -> np.ndarray:
        """det A (...), real or complex x."""
        x = np.asarray(x)
        return self._call("det", x)

    def det_A_derivative(self, x, e) -> np.ndarray:
        """d(det A)/ds along x + s e, by a complex step (exact to rounding)."""
        from rrps.protocol import COMPLEX_STEP

        x = np.asarray(x, float)
        z = x + 1j * COMPLEX_STEP * np.broadcast_to(e, x.shape)
        return np.imag(self.det_A(z)) / COMPLEX_STEP

    def inverse_dynamics(self, x, xd, xdd, t=None):
        """:class:`rrps.protocol.InverseDynamics`: tau = beta sigma / delta (N or N m)."""
        from rrps.protocol import InverseDynamics

        x, xd, xdd = (np.atleast_2d(np.asarray(v, float)) for v in (x, xd, xdd))
        Wa, sig, dlt, q, qd, qdd, _, beta = self._call("terms", x, xd, xdd)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = beta * sig / dlt[:, None]
        t = np.arange(len(x), dtype=float) if t is None else np.asarray(t, float)
        none = np.zeros(len(x), bool)
        return InverseDynamics(t, x, xd, xdd, q, qd, qdd, Wa, sig, dlt, tau, none, none)

    def forward_kinematics(self, q, box=None, seeds: int = 64, iterations: int = 40):
        """Every assembly mode x with g(x, q) = 0 that Newton's method reaches from a grid
        of seeds (the closure equations in x, q held; A = dg/dx as the Jacobian).

        Parameters
        ----------
        q : array_like, shape (n,)
            The actuated coordinates (m or rad).
        box : sequence of (float, float), optional
            The seeds' range per coordinate (default the reference +- 3 taylor_scale for a
            length, +- pi for an angle).
        seeds : int
            About this many seeds (a scrambled Sobol set, fixed seed).
        iterations : int

        Returns
        -------
        ndarray, shape (M, n)
            The distinct solutions found (to 1e-9; angles within pi of the reference's),
            sorted; ``inverse`` need not give back q at all of them (another working mode).
        """
        from scipy.stats import qmc

        d = self.desc
        q = np.asarray(q, float)
        n = len(q)
        ref = np.asarray(d.reference, float)
        if box is None:
            box = [
                (r - 3 * self.taylor_scale, r + 3 * self.taylor_scale)
                if u == "m"
                else (r - np.pi, r + np.pi)
                for r, u in zip(ref, d.x_units)
            ]
        lo, hi = np.array(box, float).T
        m = 2 ** int(np.ceil(np.log2(max(seeds, 2))))
        X = lo + qmc.Sobol(n, scramble=True, seed=2).random(m) * (hi - lo)
        Q = np.broadcast_to(q, X.shape)
        for _ in range(iterations):
            g, A = (np.asarray(v) for v in self._fns["closure_A"](X, Q))
            try:
                X = X - np.linalg.solve(A, g[..., None])[..., 0]
            except np.linalg.LinAlgError:
                X = X - np.array([np.linalg.lstsq(a, r, rcond=None)[0] for a, r in zip(A, g)])
        g = np.asarray(self._fns["closure_A"](X, Q)[0])
        scale = 1.0 + np.max(np.abs(q)) ** 2
        good = X[np.all(np.isfinite(X), axis=1) & (np.max(np.abs(g), axis=1) < 1e-12 * scale)]
        rad = np.array([u == "rad" for u in d.x_units])
        good[:, rad] = ref[rad] + (good[:, rad] - ref[rad] + np.pi) % (2 * np.pi) - np.pi
        out: list[np.ndarray] = []
        for x in good[np.lexsort(good.T[::-1])]:
            if not any(np.max(np.abs(x - y)) < 1e-9 for y in out):
                out.append(x)
        return np.array(out).reshape(-1, n)

    def physical_jacobian(self, x) -> np.ndarray:
        """The chart-free Jacobian (``desc.twist``, or A scaled: see :class:`Description`)."""
        return self._call("twist", np.asarray(x))

    def q_velocity(self, x, xd) -> np.ndarray:
        """q-dot (..., n)."""
        return self._call("qd", np.asarray(x), np.asarray(xd))

    def pose_details(self, x) -> dict:
        """The actuated joints' names and units, for the record of a pose (``rrps pose``)."""
        return {"q_names": list(self.desc.q_names), "q_units": list(self.desc.q_units)}

    def describe(self) -> dict:
        """The mechanism's name and parameters, JSON-ready."""
        return {
            "mechanism": self.desc.name,
            "coordinates": list(self.coordinate_names),
            "units": list(self.coordinate_units),
            "params": dict(self.desc.params),
        }

    @cached_property
    def _binding(self) -> GenericBinding:
        return GenericBinding(self)

    def mujoco(self) -> GenericBinding:
        """The MuJoCo binding (:class:`GenericBinding`; one per model, its kernels compiled
        once)."""
        return self._binding

    def _check_reference(self) -> None:
        """g(x_ref, q(x_ref)) = 0 to rounding, and B diagonal there."""

        d = self.desc
        x = np.asarray(d.reference, float)
        q = self.check_stroke(x[None], "reference")[0]
        g = np.asarray(d.closure(x, q))
        scale = 1.0 + np.max(np.abs(self.jacobian_A(x[None])[0]))
        if np.max(np.abs(g)) > 1e-9 * scale * max(1.0, float(np.max(np.abs(x)))):
            raise InputError(
                f"{d.name}: closure(reference, inverse(reference)) = {g.tolist()} "
                "is not 0: inverse and closure disagree",
                "closure",
            )
        B = np.asarray(jax.jacfwd(lambda r: d.closure(x, r))(q))
        off = B - np.diag(np.diag(B))
        if np.max(np.abs(off)) > 1e-12 * (1 + np.max(np.abs(B))):
            raise InputError(
                f"{d.name}: dg/dq is not diagonal at the reference: g_i must "
                "depend on q through q_i only",
                "closure",
            )


def _validate(desc: Description) -> None:
    """Sizes, units, names and joints of a description; InputError naming the field."""
    n = len(desc.x_names)
    for name, v in (
        ("x_units", desc.x_units),
        ("q_names", desc.q_names),
        ("q_units", desc.q_units),
        ("reference", desc.reference),
    ):
        if len(v) != n:
            raise InputError(f"{desc.name}: {name} has {len(v)} entries, x_names {n}", name)
    for name, v in (("x_units", desc.x_units), ("q_units", desc.q_units)):
        if any(u not in ("m", "rad") for u in v):
            raise InputError(
                f"{desc.name}: {name} = {list(v)} is out of range: 'm' or 'rad' each", name
            )
    if not desc.stroke[0] < desc.stroke[1]:
        raise InputError(
            f"{desc.name}: stroke = {tuple(desc.stroke)} is out of range: q_min < q_max", "stroke"
        )
    names = [b.name for b in desc.bodies]
    if len(set(names)) != len(names) or "world" in names:
        raise InputError(
            f"{desc.name}: body names {names} must be unique and not 'world'", "bodies"
        )
    for b in desc.bodies:
        _validate_body(desc.name, b, names)
    act = sorted(b.actuated for b in desc.bodies if b.actuated is not None)
    if act != list(range(n)):
        raise InputError(
            f"{desc.name}: actuated joints {act} are out of range: each of 0..{n - 1} once",
            "bodies",
        )
    for lp in desc.loops:
        if lp.body1 not in names or lp.body2 not in names:
            raise InputError(
                f"{desc.name}: loop {lp.body1}-{lp.body2} names a body that is not one of {names}",
                "loops",
            )
    if desc.output_body not in names:
        raise InputError(
            f"{desc.name}: output_body = {desc.output_body!r} is out of range: one of {names}",
            "output_body",
        )


def _validate_body(mech: str, b: Body, names: list) -> None:
    where = f"{mech}: body {b.name!r}"
    if b.joint not in JOINTS:
        raise InputError(
            f"{where}: joint = {b.joint!r} is out of range: one of {', '.join(JOINTS)}", "bodies"
        )
    if b.parent != "world" and (
        b.parent not in names or names.index(b.parent) >= names.index(b.name)
    ):
        raise InputError(
            f"{where}: parent = {b.parent!r} is out of range: 'world' or a body listed before it",
            "bodies",
        )
    if b.joint == "free" and b.parent != "world":
        raise InputError(f"{where}: a free joint needs parent = 'world'", "bodies")
    if b.joint == "universal" and b.actuated is not None:
        raise InputError(
            f"{where}: actuated = {b.actuated} is out of range: None for a "
            "universal joint (actuate a hinge or a slide)",
            "bodies",
        )
    if not (b.mass > 0 and all(i > 0 for i in b.inertia)):
        raise InputError(
            f"{where}: mass = {b.mass} and inertia = {tuple(b.inertia)} are out "
            "of range: each > 0 (MuJoCo moves only bodies with mass and inertia)",
            "bodies",
        )


def _fmt(v) -> str:
    return " ".join(f"{float(c):.17g}" for c in np.ravel(v))


def _quat(R) -> np.ndarray:
    import mujoco

    qv = np.zeros(4)
    mujoco.mju_mat2Quat(qv, np.ascontiguousarray(R, dtype=float).ravel())
    return qv


class GenericBinding:
    """A described mechanism in MuJoCo (:class:`rrps.protocol.SimulationBinding`): the
    bodies as a tree of their joints, assembled at a pose; the loops as connects.

    Parameters
    ----------
    model : GenericModel
    """

    def __init__(self, model: GenericModel):
        self.gm, self.desc = model, model.desc

    def default_reference(self) -> np.ndarray:
        """The description's ``reference`` pose."""
        return np.asarray(self.desc.reference, float)

    def _world(self, x):
        """World frames (p (B, 3), R (B, 3, 3)) of the bodies at one pose x."""
        d = self.desc
        poses = d.poses(x, np.asarray(d.inverse(x)))
        return (
            np.array([np.asarray(p, float) for p, _ in poses]),
            np.array([np.asarray(R, float) for _, R in poses]),
        )

    def _relative(self, x_ref):
        """Each body's frame in its parent's at x_ref: (p_rel (B, 3), R_rel (B, 3, 3))."""
        P, R = self._world(np.asarray(x_ref, float))
        names = [b.name for b in self.desc.bodies]
        pr, Rr = [], []
        for k, b in enumerate(self.desc.bodies):
            if b.parent == "world":
                pr.append(P[k])
                Rr.append(R[k])
            else:
                j = names.index(b.parent)
                pr.append(R[j].T @ (P[k] - P[j]))
                Rr.append(R[j].T @ R[k])
        return np.array(pr), np.array(Rr)

    def mjcf(self, x_ref=None, timestep: float = TIMESTEP) -> str:
        """MJCF text, assembled at ``x_ref`` (default the description's reference)."""
        d = self.desc
        x_ref = self.default_reference() if x_ref is None else np.asarray(x_ref, float)
        pr, Rr = self._relative(x_ref)
        kids: dict = {}
        for k, b in enumerate(d.bodies):
            kids.setdefault(b.parent, []).append(k)

        def body(k, ind):
            b = d.bodies[k]
            joint = _joint_mjcf(b, Rr[k], ind + "  ")
            inner = "".join(body(c, ind + "  ") for c in kids.get(b.name, []))
            sites = "".join(
                f'\n{ind}  <site name="loop{i}" pos="{_fmt(lp.point2)}" size="0.004"/>'
                for i, lp in enumerate(d.loops)
                if lp.body2 == b.name
            )
            return (
                f'\n{ind}<body name="{b.name}" pos="{_fmt(pr[k])}" '
                f'quat="{_fmt(_quat(Rr[k]))}">\n{ind}  {joint}\n{ind}  <inertial '
                f'pos="{_fmt(b.com)}" mass="{b.mass:.17g}" diaginertia="{_fmt(b.inertia)}"/>'
                f'\n{ind}  <geom type="sphere" pos="{_fmt(b.com)}" size="0.008"/>'
                f"{sites}{inner}\n{ind}</body>"
            )

        tree = "".join(body(k, "    ") for k in kids.get("world", []))
        eq = "\n".join(
            f'    <connect name="loop{i}" body1="{lp.body1}" body2="{lp.body2}" '
            f'anchor="{_fmt(lp.point1)}" solref="{SOLREF[0]:g} {SOLREF[1]:g}" '
            f'solimp="{_fmt(SOLIMP)}"/>'
            for i, lp in enumerate(d.loops)
        )
        act = sorted((b.actuated, b.name) for b in d.bodies if b.actuated is not None)
        motors = "\n".join(
            f'    <motor name="motor{i + 1}" joint="j_{name}" gear="1"/>' for i, name in act
        )
        return f"""<mujoco model="rrps {d.name}">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{timestep:g}" gravity="{_fmt(d.gravity)}" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>{tree}
  </worldbody>
  <equality>
{eq}
  </equality>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""

    def load(self, x_ref=None, timestep: float = TIMESTEP):
        """The compiled model (:class:`rrps.core.mujoco.Loaded`); q_offset = q(x_ref)."""
        d = self.desc
        x_ref = self.default_reference() if x_ref is None else np.asarray(x_ref, float)
        q_ref = np.asarray(d.inverse(x_ref), float)
        act = sorted((b.actuated, b.name) for b in d.bodies if b.actuated is not None)
        _, Rr = self._relative(x_ref)
        closures = [(lp.body1, lp.point1, lp.body2, f"loop{i}") for i, lp in enumerate(d.loops)]
        return load(
            self,
            self.mjcf(x_ref, timestep),
            x_ref,
            q_ref,
            [f"j_{name}" for _, name in act],
            closures,
            d.output_body,
            {"R_rel0": Rr, "p_rel0": self._relative(x_ref)[0]},
        )

    @cached_property
    def _rel_fn(self):
        """x -> each body's (p_rel, R_rel) flattened (12 B,), and its two time
        derivatives, compiled."""
        return shared_kernel(self.gm, "rel", self._build_rel_fn)

    def _build_rel_fn(self):

        from rrps.core.jets import second_order

        d = self.desc
        names = [b.name for b in d.bodies]

        def rel(y):
            poses = d.poses(y, d.inverse(y))
            out = []
            for b, (p, R) in zip(d.bodies, poses):
                p, R = jnp.asarray(p), jnp.asarray(R)
                if b.parent != "world":
                    pp, Rp = (jnp.asarray(v) for v in poses[names.index(b.parent)])
                    p, R = Rp.T @ (p - pp), Rp.T @ R
                out += [p, jnp.reshape(R, (9,))]
            return jnp.concatenate(out)

        return _jit(jax.vmap(lambda x, xd, xdd: second_order(rel, x, xd, xdd)))

    def state(self, loaded, x, xd, xdd):
        """(qpos, qvel, qacc) of the tree along a motion (see the module)."""
        x, xd, xdd = (np.atleast_2d(np.asarray(v, float)) for v in (x, xd, xdd))
        c, cd, cdd = (np.asarray(v) for v in _chunked(self._rel_fn, [x, xd, xdd]))
        mj, N = loaded.model, len(x)
        qpos, qvel, qacc = np.zeros((N, mj.nq)), np.zeros((N, mj.nv)), np.zeros((N, mj.nv))
        for k, b in enumerate(self.desc.bodies):
            o = 12 * k
            p, pd, pdd = c[:, o : o + 3], cd[:, o : o + 3], cdd[:, o : o + 3]
            R, Rd, Rdd = (v[:, o + 3 : o + 12].reshape(N, 3, 3) for v in (c, cd, cdd))
            R0 = loaded.extra["R_rel0"][k]
            w = np.einsum("nki,nkj->nij", R, Rd)  # R^T R-dot, body frame
            a = np.einsum("nki,nkj->nij", R, Rdd)
            jid = loaded.model.body_jntadr[loaded.model.body(b.name).id]
            qa, va = mj.jnt_qposadr[jid], mj.jnt_dofadr[jid]
            _joint_state(
                b,
                R0,
                loaded.extra["p_rel0"][k],
                (p, pd, pdd),
                (R, w, a),
                qpos[:, qa:],
                qvel[:, va:],
                qacc[:, va:],
            )
        return qpos, qvel, qacc

    def output_vector_jax(self, x):
        """(p, length_scale R) of the output body, flattened (12,), JAX-traceable."""

        d = self.desc
        k = [b.name for b in d.bodies].index(d.output_body)
        p, R = d.poses(x, d.inverse(x))[k]
        return jnp.concatenate([jnp.asarray(p), d.length_scale * jnp.ravel(jnp.asarray(R))])

    @cached_property
    def output_vector_and_jacobian(self):
        """x (n,) -> (:meth:`output_vector_jax` (12,), its Jacobian (12, n)), compiled once
        (a closed loop calls it at every control step, from :meth:`GenericModel.x_from_pose`)."""

        f = self.output_vector_jax
        return shared_kernel(
            self.gm, "output_jac", lambda: _jit(lambda x: (f(x), jax.jacfwd(f)(x)))
        )

    @cached_property
    def _output_fn(self):
        """x (N, n) -> the output body's (p (N, 3), R (N, 3, 3)), compiled."""

        d = self.desc
        k = [b.name for b in d.bodies].index(d.output_body)

        def frame(x):
            p, R = d.poses(x, d.inverse(x))[k]
            return jnp.asarray(p), jnp.asarray(R)

        return shared_kernel(self.gm, "output", lambda: _jit(jax.vmap(frame)))

    def output_pose(self, x):
        """The output body's planned world frame (p (N, 3), R (N, 3, 3))."""
        return _chunked(self._output_fn, [np.atleast_2d(np.asarray(x, float))])


def _joint_mjcf(b: Body, R_rel, ind: str) -> str:
    """A body's joint element(s); R_rel: its frame in its parent's at assembly (a
    universal joint's first axis, fixed in the parent, is written in the body's frame
    there, where both of its angles are 0)."""
    if b.joint == "free":
        return "<freejoint/>"
    if b.joint == "universal":
        a1 = np.asarray(R_rel).T @ _unit(b.axis)
        if abs(a1 @ _unit(b.axis2)) > 1e-9:
            raise InputError(
                f"body {b.name!r}: the universal joint's axes {tuple(b.axis)} "
                f"(parent) and {tuple(b.axis2)} (body) are not normal at the "
                "assembly pose",
                "bodies",
            )
        return "".join(
            f'{sep}<joint name="j_{b.name}{tag}" type="hinge" '
            f'pos="{_fmt(b.anchor)}" axis="{_fmt(a)}"/>'
            for sep, tag, a in (("", "", a1), ("\n" + ind, "_2", _unit(b.axis2)))
        )
    return (
        f'<joint name="j_{b.name}" type="{b.joint}" pos="{_fmt(b.anchor)}"'
        + ("" if b.joint == "ball" else f' axis="{_fmt(b.axis)}"')
        + "/>"
    )


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _vee(M):
    """vee of the skew part of matrices (N, 3, 3) -> (N, 3)."""
    return 0.5 * np.stack(
        [M[:, 2, 1] - M[:, 1, 2], M[:, 0, 2] - M[:, 2, 0], M[:, 1, 0] - M[:, 0, 1]], axis=1
    )


def _joint_state(b: Body, R0, p0, pos, rot, qpos, qvel, qacc) -> None:
    """One joint's qpos, qvel, qacc (written into the given column views) from its body's
    frame relative to the parent: positions (p, p-dot, p-ddot) (N, 3) and rotations
    (R, R^T R-dot, R^T R-ddot) (N, 3, 3)."""
    p, pd, pdd = pos
    R, w, a = rot
    if b.joint == "free":
        qpos[:, 0:3] = p
        for n in range(len(p)):
            qpos[n, 3:7] = _quat(R[n])
        qvel[:, 0:3], qvel[:, 3:6] = pd, _vee(w)
        qacc[:, 0:3], qacc[:, 3:6] = pdd, _vee(a)
        return
    if b.joint == "ball":
        for n in range(len(p)):
            qpos[n, 0:4] = _quat(R0.T @ R[n])
        qvel[:, 0:3], qacc[:, 0:3] = _vee(w), _vee(a)
        return
    if b.joint == "universal":
        _universal_state(_unit(R0.T @ _unit(b.axis)), _unit(b.axis2), R0, R, w, a, qpos, qvel, qacc)
        return
    ax = _unit(b.axis)
    if b.joint == "hinge":
        Rj = np.einsum("ki,nkj->nij", R0, R)  # Rot(axis, angle)
        s, c = _vee(Rj) @ ax, (np.trace(Rj, axis1=1, axis2=2) - 1) / 2
        qpos[:, 0], qvel[:, 0], qacc[:, 0] = np.arctan2(s, c), _vee(w) @ ax, _vee(a) @ ax
        return
    e = R0 @ ax  # slide: along the axis, parent frame
    qpos[:, 0], qvel[:, 0], qacc[:, 0] = (p - p0) @ e, pd @ e, pdd @ e


def _universal_state(a1, a2, R0, R, w, a, qpos, qvel, qacc) -> None:
    """The two hinge angles of a universal joint: R0^T R = Rot(a1, t1) Rot(a2, t2) with a1,
    a2 (body frame at t = 0) normal. M a2 = cos t1 a2 + sin t1 (a1 x a2) and
    c = M^T a1 = cos t2 a1 + sin t2 (a1 x a2); the body's angular velocity (body frame)
    is t1' c + t2' a2, so t1' = w.c, t2' = w.a2, and likewise the accelerations (the
    derivative of c is normal to c and to a2)."""
    M = np.einsum("ki,nkj->nij", R0, R)
    n = np.cross(a1, a2)
    v, c = M @ a2, np.einsum("nki,k->ni", M, a1)
    qpos[:, 0], qpos[:, 1] = np.arctan2(v @ n, v @ a2), np.arctan2(c @ n, c @ a1)
    om, al = _vee(w), _vee(a)
    qvel[:, 0], qvel[:, 1] = np.einsum("ni,ni->n", om, c), om @ a2
    qacc[:, 0], qacc[:, 1] = np.einsum("ni,ni->n", al, c), al @ a2
