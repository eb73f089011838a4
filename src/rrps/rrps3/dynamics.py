"""Lagrangian inverse dynamics (paper Section 4, Eqs. 10-13), vectorised over samples.

Per ``docs/conventions.md`` ("Bodies", "How rrps computes the dynamics"): the platform (a
triangular plate), and per leg a lower body turning about t_i at A_i and an upper body
sliding along u_i and carrying B_i; both leg bodies turn with omega_i = (u_i x v_Bi)/q_i.
rrps writes the whole Lagrangian L = K - U (Eqs. 11-13) in the output coordinates x (the
leg lengths and directions are functions of x), so that

    W_a = d/dt(dL/dx-dot) - dL/dx = A^T lambda,   W_b = 0,   tau = W_b - B^T lambda = 2 q lambda,

(Eq. 10 with the spec's A^T; the split of L between x and q changes lambda, never tau).
lambda = adj(A)^T W_a / det A = sigma / delta. Every derivative is exact (JAX automatic
differentiation). Units: N for tau, m and rad for x, SI throughout.

Where only the chart degenerates (det A = 0 but the platform-twist Jacobian J regular),
Eq. 16 is 0/0 although tau is finite: there tau comes from the chart-free form
J^T (tau; mu) = W (:func:`chart_free_tau`), the same d'Alembert forces projected on the six
unit twists instead of the chart's coordinate directions.
"""

from __future__ import annotations

from functools import cache, lru_cache

import numpy as np

from rrps._doc import shared
from rrps.core import mechanics as core
from rrps.core.jets import second_order
from rrps.core.lazy import lazy_module
from rrps.defaults import TOLERANCES
from rrps.protocol import InverseDynamics
from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import InputError, Mechanism
from rrps.runtime import jit

jax = lazy_module("jax")
jnp = lazy_module("jax.numpy")

__all__ = [
    "chart_free_tau",
    "config_vector",
    "energy",
    "inertia_parameters",
    "kernel_inputs",
    "inverse_dynamics",
]


@shared
def inertia_parameters(mech: Mechanism) -> dict[str, float]:
    """Masses and principal inertias of the spec's bodies.

    @@mech

    Returns
    -------
    dict of str to float
        m_p, m_1, m_2 (kg); I_u, I_w, I1_perp, I2_perp (kg m^2); e_1, e_2 (m); g (m/s^2).

    Notes
    -----
    Platform: I_u = I_v = m_p (b^2/8 + t_p^2/12), I_w = m_p b^2/4. Rods of mass m, radius
    r, length L: m (3 r^2 + L^2)/12 normal to u_i, m r^2/2 about u_i; the lower rod has
    L = 2 e_1, the upper L = 2 e_2.
    """
    p = mech.params
    r1, r2 = p.d_1 / 2, p.d_2 / 2
    return {
        "m_p": p.m_p,
        "I_u": p.m_p * (p.b**2 / 8 + p.t_p**2 / 12),
        "I_w": p.m_p * p.b**2 / 4,
        "m_1": p.m_1,
        "m_2": p.m_2,
        "e_1": p.e_1,
        "e_2": p.e_2,
        "I1_perp": p.m_1 * (3 * r1**2 + (2 * p.e_1) ** 2) / 12,
        "I1_axial": p.m_1 * r1**2 / 2,
        "I2_perp": p.m_2 * (3 * r2**2 + (2 * p.e_2) ** 2) / 12,
        "I2_axial": p.m_2 * r2**2 / 2,
        "g": p.g,
    }


def config_vector(geom, x, kind):
    """p (3), R (9, row-major) and the leg vectors L_i (9): everything K and U need."""
    R, p = kin.pose_lists(geom, x, kind)
    _, L = kin.legs_lists(geom, x, kind)
    shape = jnp.shape(x)[:-1]
    flat = (
        list(p)
        + [R[i][j] for i in range(3) for j in range(3)]
        + [L[i][k] for i in range(3) for k in range(3)]
    )
    return jnp.stack([jnp.broadcast_to(v, shape) for v in flat], axis=-1)


