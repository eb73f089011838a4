"""Kinematics of the 3-(rR)PS in all three configurations (paper Section 3).

Implements, per ``docs/conventions.md``:

* the platform pose (R, p) from the output coordinates x (paper Eqs. 22, 27, 32);
* inverse kinematics q(x) and the closure equations g(x, q) = 0 (paper Eqs. 1-2);
* the Jacobians A = dg/dx and B = dg/dq (paper Eq. 7), exact by automatic differentiation
  (JAX, forward mode; never finite differences);
* the velocity and acceleration maps q-dot(x, x-dot), q-ddot(x, x-dot, x-ddot);
* the chart-free (twist) Jacobian and the chart Jacobian x-dot -> twist;
* forward kinematics x(q) with every real assembly mode (:func:`forward_kinematics`).

Units: metres and radians. Arrays of poses have shape (..., 3); every function accepts one
pose (3,) or a batch (N, 3) and returns matching leading dimensions.

JAX runs in float64: the first kernel compiled calls :func:`rrps.runtime.configure`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from rrps._doc import shared
from rrps.core import mechanics as core
from rrps.core.batching import pad_rows
from rrps.core.lazy import lazy_module
from rrps.rrps3.model import ChartKind, InputError, Mechanism
from rrps.runtime import jit

jax = lazy_module("jax")
jnp = lazy_module("jax.numpy")

__all__ = [
    "A_kernel",
    "as_batch",
    "AssemblyMode",
    "batched",
    "bucket",
    "chart_jacobian",
    "check_stroke",
    "closure",
    "det3",
    "det_A",
    "det_A_complex",
    "det_A_derivative",
    "forward_kinematics",
    "geom_arrays",
    "in_stroke",
    "inverse_kinematics",
    "jacobian_A",
    "jacobian_B",
    "kernel_geometry",
    "leg_plane_residual",
    "legs_lists",
    "Pose",
    "pose",
    "pose_lists",
    "q_acceleration",
    "q_kernel",
    "q_velocity",
    "scaled_twist_jacobian",
    "twist_jacobian",
    "unit_tangent",
    "x_from_pose",
]


# --------------------------------------------------------------------------- JAX kernels
# The kernels are written element by element on arrays of poses (x has shape (..., 3)):
# 3x3 matrices are nested lists of arrays, so that XLA fuses each kernel into one loop over
# the poses (vmapped tiny matmuls are an order of magnitude slower on the CPU).
def _mm(X, Y):
    return [
        [X[i][0] * Y[0][j] + X[i][1] * Y[1][j] + X[i][2] * Y[2][j] for j in range(3)]
        for i in range(3)
    ]


def _const(M):
    return [[M[i, j] for j in range(3)] for i in range(3)]


def _zxz(phi, theta, psi):
    """Rz(phi) Rx(theta) Rz(psi), entry by entry (paper Eq. 22's rotation block)."""
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp_ = jnp.cos(psi), jnp.sin(psi)
    return [
        [cf * cp - sf * ct * sp_, -cf * sp_ - sf * ct * cp, sf * st],
        [sf * cp + cf * ct * sp_, -sf * sp_ + cf * ct * cp, -cf * st],
        [st * sp_, st * cp, ct],
    ]


def _tilt(phi, theta):
    """Rotation by theta about the horizontal axis (cos phi, sin phi, 0) (paper Eq. 32)."""
    kx, ky = jnp.cos(phi), jnp.sin(phi)
    c, s = jnp.cos(theta), jnp.sin(theta)
    v = 1.0 - c
    return [
        [c + v * kx * kx, v * kx * ky, s * ky],
        [v * kx * ky, c + v * ky * ky, -s * kx],
        [-s * ky, s * kx, c],
    ]


def pose_lists(geom, x, kind):
    """(R, p) from x as nested lists; ``kind``: 'zxz' (Configs I, II; R = F Rz Rx Rz F^T
    with F = geom.frame, the chart frame) or 'tilt' (III)."""
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    if kind == "tilt":
        R = _tilt(x0, x1)
        hb = 0.5 * geom.radius
        c1 = jnp.cos(x1) - 1.0
        p = [-hb * c1 * jnp.cos(2 * x0), hb * c1 * jnp.sin(2 * x0), x2 + 0.0 * x0]
        return R, p
    F = geom.frame
    R = _mm(_mm(_const(F), _zxz(x0, x1, x2)), _const(F.T))
    A, b, t, Ti = geom.base, geom.platform, geom.axes, geom.plane_inv
    rhs = []
    for i in range(3):
        rb = [R[k][0] * b[i, 0] + R[k][1] * b[i, 1] + R[k][2] * b[i, 2] for k in range(3)]
        rhs.append(sum(t[i, k] * (A[i, k] - rb[k]) for k in range(3)))
    p = [Ti[k, 0] * rhs[0] + Ti[k, 1] * rhs[1] + Ti[k, 2] * rhs[2] for k in range(3)]
    # Materialise the pose rather than let XLA fuse (and recompute) it into every consumer
    # (measured: q-ddot over 1e5 poses 0.66 s -> 0.54 s).
    return jax.lax.optimization_barrier((R, p))


def legs_lists(geom, x, kind):
    """r_i = R b_i and the leg vectors L_i = B_i - A_i, nested lists indexed by leg, then
    component."""
    R, p = pose_lists(geom, x, kind)
    A, b = geom.base, geom.platform
    r = [
        [R[k][0] * b[i, 0] + R[k][1] * b[i, 1] + R[k][2] * b[i, 2] for k in range(3)]
        for i in range(3)
    ]
    L = [[p[k] + r[i][k] - A[i, k] for k in range(3)] for i in range(3)]
    return r, L


def _pose_kernel(geom, x, kind):
    R, p = pose_lists(geom, x, kind)
    shape = jnp.shape(x)[:-1]
    Rm = jnp.stack(
        [jnp.stack([jnp.broadcast_to(v, shape) for v in row], axis=-1) for row in R], axis=-2
    )
    pv = jnp.stack([jnp.broadcast_to(v, shape) for v in p], axis=-1)
    return Rm, pv


def _legs_kernel(geom, x, kind):
    """Leg vectors B_i - A_i, shape (..., 3, 3), rows per leg."""
    _, L = legs_lists(geom, x, kind)
    shape = jnp.shape(x)[:-1]
    return jnp.stack(
        [jnp.stack([jnp.broadcast_to(v, shape) for v in row], axis=-1) for row in L], axis=-2
    )


def _h_kernel(geom, x, kind):
    """|B_i - A_i|^2, the x-part of g (paper Eq. 2), shape (..., 3)."""
    _, L = legs_lists(geom, x, kind)
    return jnp.stack([L[i][0] ** 2 + L[i][1] ** 2 + L[i][2] ** 2 for i in range(3)], axis=-1)


def q_kernel(geom, x, kind):
    """Leg lengths q (..., 3), m, of poses x (..., 3) (JAX-traceable; Eq. 2)."""
    return jnp.sqrt(_h_kernel(geom, x, kind))


def unit_tangent(x, j):
    """The unit vector along coordinate j, shaped like x (a JAX tangent for jvp)."""
    return jnp.zeros_like(x).at[..., j].set(1.0)


def A_kernel(geom, x, kind):
    """A = dh/dx by forward mode, one column per coordinate, shape (..., 3, 3)."""
    cols = [
        jax.jvp(lambda y: _h_kernel(geom, y, kind), (x,), (unit_tangent(x, j),))[1]
        for j in range(3)
    ]
    return jnp.stack(cols, axis=-1)


def det3(M):
    """Determinant of 3x3 matrices (..., 3, 3) (:func:`rrps.core.mechanics.det3`, by cofactors:
    fused, Taylor-mode friendly)."""
    return core.det3([[M[..., i, j] for j in range(3)] for i in range(3)])


def _detA_kernel(geom, x, kind):
    # The barrier keeps XLA from fusing det3 into A's computation, which would recompute
    # every entry of A once per use (10x slower on the CPU).
    return det3(jax.lax.optimization_barrier(A_kernel(geom, x, kind)))


def _ddetA_kernel(geom, x, e, kind):
    return jax.jvp(lambda y: _detA_kernel(geom, y, kind), (x,), (e,))[1]


def _qd_kernel(geom, x, xd, kind):
    return jax.jvp(lambda y: q_kernel(geom, y, kind), (x,), (xd,))[1]


def _qdd_kernel(geom, x, xd, xdd, kind):
    def qd_of(y):
        return _qd_kernel(geom, y, xd, kind)

    curv = jax.jvp(qd_of, (x,), (xd,))[1]
    return curv + _qd_kernel(geom, x, xdd, kind)


def _twist_kernel(geom, x, kind):
    """6x6 chart-free Jacobian. Rows 0-2: q-dot_i = [ (r_i x u_i)^T  u_i^T ] (omega; v);
    rows 3-5: d/dt((B_i - A_i) . t_i) = [ (r_i x t_i)^T  t_i^T ] (omega; v) = 0."""
    r, L = legs_lists(geom, x, kind)
    t = geom.axes
    shape = jnp.shape(x)[:-1]
    rows = []
    for i in range(3):
        n = jnp.sqrt(L[i][0] ** 2 + L[i][1] ** 2 + L[i][2] ** 2)
        u = [L[i][k] / n for k in range(3)]
        rows.append(list(core.cross(r[i], u)) + u)
    for i in range(3):
        ti = [t[i, k] for k in range(3)]
        rows.append(list(core.cross(r[i], ti)) + ti)
    return jnp.stack(
        [jnp.stack([jnp.broadcast_to(v, shape) for v in row], axis=-1) for row in rows], axis=-2
    )


def _chart_kernel(geom, x, kind):
    """6x3 map x-dot -> twist (omega; v): [omega]_x = R-dot R^T, v = p-dot."""
    R, _ = _pose_kernel(geom, x, kind)
    cols = []
    for j in range(3):
        dR, dp = jax.jvp(lambda y: _pose_kernel(geom, y, kind), (x,), (unit_tangent(x, j),))[1]
        W = jnp.einsum("...ij,...kj->...ik", dR, R)
        om = jnp.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
        cols.append(jnp.concatenate([om, dp], axis=-1))
    return jnp.stack(cols, axis=-1)


_KERNELS: dict[str, Callable] = {
    "pose": _pose_kernel,
    "legs": _legs_kernel,
    "h": _h_kernel,
    "q": q_kernel,
    "A": A_kernel,
    "detA": _detA_kernel,
    "ddetA": _ddetA_kernel,
    "qd": _qd_kernel,
    "qdd": _qdd_kernel,
    "twist": _twist_kernel,
    "chart": _chart_kernel,
}


@cache
def _jitted(name: str, kind: str) -> Callable:
    fn = _KERNELS[name]

    def many(geom, *xs):
        return fn(geom, *xs, kind)

    many.__name__ = many.__qualname__ = f"{name}_{kind}"  # named in JAX's compile log
    return jit(many, key=f"kinematics.{name}.{kind}")


def geom_arrays(mech: Mechanism):
    """The mechanism's geometry (:meth:`rrps.rrps3.model.Mechanism.geometry`) as float arrays,
    the first argument of every JAX kernel."""
    g = mech.geometry()
    return type(g)(*(np.asarray(v, float) for v in g))


def as_batch(*arrays, dtype=float):
    """(leading shape, [each array as (N, 3)]) of arrays of shape (..., 3), all alike;
    InputError otherwise."""
    arrs = [np.asarray(a, dtype=dtype) for a in arrays]
    shape = arrs[0].shape
    for a in arrs:
        if a.shape[-1:] != (3,) or a.shape != shape:
            raise InputError(f"x has shape {a.shape}: expected (3,) or (N, 3)")
    lead = shape[:-1]
    return lead, [a.reshape(-1, 3) for a in arrs]


#: largest batch a kernel is compiled for; longer inputs run in chunks of this size
CHUNK = 16384


def bucket(n: int) -> int:
    """Batch size a kernel is compiled for: the next power of four (at least 64, at most
    CHUNK). Each distinct shape costs XLA a compilation; a few sizes keep that bounded and
    let the persistent cache serve every later run."""
    b = 64
    while b < n and b < CHUNK:
        b *= 4
    return b


def batched(fn, arrays, *args):
    """fn(*args, *arrays) on row-batches of the (m, ...) ``arrays``: padded to a bucket
    size, in chunks of CHUNK rows; outputs (a tree of arrays with leading m) concatenated
    and cut back to m rows."""
    m = len(arrays[0])
    if m == 0:  # the outputs' shapes, with no rows
        res = fn(*args, *[np.zeros((1,) + np.shape(a)[1:], np.asarray(a).dtype) for a in arrays])
        return jax.tree_util.tree_map(lambda o: np.asarray(o)[:0], res)
    outs = []
    for lo in range(0, m, CHUNK):
        part = [a[lo : lo + CHUNK] for a in arrays]
        n = len(part[0])
        nb = bucket(n)
        res = fn(*args, *[pad_rows(a, nb) for a in part])
        outs.append(jax.tree_util.tree_map(lambda o, n=n: np.asarray(o)[:n], res))
    if len(outs) == 1:
        return outs[0]
    return jax.tree_util.tree_map(lambda *o: np.concatenate(o, axis=0), *outs)


#: where q, A, det A, the pose, J, E and the legs come from: ``compiled``, the compiled
#: kernel (rrps.rrps3._fast, for any number of samples, real or complex: no JAX trace per
#: process or XLA compile per batch size, which a cold start pays), or ``jax``, the JAX
#: kernels above (the reference it is tested against). The twist Jacobian J, the chart's E
#: and the leg vectors follow from the compiled pose (E by a complex step through the
#: kernel, exact to rounding), so a pose needs no JAX kernel at all; every other
#: kinematic quantity comes from the JAX ones
BACKENDS = ("compiled", "jax")
_COMPILED = ("q", "detA", "A", "pose", "twist", "chart", "legs")
#: the complex step of :func:`_compiled`'s E (no subtraction: exact to rounding)
_CHART_STEP = 1e-30


@lru_cache(maxsize=64)
def kernel_geometry(mech: Mechanism) -> tuple:
    """The compiled kernel's constant inputs for ``mech``, packed once
    (:func:`rrps.rrps3._fast.constants`), with unit inertias: q, A, det A and the pose do not
    depend on them (:func:`rrps.rrps3.dynamics.kernel_inputs` puts in the mechanism's own).

    @@mech

    Returns
    -------
    tuple
    """
    from rrps.rrps3._fast import constants

    return constants(
        mech.geometry(), mech.chart_frame, mech.config.chart_kind is ChartKind.TILT, None
    )


def _compiled(mech: Mechanism, name: str, x: np.ndarray):
    """q, A, det A, the pose (R, p), the twist Jacobian J, the chart's E or the leg vectors
    at x (N, 3) from the compiled kernel (a standing pose: x-dot = 0)."""
    from rrps.rrps3._fast import run

    if name == "chart":
        return _compiled_chart(mech, x)
    z = np.zeros_like(x)
    _, _, delta, q, _, _, A, R, p = run(kernel_geometry(mech), x, z, z, "pose")
    if name in ("twist", "legs"):
        return _from_pose(mech, name, R, p)
    out = {"q": q, "detA": delta, "A": A, "pose": (R, p)}[name]
    return tuple(map(np.ascontiguousarray, out)) if name == "pose" else np.ascontiguousarray(out)


def _from_pose(mech: Mechanism, name: str, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The leg vectors L_i = B_i - A_i (N, 3, 3), or the twist Jacobian J (N, 6, 6) (see
    :func:`twist_jacobian`; the JAX kernel's formula), from the poses (R, p)."""
    r = np.einsum("nkl,il->nik", R, mech.platform_points)  # r_i = R b_i
    L = p[:, None, :] + r - mech.base_points
    if name == "legs":
        return L
    u = L / np.sqrt(np.sum(L * L, axis=-1))[..., None]  # holomorphic: no abs
    t = np.broadcast_to(mech.t_axes, L.shape)
    top = np.concatenate([np.cross(r, u), u], axis=-1)
    bottom = np.concatenate([np.cross(r, t), t], axis=-1)
    return np.concatenate([top, bottom], axis=-2)


def _compiled_chart(mech: Mechanism, x: np.ndarray) -> np.ndarray:
    """E (N, 6, 3): column j the twist (omega; v) of x-dot = e_j, from a complex step of
    the compiled pose: dR = Im R(x + i h e_j) / h, [omega]_x = dR R^T, v = dp."""
    from rrps.rrps3._fast import run

    x = np.asarray(x, float)
    R, _ = _compiled(mech, "pose", x)
    cols = []
    for j in range(3):
        xc = x.astype(complex)
        xc[:, j] += 1j * _CHART_STEP
        z = np.zeros_like(xc)
        out = run(kernel_geometry(mech), xc, z, z, "pose")
        dR, dp = out[7].imag / _CHART_STEP, out[8].imag / _CHART_STEP
        W = np.einsum("nij,nkj->nik", dR, R)
        cols.append(np.concatenate([np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], -1), dp], -1))
    return np.stack(cols, axis=-1)


def _call(mech: Mechanism, name: str, *xs, dtype=float, backend: str = "jax"):
    if backend not in BACKENDS:
        raise InputError(f"backend = {backend!r} is out of range: one of {', '.join(BACKENDS)}")
    lead, flat = as_batch(*xs, dtype=dtype)
    if backend == "compiled" and name in _COMPILED:
        out = _compiled(mech, name, flat[0])
    else:
        out = batched(_jitted(name, mech.config.kernel), flat, geom_arrays(mech))
    if isinstance(out, tuple):
        return tuple(o.reshape(lead + o.shape[1:]) for o in out)
    return out.reshape(lead + out.shape[1:])


# --------------------------------------------------------------------------- public API
@dataclass(frozen=True)
class Pose:
    """Platform pose. R (3, 3) platform -> base rotation; p (3,) platform centre P, m;
    B (3, 3) spherical-joint centres B_i = p + R b_i in the base frame, rows per leg, m."""

    R: np.ndarray
    p: np.ndarray
    B: np.ndarray


@shared
def pose(mech: Mechanism, x, backend: str = "compiled") -> Pose:
    """Platform pose from x (spec "Output coordinates"; paper Eqs. 22, 27, 32).

    @@mech,x
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    Pose
        R (..., 3, 3), p (..., 3), m, and the platform joints B (..., 3, 3), m.

    Notes
    -----
    Configs I/II: R = F Rz(phi) Rx(theta) Rz(psi) F^T, p from the leg-plane constraints
    t_i . p = t_i . (A_i - R b_i). Config III: R the tilt by theta about
    (cos phi, sin phi, 0) and p = (-(b/2)(cos theta - 1) cos 2 phi,
    (b/2)(cos theta - 1) sin 2 phi, z).
    """
    R, p = _call(mech, "pose", x, backend=backend)
    B = p[..., None, :] + np.einsum("...jk,ik->...ij", R, mech.platform_points)
    return Pose(R, p, B)


@shared
def inverse_kinematics(mech: Mechanism, x, backend: str = "compiled") -> np.ndarray:
    """Leg lengths q_i = |p + R b_i - A_i| (paper Eq. 2).

    @@mech,x
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    ndarray, shape (..., 3)
        q, m.
    """
    return _call(mech, "q", x, backend=backend)


def in_stroke(mech: Mechanism, q) -> np.ndarray:
    """Which leg lengths lie in the stroke [q_min, q_max] (NaN, no solution: False).

    Parameters
    ----------
    mech : Mechanism
    q : array_like, shape (..., 3)
        m.

    Returns
    -------
    ndarray of bool, shape (..., 3)
    """
    q, p = np.asarray(q), mech.params
    return (q >= p.q_min) & (q <= p.q_max)


@shared
def check_stroke(mech: Mechanism, x, what: str = "x is unreachable") -> np.ndarray:
    """The leg lengths of poses x, refusing any leg outside the stroke [q_min, q_max].

    @@mech,x
    what : str
        Opens the error message; for a batch of poses ``{row}`` in it is filled with the
        first bad pose's 1-based index.

    Returns
    -------
    ndarray, shape (..., 3)
        q, m.

    Raises
    ------
    rrps.errors.Unreachable
        Naming the first leg outside the stroke, its length and the stroke.
    """
    from rrps.errors import Unreachable

    q = inverse_kinematics(mech, x)
    p = mech.params
    bad = np.argwhere(~in_stroke(mech, q))
    if len(bad):
        *row, i = (int(v) for v in bad[0])
        where = what.format(row=row[0] + 1) if row else what
        raise Unreachable(where, i + 1, float(q[tuple(bad[0])]), p.q_min, p.q_max)
    return q


@shared
def closure(mech: Mechanism, x, q) -> np.ndarray:
    """The closure equations g_i(x, q) = |p(x) + R(x) b_i - A_i|^2 - q_i^2 (paper Eqs. 1-2).

    @@mech,x
    q : array_like, shape (..., 3)
        Leg lengths, m.

    Returns
    -------
    ndarray, shape (..., 3)
        g, m^2 (zero where x and q belong together).
    """
    return _call(mech, "h", x) - np.asarray(q, dtype=float) ** 2


@shared
def leg_plane_residual(mech: Mechanism, x) -> np.ndarray:
    """(B_i - A_i) . t_i for each leg: zero on a valid pose.

    @@mech,x

    Returns
    -------
    ndarray, shape (..., 3)
        The residual, m.
    """
    legs = _call(mech, "legs", x, backend="compiled")
    return np.einsum("...ij,ij->...i", legs, mech.t_axes)


@shared
def jacobian_A(mech: Mechanism, x, backend: str = "compiled") -> np.ndarray:
    """Direct Jacobian A = dg/dx (paper Eq. 7), p's dependence on x included.

    @@mech,x
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        A, one row per leg; m^2/rad (m for the z column of Config III).
    """
    return _call(mech, "A", x, backend=backend)


def jacobian_B(q) -> np.ndarray:
    """Inverse Jacobian B = dg/dq = -2 diag(q) (paper Eq. 7).

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Leg lengths, m.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        B, m.
    """
    q = np.asarray(q, dtype=float)
    return -2.0 * q[..., :, None] * np.eye(3)


@shared
def det_A(mech: Mechanism, x, backend: str = "compiled") -> np.ndarray:
    """det A (paper Eq. 8): zero at Type-2 (and chart) singularities.

    @@mech,x
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    ndarray, shape (...)
        det A, m^6/rad^3 (m^5/rad^2 in Config III, whose z column is in m).
    """
    return _call(mech, "detA", x, backend=backend)


@shared
def det_A_derivative(mech: Mechanism, x, e) -> np.ndarray:
    """Directional derivative d/ds det A(x + s e) at s = 0 (JAX forward mode).

    @@mech,x
    e : array_like, shape (..., 3)
        The direction.

    Returns
    -------
    ndarray, shape (...)
    """
    return _call(mech, "ddetA", x, e)


@shared
def det_A_complex(mech: Mechanism, x, backend: str = "compiled") -> np.ndarray:
    """det A at complex x: det A is an entire function of x (sines and cosines), so
    this is its analytic continuation, used for Taylor coefficients by Cauchy's formula.

    @@mech
    x : array_like of complex, shape (..., 3)
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    ndarray of complex, shape (...)
    """
    return _call(mech, "detA", x, dtype=complex, backend=backend)


@shared
def q_velocity(mech: Mechanism, x, xd) -> np.ndarray:
    """Leg rates q-dot = -B^-1 A x-dot (paper Eq. 7).

    @@mech,x
    xd : array_like, shape (..., 3)
        x-dot, rad/s (m/s for z).

    Returns
    -------
    ndarray, shape (..., 3)
        q-dot, m/s.
    """
    return _call(mech, "qd", x, xd)


@shared
def q_acceleration(mech: Mechanism, x, xd, xdd) -> np.ndarray:
    """Leg accelerations q-ddot = d/dt q-dot along x(t).

    @@mech,x
    xd, xdd : array_like, shape (..., 3)
        x-dot and x-ddot, rad/s and rad/s^2 (m/s, m/s^2 for z).

    Returns
    -------
    ndarray, shape (..., 3)
        q-ddot, m/s^2.
    """
    return _call(mech, "qdd", x, xd, xdd)


@shared
def twist_jacobian(mech: Mechanism, x, backend: str = "compiled") -> np.ndarray:
    """Chart-free Jacobian J acting on the platform twist (omega; v_P).

    @@mech
    x : array_like, shape (..., 3)
        Output coordinates: (phi, theta, psi) rad in Configurations I and II,
        (phi, theta, z) rad, rad, m in III. Complex x gives the holomorphic extension
        (for complex-step derivatives).
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    ndarray, shape (..., 6, 6)
        J: rows 0-2 give q-dot_i = u_i . (v + omega x r_i), r_i = R b_i; rows 3-5 are
        the time derivatives of the leg-plane constraints (B_i - A_i) . t_i = 0.

    Notes
    -----
    rank J < 6 is a physical Type-2 (actuation or constraint) singularity whatever chart
    x uses.
    """
    return _call(mech, "twist", x, dtype=complex if np.iscomplexobj(x) else float, backend=backend)


@shared
def chart_jacobian(mech: Mechanism, x, backend: str = "compiled") -> np.ndarray:
    """The chart's Jacobian E: twist (omega; v_P) = E x-dot.

    @@mech,x
    backend : {'compiled', 'jax'}
        :data:`BACKENDS` (the two agree to rounding; tested).

    Returns
    -------
    ndarray, shape (..., 6, 3)
        E; A = 2 diag(q) J[:3] E on valid poses.
    """
    return _call(mech, "chart", x, backend=backend)


# --------------------------------------------------------------------------- charts
def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@shared
def x_from_pose(
    mech: Mechanism, R: np.ndarray, p: np.ndarray, near=None, tol: float | None = 1e-7
) -> np.ndarray | None:
    """Chart coordinates x of a pose (R, p), or None where the chart cannot represent it.

    @@mech
    R : ndarray, shape (3, 3)
        Platform rotation.
    p : ndarray, shape (3,)
        Platform centre, m.
    near : array_like, shape (3,), optional
        Of the equivalent representations, the one closest to this x is returned.
    tol : float or None
        The largest mismatch (R entries, p in m) between the pose and the pose of the
        returned x; None skips the check (a measured pose, whose p the chart does not
        hold exactly).

    Returns
    -------
    ndarray, shape (3,), or None
        x (rad; m for z); None for a pose the chart cannot hold.

    Notes
    -----
    ZXZ (Configs I, II): theta in [0, pi]; at theta = 0 the split of phi + psi is
    arbitrary and psi = 0 is taken. Tilt (Config III): theta in [0, pi], None for the
    half-turn assembly modes that are not tilts (rotation axis not horizontal).
    """
    R = np.asarray(R, dtype=float)
    if mech.config.chart_kind is ChartKind.TILT:
        Rp = R
    else:
        F = mech.chart_frame
        Rp = F.T @ R @ F
    c = float(np.clip(Rp[2, 2], -1.0, 1.0))
    theta = float(np.arccos(c))
    s = np.sin(theta)
    if s > 1e-9:
        phi = float(np.arctan2(Rp[0, 2], -Rp[1, 2]))
        third = float(np.arctan2(Rp[2, 0], Rp[2, 1]))
    else:
        phi = (
            float(np.arctan2(Rp[1, 0], Rp[0, 0]))
            if c > 0
            else float(np.arctan2(-Rp[1, 0], -Rp[0, 0]))
        )
        third = 0.0
    if mech.config.chart_kind is ChartKind.TILT:
        x = np.array([phi, theta, float(p[2])])
        cands = [x, np.array([_wrap(phi + np.pi), -theta, x[2]])]
    else:
        x = np.array([phi, theta, third])
        cands = [x, np.array([_wrap(phi + np.pi), -theta, _wrap(third + np.pi)])]
    if near is not None:
        near = np.asarray(near, dtype=float)

        def dist(c):
            d = c - near
            d[:2] = _wrap(d[:2])
            if mech.config.chart_kind is ChartKind.ZXZ:
                d[2] = _wrap(d[2])
            return float(np.linalg.norm(d))

        best = min(cands, key=dist)
        # carry the angle branch of `near` (no jumps of 2 pi)
        x = best.copy()
        for k in range(3 if mech.config.chart_kind is ChartKind.ZXZ else 2):
            x[k] = near[k] + _wrap(best[k] - near[k])
    if tol is None:
        return x
    P = pose(mech, x)
    if np.max(np.abs(P.R - R)) > tol or np.max(np.abs(P.p - p)) > tol:
        return None
    return x


# --------------------------------------------------------------------------- forward kinematics
@dataclass(frozen=True)
class AssemblyMode:
    """One real solution of the forward kinematics.

    R, p, B as in :class:`Pose`; x the chart coordinates or None where the chart cannot
    represent the pose (Config III's half-turn modes); residual the largest closure and
    leg-plane residual, m^2 and m.
    """

    R: np.ndarray
    p: np.ndarray
    B: np.ndarray
    x: np.ndarray | None
    residual: float


_V = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, -1.0], [0.0, 2.0, 0.0]])  # (1, c, s) -> powers of x
_OFFSET = 0.4123  # rad: rotates each leg's circle chart away from half-angle infinity


