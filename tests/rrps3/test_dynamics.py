"""Inverse dynamics: energy balance, statics, the two derivations of W_a, MuJoCo."""

import math

import numpy as np
import pytest

from rrps.rrps3 import kinematics as kin
from rrps.rrps3.dynamics import energy, inverse_dynamics
from rrps.rrps3.model import Configuration, InputError, Mechanism
from tests.conftest import CONFIGS


def smooth_motion(mech, seed):
    """A smooth random motion (sums of sines) that stays away from singularities: drawn
    again (same generator) until det A keeps its sign over 0..2 s and min |det A| exceeds
    1e-3 of its max."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        if mech.config.name == "III":
            x0 = np.array([rng.uniform(-0.5, 0.5), rng.uniform(0.3, 0.6), rng.uniform(0.28, 0.34)])
            amp = np.array([0.2, 0.15, 0.02])
        else:
            x0 = np.array([rng.uniform(-0.5, 0.5), rng.uniform(0.4, 0.8), rng.uniform(-0.5, 0.5)])
            amp = np.array([0.15, 0.15, 0.15])
        w = rng.uniform(1.0, 3.0, (2, 3))
        ph = rng.uniform(0, 2 * np.pi, (2, 3))

        def traj(t, x0=x0, amp=amp, w=w, ph=ph):
            t = np.asarray(t, float)[:, None]
            x = x0 + amp * (np.sin(w[0] * t + ph[0]) + 0.5 * np.sin(w[1] * t + ph[1]))
            xd = amp * (w[0] * np.cos(w[0] * t + ph[0]) + 0.5 * w[1] * np.cos(w[1] * t + ph[1]))
            xdd = -amp * (
                w[0] ** 2 * np.sin(w[0] * t + ph[0]) + 0.5 * w[1] ** 2 * np.sin(w[1] * t + ph[1])
            )
            return x, xd, xdd

        d = kin.det_A(mech, traj(np.linspace(0, 2, 2000))[0])
        if np.all(d > 0) or np.all(d < 0):
            if np.min(np.abs(d)) > 1e-3 * np.max(np.abs(d)):
                return traj
    raise AssertionError("no regular motion drawn")


def _gauss(T, panels=200, order=10):
    g, wts = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0, T, panels + 1)
    a, b = edges[:-1, None], edges[1:, None]
    t = (0.5 * (b - a) * g + 0.5 * (b + a)).ravel()
    w = (0.5 * (b - a) * wts).ravel()
    return t, w


@pytest.mark.parametrize("key", sorted(CONFIGS))
@pytest.mark.parametrize("seed", [0, 1])
def test_energy_balance(key, seed):
    """integral of tau . q-dot dt = change of K + U, to 1e-9 relative (Gauss-Legendre,
    200 panels of 10 nodes over 1.5 s)."""
    mech = Mechanism(config=CONFIGS[key])
    traj = smooth_motion(mech, seed)
    T = 1.5
    t, w = _gauss(T)
    x, xd, xdd = traj(t)
    assert np.min(np.abs(kin.det_A(mech, x))) > 1e-3 * np.max(np.abs(kin.det_A(mech, x)))
    res = inverse_dynamics(mech, x, xd, xdd)
    power = np.sum(res.tau * res.qd, axis=1)
    work = float(np.sum(w * power))
    xe, xde, _ = traj(np.array([0.0, T]))
    K, U = energy(mech, xe, xde)
    dE = float((K[1] + U[1]) - (K[0] + U[0]))
    scale = float(np.sum(w * np.abs(power)))
    assert abs(work - dE) <= 1e-9 * scale


@pytest.mark.parametrize("key", sorted(CONFIGS))
def test_three_derivations_agree(key):
    """The compiled path (numba, analytic pose derivatives) and the JAX d'Alembert path
    against W_a differentiated straight from K and U; q, its rates and A as well."""
    mech = Mechanism(config=CONFIGS[key])
    x, xd, xdd = smooth_motion(mech, 3)(np.linspace(0, 2, 50))
    ref = inverse_dynamics(mech, x, xd, xdd, method="lagrange")
    for method in ("compiled", "projected"):
        a = inverse_dynamics(mech, x, xd, xdd, method=method)
        assert np.allclose(a.W_a, ref.W_a, rtol=1e-12, atol=1e-12)
        assert np.allclose(a.tau, ref.tau, rtol=1e-10, atol=1e-10)
        for f in ("q", "qd", "qdd", "sigma", "delta"):
            assert np.allclose(getattr(a, f), getattr(ref, f), rtol=1e-11, atol=1e-13), f
    assert np.allclose(ref.delta, kin.det_A(mech, x), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("key", sorted(CONFIGS))
def test_static_holding_forces(key):
    """At rest the forces hold the mechanism against gravity: by virtual work,
    (dq/dx)^T tau = dU/dx, with dU/dx here by central finite differences of U."""
    mech = Mechanism(config=CONFIGS[key])
    x = smooth_motion(mech, 5)(np.array([0.0]))[0][0]
    zero = np.zeros((1, 3))
    tau = inverse_dynamics(mech, x[None], zero, zero).tau[0]
    h = 1e-6
    dU = np.array(
        [
            (
                energy(mech, (x + h * e)[None], zero)[1][0]
                - energy(mech, (x - h * e)[None], zero)[1][0]
            )
            / (2 * h)
            for e in np.eye(3)
        ]
    )
    dq = kin.jacobian_A(mech, x) / (2 * kin.inverse_kinematics(mech, x))[:, None]
    assert np.allclose(dq.T @ tau, dU, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("key", sorted(CONFIGS))
def test_statics_by_free_bodies(key):
    """At rest, rrps' tau balances each body (Newton-Euler statics, independent of the
    Lagrangian). Per leg, with F_i the force of the leg on the platform at B_i:
    the upper body along u_i: F_i . u_i = tau_i - m_2 g u_i,z; the whole leg about its hinge
    t_i: F_i . (t_i x u_i) = (m_1 e_1 + m_2 (q_i - e_2)) t_i . (u_i x g) / q_i. The hinge
    carries F_i . t_i, unknown; the platform's six balance equations (forces: the vertical
    forces carry its weight; moments about P) must then be solvable for those three."""
    mech = Mechanism(config=CONFIGS[key])
    p = mech.params
    gv = np.array([0.0, 0.0, -p.g])
    for seed in range(4):
        x = smooth_motion(mech, seed)(np.array([0.0]))[0][0]
        zero = np.zeros((1, 3))
        tau = inverse_dynamics(mech, x[None], zero, zero).tau[0]
        P = kin.pose(mech, x)
        L = P.B - mech.base_points
        q = np.linalg.norm(L, axis=1)
        rows_F, rows_M = [], []
        for i in range(3):
            u, t = L[i] / q[i], mech.t_axes[i]
            w = np.cross(t, u)
            Fu = tau[i] - p.m_2 * p.g * u[2]
            Fw = (p.m_1 * p.e_1 + p.m_2 * (q[i] - p.e_2)) * (t @ np.cross(u, gv)) / q[i]
            Fk = Fu * u + Fw * w  # the known part of F_i; F_i = Fk + f_i t
            r = P.B[i] - P.p
            rows_F.append((Fk, t))
            rows_M.append((np.cross(r, Fk), np.cross(r, t)))
        M = np.zeros((6, 3))
        rhs = np.zeros(6)
        rhs[:3] = -p.m_p * gv
        for i in range(3):
            M[:3, i] = rows_F[i][1]
            M[3:, i] = rows_M[i][1]
            rhs[:3] -= rows_F[i][0]
            rhs[3:] -= rows_M[i][0]
        f, *_ = np.linalg.lstsq(M, rhs, rcond=None)
        assert np.linalg.norm(M @ f - rhs) < 1e-9 * p.m_p * p.g
        Fz = sum(rows_F[i][0][2] + f[i] * rows_F[i][1][2] for i in range(3))
        assert Fz == pytest.approx(p.m_p * p.g, rel=1e-10)  # vertical forces in balance


def test_refuses_bad_shapes_and_method():
    mech = Mechanism()
    with pytest.raises(InputError):
        inverse_dynamics(mech, np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="method"):
        inverse_dynamics(mech, np.ones((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), method="x")


def test_unbounded_near_a_singularity():
    """Config III moving across the singular surface at theta = 60 deg with no condition
    imposed: tau grows like 1 / (distance to the singularity) (paper Fig. 17a)."""
    mech = Mechanism(config=Configuration.named("III"))
    eps = np.array([1e-2, 1e-3, 1e-4, 1e-5])
    x = np.stack([0 * eps, math.pi / 3 - eps, 0 * eps + 3 * math.sqrt(13) / 32], axis=1)
    r = inverse_dynamics(mech, x, np.tile([0.0, 1.0, 0.0], (4, 1)), np.zeros((4, 3)))
    peak = np.max(np.abs(r.tau), axis=1)
    assert np.allclose(peak[1:] / peak[:-1], 10.0, rtol=0.05)
    assert peak[-1] > 1e5


@pytest.mark.simulator
@pytest.mark.parametrize("key", sorted(CONFIGS))
def test_mujoco_inverse_agreement(key):
    """MuJoCo's inverse dynamics of the same motion: per-leg mean absolute error < 0.01 N
    (the issue's bound; the agreement is in fact at rounding level, asserted < 1e-9 N)."""
    from rrps.sim.verify import mujoco_inverse

    mech = Mechanism(config=CONFIGS[key])
    x, xd, xdd = smooth_motion(mech, 7)(np.linspace(0, 2, 120))
    chk = mujoco_inverse(mech, x, xd, xdd)
    assert np.all(chk.mae < 0.01)
    assert np.all(chk.max_err < 1e-9)
    assert chk.residual < 1e-12


@pytest.mark.simulator
@pytest.mark.parametrize("key", ["I", "II_30", "III", "mixed_0_90_90"])
def test_mujoco_forward_drift(key):
    """Driven open loop by rrps' forces, MuJoCo (RK4, dt = 1e-4 s) follows the plan: after
    0.5 s the leg lengths are within 1 mm and the orientation within 0.01 rad."""
    from rrps.sim.verify import mujoco_forward

    mech = Mechanism(config=CONFIGS[key])
    fw = mujoco_forward(mech, smooth_motion(mech, 7), 0.5)
    assert fw.integrator == "RK4" and fw.timestep == 1e-4
    assert fw.drift_q < 1e-3 and fw.drift_R < 1e-2
