"""The convex planner (rrps.planning.timelaw, rrps.planning.convex): its certificate
against brute force and against feasible plans, the targets it meets, its determinism, and
its proof of infeasibility."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from rrps.paper import EQ34_Z
from rrps.planning import Limits, PlannerSettings, PlanStatus, plan, single_dof_knots
from rrps.planning.timelaw import LawStatus, Station, TimeLawPath, best_time_law
from rrps.rrps3.builtin import as_model
from rrps.rrps3.dynamics import inverse_dynamics
from rrps.rrps3.model import Configuration, Mechanism

D = math.radians
III = Mechanism(config=Configuration.named("III"))
III_FIX = (0.0, 0.0, EQ34_Z)


def _paper_knots(times=(0.0, 1.0, 2.0), through=(30.0, 60.0, 90.0)):
    return single_dof_knots(III_FIX, 1, [D(v) for v in through], times, [None], [None], [None])


@pytest.fixture(scope="module")
def convex_III():
    return plan(III, _paper_knots(), (1,))


def test_config_III_meets_its_target_with_a_tight_certificate(convex_III):
    """Config III, 30 -> 60 -> 90 deg at 0, 1, 2 s inside [30, 90] deg: a plan of at most
    21.0 N whose certified lower bound (over every monotone time law along this path and
    timing) is within 1.2 % of it; the grid converged to 0.1 %; the crossing conditions
    hold; the forces rise and fall about once per leg (the multi-start plan swung four
    times)."""
    pl = convex_III
    c = pl.certificate
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    assert pl.peak <= 21.0
    assert c["status"] == "optimal" and c["lower_bound_N"] <= pl.peak
    assert c["gap_rel"] <= 0.012 and c["grid_change_rel"] < 1e-3
    assert all(r.met for cr in pl.crossings for r in cr.conditions)
    assert np.all(pl.ripple < 1.5)
    # monotone, 30 -> 60 -> 90 deg, never back (to 1e-6 rad: the spline's interpolation
    # of the law near its ends)
    th = pl.samples.x[:, 1]
    assert D(30) - 1e-6 <= th.min() and th.max() <= D(90) + 1e-6
    assert np.all(np.diff(th) >= -1e-6)
    # where the least peak needs less time than the knots give, the plan says so
    waits = [w for w in pl.solver["waits_s"] if w > 0.01 * pl.duration]
    assert bool(waits) == any("waits at rest" in n for n in pl.notes)


def test_dual_bound_is_below_every_feasible_plan(convex_III):
    """The certificate is a lower bound: the multi-start NLP's bounded plan of the same
    question (another family member, found another way) never peaks below it."""
    other = plan(III, _paper_knots(), (1,), settings=PlannerSettings(method="multistart"))
    assert other.status is PlanStatus.BOUNDED
    assert convex_III.certificate["lower_bound_N"] <= other.peak
    assert convex_III.peak <= other.peak


def _rest_to_rest(c1, c2, tau):
    """s/L on [0, 1]: the quintic rest-to-rest law plus two shapes that keep rest at both
    ends (zero rate and acceleration), and its first two derivatives."""
    P = np.polynomial.Polynomial
    base = P([0, 0, 0, 10, -15, 6])
    w = P([0, 0, 0, 1]) * P([1, -1]) ** 3
    law = base + c1 * w + c2 * w * P([0, 1])
    return law(tau), law.deriv(1)(tau), law.deriv(2)(tau)


def _members(x0, L, T, tt):
    """(x, x-dot, x-ddot) on the samples tt (s / T) of every monotone member of the 41 x 41
    rest-to-rest family (:func:`_rest_to_rest`) moving theta by L in T."""
    for c1 in np.linspace(-6.0, 6.0, 41):
        for c2 in np.linspace(-6.0, 6.0, 41):
            s, sd, sdd = _rest_to_rest(c1, c2, tt)
            if np.any(sd < -1e-12):
                continue
            x = np.tile(x0, (len(tt), 1))
            x[:, 1] += L * s
            xd, xdd = np.zeros_like(x), np.zeros_like(x)
            xd[:, 1], xdd[:, 1] = L * sd / T, L * sdd / T**2
            yield x, xd, xdd


def test_certificate_against_brute_force():
    """A small case with no singularity, Config III 30 -> 50 deg in 1 s at rest at both
    ends: a fine grid (41 x 41) over two free values of a rest-to-rest family. No monotone
    member of it peaks below the certified bound, and the convex plan is at least as good
    as the best member (to the grid's 0.1 %)."""
    L, T = D(20), 1.0
    path = TimeLawPath(
        np.array([0.0, D(30), EQ34_Z]),
        np.array([0.0, 1.0, 0.0]),
        (Station(0.0, 0.0), Station(L, T)),
    )
    tt = np.linspace(0.0, 1.0, 801)
    best = min(
        float(np.max(np.abs(inverse_dynamics(III, *m).tau))) for m in _members(path.x0, L, T, tt)
    )
    static = float(
        np.max(np.abs(inverse_dynamics(III, path.x0[None], np.zeros((1, 3)), np.zeros((1, 3))).tau))
    )
    cert, law = best_time_law(as_model(III), path, static, slack=0.0)
    assert cert.status is LawStatus.OPTIMAL and law.status is LawStatus.OPTIMAL
    assert cert.bound <= best
    assert law.F <= best * (1 + 1e-3)
    # the second stage (smoothing) gives up at most its slack, 1 %
    _, smooth = best_time_law(as_model(III), path, static, slack=0.01)
    assert law.F <= smooth.F <= law.F * 1.01 * (1 + 1e-9)


@pytest.mark.slow
def test_same_plan_in_two_processes_and_under_one_ulp():
    """Deterministic by construction: the plan's peak and certificate agree to 1e-9 in a
    fresh process, and a one-ulp change of the singular knot's time and of the last knot's
    place moves the peak by at most 1e-6 relative."""
    code = (
        "import json, math; from rrps.rrps3.model import Configuration, Mechanism; "
        "from rrps.paper import EQ34_Z; from rrps.planning import plan, single_dof_knots; "
        "m = Mechanism(config=Configuration.named('III')); "
        "k = single_dof_knots((0, 0, EQ34_Z), 1, [math.radians(v) for v in (30, 60, 90)],"
        " (0, 1, 2), [None], [None], [None]); p = plan(m, k, (1,)); "
        "print(json.dumps([p.peak, p.certificate['lower_bound_N']]))"
    )
    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True
            ).stdout
        )
        for _ in range(2)
    ]
    assert runs[0] == pytest.approx(runs[1], rel=1e-9)
    ref = runs[0][0]
    up = np.nextafter(1.0, 2.0)
    moved_t = plan(III, _paper_knots(times=(0.0, up, 2.0)), (1,))
    moved_x = plan(
        III,
        single_dof_knots(
            III_FIX, 1, [D(30), D(60), np.nextafter(D(90), 2)], (0, 1, 2), [None], [None], [None]
        ),
        (1,),
    )
    for pl in (moved_t, moved_x):
        assert pl.peak == pytest.approx(ref, rel=1e-6)