def _circle_bases(mech: Mechanism):
    t = mech.t_axes
    s = mech.s_axes
    w1 = s - np.sum(s * t, axis=1, keepdims=True) * t
    w1 /= np.linalg.norm(w1, axis=1, keepdims=True)
    w2 = np.cross(t, w1)
    c, sn = np.cos(_OFFSET), np.sin(_OFFSET)
    return c * w1 + sn * w2, -sn * w1 + c * w2


def _pair_matrix(mech, q, w1, w2, i, j):
    """M with |B_i - B_j|^2 - 3 b^2 = [1, c_i, s_i] M [1, c_j, s_j]^T."""
    A = mech.base_points
    d = A[i] - A[j]
    b = mech.params.b
    M = np.zeros((3, 3))
    M[0, 0] = d @ d + q[i] ** 2 + q[j] ** 2 - 3 * b * b
    M[1, 0] = 2 * q[i] * d @ w1[i]
    M[2, 0] = 2 * q[i] * d @ w2[i]
    M[0, 1] = -2 * q[j] * d @ w1[j]
    M[0, 2] = -2 * q[j] * d @ w2[j]
    Ui = (w1[i], w2[i])
    Uj = (w1[j], w2[j])
    for m in range(2):
        for n in range(2):
            M[1 + m, 1 + n] = -2 * q[i] * q[j] * Ui[m] @ Uj[n]
    return M


