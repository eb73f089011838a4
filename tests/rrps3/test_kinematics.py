"""Kinematics against independent checks: finite differences, constraints, round trips."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import Configuration, Mechanism
from tests.conftest import CONFIGS, random_x

seeds = st.integers(0, 2**31 - 1)


def fd_jacobian(f, x, h=1e-6):
    cols = []
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("key", sorted(CONFIGS))
@given(seed=seeds)
def test_jacobian_A_matches_finite_differences(key, seed):
    mech = Mechanism(config=CONFIGS[key])
    x = random_x(mech, np.random.default_rng(seed))
    A = kin.jacobian_A(mech, x)
    A_fd = fd_jacobian(lambda y: kin.inverse_kinematics(mech, y) ** 2, x)
    assert np.allclose(A, A_fd, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("key", sorted(CONFIGS))
@given(seed=seeds)
def test_leg_plane_constraints_hold(key, seed):
    mech = Mechanism(config=CONFIGS[key])
    x = random_x(mech, np.random.default_rng(seed), n=64)
    assert np.max(np.abs(kin.leg_plane_residual(mech, x))) < 1e-12
    P = kin.pose(mech, x)
    RtR = np.einsum("nji,njk->nik", P.R, P.R)
    assert np.max(np.abs(RtR - np.eye(3))) < 1e-13
    assert np.allclose(np.linalg.det(P.R), 1.0, atol=1e-13)


@pytest.mark.parametrize("key", sorted(CONFIGS))
@given(seed=seeds)
def test_velocity_and_acceleration_maps(key, seed):
    mech = Mechanism(config=CONFIGS[key])
    rng = np.random.default_rng(seed)
    x0 = random_x(mech, rng)
    v, a = rng.normal(size=3), rng.normal(size=3)
    if mech.config.name == "III":
        v[2] *= 0.05
        a[2] *= 0.05

    def q_of(t):
        return kin.inverse_kinematics(mech, x0 + v * t + 0.5 * a * t * t)

    # fourth-order central differences (truncation ~ h^4, rounding ~ 1e-16 / h^k)
    h = 1e-3
    f2, f1, f0, fm1, fm2 = (q_of(k * h) for k in (2, 1, 0, -1, -2))
    qd_fd = (-f2 + 8 * f1 - 8 * fm1 + fm2) / (12 * h)
    qdd_fd = (-f2 + 16 * f1 - 30 * f0 + 16 * fm1 - fm2) / (12 * h * h)
    assert np.allclose(kin.q_velocity(mech, x0, v), qd_fd, rtol=1e-7, atol=1e-10)
    assert np.allclose(kin.q_acceleration(mech, x0, v, a), qdd_fd, rtol=1e-6, atol=1e-8)
    # paper Eq. 7: A x-dot + B q-dot = 0
    q = kin.inverse_kinematics(mech, x0)
    qd = kin.q_velocity(mech, x0, v)
    assert np.allclose(kin.jacobian_A(mech, x0) @ v + kin.jacobian_B(q) @ qd, 0, atol=1e-13)


@pytest.mark.parametrize("key", sorted(CONFIGS))
@given(seed=seeds)
def test_twist_jacobian_factors_A(key, seed):
    """A = 2 diag(q) J_act E and J_constraint E = 0; E against finite differences."""
    mech = Mechanism(config=CONFIGS[key])
    x = random_x(mech, np.random.default_rng(seed))
    J = kin.twist_jacobian(mech, x)
    E = kin.chart_jacobian(mech, x)
    q = kin.inverse_kinematics(mech, x)
    assert np.allclose(kin.jacobian_A(mech, x), 2 * q[:, None] * (J[:3] @ E), atol=1e-13)
    assert np.max(np.abs(J[3:] @ E)) < 1e-13
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        Pp, Pm, P0 = kin.pose(mech, x + e), kin.pose(mech, x - e), kin.pose(mech, x)
        W = (Pp.R - Pm.R) / (2 * h) @ P0.R.T
        om = np.array([W[2, 1], W[0, 2], W[1, 0]])
        assert np.allclose(E[:3, j], om, atol=1e-8)
        assert np.allclose(E[3:, j], (Pp.p - Pm.p) / (2 * h), atol=1e-8)


def test_config_III_centre_matches_spec_formula():
    # spec: p = (-(b/2)(cos theta - 1) cos 2phi, (b/2)(cos theta - 1) sin 2phi, z)
    mech = Mechanism(config=Configuration.named("III"))
    x = np.array([0.4, 0.7, 0.3])
    p = kin.pose(mech, x).p
    b = mech.params.b
    assert np.allclose(
        p,
        [
            -(b / 2) * (math.cos(0.7) - 1) * math.cos(0.8),
            (b / 2) * (math.cos(0.7) - 1) * math.sin(0.8),
            0.3,
        ],
        atol=1e-15,
    )


def test_batch_shapes():
    mech = Mechanism(config=Configuration.named("II"))
    x = np.zeros((4, 5, 3)) + 0.3
    assert kin.jacobian_A(mech, x).shape == (4, 5, 3, 3)
    assert kin.det_A(mech, x).shape == (4, 5)
    assert kin.pose(mech, x).B.shape == (4, 5, 3, 3)
    assert kin.twist_jacobian(mech, x[0, 0]).shape == (6, 6)


@pytest.mark.parametrize("key", sorted(CONFIGS))
@given(seed=seeds)
def test_forward_inverse_round_trip(key, seed):
    mech = Mechanism(config=CONFIGS[key])
    x = random_x(mech, np.random.default_rng(seed))
    q = kin.inverse_kinematics(mech, x)
    modes = kin.forward_kinematics(mech, q, near=x)
    assert modes, "no assembly mode found"
    P = kin.pose(mech, x)
    # the pose we started from is among the modes, and its chart value is x
    assert np.max(np.abs(modes[0].B - P.B)) < 1e-9
    assert modes[0].x is not None and np.allclose(modes[0].x, x, atol=1e-9)
    for m in modes:
        assert m.residual < 1e-12
        if m.x is not None:  # every mode maps back to the same leg lengths
            assert np.allclose(kin.inverse_kinematics(mech, m.x), q, atol=1e-12)
            assert np.max(np.abs(kin.leg_plane_residual(mech, m.x))) < 1e-12
        else:
            assert mech.config.name == "III"  # only the half-turn modes of Config III
            L = m.B - mech.base_points
            assert np.allclose(np.linalg.norm(L, axis=1), q, atol=1e-12)


def _multistart(mech, q, rng, starts):
    """Every solution that Newton's method finds from ``starts`` random circle angles (40
    steps; the least-squares step of kin._newton, by the pseudo-inverse), all starts at
    once: an independent brute force of the same equations (|B_i - B_j|^2 = 3 b^2, B_i on
    leg i's circle) that the forward kinematics solves by elimination."""
    w1, w2 = kin._circle_bases(mech)
    rho = rng.uniform(-np.pi, np.pi, (starts, 3))  # the draws of one start after another
    pairs = ((0, 1), (0, 2), (1, 2))

    def residual(rho):
        B = mech.base_points + q[:, None] * (
            np.cos(rho)[..., None] * w1 + np.sin(rho)[..., None] * w2
        )  # (S, 3, 3)
        dB = q[:, None] * (-np.sin(rho)[..., None] * w1 + np.cos(rho)[..., None] * w2)
        F = np.stack(
            [np.sum((B[:, i] - B[:, j]) ** 2, -1) - 3 * mech.params.b**2 for i, j in pairs], -1
        )
        J = np.zeros((len(rho), 3, 3))
        for r, (i, j) in enumerate(pairs):
            J[:, r, i] = 2 * np.sum((B[:, i] - B[:, j]) * dB[:, i], -1)
            J[:, r, j] = -2 * np.sum((B[:, i] - B[:, j]) * dB[:, j], -1)
        return B, F, J

    for _ in range(40):
        _, F, J = residual(rho)
        rho = rho - np.einsum("sij,sj->si", np.linalg.pinv(J), F)
    B, F, _ = residual(rho)
    sols = []
    for k in np.nonzero(np.max(np.abs(F), -1) < 1e-12 * mech.params.b**2)[0]:
        if not any(np.max(np.abs(B[k] - s)) < 1e-7 for s in sols):
            sols.append(B[k])
    return sols


@pytest.mark.slow
@pytest.mark.parametrize("key", sorted(CONFIGS))
def test_forward_kinematics_complete_against_multistart(key):
    """Every solution a dense multistart Newton search finds is among the modes returned."""
    mech = Mechanism(config=CONFIGS[key])
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = kin.inverse_kinematics(mech, random_x(mech, rng))
        modes = kin.forward_kinematics(mech, q)
        sols = _multistart(mech, q, rng, 1500)
        assert len(sols) >= 1
        for B in sols:
            assert any(np.max(np.abs(B - m.B)) < 1e-7 for m in modes)
        assert len(modes) >= len(sols)


def test_forward_kinematics_config_III_modes():
    """Hunt's 3-RPS has up to 16 assembly modes. The leg planes force R_12 = R_21, so a mode
    is a tilt (what the chart holds) or a half-turn (trace R = -1), nothing else."""
    mech = Mechanism(config=Configuration.named("III"))
    rng = np.random.default_rng(3)
    counts, half_turns = [], 0
    for _ in range(12):
        q = kin.inverse_kinematics(mech, random_x(mech, rng))
        modes = kin.forward_kinematics(mech, q)
        counts.append(len(modes))
        for m in modes:
            assert abs(m.R[0, 1] - m.R[1, 0]) < 1e-9
            if m.x is None:
                half_turns += 1
                assert abs(np.trace(m.R) + 1) < 1e-9
    assert max(counts) >= 8 and all(c % 2 == 0 for c in counts)
    assert half_turns > 0


def test_forward_kinematics_refuses_bad_q():
    mech = Mechanism()
    with pytest.raises(ValueError, match="q"):
        kin.forward_kinematics(mech, [0.2, -0.1, 0.2])


def test_x_from_pose_equivalent_representations():
    mech = Mechanism(config=Configuration.named("I"))
    x = np.array([0.3, -0.5, 0.2])  # theta < 0: the canonical chart value has theta > 0
    P = kin.pose(mech, x)
    xc = kin.x_from_pose(mech, P.R, P.p)
    assert xc[1] > 0 and np.allclose(kin.pose(mech, xc).R, P.R, atol=1e-12)
    assert np.allclose(kin.x_from_pose(mech, P.R, P.p, near=x), x, atol=1e-12)
