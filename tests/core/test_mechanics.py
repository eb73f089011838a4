"""rrps.core.mechanics: the one definition of vee, det3/adjugate, Euler's equations and the leg
state, checked against NumPy and against finite differences, and its numba copies against
the Python source bit for bit (so the JAX, compiled and MuJoCo-mapping paths share it)."""

import numpy as np
import pytest

from rrps.core import mechanics as core

RNG = np.random.default_rng(7)


def _leg_path(t):
    """A smooth leg vector L(t) (m) for the finite-difference checks."""
    return np.array([0.2 + 0.1 * np.sin(2 * t), -0.1 + 0.05 * t**2, 0.3 + 0.1 * np.cos(t)])


def test_det3_and_adjugate_match_numpy():
    for _ in range(20):
        M = RNG.normal(size=(3, 3))
        v = RNG.normal(size=3)
        assert core.det3(M) == pytest.approx(np.linalg.det(M), rel=1e-12)
        adj_t_v = np.linalg.det(M) * np.linalg.solve(M.T, v)
        assert np.allclose(core.adjugate_T_dot(M, v), adj_t_v, rtol=1e-10, atol=1e-12)


def test_vee_is_the_body_angular_velocity():
    w = np.array([0.3, -1.2, 0.7])

    def rot(t):  # R(t) = expm(t [w]x) by Rodrigues
        th = np.linalg.norm(w) * t
        k = w / np.linalg.norm(w)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K

    R0 = RNG.normal(size=(3, 3))
    R0, _ = np.linalg.qr(R0)
    h = 1e-6
    Rd = (R0 @ rot(h) - R0 @ rot(-h)) / (2 * h)  # R0 R(t): body-frame rate w
    assert np.allclose(core.vee_RtM(R0, Rd), w, atol=1e-8)


def test_leg_motion_matches_finite_differences():
    t, h = 0.4, 1e-4
    L = _leg_path(t)
    Ld = (_leg_path(t + h) - _leg_path(t - h)) / (2 * h)
    Ldd = (_leg_path(t + h) - 2 * L + _leg_path(t - h)) / h**2
    mo = core.leg_motion(L, Ld, Ldd, np.linalg.norm(L), 0.05, 0.1)

    def q(s):
        return np.linalg.norm(_leg_path(s))

    def u(s):
        return _leg_path(s) / q(s)

    assert mo.qd == pytest.approx((q(t + h) - q(t - h)) / (2 * h), rel=1e-7)
    assert mo.qdd == pytest.approx((q(t + h) - 2 * q(t) + q(t - h)) / h**2, rel=1e-5)
    assert np.allclose(mo.ud, (u(t + h) - u(t - h)) / (2 * h), atol=1e-7)
    udd = (u(t + h) - 2 * u(t) + u(t - h)) / h**2
    assert np.allclose(mo.udd, udd, atol=1e-4)
    assert np.allclose(np.cross(mo.omega, mo.u), mo.ud, atol=1e-12)  # u-dot = omega x u
    assert abs(np.dot(mo.omega, mo.u)) < 1e-12
    # the upper body's centre (q - e2) u: its acceleration
    c = [(q(s) - 0.1) * u(s) for s in (t - h, t, t + h)]
    assert np.allclose(mo.a2, (c[2] - 2 * c[1] + c[0]) / h**2, atol=1e-4)


def test_leg_work_is_the_virtual_power():
    """leg_work with Lv = L-dot is the leg bodies' d'Alembert power: m v.a + omega.I alpha."""
    L, Ld, Ldd = (RNG.normal(size=3) for _ in range(3))
    q = np.linalg.norm(L)
    m1, m2, e1, e2, Ie = 1.3, 0.7, 0.05, 0.1, 0.02
    mo = core.leg_motion(L, Ld, Ldd, q, e1, e2)
    got = core.leg_work(L, Ld, q, mo.q2, mo.u, mo.a1, mo.a2, mo.alpha, m1, m2, e1, e2, Ie)
    v1 = e1 * np.array(mo.ud)
    v2 = mo.qd * np.array(mo.u) + (q - e2) * np.array(mo.ud)
    want = m1 * v1 @ mo.a1 + m2 * v2 @ mo.a2 + Ie * np.dot(mo.omega, mo.alpha)
    assert got == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("dtype", [float, complex])
def test_numba_copies_are_the_same_arithmetic(dtype):
    M = RNG.normal(size=(3, 3)).astype(dtype)
    N = RNG.normal(size=(3, 3)).astype(dtype)
    v = RNG.normal(size=3).astype(dtype)
    if dtype is complex:
        M = M + 0.1j * RNG.normal(size=(3, 3))
    assert core.det3_nb(M) == core.det3(M)
    assert core.adjugate_T_dot_nb(M, v) == core.adjugate_T_dot(M, v)
    assert core.vee_RtM_nb(M, N) == core.vee_RtM(M, N)
    I3 = (0.1, 0.1, 0.2)
    assert core.euler_torque_nb(I3, tuple(v), tuple(M[0])) == core.euler_torque(
        I3, tuple(v), tuple(M[0])
    )
    L, Ld, Ldd = M[0], M[1], M[2]
    q = np.sqrt(core.dot(L, L))
    a, b = core.leg_motion(L, Ld, Ldd, q, 0.05, 0.1), core.leg_motion_nb(L, Ld, Ldd, q, 0.05, 0.1)
    if dtype is float:
        assert tuple(a) == tuple(b)
    else:  # complex division is rounded differently by numba and NumPy (last bit)
        va, vb = (np.hstack([np.ravel(v) for v in r]) for r in (a, b))
        assert np.max(np.abs(va - vb)) <= 1e-14 * np.max(np.abs(va))
    w1 = core.leg_work(L, N[0], q, a.q2, a.u, a.a1, a.a2, a.alpha, 1.0, 2.0, 0.05, 0.1, 0.02)
    w2 = core.leg_work_nb(L, N[0], q, a.q2, a.u, a.a1, a.a2, a.alpha, 1.0, 2.0, 0.05, 0.1, 0.02)
    assert w1 == w2 if dtype is float else w1 == pytest.approx(w2, rel=1e-15)