def _points(mech, q, w1, w2, rho):
    rho = np.asarray(rho)
    return mech.base_points + q[:, None] * (np.cos(rho)[:, None] * w1 + np.sin(rho)[:, None] * w2)


def _distance_residual(mech, q, w1, w2, rho):
    B = _points(mech, q, w1, w2, rho)
    L2 = 3 * mech.params.b**2
    pairs = ((0, 1), (0, 2), (1, 2))
    F = np.array([(B[i] - B[j]) @ (B[i] - B[j]) - L2 for i, j in pairs])
    dB = q[:, None] * (-np.sin(rho)[:, None] * w1 + np.cos(rho)[:, None] * w2)
    J = np.zeros((3, 3))
    for r, (i, j) in enumerate(pairs):
        J[r, i] = 2 * (B[i] - B[j]) @ dB[i]
        J[r, j] = -2 * (B[i] - B[j]) @ dB[j]
    return F, J


def _newton(mech, q, w1, w2, rho, iters=60):
    rho = np.array(rho, dtype=float)
    for _ in range(iters):
        F, J = _distance_residual(mech, q, w1, w2, rho)
        try:
            step = np.linalg.lstsq(J, -F, rcond=None)[0]
        except np.linalg.LinAlgError:
            break
        rho += step
        if np.max(np.abs(step)) < 1e-15:
            break
    F, _ = _distance_residual(mech, q, w1, w2, rho)
    return rho, float(np.max(np.abs(F)))