def _kinetic(geom, ip, x, xd, kind):
    """K (Eq. 13) per sample, J."""
    c, cd = jax.jvp(lambda y: config_vector(geom, y, kind), (x,), (xd,))
    # barrier: stops XLA from fusing (and so recomputing) the pose into every use
    c, cd = jax.lax.optimization_barrier((c, cd))
    v = cd[..., 0:3]
    R = c[..., 3:12].reshape(c.shape[:-1] + (3, 3))
    Rd = cd[..., 3:12].reshape(c.shape[:-1] + (3, 3))
    W = jnp.einsum("...ki,...kj->...ij", R, Rd)  # R^T R-dot: body-frame angular velocity
    wb = jnp.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
    K = 0.5 * ip["m_p"] * jnp.sum(v * v, axis=-1)
    K = K + 0.5 * (ip["I_u"] * (wb[..., 0] ** 2 + wb[..., 1] ** 2) + ip["I_w"] * wb[..., 2] ** 2)
    for i in range(3):
        L = c[..., 12 + 3 * i : 15 + 3 * i]
        Ld = cd[..., 12 + 3 * i : 15 + 3 * i]
        q2 = jnp.sum(L * L, axis=-1)
        q = jnp.sqrt(q2)
        qd = jnp.sum(L * Ld, axis=-1) / q
        w2 = (jnp.sum(Ld * Ld, axis=-1) - qd * qd) / q2  # |omega_i|^2, omega_i normal to u_i
        K = K + 0.5 * (ip["m_1"] * ip["e_1"] ** 2 + ip["I1_perp"]) * w2
        K = K + 0.5 * ip["m_2"] * (qd * qd + (q - ip["e_2"]) ** 2 * w2) + 0.5 * ip["I2_perp"] * w2
    return K


def _potential(geom, ip, x, kind):
    """U (Eq. 12) per sample, J; heights measured from the base plane z = 0."""
    c = jax.lax.optimization_barrier(config_vector(geom, x, kind))
    U = ip["m_p"] * c[..., 2]
    A = geom.base
    for i in range(3):
        L = c[..., 12 + 3 * i : 15 + 3 * i]
        q = jnp.sqrt(jnp.sum(L * L, axis=-1))
        uz = L[..., 2] / q
        U = (
            U
            + ip["m_1"] * (A[i, 2] + ip["e_1"] * uz)
            + ip["m_2"] * (A[i, 2] + (q - ip["e_2"]) * uz)
        )
    return ip["g"] * U


def _parts(a):
    """Components of vectors (..., 3) or rows of matrices (..., 3, 3), for the element-wise
    formulas of :mod:`rrps.core.mechanics` (XLA fuses them into one loop)."""
    if a.ndim >= 2 and a.shape[-2:] == (3, 3):
        return [[a[..., i, j] for j in range(3)] for i in range(3)]
    return [a[..., k] for k in range(3)]


def _stack(parts):
    """The inverse of :func:`_parts` for vectors: components -> (..., 3)."""
    return jnp.stack(jnp.broadcast_arrays(*parts), axis=-1)


def _motion_terms(geom, ip, x, xd, xdd, kind):
    """The d'Alembert forces of the motion, as components: R (3 rows); the platform's
    inertia and gravity force (3), N, and body-frame torque (3), N m; per leg
    (L, q, LegMotion, a1 + g e_z, a2 + g e_z); and q, q-dot, q-ddot (..., 3).
    Everything follows from the configuration vector and its time derivatives, which are
    smooth in x even where the chart degenerates."""
    c, cd, cdd = jax.lax.optimization_barrier(
        second_order(lambda y: config_vector(geom, y, kind), x, xd, xdd)
    )
    shp = c.shape[:-1]
    R = _parts(c[..., 3:12].reshape(shp + (3, 3)))
    wb = core.vee_RtM(R, _parts(cd[..., 3:12].reshape(shp + (3, 3))))  # body-frame omega
    ab = core.vee_RtM(R, _parts(cdd[..., 3:12].reshape(shp + (3, 3))))  # and alpha
    torque_p = core.euler_torque((ip["I_u"], ip["I_u"], ip["I_w"]), wb, ab)
    pdd = _parts(cdd[..., 0:3])
    force_p = (ip["m_p"] * pdd[0], ip["m_p"] * pdd[1], ip["m_p"] * (pdd[2] + ip["g"]))
    legs, rates = [], []
    for i in range(3):
        sl = slice(12 + 3 * i, 15 + 3 * i)
        L, Ld, Ldd = _parts(c[..., sl]), _parts(cd[..., sl]), _parts(cdd[..., sl])
        q = jnp.sqrt(core.dot(L, L))
        mo = core.leg_motion(L, Ld, Ldd, q, ip["e_1"], ip["e_2"])
        a1g = (mo.a1[0], mo.a1[1], mo.a1[2] + ip["g"])
        a2g = (mo.a2[0], mo.a2[1], mo.a2[2] + ip["g"])
        legs.append((L, q, mo, a1g, a2g))
        rates.append((q, mo.qd, mo.qdd))
    qs = tuple(jnp.stack([r[k] for r in rates], axis=-1) for k in range(3))
    return R, force_p, torque_p, legs, qs


