"""Planned crossings (rrps.planning): both trajectory families, the NLP's gradients, the
status a plan gets, the optimiser against brute force, energy balance through t_s,
refusals, and the MuJoCo checks of a crossing."""

import math

import numpy as np
import pytest

from rrps.paper import EQ34_Z, PAPER_PLANS
from rrps.planning import Limits, PlanStatus, plan, single_dof_knots
from rrps.planning.planner import problems
from rrps.planning.settings import FEASIBLE
from rrps.rrps3.dynamics import energy, inverse_dynamics
from rrps.rrps3.model import Configuration, InputError, Mechanism
from rrps.singularity import LinePath
from rrps.trajectory import rest_to_rest

D = math.radians
I_PAPER = Mechanism(config=Configuration.named("I", chart="paper"))
II_30 = Mechanism(config=Configuration.named("II", alpha=D(30), beta=D(30)))
III = Mechanism(config=Configuration.named("III"))
III_FIX = (0.0, 0.0, EQ34_Z)
WIDE = {1: (D(0.5), D(120.0))}  # --bounds theta=0.5:120


def _knots(key, rate=None, accel=None, jerk=None, fixed=(0.0, 0.0, 0.0), times=None):
    P = PAPER_PLANS[key]
    return single_dof_knots(
        fixed, 1, [D(v) for v in P["through"]], times or P["times"], [rate], [accel], [jerk]
    )


@pytest.fixture(scope="module")
def plan_I():
    return plan(I_PAPER, _knots("I_54.7_paper", rate=2.46), (1,))


@pytest.fixture(scope="module")
def plan_III():
    """The issue's case: the paper's knots and times (0, 1, 2 s), every value free."""
    return plan(III, _knots("III", fixed=III_FIX), (1,))


@pytest.fixture(scope="module")
def plan_III_fast():
    """Single polynomial at times 0, 0.634, 1 s with theta in [0.5, 120] deg."""
    return plan(
        III,
        _knots("III", fixed=III_FIX, times=(0.0, 0.634, 1.0)),
        (1,),
        family="polynomial",
        bounds=WIDE,
    )


def _fine_check(pl):
    """max |tau| over the plan's fine grid (which holds t_s and t_s +/- 1e-6 s)."""
    s = pl.samples
    for c in pl.crossings:
        for d in (-1e-6, 0.0, 1e-6):
            assert np.any(np.abs(s.t - (c.t + d)) < 1e-12)
    return np.max(np.abs(s.tau))


def _static_floor(mech, pl):
    """The largest static force at the end poses, computed here independently."""
    x = pl.samples.x[[0, -1]]
    z = np.zeros_like(x)
    return np.max(np.abs(inverse_dynamics(mech, x, z, z).tau))


def _before(mech, x0, x1, T, ts):
    """Forces of the quintic rest-to-rest motion (no condition) at t_s - 1e-6 s."""
    mo = rest_to_rest(np.array(x0), np.array(x1), T)
    x, xd, xdd = mo(np.array([ts - 1e-3, ts - 1e-6]))
    return np.max(np.abs(inverse_dynamics(mech, x, xd, xdd).tau), axis=1)


def test_config_I_bounded_after_conditions(plan_I):
    c = plan_I.crossings[0]
    assert plan_I.family == "spline" and plan_I.status is PlanStatus.BOUNDED
    assert c.kind == "physical" and c.order == 2
    assert all(x.met for x in c.conditions)
    assert abs(c.jet[2][1]) < 1e-6  # the condition: theta-ddot(t_s) = 0 (Eq. 25 says 3.86)
    # planned by the convex core, whose C^3 spline pins the jet to the jerk: at this zero the
    # conditions and tau(t_s) need no more (the numerators vanish there); the continuity
    # of tau through t_s below checks it on the motion itself
    assert len(c.jet) == 4 and plan_I.solver["name"] == "convex (Clarabel)"
    peak = _fine_check(plan_I)
    assert np.isfinite(peak) and peak < 1.2 * _static_floor(I_PAPER, plan_I)
    assert not [o for o in plan_I.other if o.kind != "chart"]
    # continuous through t_s: tau(t_s +/- 1e-6) within 1e-3 N of the limit
    s = plan_I.samples
    near = np.abs(s.t - c.t) <= 1.5e-6
    assert np.max(np.abs(s.tau[near] - np.array(c.tau_ts))) < 1e-3


