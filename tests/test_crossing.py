"""Crossing conditions and exact forces at t_s (rrps.crossing, rrps.planning.series_force)."""

import math

import numpy as np
import pytest

from rrps import crossing as cr
from rrps.paper import EQ34_Z
from rrps.planning import series_force
from rrps.rrps3.dynamics import inverse_dynamics
from rrps.rrps3.model import Configuration, Mechanism
from rrps.trajectory import PolynomialMotion

D = math.radians
III = Mechanism(config=Configuration.named("III"))
I_PAPER = Mechanism(config=Configuration.named("I", chart="paper"))


def _line_jet(x0, rates):
    jet = np.zeros((len(rates) + 1, 3))
    jet[0] = x0
    jet[1:, 1] = rates
    return jet


def test_taylor_coefficients_match_the_kernel():
    """The Cauchy-FFT coefficients of delta, sigma and q reproduce the kernel's values at
    nearby real times (an independent evaluation) to rounding."""
    m = PolynomialMotion(
        np.array([[0.1, 0.9, 0.33], [0.2, 0.5, 0.01], [0.0, -0.3, 0.0], [0.05, 0.1, 0.0]]),
        0.0,
        1.0,
        0.0,
    )
    tay = cr.motion_taylor(III, m, 0.4, order=30)
    for dt in (-0.02, 0.01, 0.03):
        x, xd, xdd = m(np.array([0.4 + dt]))
        ref = inverse_dynamics(III, x, xd, xdd)
        pw = dt ** np.arange(31)
        assert pw @ tay.delta == pytest.approx(ref.delta[0], rel=1e-10, abs=1e-14)
        assert np.allclose(pw @ tay.sigma, ref.sigma[0], rtol=1e-9, atol=1e-13)
        assert np.allclose(pw @ tay.q, ref.q[0], rtol=1e-12)


def test_order_of_the_zero():
    """Config III's theta = 60 deg (phi = 0, z = 3 sqrt(13)/32) is a simple zero of det A
    along theta; Config I's home pose in the paper's chart a double one (Section 5)."""
    tay = cr.motion_taylor(
        III, cr.jet_motion(1.0, _line_jet([0, D(60), EQ34_Z], [1.4, 0, 0])), 1.0, order=6
    )
    assert tay.order == 1
    tay = cr.motion_taylor(
        I_PAPER, cr.jet_motion(1.0, _line_jet([0, 0, 0], [2.0, 0, 0])), 1.0, order=6
    )
    assert tay.order == 2


def _residual(mech, x0, rates, rule="general", k=None):
    tay = cr.motion_taylor(mech, cr.jet_motion(1.0, _line_jet(x0, rates)), 1.0, order=6)
    return tay, cr.conditions(mech, tay, rule, 2.0, x_s=x0, k=k)


def test_config_III_condition_is_linear_in_the_acceleration():
    """n^T W_a = 0 fixes the acceleration at t_s for a given rate; the residual changes sign
    across that value and the paper's (1.42, 0.67) leave it unmet (Eq. 35)."""
    x0 = np.array([0, D(60), EQ34_Z])
    # the exact singular theta at this z (within 1e-12 of 60 deg)
    _, c_paper = _residual(III, x0, [1.42, 0.67, 9.1])
    assert not c_paper[0].met and c_paper[0].residual > 1.0
    from scipy.optimize import brentq

    def f(a):
        tay = cr.motion_taylor(III, cr.jet_motion(1.0, _line_jet(x0, [1.42, a, 0])), 1.0)
        return tay.sigma[0][0]

    a_star = brentq(f, 0, 200)
    _, c = _residual(III, x0, [1.42, a_star, 0.0])
    assert c[0].met
    assert 80 < a_star < 90  # gravity along the gained motion needs ~83 rad/s^2


def test_limit_equals_the_cauchy_mean_of_tau():
    """When the conditions hold tau is analytic through t_s, so tau(t_s) is the mean of tau
    over a circle around t_s (Cauchy's integral formula): an independent check of
    2 q sigma_k / delta_k (L'Hopital's rule)."""
    x0 = np.array([0.0, 0.0, 0.0])
    jet = _line_jet(x0, [2.46, 0.0, 1.0])  # Config I, paper's chart: accel 0 meets sigma_1 = 0
    mo = cr.jet_motion(1.0, jet)
    tay = cr.motion_taylor(I_PAPER, mo, 1.0, order=8)
    conds = cr.conditions(I_PAPER, tay, "general", 2.0)
    assert all(c.met for c in conds)
    import dataclasses

    from rrps.defaults import TOLERANCES

    strict = dataclasses.replace(TOLERANCES, met_rel=1e-300)  # tol= per call
    assert not all(c.met for c in cr.conditions(I_PAPER, tay, "general", 2.0, tol=strict))
    lim = cr.force_limit(tay)
    z = 1.0 + 0.02 * np.exp(2j * np.pi * np.arange(64) / 64)
    Wa, sig, dlt, q, _, _ = cr.evaluate(I_PAPER, *mo(z))
    mean = np.mean(2 * q * sig / dlt[:, None], axis=0)
    assert np.allclose(lim, mean.real, rtol=1e-8)
    assert np.max(np.abs(mean.imag)) < 1e-8


def test_series_force_joins_the_kernel_and_is_finite_at_ts():
    x0 = np.array([0.0, 0.0, 0.0])
    mo = cr.jet_motion(1.0, _line_jet(x0, [2.46, 0.0, 1.0]))
    tay = cr.motion_taylor(I_PAPER, mo, 1.0, order=20)
    dt = np.array([-2e-3, -1e-6, 0.0, 1e-6, 2e-3])
    tau = series_force(tay, dt, bounded=True)
    x, xd, xdd = mo(1.0 + dt[[0, 4]])
    direct = inverse_dynamics(I_PAPER, x, xd, xdd).tau
    assert np.allclose(tau[[0, 4]], direct, rtol=1e-7)
    assert np.all(np.isfinite(tau))
    assert np.allclose(tau[2], cr.force_limit(tay), rtol=1e-12)
    assert np.allclose(tau[1], tau[2], atol=1e-4) and np.allclose(tau[3], tau[2], atol=1e-4)


def test_unmet_condition_blows_up_like_the_residual_says():
    """Config III with the paper's values: tau ~ r / (t - t_s) with r the residual."""
    x0 = np.array([0, D(60), EQ34_Z])
    tay, c = _residual(III, x0, [1.42, 0.67, 9.1])
    tau = series_force(tay, np.array([1e-6, 1e-4, 0.0]), bounded=False)
    r = c[0].residual
    assert np.max(np.abs(tau[0])) * 1e-6 == pytest.approx(r, rel=1e-3)
    assert np.max(np.abs(tau[1])) * 1e-4 == pytest.approx(r, rel=2e-2)
    assert np.all(np.isinf(tau[2]))


def test_paper_rule_eq20_asks_tau_ts_zero_at_a_simple_zero():
    """At a simple zero (k = 1) the paper's Eq. 20 (sigma'(t_s) = 0) is not an
    indeterminate form: its residual is |2 q sigma_1 / delta_1|, the force at t_s itself."""
    x0 = np.array([0, D(60), EQ34_Z])
    tay, c = _residual(III, x0, [1.42, 83.32, 0.0], rule="paper")
    names = [x.name for x in c]
    assert names[0].startswith("Eq. 14") and names[2].startswith("Eq. 20")
    assert c[2].residual == pytest.approx(np.max(np.abs(cr.force_limit(tay))), rel=1e-9)
    assert c[2].power == 0 and not c[2].met