def _virtual_work(ip, R, force_p, torque_p, legs, v):
    """Virtual work of the d'Alembert forces for one virtual velocity ``v`` of the
    configuration vector (..., 21): p (3), R (9, row-major), L_i (3 x 3)."""
    shp = v.shape[:-1]
    Rv = _parts(v[..., 3:12].reshape(shp + (3, 3)))
    col = core.work(_parts(v[..., 0:3]), core.vee_RtM(R, Rv), force_p, torque_p)
    Ie = ip["I1_perp"] + ip["I2_perp"]
    for i, (L, q, mo, a1g, a2g) in enumerate(legs):
        Lv = _parts(v[..., 12 + 3 * i : 15 + 3 * i])
        col = col + core.leg_work(
            L,
            Lv,
            q,
            mo.q2,
            mo.u,
            a1g,
            a2g,
            mo.alpha,
            ip["m_1"],
            ip["m_2"],
            ip["e_1"],
            ip["e_2"],
            Ie,
        )
    return col


def _wa_projected(geom, ip, x, xd, xdd, kind):
    """W_a as the generalised inertia and gravity forces of the bodies (Lagrange's equations
    in the form of d'Alembert's principle): for each x_j,
    W_a,j = sum_bodies v_b(e_j) . m_b (a_b + g e_z)
            + omega_b(e_j) . (I_b alpha_b + omega_b x I_b omega_b),
    with v_b(e_j), omega_b(e_j) the velocities for x-dot = e_j. Identical to
    d/dt(dK/dx-dot) - dK/dx + dU/dx for the K and U of Eqs. 12-13 (tested), and much cheaper.
    Also returns (A, q, q-dot, q-ddot), A = dh/dx with h_i = |L_i|^2."""
    R, force_p, torque_p, legs, (q, qd, qdd) = _motion_terms(geom, ip, x, xd, xdd, kind)
    virt = jax.lax.optimization_barrier(
        [
            jax.jvp(lambda y: config_vector(geom, y, kind), (x,), (kin.unit_tangent(x, j),))[1]
            for j in range(3)
        ]
    )
    cols = [_virtual_work(ip, R, force_p, torque_p, legs, v) for v in virt]
    # column j of A is 2 L_i . dL_i/dx_j
    A = jnp.stack(
        [
            jnp.stack(
                [
                    2 * core.dot(legs[i][0], _parts(v[..., 12 + 3 * i : 15 + 3 * i]))
                    for i in range(3)
                ],
                axis=-1,
            )
            for v in virt
        ],
        axis=-1,
    )
    return jnp.stack(cols, axis=-1), (A, q, qd, qdd)


def _twist_virtuals(geom, x, kind):
    """Virtual velocities of the configuration vector (..., 21) for the six unit platform
    twists (omega; v_P): p-dot = v, R-dot = [omega]x R, L_i-dot = v + omega x R b_i."""
    cfg = config_vector(geom, x, kind)
    shp = cfg.shape[:-1]
    R = cfg[..., 3:12].reshape(shp + (3, 3))
    r = jnp.einsum("...kj,ij->...ik", R, geom.platform)  # r_i = R b_i, (..., 3 legs, 3)
    out = []
    for k in range(6):
        e = jnp.zeros(shp + (3,)).at[..., k % 3].set(1.0)
        w, v = (e, jnp.zeros_like(e)) if k < 3 else (jnp.zeros_like(e), e)
        Rd = jnp.stack(
            [_stack(core.cross(_parts(w), _parts(R[..., :, j]))) for j in range(3)], axis=-1
        )
        Ld = [v + _stack(core.cross(_parts(w), _parts(r[..., i, :]))) for i in range(3)]
        out.append(jnp.concatenate([v, Rd.reshape(shp + (9,))] + Ld, axis=-1))
    return out


def _w_twist(geom, ip, x, xd, xdd, kind):
    """W (..., 6): the d'Alembert forces' virtual work for the six unit twists (omega; v_P).
    With the chart-free J of :func:`rrps.rrps3.kinematics.twist_jacobian`, J^T (tau; mu) = W
    (mu: the leg-plane constraints' reactions), whatever the chart does."""
    R, force_p, torque_p, legs, _ = _motion_terms(geom, ip, x, xd, xdd, kind)
    return jnp.stack(
        [_virtual_work(ip, R, force_p, torque_p, legs, v) for v in _twist_virtuals(geom, x, kind)],
        axis=-1,
    )