def test_config_I_unbounded_with_the_papers_acceleration():
    """Eq. 25's theta-ddot = 3.86 rad/s^2 leaves sigma_1 != 0: tau ~ r/(t - t_s), and the
    plan's status says it was forced."""
    pl = plan(
        I_PAPER,
        _knots("I_54.7_paper", 2.46, 3.86, -5.19),
        (1,),
        family="polynomial",
        force=True,
        optimise=False,
    )
    assert not pl.bounded and pl.status is PlanStatus.FORCED
    c = pl.crossings[0]
    assert c.tau_ts is None and not c.conditions[1].met
    s = pl.samples
    near = np.abs(s.t - c.t - 1e-6) < 1e-12
    assert np.max(np.abs(s.tau[near])) > 1e3


def test_config_III_spline_at_the_papers_times(plan_III):
    """The paper's times 0, 1, 2 s: a bounded spline crossing of det A = 0 at t_s only,
    inside the knots' range, with its peak beside the static lower bound."""
    pl = plan_III
    c = pl.crossings[0]
    assert pl.status is PlanStatus.BOUNDED and pl.bounded and pl.stroke_ok
    assert c.kind == "physical" and c.order == 1 and all(x.met for x in c.conditions)
    assert c.t == 1.0 and pl.duration == 2.0
    assert not [o for o in pl.other if o.kind != "chart"]
    th = pl.samples.x[:, 1]
    assert th.min() >= D(30) - 1e-4 * D(60) and th.max() <= D(90) + 1e-4 * D(60)
    floor = _static_floor(III, pl)
    assert pl.lower_bound == pytest.approx(floor, rel=1e-12)
    assert floor <= _fine_check(pl) < 2.5 * floor
    # before: the quintic rest-to-rest over the paper's path, no condition
    peaks = _before(III, [0, D(30), EQ34_Z], [0, D(90), EQ34_Z], 2.0, 1.0)
    assert peaks[1] > 100 * peaks[0] / 10  # ~1/distance: 1e-3 s -> 1e-6 s multiplies by ~1e3


def test_config_III_polynomial_at_the_papers_times_has_no_bounded_plan():
    """One polynomial through the paper's knots at 0, 1, 2 s: no choice of the free values
    crosses once within the knots' range: no_bounded_plan, with the smallest violation."""
    pl = plan(III, _knots("III", fixed=III_FIX), (1,), family="polynomial")
    assert pl.status is PlanStatus.NO_BOUNDED_PLAN
    assert pl.solver["violation"] > FEASIBLE and pl.solver["violated"]
    assert any("smallest violation" in n for n in pl.notes)


def test_config_III_polynomial_fast_bounded(plan_III_fast):
    pl = plan_III_fast
    assert pl.status is PlanStatus.BOUNDED and pl.family == "polynomial"
    assert pl.motion.degree == 11
    assert not [o for o in pl.other if o.kind != "chart"]
    th = pl.samples.x[:, 1]
    assert th.min() >= D(0.5) - 1e-3 and th.max() <= D(120) + 1e-3


def test_config_III_with_the_papers_rate():
    """Rate 1.42 rad/s fixed: the condition needs theta-ddot = 83.3 rad/s^2; the spline
    still crosses once (widening the bounds where the default leaves no plan)."""
    kn = _knots("III", rate=1.42, fixed=III_FIX)
    pl = plan(III, kn, (1,))
    if not pl.bounded:
        pl = plan(III, kn, (1,), bounds=WIDE)
    assert pl.status is PlanStatus.BOUNDED
    c = pl.crossings[0]
    assert c.jet[1][1] == 1.42 and 83.0 < c.jet[2][1] < 83.7
    assert not [o for o in pl.other if o.kind != "chart"]


