"""The one definition of the small pieces of rigid-body mechanics rrps uses everywhere.

Every function here is pure arithmetic on *components*: a vector is any sequence of three
components and a matrix any sequence of three rows, and a component is a float, a NumPy
array or a JAX tracer. So the same source serves three back ends:

* the JAX kernels (:mod:`rrps.rrps3.dynamics`, :mod:`rrps.rrps3.kinematics`) trace it with
  components that are arrays over the samples (XLA fuses the whole expression into one loop);
* the compiled kernel (:mod:`rrps.rrps3._fast`) calls the numba-compiled copies (``*_nb``,
  inlined) on float or complex scalars and 1-D/2-D scratch arrays;
* the MuJoCo state mapping (:func:`rrps.rrps3.mjcf.tree_state`) calls it on NumPy arrays.

The order of the floating-point operations is the same in every back end, so on real
inputs they agree to the last bit where their inputs do (complex division, used at complex
times, is rounded by each back end's own algorithm: the last bit may differ). Square roots
are taken by the caller (each back end has its own ``sqrt``); everything else is + - * /.

numba caches the compiled kernel beside :mod:`rrps.rrps3._fast` and checks only that file's
time stamp: after editing this module, touch ``_fast.py`` (or delete its ``__pycache__``)
so that the kernel is compiled again; the tests comparing the compiled kernel with the JAX
paths catch a stale one.

Notation (``docs/conventions.md``, "Bodies"): L_i = B_i - A_i is leg i's vector,
q_i = |L_i| its length, u_i = L_i / q_i its direction; omega_i and alpha_i are the angular
velocity and acceleration the leg's two bodies share (omega_i normal to u_i).
"""

from __future__ import annotations

import types
from typing import NamedTuple

from numba import njit

__all__ = [
    "adjugate_T_dot",
    "cofactor",
    "cross",
    "det3",
    "dot",
    "euler_torque",
    "leg_motion",
    "leg_work",
    "LegMotion",
    "vee_RtM",
    "work",
]


def dot(a, b):
    """a . b of two 3-vectors (sum in the order 0, 1, 2)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    """a x b of two 3-vectors, as a tuple of components."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def det3(M):
    """det M of a 3x3 matrix (rows M[0], M[1], M[2]) by cofactors along the first row."""
    return (
        M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1])
        - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0])
        + M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])
    )