def _wa_lagrange(geom, ip, x, xd, xdd, kind):
    """W_a = d/dt(dK/dx-dot) - dK/dx + dU/dx straight from the energies of Eqs. 12-13
    (automatic differentiation of K and U): the reference the fast path is tested against."""

    def Ksum(y, yd):
        return jnp.sum(_kinetic(geom, ip, y, yd, kind))

    def Usum(y):
        return jnp.sum(_potential(geom, ip, y, kind))

    dK_dxd = jax.grad(Ksum, argnums=1)
    ddt = jax.jvp(dK_dxd, (x, xd), (xd, xdd))[1]
    return ddt - jax.grad(Ksum, argnums=0)(x, xd) + jax.grad(Usum)(x)


def _inverse_kernel(geom, ip, x, xd, xdd, kind, method):
    """W_a, sigma = adj(A)^T W_a, delta = det A, and q, q-dot, q-ddot (Eqs. 10, 15-16).

    The projected path gets A, q and its rates from the same pose derivatives it already
    has; the Lagrange path computes them with the kinematics kernels."""
    if method == "projected":
        Wa, (A, q, qd, qdd) = _wa_projected(geom, ip, x, xd, xdd, kind)
    else:
        Wa = _wa_lagrange(geom, ip, x, xd, xdd, kind)
        A = kin.A_kernel(geom, x, kind)
        q, qd, qdd = second_order(lambda y: kin.q_kernel(geom, y, kind), x, xd, xdd)
    Wa, A = jax.lax.optimization_barrier((Wa, A))
    Am, W = _parts(A), _parts(Wa)
    sigma = _stack(core.adjugate_T_dot(Am, W))
    delta = core.det3(Am)
    return Wa, sigma, delta, q, qd, qdd


def _energy_kernel(geom, ip, x, xd, kind):
    return _kinetic(geom, ip, x, xd, kind), _potential(geom, ip, x, kind)


@cache
def _jitted(name: str, kind: str, method: str = ""):
    if name == "inverse":
        return jit(
            lambda geom, ip, x, xd, xdd: _inverse_kernel(geom, ip, x, xd, xdd, kind, method),
            key=f"dynamics.inverse.{kind}.{method}",
        )
    if name == "twist":
        return jit(
            lambda geom, ip, x, xd, xdd: _w_twist(geom, ip, x, xd, xdd, kind),
            key=f"dynamics.twist.{kind}",
        )
    return jit(
        lambda geom, ip, x, xd: _energy_kernel(geom, ip, x, xd, kind), key=f"dynamics.{name}.{kind}"
    )


def _ip(mech):
    return {k: jnp.asarray(v) for k, v in inertia_parameters(mech).items()}


@lru_cache(maxsize=64)
def kernel_inputs(mech: Mechanism) -> tuple:
    """The compiled kernel's constant inputs for ``mech``, packed once: those of
    :func:`rrps.rrps3.kinematics.kernel_geometry` with the mechanism's inertia parameters.

    @@mech

    Returns
    -------
    tuple
    """
    from rrps.rrps3._fast import inertia_vector

    return kin.kernel_geometry(mech)[:-1] + (inertia_vector(inertia_parameters(mech)),)


@shared
def energy(mech: Mechanism, x, xd) -> tuple[np.ndarray, np.ndarray]:
    """Kinetic and potential energy of the mechanism (paper Eqs. 12-13).

    @@mech
    x, xd : array_like, shape (..., 3)
        Output coordinates and their rates.

    Returns
    -------
    K, U : ndarray, shape (...)
        J; U measured from the base plane.
    """
    lead, (xf, xdf) = kin.as_batch(x, xd)
    K, U = kin.batched(
        _jitted("energy", mech.config.kernel), [xf, xdf], kin.geom_arrays(mech), _ip(mech)
    )
    return K.reshape(lead), U.reshape(lead)