def _quad_roots(coeffs_asc):
    c = np.trim_zeros(np.asarray(coeffs_asc, dtype=complex)[::-1], "f")
    if len(c) <= 1:
        return np.array([])
    return np.roots(c)


def _eliminant(C12, C13, C23, z):
    """D(z) = Res_x3( Res_x2(P12(z, .), P23(., x3)), P13(z, .) ) at complex z."""
    zp = z ** np.arange(3)
    a = zp @ C12  # a_l: coefficient of x2^l in P12(z, x2)
    bq = C23  # b_k(x3) = sum_l C23[k, l] x3^l: coefficient of x2^k
    a0, a1, a2 = a
    b0, b1, b2 = bq[0], bq[1], bq[2]
    P = np.polynomial.polynomial
    t1 = a2 * b0 - a0 * b2
    t2 = a2 * b1 - a1 * b2
    t3 = a1 * b0 - a0 * b1
    r4: np.ndarray = P.polysub(P.polymul(t1, t1), P.polymul(t2, t3))  # ascending, degree 4
    Rx3 = np.concatenate([r4, np.zeros(5 - len(r4))])
    c = zp @ C13
    # Sylvester matrix of R (deg 4) and c (deg 2), descending coefficients.
    r = Rx3[::-1]
    cc = c[::-1]
    S = np.zeros((6, 6), dtype=complex)
    for k in range(2):
        S[k, k : k + 5] = r
    for k in range(4):
        S[2 + k, k : k + 3] = cc
    return np.linalg.det(S)