def test_a_limit_that_forbids_a_bounded_crossing_is_found():
    """q-ddot <= 5 m/s^2 on the paper's path and timing: the least peak doubles with every
    doubling of the grid (as 1/h), so no bounded monotone motion meets it; the plan says
    so instead of reporting a kilonewton peak as bounded."""
    pl = plan(III, _paper_knots(), (1,), limits=Limits(qdd=(5.0,) * 3))
    assert pl.status is not PlanStatus.BOUNDED
    assert pl.certificate["status"] == "infeasible"
    assert "grows as the grid is refined" in pl.certificate["reason"]


def test_infeasible_limits_get_a_proof():
    """A tau limit below the static force: the convex core proves no monotone motion along
    the path meets it, the plan says so and is not bounded (the CLI exits 3)."""
    pl = plan(III, _paper_knots(), (1,), limits=Limits(tau=(10.0,) * 3))
    assert pl.status is PlanStatus.NO_BOUNDED_PLAN
    assert pl.certificate["status"] == "infeasible"
    assert "static force at the end poses alone is 15.19 N" in pl.certificate["reason"]
    assert any(n.startswith("the convex core proves") for n in pl.notes)


def test_a_time_limit_below_the_static_force_gets_a_proof():
    """The shortest crossing under |tau| <= 10 N, below the 15.19 N the end poses hold:
    the convex core proves no monotone motion along the path meets it, however long."""
    path = TimeLawPath(
        np.array([0.0, D(30), EQ34_Z]),
        np.array([0.0, 1.0, 0.0]),
        (Station(0.0, 0.0), Station(D(30), 1.0, True), Station(D(60), 2.0)),
    )
    cert, law = best_time_law(
        as_model(III), path, 15.19, limits={"tau": (10.0,) * 3}, objective="time"
    )
    assert cert.status is LawStatus.INFEASIBLE and law.status is not LawStatus.OPTIMAL
    assert "however long it takes" in cert.reason