def cofactor(M, i, j):
    """Cofactor C_ij of a 3x3 matrix, so that adj(M)^T = C and M^{-T} = C / det M
    (paper Eq. 16's sigma = adj(A)^T W_a)."""
    i1, i2, j1, j2 = (i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3
    return M[i1][j1] * M[i2][j2] - M[i1][j2] * M[i2][j1]


def adjugate_T_dot(M, v):
    """adj(M)^T v, the cofactor matrix times v, a 3-tuple (paper Eq. 16: sigma =
    adj(A)^T W_a, so that lambda = sigma / det A without dividing by zero)."""

    def row(i):
        return cofactor(M, i, 0) * v[0] + cofactor(M, i, 1) * v[1] + cofactor(M, i, 2) * v[2]

    return (row(0), row(1), row(2))


def vee_RtM(R, M):
    """vee of the skew part of R^T M, a 3-tuple.

    With M = R-dot this is the body-frame angular velocity of R; with M = R-ddot the
    body-frame angular acceleration (R^T R-ddot's skew part, since R^T R-dot is skew);
    with M = dR/dx_j the body-frame angular velocity for x-dot = e_j.
    """

    def e(i, j):
        return R[0][i] * M[0][j] + R[1][i] * M[1][j] + R[2][i] * M[2][j]

    return (0.5 * (e(2, 1) - e(1, 2)), 0.5 * (e(0, 2) - e(2, 0)), 0.5 * (e(1, 0) - e(0, 1)))


def euler_torque(I, w, a):
    """Euler's equations: I alpha + omega x (I omega) for principal inertias I, body-frame
    omega = w and alpha = a (3-tuples; kg m^2, rad/s, rad/s^2 -> N m)."""
    Iw = (I[0] * w[0], I[1] * w[1], I[2] * w[2])
    return (
        I[0] * a[0] + w[1] * Iw[2] - w[2] * Iw[1],
        I[1] * a[1] + w[2] * Iw[0] - w[0] * Iw[2],
        I[2] * a[2] + w[0] * Iw[1] - w[1] * Iw[0],
    )


def work(v, w, force, torque):
    """Virtual work v . force + w . torque of a rigid body's d'Alembert force and torque for
    the virtual velocity v and angular velocity w (summed in this order)."""
    return (
        v[0] * force[0]
        + v[1] * force[1]
        + v[2] * force[2]
        + w[0] * torque[0]
        + w[1] * torque[1]
        + w[2] * torque[2]
    )


class LegMotion(NamedTuple):
    """One leg's motion from L_i and its time derivatives (:func:`leg_motion`).

    q2 = q^2 (m^2); q-dot, q-ddot (m/s, m/s^2); u, u-dot, u-ddot (3-tuples); omega
    (rad/s) and alpha (rad/s^2), the angular velocity and acceleration of the leg's
    bodies; a1, a2 (m/s^2), the accelerations of the lower and upper bodies' centres,
    gravity not included.
    """

    q2: object
    qd: object
    qdd: object
    u: tuple
    ud: tuple
    udd: tuple
    omega: tuple
    alpha: tuple
    a1: tuple
    a2: tuple


def _scaled(v, s):
    """v / s, componentwise."""
    return (v[0] / s, v[1] / s, v[2] / s)


def leg_motion(L, Ld, Ldd, q, e1, e2):
    """A leg's rates and its bodies' accelerations from L_i(t) (spec "Bodies"; the leg part
    of paper Eq. 13).

    Parameters
    ----------
    L, Ld, Ldd : sequence of 3 components
        L_i, its first and second time derivatives (m, m/s, m/s^2).
    q : component
        |L_i| (m), taken by the caller with its back end's sqrt.
    e1, e2 : float
        The lower body's centre at e1 from A_i along u_i; the upper body's at e2 from B_i
        back along u_i (m).

    Returns
    -------
    LegMotion
    """
    q2 = dot(L, L)
    u = _scaled(L, q)
    qd = dot(u, Ld)
    qdd = (dot(Ld, Ld) - qd * qd + L[0] * Ldd[0] + L[1] * Ldd[1] + L[2] * Ldd[2]) / q
    ud = _scaled((Ld[0] - qd * u[0], Ld[1] - qd * u[1], Ld[2] - qd * u[2]), q)
    udd = _scaled(
        (
            Ldd[0] - qdd * u[0] - 2 * qd * ud[0],
            Ldd[1] - qdd * u[1] - 2 * qd * ud[1],
            Ldd[2] - qdd * u[2] - 2 * qd * ud[2],
        ),
        q,
    )
    w = _scaled(cross(L, Ld), q2)
    c = cross(L, Ldd)
    r = 2 * (qd / q)
    alpha = (c[0] / q2 - r * w[0], c[1] / q2 - r * w[1], c[2] / q2 - r * w[2])
    a1 = (e1 * udd[0], e1 * udd[1], e1 * udd[2])
    h = q - e2
    a2 = (
        qdd * u[0] + 2 * qd * ud[0] + h * udd[0],
        qdd * u[1] + 2 * qd * ud[1] + h * udd[1],
        qdd * u[2] + 2 * qd * ud[2] + h * udd[2],
    )
    return LegMotion(q2, qd, qdd, u, ud, udd, w, alpha, a1, a2)


def leg_work(L, Lv, q, q2, u, a1g, a2g, alpha, m1, m2, e1, e2, Ie):
    """The virtual work of a leg's d'Alembert forces for a virtual L_i-dot = Lv (the leg's
    share of one column of paper Eq. 10's W_a, with Lv = dL_i/dx_j).

    Parameters
    ----------
    L, Lv : sequence of 3 components
        L_i (m) and the virtual L_i-dot.
    q, q2 : component
        |L_i| (m) and |L_i|^2.
    u, alpha : sequence of 3 components
        L_i / q and the bodies' angular acceleration (:class:`LegMotion`).
    a1g, a2g : sequence of 3 components
        The bodies' centre accelerations plus g e_z (m/s^2).
    m1, m2, e1, e2, Ie : float
        The lower and upper bodies' masses (kg) and centres (m, :func:`leg_motion`), and
        the sum of their inertias about a line normal to u_i through A_i (kg m^2).

    Returns
    -------
    component
        sum over the bodies of v . m (a + g e_z) + omega . I alpha, J per unit of the
        virtual velocity.
    """
    qv = dot(u, Lv)
    h = q - e2
    c = cross(L, Lv)
    acc = 0.0
    for k in range(3):
        uvk = (Lv[k] - qv * u[k]) / q
        acc += (
            m1 * e1 * uvk * a1g[k]
            + m2 * (qv * u[k] + h * uvk) * a2g[k]
            + Ie * (c[k] / q2) * alpha[k]
        )
    return acc


# numba copies, inlined into the compiled kernel. The Python functions above stay as they
# are, for JAX and NumPy; each copy is the same code object with its helpers (dot, cross,
# _scaled) bound to their compiled copies, so there is still one source.
def _compiled(fn, helpers):
    clone = types.FunctionType(
        fn.__code__, {**globals(), **helpers}, fn.__name__, fn.__defaults__, fn.__closure__
    )
    return njit(inline="always", cache=True)(clone)


dot_nb = _compiled(dot, {})
cross_nb = _compiled(cross, {})
_scaled_nb = _compiled(_scaled, {})
_HELPERS = {"dot": dot_nb, "cross": cross_nb, "_scaled": _scaled_nb}
det3_nb = _compiled(det3, {})
cofactor_nb = _compiled(cofactor, {})
adjugate_T_dot_nb = _compiled(adjugate_T_dot, {"cofactor": cofactor_nb})
vee_RtM_nb = _compiled(vee_RtM, {})
euler_torque_nb = _compiled(euler_torque, {})
work_nb = _compiled(work, {})
leg_motion_nb = _compiled(leg_motion, _HELPERS)
leg_work_nb = _compiled(leg_work, _HELPERS)
