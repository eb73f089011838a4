"""Compiled (numba) inverse dynamics: the d'Alembert formulas of
:func:`rrps.rrps3.dynamics._wa_projected` with the pose derivatives written out analytically.

R = F Rz(phi) Rx(theta) Rz(psi) F^T (Configs I, II; F = I or the paper's frame) or the tilt
Rz(phi) Rx(theta) Rz(-phi) (Config III); p from the leg-plane constraints (linear in R) or
the spec's Config III formula. First and second partial derivatives of R and p are exact
closed forms (products of the rotation generators), so the kernel is exact like the JAX one
and is tested against it and against the Lagrangian.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rrps.core.mechanics import (
    adjugate_T_dot_nb,
    det3_nb,
    dot_nb,
    euler_torque_nb,
    leg_motion_nb,
    leg_work_nb,
    vee_RtM_nb,
    work_nb,
)

__all__ = ["COLUMNS", "constants", "inertia_vector", "run"]


@njit(cache=True, inline="always")
def _mm(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True)
def _kernel(x, xd, xdd, G, framed, tilt, bpar, ip, out):
    """W_a, sigma = adj(A)^T W_a, delta = det A, q, q-dot, q-ddot and A for each sample
    (paper Eqs. 2, 7, 10-16), and the pose (R, p),
    written into the columns of ``out`` (N, 37) (:data:`COLUMNS`).

    One long loop on purpose: numba compiles it to a single pass over the samples with
    every 3x3 scratch matrix allocated once, outside the loop (helpers returning arrays
    would allocate them per sample); its length is that of the formulas. Inputs:
    x, xd, xdd (N, 3), real or complex; the geometry G (5, 3, 3) (base points, platform
    points, axes; the leg-plane solve; F the chart frame, ``framed`` if not I; ``tilt``
    for Config III; bpar) and ip, the inertia parameters, as :func:`constants` packs
    them (few arguments: numba's dispatch costs about half a microsecond per argument).
    """
    mp, Iu, Iw, m1, m2, e1, e2, Ie, g = ip[0], ip[1], ip[2], ip[3], ip[4], ip[5], ip[6], ip[7], ip[8]
    Ab, bb, tt, Ti, F = G[0], G[1], G[2], G[3], G[4]
    N = x.shape[0]
    dt = x.dtype  # float64, or complex128 for evaluation at complex times
    Z1 = np.zeros((3, 3), dt); X = np.zeros((3, 3), dt); Z2 = np.zeros((3, 3), dt)
    GZ1 = np.zeros((3, 3), dt); GX = np.zeros((3, 3), dt); GZ2 = np.zeros((3, 3), dt)
    GGZ1 = np.zeros((3, 3), dt); GGX = np.zeros((3, 3), dt); GGZ2 = np.zeros((3, 3), dt)
    T1 = np.zeros((3, 3), dt); T2 = np.zeros((3, 3), dt)
    Ry = np.zeros((10, 3, 3), dt)
    Rx1 = np.zeros((3, 3, 3), dt)
    Rx2 = np.zeros((3, 3, 3, 3), dt)
    p = np.zeros(3, dt); p1 = np.zeros((3, 3), dt); p2 = np.zeros((3, 3, 3), dt)
    rhs = np.zeros(3, dt); r1 = np.zeros((3, 3), dt); r2 = np.zeros((3, 3, 3), dt)
    Rd = np.zeros((3, 3), dt); Rdd = np.zeros((3, 3), dt)
    pd = np.zeros(3, dt); pdd = np.zeros(3, dt)
    col = np.zeros(3, dt); Am = np.zeros((3, 3), dt)
    L = np.zeros(3, dt); Ld = np.zeros(3, dt); Ldd = np.zeros(3, dt); Lv = np.zeros((3, 3), dt)
    for n in range(N):  # scratch arrays above are allocated once
        y0 = x[n, 0]
        y1 = x[n, 1]
        y2 = -x[n, 0] if tilt else x[n, 2]
        c, s = np.cos(y0), np.sin(y0)
        Z1[0, 0] = c; Z1[0, 1] = -s; Z1[1, 0] = s; Z1[1, 1] = c; Z1[2, 2] = 1.0
        GZ1[0, 0] = -s; GZ1[0, 1] = -c; GZ1[1, 0] = c; GZ1[1, 1] = -s
        GGZ1[0, 0] = -c; GGZ1[0, 1] = s; GGZ1[1, 0] = -s; GGZ1[1, 1] = -c
        ct, st = np.cos(y1), np.sin(y1)
        X[0, 0] = 1.0; X[1, 1] = ct; X[1, 2] = -st; X[2, 1] = st; X[2, 2] = ct
        GX[1, 1] = -st; GX[1, 2] = -ct; GX[2, 1] = ct; GX[2, 2] = -st
        GGX[1, 1] = -ct; GGX[1, 2] = st; GGX[2, 1] = -st; GGX[2, 2] = -ct
        c, s = np.cos(y2), np.sin(y2)
        Z2[0, 0] = c; Z2[0, 1] = -s; Z2[1, 0] = s; Z2[1, 1] = c; Z2[2, 2] = 1.0
        GZ2[0, 0] = -s; GZ2[0, 1] = -c; GZ2[1, 0] = c; GZ2[1, 1] = -s
        GGZ2[0, 0] = -c; GGZ2[0, 1] = s; GGZ2[1, 0] = -s; GGZ2[1, 1] = -c
        # R(y) and its partials in y = (y0, y1, y2) = (phi, theta, psi)
        facs = ((Z1, X, Z2), (GZ1, X, Z2), (Z1, GX, Z2), (Z1, X, GZ2), (GGZ1, X, Z2),
                (Z1, GGX, Z2), (Z1, X, GGZ2), (GZ1, GX, Z2), (GZ1, X, GZ2), (Z1, GX, GZ2))
        for k in range(10):
            M1, M2, M3 = facs[k]
            _mm(M1, M2, T1)
            _mm(T1, M3, T2)
            if framed:  # R = F R0 F^T
                _mm(F, T2, T1)
                for i in range(3):
                    for j in range(3):
                        Ry[k, i, j] = T1[i, 0] * F[j, 0] + T1[i, 1] * F[j, 1] + T1[i, 2] * F[j, 2]
            else:
                for i in range(3):
                    for j in range(3):
                        Ry[k, i, j] = T2[i, j]
        # partials in x: tilt has y = (phi, theta, -phi)
        pair = ((4, 7, 8), (7, 5, 9), (8, 9, 6))
        if tilt:
            for i in range(3):
                for j in range(3):
                    Rx1[0, i, j] = Ry[1, i, j] - Ry[3, i, j]
                    Rx1[1, i, j] = Ry[2, i, j]
                    Rx2[0, 0, i, j] = Ry[4, i, j] - 2.0 * Ry[8, i, j] + Ry[6, i, j]
                    Rx2[0, 1, i, j] = Ry[7, i, j] - Ry[9, i, j]
                    Rx2[1, 0, i, j] = Rx2[0, 1, i, j]
                    Rx2[1, 1, i, j] = Ry[5, i, j]
        else:
            for a in range(3):
                for i in range(3):
                    for j in range(3):
                        Rx1[a, i, j] = Ry[1 + a, i, j]
                        for b in range(3):
                            Rx2[a, b, i, j] = Ry[pair[a][b], i, j]
        R = Ry[0]
        # p and its partials
        if tilt:
            cm1 = ct - 1.0
            C2, S2 = np.cos(2 * x[n, 0]), np.sin(2 * x[n, 0])
            hb = 0.5 * bpar
            p[0] = -hb * cm1 * C2; p[1] = hb * cm1 * S2; p[2] = x[n, 2]
            p1[0, 0] = bpar * cm1 * S2; p1[0, 1] = hb * st * C2
            p1[1, 0] = bpar * cm1 * C2; p1[1, 1] = -hb * st * S2
            p1[2, 2] = 1.0
            p2[0, 0, 0] = 2 * bpar * cm1 * C2; p2[0, 0, 1] = -2 * bpar * cm1 * S2
            p2[0, 1, 0] = -bpar * st * S2; p2[0, 1, 1] = -bpar * st * C2
            p2[1, 0, 0] = p2[0, 1, 0]; p2[1, 0, 1] = p2[0, 1, 1]
            p2[1, 1, 0] = hb * ct * C2; p2[1, 1, 1] = -hb * ct * S2
        else:
            for i in range(3):
                acc = 0.0
                for k in range(3):
                    Rb = R[k, 0] * bb[i, 0] + R[k, 1] * bb[i, 1] + R[k, 2] * bb[i, 2]
                    acc += tt[i, k] * (Ab[i, k] - Rb)
                rhs[i] = acc
                for a in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc -= tt[i, k] * (Rx1[a, k, 0] * bb[i, 0] + Rx1[a, k, 1] * bb[i, 1]
                                           + Rx1[a, k, 2] * bb[i, 2])
                    r1[a, i] = acc
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc -= tt[i, k] * (Rx2[a, b, k, 0] * bb[i, 0] + Rx2[a, b, k, 1] * bb[i, 1]
                                               + Rx2[a, b, k, 2] * bb[i, 2])
                        r2[a, b, i] = acc
            for k in range(3):
                p[k] = Ti[k, 0] * rhs[0] + Ti[k, 1] * rhs[1] + Ti[k, 2] * rhs[2]
                for a in range(3):
                    p1[k, a] = Ti[k, 0] * r1[a, 0] + Ti[k, 1] * r1[a, 1] + Ti[k, 2] * r1[a, 2]
                    for b in range(3):
                        p2[a, b, k] = (Ti[k, 0] * r2[a, b, 0] + Ti[k, 1] * r2[a, b, 1]
                                       + Ti[k, 2] * r2[a, b, 2])
        # time derivatives along the motion
        v = xd[n]
        w_ = xdd[n]
        for i in range(3):
            for j in range(3):
                acc = 0.0
                acc2 = 0.0
                for a in range(3):
                    acc += Rx1[a, i, j] * v[a]
                    acc2 += Rx1[a, i, j] * w_[a]
                    for b in range(3):
                        acc2 += Rx2[a, b, i, j] * v[a] * v[b]
                Rd[i, j] = acc
                Rdd[i, j] = acc2
        for k in range(3):
            acc = 0.0
            acc2 = 0.0
            for a in range(3):
                acc += p1[k, a] * v[a]
                acc2 += p1[k, a] * w_[a]
                for b in range(3):
                    acc2 += p2[a, b, k] * v[a] * v[b]
            pd[k] = acc
            pdd[k] = acc2
        # platform: body-frame angular velocity and acceleration
        wb = vee_RtM_nb(R, Rd)
        ab = vee_RtM_nb(R, Rdd)
        torque = euler_torque_nb((Iu, Iu, Iw), wb, ab)
        force = (mp * pdd[0], mp * pdd[1], mp * (pdd[2] + g))
        for a in range(3):  # platform virtual velocities for x-dot = e_a
            col[a] = work_nb((p1[0, a], p1[1, a], p1[2, a]), vee_RtM_nb(R, Rx1[a]), force, torque)
        for i in range(3):
            for k in range(3):
                L[k] = p[k] + R[k, 0] * bb[i, 0] + R[k, 1] * bb[i, 1] + R[k, 2] * bb[i, 2] - Ab[i, k]
                Ld[k] = pd[k] + Rd[k, 0] * bb[i, 0] + Rd[k, 1] * bb[i, 1] + Rd[k, 2] * bb[i, 2]
                Ldd[k] = pdd[k] + Rdd[k, 0] * bb[i, 0] + Rdd[k, 1] * bb[i, 1] + Rdd[k, 2] * bb[i, 2]
                for a in range(3):
                    Lv[a, k] = (p1[k, a] + Rx1[a, k, 0] * bb[i, 0] + Rx1[a, k, 1] * bb[i, 1]
                                + Rx1[a, k, 2] * bb[i, 2])
            q = np.sqrt(dot_nb(L, L))
            mo = leg_motion_nb(L, Ld, Ldd, q, e1, e2)
            a1g = (mo.a1[0], mo.a1[1], mo.a1[2] + g)
            a2g = (mo.a2[0], mo.a2[1], mo.a2[2] + g)
            out[n, 7 + i] = q
            out[n, 10 + i] = mo.qd
            out[n, 13 + i] = mo.qdd
            for a in range(3):
                Lva = Lv[a]  # a view, not a copy
                Am[i, a] = 2 * dot_nb(L, Lva)
                col[a] += leg_work_nb(L, Lva, q, mo.q2, mo.u, a1g, a2g, mo.alpha,
                                      m1, m2, e1, e2, Ie)
        for a in range(3):
            out[n, a] = col[a]
            for i in range(3):
                out[n, 16 + 3 * i + a] = Am[i, a]
        # sigma = adj(A)^T W_a (the cofactor matrix times W_a), delta = det A
        sg = adjugate_T_dot_nb(Am, col)
        for i in range(3):
            out[n, 3 + i] = sg[i]
        out[n, 6] = det3_nb(Am)
        for i in range(3):  # the pose itself
            out[n, 34 + i] = p[i]
            for j in range(3):
                out[n, 25 + 3 * i + j] = R[i, j]


#: the kernel's output columns: W_a, sigma, delta, q, q-dot, q-ddot, A and R (row-major), p
COLUMNS: dict[str, slice | int] = {"W_a": slice(0, 3), "sigma": slice(3, 6), "delta": 6, "q": slice(7, 10),
           "qd": slice(10, 13), "qdd": slice(13, 16), "A": slice(16, 25), "R": slice(25, 34),
           "p": slice(34, 37)}


def constants(geom, F: np.ndarray, tilt: bool, ip: dict | None) -> tuple:
    """The kernel's per-mechanism inputs, packed once (see :func:`run`).

    Parameters
    ----------
    geom : rrps.rrps3.model.Geometry
    F : ndarray, shape (3, 3)
        The chart frame.
    tilt : bool
        The tilt chart (Config III).
    ip : dict or None
        :func:`rrps.rrps3.dynamics.inertia_parameters`; None (unit values) where only q, A
        and det A are wanted, which do not depend on them.

    Returns
    -------
    tuple
        (G (5, 3, 3): base points, platform points, axes t_i, the leg-plane solve, F;
        framed, tilt, b, the inertia parameters (9,)).
    """
    Ti = geom.plane_inv if not tilt else np.zeros((3, 3))
    G = np.ascontiguousarray(np.stack([geom.base, geom.platform, geom.axes, Ti, F]), float)
    return (G, bool(np.any(np.abs(F - np.eye(3)) > 0)), bool(tilt), float(geom.radius),
            inertia_vector(ip))


def inertia_vector(ip: dict | None) -> np.ndarray:
    """The kernel's inertia parameters (9,), in its order.

    Parameters
    ----------
    ip : dict or None
        :func:`rrps.rrps3.dynamics.inertia_parameters`; None gives unit values.

    Returns
    -------
    ndarray, shape (9,)
        m_p, I_u, I_w, m_1, m_2, e_1, e_2, I1_perp + I2_perp, g.
    """
    if ip is None:
        return np.ones(9)
    return np.array([ip["m_p"], ip["I_u"], ip["I_w"], ip["m_1"], ip["m_2"], ip["e_1"],
                     ip["e_2"], ip["I1_perp"] + ip["I2_perp"], ip["g"]], dtype=float)


def run(packed: tuple, x, xd, xdd, with_A: bool | str = False):
    """The kernel at samples, its constant inputs packed by :func:`constants` (a caller
    that keeps them saves their packing at every call).

    Parameters
    ----------
    packed : tuple
        :func:`constants`.
    x, xd, xdd : array_like, shape (N, 3)
        Real, or complex (a motion at complex times, for Cauchy's formula).
    with_A : bool or 'pose'
        Also return A; 'pose': A, R (N, 3, 3) and p (N, 3).

    Returns
    -------
    tuple of ndarray
        (W_a, sigma, delta, q, qd, qdd[, A[, R, p]]), views of one (N, 37) block;
        complex inputs give the holomorphic extension (the kernel uses no conjugates or
        absolute values).
    """
    cplx = any(np.iscomplexobj(a) for a in (x, xd, xdd))
    dt = complex if cplx else float
    out = np.empty((len(x), 37), dt)
    _kernel(np.ascontiguousarray(x, dt), np.ascontiguousarray(xd, dt),  # type: ignore[call-arg]
            np.ascontiguousarray(xdd, dt), *packed, out)  # (numba's stubs type no arguments)
    res = tuple(out[:, COLUMNS[k]] for k in ("W_a", "sigma", "delta", "q", "qd", "qdd"))
    if with_A == "pose":
        return res + (out[:, COLUMNS["A"]].reshape(-1, 3, 3),
                      out[:, COLUMNS["R"]].reshape(-1, 3, 3), out[:, COLUMNS["p"]])
    return res + (out[:, COLUMNS["A"]].reshape(-1, 3, 3),) if with_A else res