def test_a_tightened_limit_holds_on_the_fine_check():
    """A q-ddot limit the unconstrained plan breaks (6 m/s^2) is met on the 4001 samples,
    and the certificate's bound rises above the unconstrained one (the limit costs)."""
    free = plan(III, _paper_knots(), (1,))
    pl = plan(III, _paper_knots(), (1,), limits=Limits(qdd=(6.0,) * 3))
    assert np.max(np.abs(free.samples.qdd)) > 6.0
    assert pl.status is PlanStatus.BOUNDED
    assert np.max(np.abs(pl.samples.qdd)) <= 6.0 * (1 + 1e-3)
    assert pl.certificate["lower_bound_N"] >= free.certificate["lower_bound_N"] * (1 - 1e-6)


def _shortest_member(tau_1s, G, limit):
    """The least duration T at which a rest-to-rest member's samples stay within the force
    limit: tau(T) = G + (tau(1 s) - G) / T^2 (rates scale as 1/T, accelerations 1/T^2)."""
    inertial = tau_1s - G
    need = np.where(inertial > 0, inertial / (limit - G), -inertial / (limit + G))
    return float(np.sqrt(np.max(need)))


def test_shortest_duration_against_brute_force():
    """The time objective's certificate on the small case of the brute force above (Config
    III 30 -> 50 deg at rest, |tau| <= 1.3 x the largest static force on the path): the
    shortest duration of
    every monotone member of the 41 x 41 rest-to-rest family (computed exactly: forces are
    static + inertial / T^2) is never below the certified shortest duration, and the convex
    plan's law is at least as fast as the fastest member (to the grid's 0.1 %)."""
    L = D(20)
    path = TimeLawPath(
        np.array([0.0, D(30), EQ34_Z]),
        np.array([0.0, 1.0, 0.0]),
        (Station(0.0, 0.0), Station(L, 1.0)),
    )
    tt = np.linspace(0.0, 1.0, 801)
    x = np.tile(path.x0, (len(tt), 1))
    zero = np.zeros_like(x)
    x[:, 1] += L * tt
    static = float(np.max(np.abs(inverse_dynamics(III, x, zero, zero).tau)))
    limit, best = 1.3 * static, math.inf
    for c1 in np.linspace(-6.0, 6.0, 41):
        for c2 in np.linspace(-6.0, 6.0, 41):
            s, sd, sdd = _rest_to_rest(c1, c2, tt)
            if np.any(sd < -1e-12):
                continue
            x[:, 1] = path.x0[1] + L * s
            xd, xdd = zero.copy(), zero.copy()
            xd[:, 1], xdd[:, 1] = L * sd, L * sdd
            tau = inverse_dynamics(III, x, xd, xdd).tau
            G = inverse_dynamics(III, x, zero, zero).tau
            best = min(best, _shortest_member(tau, G, limit))
    cert, law = best_time_law(
        as_model(III), path, static, slack=0.0, limits={"tau": (limit,) * 3}, objective="time"
    )
    assert cert.status is LawStatus.OPTIMAL and law.status is LawStatus.OPTIMAL
    assert cert.bound <= best
    assert law.duration <= best * (1 + 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("limit", [30.0, 50.0])
def test_minimum_time_crossing(limit):
    """Config III 30 -> 60 -> 90 deg, at rest at both ends, as fast as |tau| <= limit
    allows: bounded, the crossing conditions met, the limit held on the 4001-sample check,
    the duration above the certified shortest and within 3 % (30 N) or 4 % (50 N) of it
    (measured 2.6 % and 3.3 %: the re-solves that hold the limit between the grid's nodes
    cost most of it), and
    MuJoCo's inverse dynamics of the motion agree to 0.01 N per leg."""
    from rrps.report.reproduction import mujoco_inverse_plan

    pl = plan(III, _paper_knots(), (1,), objective="time", limits=Limits(tau=(limit,) * 3))
    c = pl.certificate
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    assert all(r.met for cr in pl.crossings for r in cr.conditions)
    assert np.max(np.abs(pl.samples.tau)) <= limit * (1 + 1e-3)
    assert c["status"] == "optimal" and c["shortest_duration_s"] <= pl.duration
    assert c["gap_rel"] <= (0.03 if limit == 30.0 else 0.04)
    _, chk = mujoco_inverse_plan(III, pl)
    assert np.all(chk.mae < 0.01)


def test_a_free_duration_is_planned_by_the_convex_core(convex_III):
    """--max-duration 2 s on the paper's path: the knots' times are free, so the program
    is a relaxation of the one at 0, 1, 2 s: its certified bound is no higher, the plan
    takes at most 2 s (the least time among the plans of least peak) and no longer waits
    at rest, and it peaks within its slack of the fixed-time plan's optimum."""
    pl = plan(III, _paper_knots(), (1,), max_duration=2.0)
    c, fixed = pl.certificate, convex_III.certificate
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    assert c["lower_bound_N"] <= fixed["lower_bound_N"] * (1 + 1e-6)
    assert pl.duration <= 2.0 and pl.solver["waits_s"] == [0.0, 0.0]
    assert pl.peak <= convex_III.peak * (1 + 1e-3)


II_30 = Mechanism(config=Configuration.named("II"))
II_KNOTS = [D(v) for v in (-60.0, -31.2089822351, 32.0869632876, 60.0)]


@pytest.mark.parametrize("times", [(0.0, 0.875, 1.209, 2.0), (0.0, 0.48, 1.535, 2.0)])
def test_two_crossings_at_their_times(times):
    """Config II 30/30 through both physical singularities: the stretch between the two
    crossings cannot wait at rest, so it must take its time although the least peak would
    run through it sooner (at the reproduction's times 0.48 and 1.535 s it reaches the
    second crossing at 1.003 s). The convex plan crosses each at its time (to 1e-3 of the
    duration), at most 71.2 N (the target at the first timing), within 2 % of the
    certified bound."""
    pl = plan(
        II_30,
        single_dof_knots((0.0, 0.0, 0.0), 1, II_KNOTS, times, [None] * 2, [None] * 2, [None] * 2),
        (1,),
    )
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    got = sorted(c.t for c in pl.crossings)
    assert got == pytest.approx(times[1:3], abs=2e-3)
    assert pl.peak <= 71.2 and pl.certificate["gap_rel"] <= 0.02


def test_without_slack_the_plan_meets_its_bound_and_still_takes_its_times():
    """--peak-slack 0: no smoothing stage, so the plan is the plan program's optimum on
    the fine samples, within 0.5 % of the certified bound (Configuration III: measured
    0.20 %; with the default 1 % slack, spent on a smoother force, 1.02 %): what a local
    polish could still gain. Through two crossings the stretch between them must still
    take its time, so the second stage runs there with a slack of 1e-6: Configuration II
    30/30 stays with the convex core, within 1 % of its bound (before, the plan ran
    through that stretch early, was refused, and the NLP gave 101.8 N)."""
    flat = PlannerSettings(peak_slack=0.0)
    pl = plan(III, _paper_knots(), (1,), settings=flat)
    assert pl.status is PlanStatus.BOUNDED and pl.certificate["gap_rel"] <= 0.005
    times = (0.0, 0.48, 1.535, 2.0)
    two = plan(
        II_30,
        single_dof_knots((0.0, 0.0, 0.0), 1, II_KNOTS, times, [None] * 2, [None] * 2, [None] * 2),
        (1,),
        settings=flat,
    )
    assert two.status is PlanStatus.BOUNDED and two.solver["name"] == "convex (Clarabel)"
    assert sorted(c.t for c in two.crossings) == pytest.approx(times[1:3], abs=2e-3)
    assert two.certificate["gap_rel"] <= 0.01, two.certificate


I_PAPER = Mechanism(config=Configuration.named("I", chart="paper"))


@pytest.mark.slow
def test_a_zero_of_order_two_is_planned_by_the_convex_core():
    """Configuration I (paper chart), -90 -> 0 -> 90 deg at 0, 1, 2 s: theta = 0 is a zero
    of det A of order 2, whose conditions (sigma_0 = 0 holds by itself, sigma_1 = 0 needs
    s-ddot = 0 there) and force limit depend on the law's jet only to the jerk, so the
    convex core takes it: bounded, both conditions met on the motion's Taylor series, a
    certified bound at least the static floor (8.143 N) and within 1 % of the peak, a peak
    no higher than the multi-start NLP's in the same run, and MuJoCo's inverse dynamics
    agreeing to 0.01 N per leg."""
    from rrps.report.reproduction import mujoco_inverse_plan

    kn = single_dof_knots(
        (0.0, 0.0, 0.0), 1, [D(-90), 0.0, D(90)], (0.0, 1.0, 2.0), [None], [None], [None]
    )
    pl = plan(I_PAPER, kn, (1,))
    c = pl.certificate
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    assert pl.crossings[0].order == 2 and all(r.met for r in pl.crossings[0].conditions)
    assert c["static_floor_N"] <= c["lower_bound_N"] * (1 + 1e-9) <= pl.peak
    assert c["gap_rel"] <= 0.01
    nlp = plan(I_PAPER, kn, (1,), settings=PlannerSettings(method="multistart"))
    assert nlp.status is PlanStatus.BOUNDED and pl.peak <= nlp.peak
    _, chk = mujoco_inverse_plan(I_PAPER, pl)
    assert np.all(chk.mae < 0.01)


def test_the_planner_table_row_puts_the_nlp_beside_the_certificate():
    """The planner table's row of Configuration III at the paper's rate 1.42 rad/s (the
    report's, with --full): the multi-start NLP's feasible plan peaks above the convex
    core's certified bound (the certificate holds for it), and here higher than the convex
    plan (the issue measured 216 to 221 N against about 146 N reachable)."""
    from rrps.report import reproduction as rp

    case = next(c for c in rp.planner_cases() if c[0] == "III_rate_1.42")
    row = rp.planner_row(*case, compare=True)
    assert row["certified_bound_N"] <= row["peak_N"] <= 149.0
    assert row["multistart_peak_N"] >= row["certified_bound_N"]
    assert row["multistart_peak_N"] > row["peak_N"] and row["multistart_s"] > 0


def test_the_five_bars_forces_rise_and_fall_once():
    """The five-bar, which has no static force at its rest ends: the convex plan is
    bounded, certified within 12 % (measured 11.0 %), and each motor's torque rises and
    falls about once (ripple at most 1.2; measured 1.03). Its second stage smooths the
    torque everywhere but across the rest intervals, where the torque must rise from 0 to
    near the peak over the grid's shortest interval: weighed there, Clarabel stopped at
    its iteration limit and the torque swung (ripple 1.95), which this test catches; the
    rows of the Configuration III plans, whose rest ends hold the static force, keep the
    term (their peaks are pinned in the reproduction's rows)."""
    from rrps.report import reproduction as rp

    _, mech, knots, varied, kw = next(c for c in rp.planner_cases() if c[0] == "five_bar")
    pl = plan(mech, knots, varied, **kw)
    c = pl.certificate
    assert pl.status is PlanStatus.BOUNDED and c["status"] == "optimal"
    assert c["lower_bound_N"] <= pl.peak and c["gap_rel"] <= 0.12
    assert np.all(np.asarray(pl.ripple) <= 1.2), pl.ripple
    assert c["static_floor_N"] == 0.0  # the rest ends' static torque


def test_least_effort_against_brute_force():
    """The effort objective on the small case of the brute force above (Config III
    30 -> 50 deg in 1 s at rest at both ends): the certified least effort (the integral
    of |tau|^2 dt over the motion; it counts no time at rest) is below every monotone
    member of the 41 x 41 rest-to-rest family, and the convex plan's effort on its fine
    samples (a wait at rest included) is at most the best member's (to 0.5 %: the
    grid and the samples' trapezoid rule) and the multi-start NLP's (measured: 209.4
    against 217.7 N^2 s, the bound 67.3 N^2 s)."""
    L = D(20)
    x0 = np.array([0.0, D(30), EQ34_Z])
    tt = np.linspace(0.0, 1.0, 2001)
    best = min(
        float(np.trapezoid(np.sum(inverse_dynamics(III, *m).tau ** 2, axis=1), tt))
        for m in _members(x0, L, 1.0, tt)
    )
    kn = single_dof_knots(x0, 1, [D(30), D(50)], (0.0, 1.0))
    pl = plan(III, kn, (1,), objective="effort")
    c = pl.certificate
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    assert c["status"] == "optimal" and c["least_effort_N2s"] <= best
    assert pl.objective["value"] <= best * 1.005
    assert c["effort_N2s"] == pl.objective["value"]
    # the planner made the multi-start NLP's plan too and kept the one of less effort;
    # the certified bound is below that one as well
    note = next(n for n in pl.notes if n.startswith("least effort: the multi-start NLP's"))
    other = float(note.split("takes ")[1].split(" ")[0])
    assert c["least_effort_N2s"] <= pl.objective["value"] <= other


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_fixed_rate_accel_and_jerk_at_an_interior_knot(sign):
    """Config III 30 -> 40 -> 50 deg (and back the other way) at 0, 1, 2 s with the rate,
    acceleration and jerk of theta fixed at the middle knot: the convex core plans it
    (s-ddot fixed is linear; the jerk, a' s-dot, is with the rate fixed) and the motion
    has exactly those values at t = 1 s; a fixed jerk with a free rate goes to the NLP."""
    thr = [D(30), D(40), D(50)][:: int(sign)]
    vals = (0.2 * sign, -0.1 * sign, 0.5 * sign)
    kn = single_dof_knots(III_FIX, 1, thr, (0.0, 1.0, 2.0), [vals[0]], [vals[1]], [vals[2]])
    pl = plan(III, kn, (1,))
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    for j, want in enumerate(vals, start=1):
        assert pl.motion.derivative(1.0, j)[0][1] == pytest.approx(want, abs=1e-9)
    assert pl.certificate["lower_bound_N"] <= pl.peak
    free_rate = single_dof_knots(III_FIX, 1, thr, (0.0, 1.0, 2.0), [None], [None], [vals[2]])
    from rrps.planning.convex import unsupported
    from rrps.planning.planner import _context

    ctx = _context(as_model(III), free_rate, (1,))[0]  # the planner's stages take the model
    assert "a fixed jerk and a free rate" in unsupported(ctx)


def test_the_full_report_puts_the_nlp_beside_each_crossing():
    """`rrps reproduce --full`: the planner table's row of a crossing (here III, from its
    families row) gains the multi-start NLP's plan of the same knots, which peaks at or
    above the certified bound."""
    from rrps.report import reproduction as rp
    from rrps.report.run import _planner_rows
    from rrps.rrps3.model import Params

    mech, kn = rp.case_question(Params(), "III")
    pl = plan(mech, kn, (1,))
    fam = [
        {
            "case": "III",
            "label": "III",
            "family": "spline",
            "peak_N": pl.peak,
            "certified_bound_N": pl.certificate["lower_bound_N"],
            "gap_rel": 0.0,
            "static_lower_bound_N": pl.lower_bound,
            "ripple": [1.0] * 3,
            "planning_s": 0.1,
        }
    ]
    nlp = {"III": rp.multistart(mech, kn, (1,), {}, **rp.CASE_SETTINGS.get("III", {}))}
    (row,) = _planner_rows(fam, [], nlp)
    assert row["multistart_peak_N"] >= row["certified_bound_N"] and row["multistart_s"] > 0


@pytest.mark.slow
def test_several_coordinates_move_along_the_curve_through_the_knots():
    """Config III, theta 30 -> 60 -> 90 deg and z 0.33799 -> 0.33799 -> 0.32 m at 0, 1, 2
    s: the convex core plans along the C^3 curve through the knots (its note says the
    certificate holds for that curve): bounded, the condition met, within 2 % of the
    certified bound, z never outside the knots' range (the shape-preserving slopes; to
    the planner's bounds tolerance, 1e-4 of the range: the motion follows the curve
    between its grid nodes only to about 3e-9 m), and
    MuJoCo's inverse dynamics agreeing to 0.01 N per leg (measured: 20.12 N, bound
    19.91 N; the multi-start NLP 40.51 N in 14 s)."""
    from rrps.planning import path_knots
    from rrps.planning.convex import CURVE_NOTE
    from rrps.report.reproduction import mujoco_inverse_plan

    kn = path_knots(
        (0.0, 0.0, 0.0), (1, 2), [[D(30), D(60), D(90)], [0.33799, 0.33799, 0.32]], (0.0, 1.0, 2.0)
    )
    pl = plan(III, kn, (1, 2))
    assert pl.status is PlanStatus.BOUNDED and pl.solver["name"] == "convex (Clarabel)"
    assert CURVE_NOTE in pl.notes and all(r.met for r in pl.crossings[0].conditions)
    assert pl.certificate["lower_bound_N"] <= pl.peak
    assert pl.certificate["gap_rel"] <= 0.02
    from rrps.planning.settings import BOUND_REL

    z, tol = pl.samples.x[:, 2], BOUND_REL * (0.33799 - 0.32)  # the planner's bounds check
    assert 0.32 - tol <= z.min() and z.max() <= 0.33799 + tol
    _, chk = mujoco_inverse_plan(III, pl)
    assert np.all(chk.mae < 0.01)


def test_a_plan_describes_its_own_moving_coordinates(convex_III):
    """A plan keeps the coordinates it moves: to_dict() needs no index from its caller."""
    d = convex_III.to_dict()
    assert convex_III.varied == (1,) and d == convex_III.to_dict((1,))
    assert d["piecewise"]["coordinates"] == ["theta"]