def test_the_nlp_gradients_match_finite_differences(plan_III):
    """Every constraint row and the objective: exact gradients (complex step through the
    compiled kernel, the implicit-function sensitivity of the eliminated conditions, the
    envelope rule for the bounds) against central differences."""
    rng = np.random.default_rng(3)
    for family, kn in (
        ("spline", _knots("III", fixed=III_FIX)),
        ("polynomial", _knots("III", fixed=III_FIX, times=(0, 0.634, 1))),
    ):
        for objective in ("peak", "effort"):
            prob = problems(III, kn, (1,), family=family, objective=objective, bounds=WIDE)[0]
            u = 0.05 * rng.normal(size=len(prob.choice))
            w = np.concatenate([u, [prob.peak(u) / prob.F0] if objective == "peak" else [], [0.01]])
            g, G, groups = prob.rows(w)
            f, df = prob.objective_value(w)
            for i in range(len(w)):
                fd = _richardson(lambda v: prob.rows(v)[0], w, i)
                # the reference is noisy at ~1e-6: the eliminated values are solved to
                # 1e-3 of their tolerance, not to rounding; a wrong gradient is off by O(1)
                assert np.allclose(G[:, i], fd, rtol=1e-4, atol=1e-5 * max(1, np.abs(fd).max()))
                dfd = _richardson(lambda v: prob.objective_value(v)[0], w, i)
                assert df[i] == pytest.approx(dfd, rel=1e-4, abs=1e-8)


def _richardson(f, w, i, h=1e-5):
    """d f / d w_i by central differences with one Richardson step (error O(h^4))."""

    def central(hh):
        e = np.zeros(len(w))
        e[i] = hh
        return (np.asarray(f(w + e)) - np.asarray(f(w - e))) / (2 * hh)

    return (4 * central(h / 2) - central(h)) / 3


@pytest.mark.slow
def test_the_optimiser_against_brute_force(plan_III_fast):
    """Two free values (the rate and the jerk at t_s; the acceleration is solved from the
    condition): the peak the optimiser finds is within 1 % of the best of a fine grid of
    the same NLP, over the region where the grid finds feasible points."""
    kn = _knots("III", fixed=III_FIX, times=(0.0, 0.634, 1.0))
    prob = problems(III, kn, (1,), family="polynomial", bounds=WIDE)[0]
    assert len(prob.choice) == 2
    best = np.inf
    for r in np.linspace(6.4, 8.0, 33):
        for j in np.linspace(-1300.0, -850.0, 37):
            u = (np.array([r, j]) - prob.z0) / prob.scale
            if prob.violation(u)[0] <= FEASIBLE:
                best = min(best, prob.peak(u))
    assert np.isfinite(best)
    z = np.array([plan_III_fast.crossings[0].jet[1][1], plan_III_fast.crossings[0].jet[3][1]])
    found = prob.peak((z - prob.z0) / prob.scale)
    assert found <= 1.01 * best


def test_limits_are_a_constraint_and_the_check_fails_below_the_floor(plan_III):
    """A tau limit below the static lower bound: no plan can meet it (no_bounded_plan); a
    q-ddot limit the unconstrained plan breaks is met when imposed."""
    kn = _knots("III", fixed=III_FIX)
    low = plan(III, kn, (1,), limits=Limits(tau=(10.0, 10.0, 10.0)))
    assert low.lower_bound > 10.0 and low.status is PlanStatus.NO_BOUNDED_PLAN
    assert any("limit on tau exceeded" in n for n in low.notes)
    lim = 6.0
    assert np.max(np.abs(plan_III.samples.qdd)) > lim
    pl = plan(III, kn, (1,), limits=Limits(qdd=(lim,) * 3))
    assert pl.status is PlanStatus.BOUNDED
    assert np.max(np.abs(pl.samples.qdd)) <= lim * (1 + 1e-6)


@pytest.mark.slow
def test_minimum_time_under_limits():
    """objective = time: the shortest duration (<= the knots' 2 s) within a q-ddot limit;
    the limit is met and the duration is shorter than the given one."""
    kn = _knots("III", fixed=III_FIX)
    pl = plan(III, kn, (1,), objective="time", limits=Limits(qdd=(20.0,) * 3))
    assert pl.status is PlanStatus.BOUNDED and pl.duration < 2.0
    assert np.max(np.abs(pl.samples.qdd)) <= 20.0 * (1 + 1e-6)
    assert pl.objective["name"] == "time" and pl.objective["value"] == pytest.approx(pl.duration)
    with pytest.raises(InputError, match="objective = time"):
        plan(III, kn, (1,), objective="time")