@shared
def chart_free_tau(mech: Mechanism, x, xd, xdd) -> np.ndarray:
    """Actuator forces from the chart-free formulation J^T (tau; mu) = W.

    @@mech,xdd

    Returns
    -------
    ndarray, shape (N, 3)
        tau, N; NaN where J is singular (a physical singularity).

    Notes
    -----
    J is the (6, 6) Jacobian of the platform twist (:func:`rrps.rrps3.kinematics.twist_jacobian`),
    W the d'Alembert forces' virtual work for the unit twists. The same tau as Eq. 16
    wherever both are defined (tested), and finite at chart singularities (det A = 0, J
    regular), where Eq. 16 is 0/0.
    """
    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, xd, xdd))
    W = kin.batched(
        _jitted("twist", mech.config.kernel), [x, xd, xdd], kin.geom_arrays(mech), _ip(mech)
    )
    J = kin.twist_jacobian(mech, x)
    out = np.full((len(x), 3), np.nan)
    for n in range(len(x)):
        try:
            out[n] = np.linalg.solve(J[n].T, W[n])[:3]
        except np.linalg.LinAlgError:
            pass
    return out


#: sigma_min/sigma_max of A below which Eq. 16's 0/0 loses its digits and tau comes from
#: the chart-free formulation instead (when J is regular there)
CHART_FREE_BELOW = TOLERANCES.chart_free_below


METHODS = ("compiled", "projected", "lagrange")


def _singular_rows(mech: Mechanism, x: np.ndarray, tau: np.ndarray, A=None):
    """(chart, physical) masks (N,): samples where A (N, 3, 3; default: computed) is
    (nearly) singular or tau is not finite, split by whether the chart-free J is regular
    there."""
    from rrps.protocol import sigma_ratio
    from rrps.rrps3.kinematics import scaled_twist_jacobian

    sv = np.linalg.svd(kin.jacobian_A(mech, x) if A is None else A, compute_uv=False)
    near = ~(sv[:, -1] > CHART_FREE_BELOW * sv[:, 0]) | ~np.all(np.isfinite(tau), axis=1)
    chart, phys = np.zeros(len(x), bool), np.zeros(len(x), bool)
    if np.any(near):
        regular = sigma_ratio(scaled_twist_jacobian(mech, x[near])) > TOLERANCES.rank
        chart[near], phys[near] = regular, ~regular
    return chart, phys


@shared
def inverse_dynamics(
    mech: Mechanism, x, xd, xdd, t=None, method: str = "compiled"
) -> InverseDynamics:
    """Actuator forces for a motion given as samples (paper Eqs. 10-16).

    @@mech,xdd
    t : array_like, shape (N,), optional
        Times, s (only carried along).
    method : {'compiled', 'projected', 'lagrange'}
        'compiled' (default: numba, the d'Alembert formulas with analytic pose
        derivatives, :mod:`rrps.rrps3._fast`), 'projected' (the same formulas, pose derivatives
        by JAX automatic differentiation) or 'lagrange' (W_a by differentiating K and U
        directly, JAX); all three agree to rounding (tested).

    Returns
    -------
    InverseDynamics
        tau = 2 q sigma / delta, N, or the chart-free tau on samples at a chart
        singularity (masks ``chart_free`` and ``physical``).

    Raises
    ------
    InputError
        An unknown method, or arrays not all of shape (N, 3).
    """
    if method not in METHODS:
        raise InputError(f"method = {method!r} is out of range: one of {', '.join(METHODS)}")
    x = np.atleast_2d(np.asarray(x, dtype=float))
    xd = np.atleast_2d(np.asarray(xd, dtype=float))
    xdd = np.atleast_2d(np.asarray(xdd, dtype=float))
    if not (x.shape == xd.shape == xdd.shape) or x.shape[-1] != 3 or x.ndim != 2:
        raise InputError(
            f"trajectory shapes {x.shape}, {xd.shape}, {xdd.shape} are out of "
            "range: three arrays of shape (N, 3)"
        )
    if method == "compiled":
        from rrps.rrps3._fast import run

        Wa, sigma, delta, q, qd, qdd, A = run(kernel_inputs(mech), x, xd, xdd, True)
    else:
        fn = _jitted("inverse", mech.config.kernel, method)
        Wa, sigma, delta, q, qd, qdd = kin.batched(
            fn, [x, xd, xdd], kin.geom_arrays(mech), _ip(mech)
        )
        A = None
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        tau = 2.0 * q * sigma / delta[:, None]
    chart, phys = _singular_rows(mech, x, tau, A)
    if np.any(chart):
        tau[chart] = chart_free_tau(mech, x[chart], xd[chart], xdd[chart])
    tt = np.arange(len(x), dtype=float) if t is None else np.asarray(t, dtype=float)
    return InverseDynamics(tt, x, xd, xdd, q, qd, qdd, Wa, sigma, delta, tau, chart, phys)
