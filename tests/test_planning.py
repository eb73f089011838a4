"""Planned crossings (rrps.planning): bounded after the conditions, unbounded before,
energy balance through t_s, refusals, and the MuJoCo checks of a crossing."""

import math

import numpy as np
import pytest

from rrps.dynamics import energy
from rrps.model import Configuration, InputError, Mechanism
from rrps.paper import EQ34_Z, PAPER_PLANS
from rrps.planning import plan, single_dof_knots
from rrps.trajectory import rest_to_rest
from rrps.dynamics import inverse_dynamics

D = math.radians
I_PAPER = Mechanism(config=Configuration.named("I", chart="paper"))
II_30 = Mechanism(config=Configuration.named("II", alpha=D(30), beta=D(30)))
III = Mechanism(config=Configuration.named("III"))


def _knots(key, rate=None, accel=None, jerk=None, fixed=(0.0, 0.0, 0.0)):
    P = PAPER_PLANS[key]
    return single_dof_knots(fixed, 1, [D(v) for v in P["through"]], P["times"], [rate],
                            [accel], [jerk])


@pytest.fixture(scope="module")
def plan_I():
    return plan(I_PAPER, _knots("I_54.7_paper", rate=2.46), (1,))


@pytest.fixture(scope="module")
def plan_III():
    return plan(III, _knots("III", fixed=(0.0, 0.0, EQ34_Z)), (1,), free_times=True)


def _fine_check(pl):
    """max |tau| over the plan's fine grid (which holds t_s and t_s +/- 1e-6 s)."""
    s = pl.samples
    for c in pl.crossings:
        for d in (-1e-6, 0.0, 1e-6):
            assert np.any(np.abs(s.t - (c.t + d)) < 1e-12)
    return np.max(np.abs(s.tau))


def _before(mech, x0, x1, T, ts):
    """Forces of the quintic rest-to-rest motion (no condition) at t_s - 1e-6 s."""
    mo = rest_to_rest(np.array(x0), np.array(x1), T)
    x, xd, xdd = mo(np.array([ts - 1e-3, ts - 1e-6]))
    return np.max(np.abs(inverse_dynamics(mech, x, xd, xdd).tau), axis=1)


def test_config_I_bounded_after_conditions(plan_I):
    c = plan_I.crossings[0]
    assert c.kind == "physical" and c.order == 2
    assert all(x.met for x in c.conditions)
    assert abs(c.jet[2][1]) < 1e-6  # the condition: theta-ddot(t_s) = 0 (Eq. 25 says 3.86)
    peak = _fine_check(plan_I)
    assert np.isfinite(peak) and peak < 20
    assert plan_I.bounded and not plan_I.other
    # continuous through t_s: tau(t_s +/- 1e-6) within 1e-3 N of the limit
    s = plan_I.samples
    near = np.abs(s.t - c.t) <= 1.5e-6
    assert np.max(np.abs(s.tau[near] - np.array(c.tau_ts))) < 1e-3


def test_config_I_unbounded_with_the_papers_acceleration():
    """Eq. 25's theta-ddot = 3.86 rad/s^2 leaves sigma_1 != 0: tau ~ r/(t - t_s)."""
    pl = plan(I_PAPER, _knots("I_54.7_paper", 2.46, 3.86, -5.19), (1,), force=True,
              optimise=False)
    assert not pl.bounded
    c = pl.crossings[0]
    assert c.tau_ts is None and not c.conditions[1].met
    s = pl.samples
    near = np.abs(s.t - c.t - 1e-6) < 1e-12
    assert np.max(np.abs(s.tau[near])) > 1e3


def test_config_III_bounded_after_unbounded_before(plan_III):
    c = plan_III.crossings[0]
    assert c.kind == "physical" and c.order == 1 and all(x.met for x in c.conditions)
    assert plan_III.bounded and plan_III.stroke_ok
    assert not [o for o in plan_III.other if o.kind != "chart"]
    assert _fine_check(plan_III) < 100
    # before: the quintic rest-to-rest over the paper's path, no condition
    peaks = _before(III, [0, D(30), EQ34_Z], [0, D(90), EQ34_Z], 2.0, 1.0)
    assert peaks[1] > 100 * peaks[0] / 10  # ~1/distance: 1e-3 s -> 1e-6 s multiplies by ~1e3