@pytest.mark.slow
def test_free_ts_and_max_duration(plan_III):
    """--free-ts moves t_s between its neighbours; --max-duration chooses a duration up to
    the bound; both plans are bounded and no worse than the fixed timing (plan_III)."""
    from rrps.planning import PlannerSettings

    kn = _knots("III", fixed=III_FIX)
    base = plan_III
    quick = PlannerSettings(outer=4)  # four evaluations of the timing search, not ten
    free = plan(III, kn, (1,), free_ts=True, settings=quick)
    assert free.status is PlanStatus.BOUNDED and 0.0 < free.crossings[0].t < 2.0
    # the timing search compares the NLP's objective (the peak on its samples); the fine
    # check may differ from it by a fraction of a percent
    assert free.peak <= base.peak * 1.01
    short = plan(III, kn, (1,), max_duration=2.0, settings=quick)
    assert short.status is PlanStatus.BOUNDED and short.duration <= 2.0 + 1e-12


@pytest.mark.slow
def test_config_II_two_physical_crossings_bounded():
    """The paper's Config II path crosses two physical singularities (not theta = 0): one
    knot on each over 2 s, planned together with bounded forces."""
    from rrps.paper import paper_paths
    from rrps.planning import physical_knots

    case = [c for c in paper_paths() if c["key"] == "II_30_30"][0]
    pos, times = physical_knots(II_30, LinePath(1, case["lo"], case["hi"], case["fixed"]), 2.0)
    assert [round(math.degrees(v), 3) for v in pos[1:-1]] == [-31.209, 32.087]
    n = len(pos) - 2
    pl = plan(
        II_30, single_dof_knots((0, 0, 0), 1, pos, times, [None] * n, [None] * n, [None] * n), (1,)
    )
    assert len(pl.crossings) == 2 and all(c.bounded for c in pl.crossings)
    assert pl.status is PlanStatus.BOUNDED and np.isfinite(_fine_check(pl))
    # before: the same path at constant speed crosses them with unbounded forces
    peaks = _before(II_30, [0, D(-60), 0], [0, D(60), 0], 1.0, 0.3531)
    assert np.max(peaks) > 1e2


def test_chart_singularity_needs_no_condition():
    """Config II's theta = 0 is a chart singularity: the paper's own values (Eq. 28) give
    bounded forces there, and the planner says no condition was imposed."""
    pl = plan(
        II_30,
        _knots("II_30_30", 2.64, 4.89, -251.2),
        (1,),
        family="polynomial",
        force=True,
        optimise=False,
    )
    c = pl.crossings[0]
    assert c.kind == "chart" and c.bounded
    assert any("chart singularity" in n for n in pl.notes)
    # ... but the path crosses the physical singularities elsewhere, unconditioned
    assert [o for o in pl.other if o.kind == "physical"] and not pl.bounded
    assert pl.status is PlanStatus.NO_BOUNDED_PLAN


def test_contradicting_jerk_with_fixed_rate_and_accel_is_refused():
    """Config I: sigma_1 = 0 needs theta-ddot = 0; fixing 3.86 is refused, naming the
    condition and its residual; --force plans it and reports the unbounded forces."""
    with pytest.raises(
        InputError,
        match=r"condition sigma_1 = 0 \(residual 0\.01\d+ N s, "
        r"tolerance .*\) at t = 1 s cannot be met",
    ):
        plan(I_PAPER, _knots("I_54.7_paper", 2.46, 3.86, -5.19), (1,))


def test_paper_rule_cannot_be_met_in_config_III():
    """Eq. 20 at a simple zero would need tau(t_s) = 0: no rate, accel and jerk meet
    Eqs. 14, 18 and 20 together on the paper's path."""
    with pytest.raises(InputError, match="Eq. 20"):
        plan(III, _knots("III", fixed=III_FIX), (1,), rule="paper")


