"""The crossing conditions at a zero of any order along a straight path, as linear rows.

Along a straight run x(s) = x0 + s e of the path, with a(s) = s-ddot and b(s) = s-dot^2
(b' = 2a), the force numerators are N_i(s) = K_i(s) . (a(s), b(s), 1) and
tau_i = N_i / delta (:mod:`rrps.planning.timelaw`). At a zero of order k of delta at s0
the crossing conditions sigma_j = 0, j < k (time derivatives at t_s; with s-dot != 0 they
hold exactly when the first k s-derivatives of N vanish) read, in the Taylor coefficients
at s0 (K_j of K, alpha_l of a, beta_l of b, with beta_l = 2 alpha_(l-1) / l from b' = 2a),

    N_j = sum_(l=0..j) K_(j-l) . (alpha_l, beta_l, [l = 0]) = 0,      j = 0, ..., k - 1,

linear in the time law's jet z = (b_0, alpha_0, ..., alpha_(k-1)) at s0; and the force
there is the limit tau(s0) = N_k / delta_k (L'Hopital's rule k times; paper Eqs. 19, 21),
affine in (b_0, alpha_0, ..., alpha_k). So whether any motion along the path crosses with
bounded forces at a speed s-dot(t_s) > 0 is a question of linear algebra, answered here
exactly (to rounding): :func:`prove_no_crossing`.

The Taylor coefficients come from the holomorphic extension of the kernel on a circle
|s - s0| = r (one FFT; as :func:`rrps.crossing.motion_taylor`). Units: s in rad or m,
forces in N (N m for a motor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rrps.defaults import TOLERANCES

__all__ = [
    "Coeffs",
    "PathSeries",
    "coefficients",
    "condition_rows",
    "force_rows",
    "path_series",
    "prove_no_crossing",
]

#: nodes on the circle of the Taylor coefficients (one FFT)
POINTS = 64
#: the circle's radius, as a fraction of the model's ``taylor_scale`` (rad or m)
RADIUS = 0.1
#: a singular value of the scaled condition rows below this fraction of the largest is zero
RANK_REL = 1e-8


@dataclass(frozen=True)
class Coeffs:
    """At samples: K (N, n, 3) the force numerators beta_i (m_i, n_i, c_i) (so that
    tau = K . (a, b, 1) / delta), delta (N,), and q' = dq/ds, q'' = d^2q/ds^2 (N, n)."""

    K: np.ndarray
    delta: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray


def coefficients(model, x, d, dd=None) -> Coeffs:
    """The force coefficients at samples of a path, from three kernel evaluations per
    sample: (x, 0, 0), (x, 0, x'), (x, x', x'') (x'' = 0 on a straight run).

    Parameters
    ----------
    model : MechanismModel
    x : ndarray, shape (N, n)
        Poses (rad or m), real or complex (the holomorphic extension).
    d : ndarray, shape (N, n)
        x' = dx/ds there.
    dd : ndarray, shape (N, n), optional
        x'' = d^2x/ds^2 there (default 0: a straight run).

    Returns
    -------
    Coeffs
    """
    N = len(x)
    z = np.zeros_like(d)
    X = np.concatenate([x, x, x])
    XD = np.concatenate([z, z, d])
    XDD = np.concatenate([z, d, z if dd is None else dd])
    t = model.terms(X, XD, XDD)
    beta = model.force_factor(X, t.q)
    num = beta * t.sigma
    c, ca, cb = num[:N], num[N : 2 * N], num[2 * N :]
    K = np.stack([ca - c, cb - c, c], axis=-1)
    return Coeffs(K, t.delta[:N], t.qdd[N : 2 * N], t.qdd[2 * N :])


@dataclass(frozen=True)
class PathSeries:
    """Taylor coefficients in s at s0 (ascending powers of s - s0): K (order+1, n, 3),
    delta (order+1,), and the circle's radius (rad or m)."""

    K: np.ndarray
    delta: np.ndarray
    radius: float


def path_series(model, x0, e, order: int, radius: float | None = None) -> PathSeries:
    """The Taylor coefficients of K and delta along x0 + s e at s = 0.

    Parameters
    ----------
    model : MechanismModel
    x0, e : array_like, shape (n,)
        The point and the unit direction of the run (x' = e).
    order : int
        The highest power kept.
    radius : float, optional
        The circle's radius (default RADIUS times the model's ``taylor_scale``).

    Returns
    -------
    PathSeries
        The aliasing error falls like (r/R)^POINTS, the rounding error is about
        1e-16 max|f| / r^j.
    """
    r = RADIUS * float(getattr(model, "taylor_scale", 1.0)) if radius is None else radius
    z = r * np.exp(2j * np.pi * np.arange(POINTS) / POINTS)
    e = np.asarray(e, float)
    x = np.asarray(x0, float)[None, :] + z[:, None] * e[None, :]
    co = coefficients(model, x, np.tile(e.astype(complex), (POINTS, 1)))
    sc = r ** np.arange(order + 1)
    K = np.real(np.fft.fft(co.K, axis=0)[: order + 1]) / POINTS / sc[:, None, None]
    dl = np.real(np.fft.fft(co.delta)[: order + 1]) / POINTS / sc
    return PathSeries(K, dl, float(r))