@pytest.mark.slow
def test_config_II_two_physical_crossings_bounded():
    """The paper's Config II path crosses two physical singularities (not theta = 0): one
    knot on each, planned together (degree 15) with bounded forces."""
    from rrps.report import _physical_knots
    from rrps.paper import paper_paths

    case = [c for c in paper_paths() if c["key"] == "II_30_30"][0]
    pos, times = _physical_knots(II_30, case)
    assert [round(math.degrees(v), 3) for v in pos[1:-1]] == [-31.209, 32.087]
    n = len(pos) - 2
    pl = plan(II_30, single_dof_knots((0, 0, 0), 1, pos, times, [None] * n, [None] * n,
                                      [None] * n), (1,), free_times=True)
    assert pl.motion.degree == 15
    assert len(pl.crossings) == 2 and all(c.bounded for c in pl.crossings)
    assert pl.bounded and np.isfinite(_fine_check(pl))
    # before: the same path at constant speed crosses them with unbounded forces
    peaks = _before(II_30, [0, D(-60), 0], [0, D(60), 0], 1.0, 0.3531)
    assert np.max(peaks) > 1e2


def test_chart_singularity_needs_no_condition():
    """Config II's theta = 0 is a chart singularity: the paper's own values (Eq. 28) give
    bounded forces there, and the planner says no condition was imposed."""
    pl = plan(II_30, _knots("II_30_30", 2.64, 4.89, -251.2), (1,), force=True, optimise=False)
    c = pl.crossings[0]
    assert c.kind == "chart" and c.bounded
    assert any("chart singularity" in n for n in pl.notes)
    # ... but the path crosses the physical singularities elsewhere, unconditioned
    assert [o for o in pl.other if o.kind == "physical"] and not pl.bounded


def test_contradicting_jerk_with_fixed_rate_and_accel_is_refused():
    """Config I: sigma_1 = 0 needs theta-ddot = 0; fixing 3.86 is refused, naming the
    condition and its residual; --force plans it and reports the unbounded forces."""
    with pytest.raises(InputError, match=r"condition sigma_1 = 0 \(residual 0\.01\d+ N s, "
                                         r"tolerance .*\) at t = 1 s cannot be met"):
        plan(I_PAPER, _knots("I_54.7_paper", 2.46, 3.86, -5.19), (1,))


def test_paper_rule_cannot_be_met_in_config_III():
    """Eq. 20 at a simple zero would need tau(t_s) = 0: no rate, accel and jerk meet
    Eqs. 14, 18 and 20 together on the paper's path."""
    with pytest.raises(InputError, match="Eq. 20"):
        plan(III, _knots("III", fixed=(0.0, 0.0, EQ34_Z)), (1,), rule="paper")


def test_energy_balance_through_the_crossing(plan_III):
    """The integral of tau . q-dot over the motion equals the change of K + U, with the
    forces through t_s from the series (Gauss-Legendre, panels split at t_s)."""
    mo = plan_III.motion
    ts = plan_III.crossings[0].t
    xg, wg = np.polynomial.legendre.leggauss(10)
    edges = np.unique(np.concatenate([np.linspace(mo.t_start, mo.t_end, 201), [ts]]))
    a, b = edges[:-1], edges[1:]
    t = ((b - a)[:, None] * (xg + 1) / 2 + a[:, None]).ravel()
    w = ((b - a)[:, None] * wg / 2).ravel()
    tau = plan_III.forces_at(t)
    x, xd, xdd = mo(t)
    qd = inverse_dynamics(III, x, xd, xdd).qd
    work = np.sum(w * np.sum(tau * qd, axis=1))
    scale = np.sum(w * np.abs(np.sum(tau * qd, axis=1)))
    x0, xd0, _ = mo(np.array([mo.t_start, mo.t_end]))
    K, U = energy(III, x0, xd0)
    assert work == pytest.approx((K[1] + U[1]) - (K[0] + U[0]), abs=1e-9 * scale)


def test_free_values_are_chosen_to_lower_the_peak(plan_I):
    """Leaving the rate free too never does worse than the paper's rate."""
    free = plan(I_PAPER, _knots("I_54.7_paper"), (1,))
    assert free.bounded
    assert np.max(free.tau_max) <= np.max(plan_I.tau_max) + 1e-6


@pytest.mark.simulator
def test_mujoco_checks_the_crossing(plan_III):
    """MuJoCo's inverse dynamics of the planned crossing agree (per-leg MAE < 0.01 N; the
    singular instant itself is excluded, where MuJoCo's split of its constraint forces is
    singular), and a forward run driven open loop by the planned forces crosses with the
    platform following the plan."""
    from rrps import verify as ver

    s = plan_III.samples
    keep = s.t != plan_III.crossings[0].t
    idx = np.nonzero(keep)[0][::8]
    chk = ver.mujoco_inverse(III, s.x[idx], s.xd[idx], s.xdd[idx], tau_rrps=s.tau[idx])
    assert np.all(chk.mae < 0.01)
    fw = ver.mujoco_forward(III, plan_III.motion, plan_III.motion.t_end,
                            tau_fn=plan_III.forces_at)
    assert fw.drift_q < 1e-4 and fw.drift_R < 1e-3
    th = fw.t  # the simulated motion passes the singular instant
    assert th[-1] > plan_III.crossings[0].t