@pytest.mark.parametrize("key", ["plan_III", "plan_III_fast"])
def test_energy_balance_through_the_crossing(key, request):
    """The integral of tau . q-dot over the motion equals the change of K + U, with the
    forces through t_s from the series (Gauss-Legendre, panels split at t_s and at every
    spline breakpoint)."""
    pl = request.getfixturevalue(key)
    mo = pl.motion
    ts = pl.crossings[0].t
    xg, wg = np.polynomial.legendre.leggauss(10)
    cuts = getattr(mo, "breakpoints", [])
    edges = np.unique(np.concatenate([np.linspace(mo.t_start, mo.t_end, 201), [ts], cuts]))
    a, b = edges[:-1], edges[1:]
    t = ((b - a)[:, None] * (xg + 1) / 2 + a[:, None]).ravel()
    w = ((b - a)[:, None] * wg / 2).ravel()
    tau = pl.forces_at(t)
    x, xd, xdd = mo(t)
    qd = inverse_dynamics(III, x, xd, xdd).qd
    work = np.sum(w * np.sum(tau * qd, axis=1))
    scale = np.sum(w * np.abs(np.sum(tau * qd, axis=1)))
    x0, xd0, _ = mo(np.array([mo.t_start, mo.t_end]))
    K, U = energy(III, x0, xd0)
    assert work == pytest.approx((K[1] + U[1]) - (K[0] + U[0]), abs=1e-9 * scale)


def test_spline_is_smooth_enough_through_t_s(plan_III):
    """The spline is C^3 at every breakpoint (C^(k+2) at the simple zero): the pieces
    before and after t_s share x .. x''', so tau is continuous there."""
    mo = plan_III.motion
    for t in mo.breakpoints[1:-1]:
        left, right = mo.segment(t, -1).jet(t, 3), mo.segment(t, 1).jet(t, 3)
        assert np.allclose(left, right, rtol=1e-9, atol=1e-9 * np.abs(right).max())


@pytest.mark.simulator
@pytest.mark.parametrize("key", ["plan_III", "plan_III_fast"])
def test_mujoco_checks_the_crossing(key, request):
    """MuJoCo's inverse dynamics of each new plan agree (per-leg MAE < 0.01 N; the
    singular instant itself is excluded, where MuJoCo's split of its constraint forces is
    singular), and in closed loop (the crossing law, measured state) the platform follows
    the plan through the singular instant."""
    from rrps.report.reproduction import closed_loop_check, mujoco_inverse_plan

    pl = request.getfixturevalue(key)
    _, chk = mujoco_inverse_plan(III, pl, quick=True)
    assert np.all(chk.mae < 0.01)
    r, d = closed_loop_check(pl)
    assert r.success and np.max(r.R_err) < 1e-2, r.reason
    assert r.t[-1] > pl.crossings[0].t  # the simulated motion passes the singular instant


def test_clearance_catches_a_near_touch():
    """Up to 59 deg and back stays clear of the physical singularity at 60 deg (det J
    keeps its sign by its margin); up to 59.7 deg (0.96 % of |det J| at the start, within
    the 1 % margin) is a near-touch: no_bounded_plan, and a note says why."""

    def go(top):
        kn = single_dof_knots(III_FIX, 1, [D(30), D(top), D(30)], (0.0, 1.0, 2.0))
        return plan(III, kn, (1,), bounds={1: (D(20), D(59.95))})  # room above the knot

    clear = go(59.0)
    assert clear.status is PlanStatus.BOUNDED and not clear.crossings
    assert not [o for o in clear.other if o.kind != "chart"]
    near = go(59.7)
    assert near.status is PlanStatus.NO_BOUNDED_PLAN and near.solver["violation"] > FEASIBLE
    assert any("clearance margin" in n for n in near.notes)


def test_stroke_is_a_constraint_that_can_fail():
    """Leg 3 shortens to 0.3064 m near theta = 52 deg on the paper's path, between knots
    where it is longer (0.3173 m at 30 deg, 0.3079 m at 60 deg): with q_min = 0.307 m every
    motion along the path leaves the stroke, and the plan says so."""
    from rrps.rrps3.model import Params

    mech = Mechanism(Params(q_min=0.307), Configuration.named("III"))
    pl = plan(mech, _knots("III", fixed=III_FIX), (1,))
    assert pl.status is PlanStatus.NO_BOUNDED_PLAN and not pl.stroke_ok
    assert any("leave their stroke" in n for n in pl.notes)
    assert np.min(pl.samples.q) < 0.307