@shared
def forward_kinematics(mech: Mechanism, q, near=None) -> list[AssemblyMode]:
    """Every real assembly mode for given leg lengths.

    @@mech
    q : array_like, shape (3,)
        Leg lengths, m, each > 0.
    near : array_like, shape (3,), optional
        Selects the chart representation of each mode's x (:func:`x_from_pose`) and
        orders the modes by their distance from it.

    Returns
    -------
    list of AssemblyMode
        Ordered by distance from ``near`` if given, else by p_z, descending.

    Raises
    ------
    InputError
        q not three finite lengths > 0.

    Notes
    -----
    Each B_i lies on the circle of radius q_i about A_i in the plane normal to t_i. With
    the half-angle substitution the three distance conditions |B_i - B_j| = sqrt(3) b are
    biquadratic; two nested resultants give one polynomial of degree 16 in the first
    leg's half-angle (evaluated at 64 roots of unity and interpolated by FFT). Its roots
    are back-substituted and polished by Newton on the full system; solutions are kept
    when the distance residual is below 1e-12 b^2 and deduplicated.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (3,) or not np.all(np.isfinite(q)) or np.any(q <= 0):
        raise InputError(f"q = {q.tolist()} is out of range: three leg lengths > 0 m")
    w1, w2 = _circle_bases(mech)
    modes: list[AssemblyMode] = []
    for rho in _fk_solutions(mech, q, w1, w2):
        m = _assembly_mode(mech, q, w1, w2, rho, near)
        if not any(np.max(np.abs(m.B - o.B)) < 1e-8 for o in modes):
            modes.append(m)
    if near is not None:
        nearP = pose(mech, np.asarray(near, dtype=float))
        modes.sort(key=lambda m: float(np.max(np.abs(m.B - nearP.B))))
    else:
        modes.sort(key=lambda m: -m.p[2])
    return modes


def _fk_solutions(mech: Mechanism, q, w1, w2) -> list[np.ndarray]:
    """The circle angles rho (3,) of every real solution of the distance conditions for
    leg lengths q: roots of the degree-16 eliminant, back-substituted and Newton-polished
    (see :func:`forward_kinematics`), possibly repeated."""
    C = {}
    for i, j in ((0, 1), (0, 2), (1, 2)):
        C[(i, j)] = _V.T @ _pair_matrix(mech, q, w1, w2, i, j) @ _V
    N = 64
    zs = np.exp(2j * np.pi * np.arange(N) / N)
    vals = np.array([_eliminant(C[(0, 1)], C[(0, 2)], C[(1, 2)], z) for z in zs])
    coeffs = np.fft.fft(vals) / N  # ascending powers
    coeffs = coeffs[:17]
    scale = np.max(np.abs(coeffs)) if np.max(np.abs(coeffs)) > 0 else 1.0
    coeffs = np.where(np.abs(coeffs) < 1e-14 * scale, 0.0, coeffs)
    roots1 = _quad_roots(coeffs)
    tol = 1e-12 * mech.params.b**2
    found: list[np.ndarray] = []
    for z1 in roots1:
        x1 = z1.real
        if abs(z1.imag) > 0.2 * (1 + abs(x1)):
            continue
        zp = x1 ** np.arange(3)
        x2s = _quad_roots(zp @ C[(0, 1)])
        x3s = _quad_roots(zp @ C[(0, 2)])
        for x2 in x2s:
            for x3 in x3s:
                rho0 = 2 * np.arctan(np.array([x1, x2.real, x3.real]))
                rho, res = _newton(mech, q, w1, w2, rho0)
                if res < tol:
                    found.append(rho)
    # Seeds from the previous solutions' neighbourhood are not needed: D has every root.
    return found


def _assembly_mode(mech: Mechanism, q, w1, w2, rho, near) -> AssemblyMode:
    """The :class:`AssemblyMode` of circle angles rho: B, the platform pose (R made
    orthonormal by the SVD), its chart x and the residual of the conditions, m."""
    B = _points(mech, q, w1, w2, rho)
    p = B.mean(axis=0)
    b = mech.params.b
    c1 = (B[0] - p) / b
    c2 = (B[1] - B[2]) / (np.sqrt(3) * b)
    R = np.stack([c1, c2, np.cross(c1, c2)], axis=1)
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    x = x_from_pose(mech, R, p, near=near)
    res_plane = float(np.max(np.abs(np.sum((B - mech.base_points) * mech.t_axes, axis=1))))
    res_len = float(np.max(np.abs(np.linalg.norm(B - mech.base_points, axis=1) - q)))
    return AssemblyMode(R, p, B, x, max(res_plane, res_len))


@shared
def scaled_twist_jacobian(mech: Mechanism, x) -> np.ndarray:
    """The chart-free twist Jacobian J with omega scaled by b: dimensionless columns.

    @@mech
    x : array_like, shape (..., 3)
        Output coordinates (rad; m for Config III's z); complex x gives the holomorphic
        extension.

    Returns
    -------
    ndarray, shape (..., 6, 6)
        :func:`twist_jacobian` with its omega columns divided by b.
    """
    J = twist_jacobian(mech, x).copy()
    J[..., :3] /= mech.params.b  # omega scaled by the platform radius: dimensionless columns
    return J