def _jet_columns(K: np.ndarray, j: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """N_j (n,) = M (n, width) . (b_0, alpha_0, ..., alpha_(width-2)) + c: the rows of the
    j-th Taylor coefficient of the numerators (see the module)."""
    n = K.shape[1]
    M, c = np.zeros((n, width)), K[j, :, 2].copy()
    M[:, 0] = K[j, :, 1]  # beta_0 = b_0, l = 0
    for l in range(j + 1):
        M[:, 1 + l] += K[j - l, :, 0]  # alpha_l
        if l >= 1:  # beta_l = 2 alpha_(l-1) / l
            M[:, l] += K[j - l, :, 1] * 2.0 / l
    return M, c


def condition_rows(ser: PathSeries, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The conditions N_j = 0, j < k, as M z + c = 0 in z = (b_0, alpha_0..alpha_(k-1)).

    Parameters
    ----------
    ser : PathSeries
        To order k - 1 at least.
    k : int
        The order of delta's zero.

    Returns
    -------
    M : ndarray, shape (k n, k + 1)
    c : ndarray, shape (k n,)
        Force numerators' Taylor coefficients (N per rad^(j) or m^(j)).
    """
    rows = [_jet_columns(ser.K, j, k + 1) for j in range(k)]
    return np.vstack([m for m, _ in rows]), np.concatenate([c for _, c in rows])


def force_rows(ser: PathSeries, k: int) -> tuple[np.ndarray, np.ndarray]:
    """tau(s0) = G z + g, z = (b_0, alpha_0, ..., alpha_k): the limit N_k / delta_k, N.

    Parameters
    ----------
    ser : PathSeries
        To order k at least.
    k : int
        The order of delta's zero.

    Returns
    -------
    G : ndarray, shape (n, k + 2)
    g : ndarray, shape (n,)
    """
    M, c = _jet_columns(ser.K, k, k + 2)
    return M / ser.delta[k], c / ser.delta[k]


def _scaled_rows(ser: PathSeries, k: int, L: float, T: float, force: float):
    """condition_rows in dimensionless form: row j divided by delta_k force L^(k-j) (so that
    a residual compares with ``met_rel``), columns in b~ = b T^2 / L^2 and
    alpha~_l = alpha_l T^2 L^(l-1)."""
    M, c = condition_rows(ser, k)
    n = ser.K.shape[1]
    row = np.repeat([1.0 / (ser.delta[k] * force * L ** (k - j)) for j in range(k)], n)
    col = np.r_[L * L / T**2, [1.0 / (T * T * L ** (l - 1)) for l in range(k)]]
    return M * row[:, None] * col[None, :], c * row


def _least(M: np.ndarray, c: np.ndarray, ref: float) -> tuple[np.ndarray, float, np.ndarray]:
    """(z, largest residual, null-space basis (k+1, r)) of M z = -c by the SVD, singular
    values below RANK_REL of ``ref`` (the largest of all k conditions' rows: the rows
    that vanish identically hold rounding only) taken as zero."""
    U, S, Vt = np.linalg.svd(M)
    keep = S > RANK_REL * ref
    r = int(np.count_nonzero(keep))
    z = -Vt[:r].T @ ((U[:, :r].T @ c) / S[:r])
    return z, float(np.max(np.abs(M @ z + c))), Vt[r:].T


#: a scaled b~ = s-dot^2 T^2 / L^2 that the conditions fix below this is s-dot = 0
AT_REST = 1e-6


def prove_no_crossing(
    ser: PathSeries, k: int, L: float, T: float, force: float, met_rel: float = TOLERANCES.met_rel
) -> tuple[int, str] | None:
    """Whether the conditions at a zero of order k leave any crossing at s-dot > 0.

    Parameters
    ----------
    ser : PathSeries
        At the singular point, up to order >= k.
    k : int
        The order of delta's zero there (k >= 1).
    L, T : float
        The path's length (rad or m) and the motion's duration (s): the scales.
    force : float
        N: residuals are met below ``met_rel`` times this (the mechanism's weight, as the
        conditions of :mod:`rrps.crossing`).
    met_rel : float

    Returns
    -------
    (j, why) or None
        The first j such that sigma_0 = ... = sigma_j = 0 already admit no motion at
        s-dot > 0 (no solution: the least residual above met_rel; or every solution at
        rest), and why; None when some jet meets all k conditions at s-dot > 0.
    """
    M, c = _scaled_rows(ser, k, L, T, force)
    n = ser.K.shape[1]
    ref = float(np.linalg.norm(M, 2)) or 1.0
    for j in range(k):
        z, res, null = _least(M[: (j + 1) * n], c[: (j + 1) * n], ref)
        if res > met_rel:
            return j, (
                f"sigma_0..sigma_{j} = 0 have no solution (least residual "
                f"{res:.3g} of the weight, tolerance {met_rel:.2g})"
            )
        b_fixed = null.shape[1] == 0 or float(np.max(np.abs(null[0]))) < RANK_REL
        if b_fixed and z[0] < AT_REST:
            what = "zero to rounding" if abs(z[0]) < AT_REST else "below zero"
            return j, (
                f"sigma_0..sigma_{j} = 0 hold only at s-dot^2 = {z[0]:.2g} (L/T)^2 "
                f"there ({what}): a motion must stop on the singularity to meet them"
            )
    return None