def test_tolerances_are_overridden_per_call():
    """PlannerSettings(tol=...) overrides rrps.defaults.TOLERANCES for one
    call. A knot 0.05 deg from Config III's physical zero (theta = 60 deg) is snapped onto
    it by default (snap 0.005 rad); with snap = 1e-6 rad it is not, and the plan then
    crosses det A = 0 where no condition holds."""
    import dataclasses

    from rrps.defaults import TOLERANCES
    from rrps.planning import PlannerSettings

    kn = single_dof_knots((0, 0, EQ34_Z), 1, [D(30), D(60.05), D(90)], (0.0, 1.0, 2.0))
    quick = dict(candidates=16, starts=2, finals=1, maxiter=40)
    snapped = plan(III, kn, (1,), settings=PlannerSettings(**quick))
    assert any("moved onto the zero of det A" in n for n in snapped.notes)
    assert snapped.crossings and snapped.status is PlanStatus.BOUNDED
    tight = dataclasses.replace(TOLERANCES, snap=1e-6)
    missed = plan(III, kn, (1,), settings=PlannerSettings(**quick, tol=tight))
    assert not missed.crossings and not any("moved onto" in n for n in missed.notes)
    assert missed.status is not PlanStatus.BOUNDED
    assert any(o.kind == "physical" for o in missed.other)
    assert TOLERANCES.snap == 0.005  # the defaults are untouched


def test_knot_ranges_are_refused_by_the_api():
    """The ranges the command line enforces live in the API, so Python
    users get the same one-line errors naming the field."""
    from rrps.errors import BadValue
    from rrps.planning import path_knots

    good = dict(fixed=(0, 0, 0), varied=[1], through=[[0.0, 0.5, 1.0]], times=[0, 1, 2])
    assert len(path_knots(**good)) == 3
    for change, field in (
        (dict(rates=[[1e4]]), "rate"),
        (dict(accels=[[-2e5]]), "accel"),
        (dict(varied=[1, 1], through=[[0, 1, 2]] * 2), "vary"),
        (dict(times=[0, 1, 1.0005]), "times"),
        (dict(times=[-1, 1, 2]), "times"),
    ):
        with pytest.raises(BadValue) as e:
            path_knots(**{**good, **change})
        assert e.value.field == field and "\n" not in str(e.value), str(e.value)
    with pytest.raises(InputError, match="outside the stroke"):  # the stroke refusal
        plan(III, single_dof_knots((0, 0, 0.9), 1, [D(30), D(60), D(90)], (0, 1, 2)), (1,))


def test_a_stalled_spline_is_solved_again_with_plain_pieces(monkeypatch):
    """planner._inner: a feasible spline result that stalled short of a local optimum
    (optimality above STALLED) is re-solved with plain Hermite pieces, and the better
    feasible result is kept; a converged one is not re-solved."""
    from dataclasses import fields, replace

    from rrps.planning import planner as P
    from rrps.planning.settings import STALLED
    from rrps.planning.solve import SolveResult

    def result(value, optimality, feasible=True):
        return SolveResult(np.zeros(1), value, feasible, 0.0, "", optimality=optimality)

    calls = []

    def fake(first):
        def solve(probs, solver, optimise):
            calls.append(probs)
            return ("spline", first) if len(calls) == 1 else ("plain", result(0.05, 1e-4))

        return solve

    monkeypatch.setattr(P, "_problems", lambda ctx, times: ctx.settings.breaks)
    ctx = P._Context(**{f.name: None for f in fields(P._Context)})
    ctx = replace(ctx, family="spline", optimise=True, settings=P.PlannerSettings())
    for first, want, solves in (
        (result(1.0, 10 * STALLED), "plain", 2),  # stalled
        (result(0.01, 10 * STALLED), "spline", 2),  # stalled, better
        (result(1.0, STALLED / 10), "spline", 1),  # converged
        (result(1.0, 1.0, False), "plain", 2),
    ):  # infeasible
        calls.clear()
        monkeypatch.setattr(P, "solve", fake(first))
        assert P._inner(ctx, [0.0, 1.0])[0] == want and len(calls) == solves
        assert calls[-1] == (0 if solves == 2 else ctx.settings.breaks)
