"""Closed-loop runs in MuJoCo (rrps.sim.control, rrps.sim.verify.closed_loop, rrps simulate).

The issue's Configuration II motion is held to well under 1 mm by pd and computed; every
crossing of the reproduction crosses with the crossing law (damped least-squares computed
force), tracking within 0.1 mm and 0.1 deg at t_s; computed force, which ignores the
degeneracy, fails through t_s, and open loop fails everywhere: the check can fail."""

import contextlib
import io
import json
import math

import numpy as np
import pytest

from rrps.cli import run
from rrps.paper import paper_paths
from rrps.rrps3.model import PARAM_RANGES, Configuration, Mechanism, Params, perturbed
from rrps.sim import control as ctl
from rrps.sim import verify as ver
from rrps.trajectory import rest_to_rest
from tests.conftest import plan_iii

D = math.radians
pytestmark = pytest.mark.simulator


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    return plan_iii(tmp_path_factory.mktemp("plan") / "p", "0,1,2")


@pytest.fixture(scope="module")
def reference(plan_dir):
    from rrps.inputs import load_plan

    return load_plan(plan_dir / "plan.json")[1]


def test_configuration_II_motion_is_held_in_closed_loop():
    mech = Mechanism(config=Configuration.named("II", alpha=D(30), beta=D(30)))
    motion = rest_to_rest(np.array([0, D(-20), 0]), np.array([0, D(-10), 0]), 1.0)
    ref = ctl.reference_from_motion(mech, motion, 1.0)
    for law in ("pd", "computed"):
        r = ver.closed_loop(ctl.make(law, ref))
        assert r.success and np.max(np.abs(r.q_sim - r.q_ref)) < 1e-3 and np.max(r.p_err) < 1e-3
    r = ver.closed_loop(ctl.make("ff", ref))
    assert not r.success and "leg tracking error" in r.reason
    assert r.failure is ver.Failure.TRACKING and r.to_dict()["failure"] == "leg tracking error"
    assert ver.closed_loop(ctl.make("pd", ref)).failure is ver.Failure.NONE
    short = ver.closed_loop(ctl.make("ff", ref), stop_on_failure=True)  # same verdict, sooner
    assert not short.success and short.reason.startswith("leg tracking error")
    assert len(short.t) < len(r.t) and np.array_equal(short.q_sim, r.q_sim[: len(short.t)])


def test_load_plan_gives_the_plans_forces(plan_dir, reference):
    """plan.json -> the same motion and forces (the series near t_s) as plan.csv holds."""
    lines = (plan_dir / "plan.csv").read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))  # certificate
    tab = np.loadtxt(plan_dir / "plan.csv", delimiter=",", skiprows=head + 1)
    t = tab[::97, 0]
    assert np.allclose(reference.motion(t)[0], tab[::97, 1:4], atol=1e-12)
    assert np.allclose(reference.forces(t), tab[::97, 13:16], rtol=1e-7, atol=1e-7)
    assert reference.t_s == (1.0,)


def test_the_crossing_plan_crosses_with_pd_and_crossing(reference):
    """Both cross; the best law (crossing) tracks within 0.1 mm and 0.1 deg at t_s. pd's
    legs are close too but its platform is further off there: near t_s the leg lengths
    hardly fix the pose, and pd only sees the legs."""
    for law in ("crossing", "pd"):
        r = ver.closed_loop(ctl.make(law, reference))
        k = int(np.argmin(np.abs(r.t - 1.0)))
        assert r.success, (law, r.reason)
        assert r.error_at_ts <= 1e-4
        if law == "crossing":
            assert r.R_err[k] <= D(0.1) and r.p_err[k] <= 1e-4


def test_computed_force_fails_through_the_singularity(reference, plan_dir, tmp_path):
    """A law that ignores the degeneracy fails, and rrps says so (exit 3, one line). It
    breaks down at t_s = 1 s: the run stops there on a non-finite force, or its force
    first leaves ten times the plan's peak there."""
    r = ver.closed_loop(ctl.make("computed", reference))
    assert not r.success
    big = np.nonzero(~(np.max(np.abs(r.tau), axis=1) <= 10 * r.planned_peak))[0]
    broke = r.t[-1] if r.t[-1] < 1.1 else r.t[big[0]]
    assert 0.9 < broke < 1.1
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = run(
            [
                "simulate",
                "--plan",
                str(plan_dir / "plan.json"),
                "--controller",
                "computed",
                "--out",
                str(tmp_path / "s"),
            ]
        )
    assert code == 3 and err.getvalue().count("\n") == 1 and not (tmp_path / "s").exists()


def test_a_small_study_from_the_command_line(plan_dir, tmp_path):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = run(
            [
                "simulate",
                "--plan",
                str(plan_dir / "plan.json"),
                "--controller",
                "pd",
                "--perturb",
                "0.05",
                "--geometry",
                "0.0005",
                "--draws",
                "2",
                "--seed",
                "3",
                "--out",
                str(tmp_path / "s"),
                "--json",
            ]
        )
    d = json.loads(out.getvalue())
    assert code == 0 and d["controller"] == "pd" and d["draws"] == 2
    assert 0 <= d["success_rate"] <= 1 and len(d["per_draw"]) == 2
    assert {"success", "rms_error", "error_at_ts", "peak_tau"} <= set(d["per_draw"][0])
    lv = d["levels"][0]
    assert lv["successes"] == round(2 * lv["success_rate"])
    assert lv["interval95"] == list(ver.wilson_interval(lv["successes"], 2))
    # two draws make a band; one level draws no success-against-error line
    assert (tmp_path / "s" / "bands.png").exists() and not (tmp_path / "s" / "success.png").exists()
    # the first draw's run, as a table and a figure
    lines = (tmp_path / "s" / "first_draw.csv").read_text().splitlines()
    assert lines[0].startswith("t,q1_ref,q2_ref,q3_ref,q1_sim,") and lines[0].endswith(",gap")
    tab = np.loadtxt(lines[1:], delimiter=",")
    one = d["per_draw"][0]
    assert np.max(np.abs(tab[:, 4:7] - tab[:, 1:4])) == pytest.approx(one["max_error"], rel=1e-12)
    assert str(tmp_path / "s" / "first_draw.png") in d["files"]
    assert d["status"] in ("every draw crossed", "some draws failed", "no draw crossed")
    rows = (tmp_path / "s" / "study.csv").read_text().splitlines()
    assert len(rows) == 3 and [r.split(",")[2] for r in rows[1:]] == [
        "1" if p["success"] else "0" for p in d["per_draw"]
    ]


def test_the_success_interval_is_wilsons():
    """The 95 % interval of a success rate against the Wilson score formula written out
    (z = 1.959964), including the ends at 0 and n successes."""
    z = 1.959963984540054
    for k, n in ((19, 20), (20, 20), (0, 2), (7, 13)):
        p = k / n
        mid = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        assert ver.wilson_interval(k, n) == pytest.approx((mid - half, mid + half), abs=1e-12)


def test_euler_gives_rk4s_verdicts_on_perturbed_mechanisms(reference, plan_dir, tmp_path):
    """The robustness study's integrator (semi-implicit Euler, rrps.sim.verify.INTEGRATORS)
    against the model's RK4 on two perturbed mechanisms: the same verdicts, RMS leg error
    within 2 % and peak force within 1 % (rrps.sim.verify.INTEGRATORS' claim; 0.65 % on the
    convex plan, whose leg 3 force swings faster through t_s); an unknown integrator is
    refused."""
    from rrps.rrps3.builtin import as_model

    model = as_model(reference.mech)
    for law, seed, rel in (("crossing", 3, 0.05), ("pd", 4, 0.1)):
        true = model.perturbed(np.random.default_rng(seed), rel, 1e-3 * rel / 0.1)
        a, b = (
            ver.closed_loop(ctl.make(law, reference), true, seed=seed, integrator=i)
            for i in ("rk4", "euler")
        )
        assert a.success == b.success and a.failure == b.failure, law
        assert b.rms_error == pytest.approx(a.rms_error, rel=0.02), law
        assert b.peak_tau == pytest.approx(a.peak_tau, rel=1e-2), law
    with pytest.raises(ver.BadValue, match="integrator"):
        ver.closed_loop(ctl.make("ff", reference), integrator="rk45")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = run(
            [
                "simulate",
                "--plan",
                str(plan_dir / "plan.json"),
                "--integrator",
                "rk45",
                "--out",
                str(tmp_path / "s"),
            ]
        )
    assert code == 2 and "integrator" in err.getvalue() and not (tmp_path / "s").exists()


def test_perturbed_mechanisms():
    p = Params()
    assert perturbed(p, np.random.default_rng(0), 0.0, 0.0) == p
    a = perturbed(p, np.random.default_rng(5), 0.1, 1e-3)
    b = perturbed(p, np.random.default_rng(5), 0.1, 1e-3)
    assert a == b and a != p
    assert abs(a.a - p.a) <= 1e-3 and abs(a.m_p / p.m_p - 1) <= 0.1 + 1e-12
    for k, (lo, hi, _) in PARAM_RANGES.items():
        assert lo <= getattr(a, k) <= hi


@pytest.mark.slow
@pytest.mark.parametrize("key", ["I_54.7_paper", "I_60", "II_30_30", "II_45_45", "III"])
def test_every_reproduction_crossing_in_closed_loop(key):
    """The reproduction's crossings (rrps' plans at 2 s), nominal model, the crossing
    law: each crosses, legs within 0.1 mm and platform within 0.1 deg at every t_s."""
    from rrps.report.reproduction import case_plan, closed_loop_check

    paths = {c["key"]: c for c in paper_paths()}
    p, _ = case_plan(Mechanism(Params(), paths[key]["config"]), key)
    r, d = closed_loop_check(p)
    assert r.success, r.reason
    assert d["tracked"] and len(d["t_s"]) == len(p.crossings) > 0
    for ts in d["t_s"]:
        k = int(np.argmin(np.abs(r.t - ts)))
        assert np.max(np.abs(r.q_sim[k] - r.q_ref[k])) <= 1e-4 and r.R_err[k] <= D(0.1)


@pytest.mark.slow
def test_the_at_ts_check_can_fail(monkeypatch):
    """The tracked-at-t_s check compares the errors at t_s with AT_TS_TOL_Q: on the same
    II_45_45 run (which succeeds, the legs within 1 mm throughout), a tolerance below the
    leg error measured at t_s makes it say not tracked (the test sets the tolerance from
    the run's own error rather than relying on the plan to miss it)."""
    from rrps.report import reproduction as rp

    case = next(c for c in paper_paths() if c["key"] == "II_45_45")
    p, _ = rp.case_plan(Mechanism(Params(), case["config"]), "II_45_45")
    r, d = rp.closed_loop_check(p)
    err = d["leg_error_at_ts_m"][0]
    assert r.success and d["tracked"] and 0 < err <= rp.AT_TS_TOL_Q
    monkeypatch.setattr(rp, "AT_TS_TOL_Q", err / 2)
    r2, d2 = rp.closed_loop_check(p)
    assert r2.success and not d2["tracked"] and d2["leg_error_at_ts_m"][0] == err


def test_the_crossing_law_is_computed_force_away_from_singularities():
    """Far from any singularity the damped solves change computed force by about the
    square of their damping, DAMPING (the force) and VELOCITY_DAMPING (the x-dot
    estimate), times (sigma_max / sigma)^2 (the Config II closed-loop motion, 1 mrad off
    the planned pose)."""
    mech = Mechanism(config=Configuration.named("II", alpha=D(30), beta=D(30)))
    motion = rest_to_rest(np.array([0, D(-20), 0]), np.array([0, D(-10), 0]), 1.0)
    ref = ctl.reference_from_motion(mech, motion, 1.0)
    from rrps.rrps3 import kinematics as kin

    x = motion(np.array([0.4]))[0][0] + np.array([0.0, 1e-3, 0.0])  # 1 mrad off
    P = kin.pose(mech, x[None])
    pose = (P.R[0], P.p[0])
    q, qd = kin.inverse_kinematics(mech, x), np.zeros(3)
    a, b = (ctl.make(law, ref)(0.4, q, qd, pose) for law in ("computed", "crossing"))
    damp = max(ctl.DAMPING, ctl.VELOCITY_DAMPING)
    assert np.all(np.isfinite(a)) and np.linalg.norm(a - b) <= 10 * damp**2 * np.linalg.norm(a)
    assert np.linalg.norm(a - b) > 0  # the damping does act


@pytest.mark.slow
def test_a_study_on_a_local_cluster_equals_the_serial_study(reference):
    """The same draws on a 2-worker Dask LocalCluster give the same runs, bit for bit."""
    from rrps.sweeps.cluster import dask_client

    law = ctl.make("crossing", reference)
    serial = ver.study(law, [(0.05, 5e-4)], 3, seed=2)
    with dask_client(2) as client:
        par = ver.study(law, [(0.05, 5e-4)], 3, seed=2, client=client)
    assert par.levels[0].success_rate == serial.levels[0].success_rate
    assert par.to_csv() == serial.to_csv() and par.status is serial.status
    for a, b in zip(serial.levels[0].runs, par.levels[0].runs):
        assert a.success == b.success and a.peak_tau == b.peak_tau
        assert np.array_equal(a.q_sim, b.q_sim) and np.array_equal(a.tau, b.tau)


def test_a_bad_scheduler_address_is_refused(plan_dir, tmp_path):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = run(
            [
                "simulate",
                "--plan",
                str(plan_dir / "plan.json"),
                "--scheduler",
                "nonsense",
                "--out",
                str(tmp_path / "s"),
            ]
        )
    assert code == 2 and "scheduler" in err.getvalue() and not (tmp_path / "s").exists()


def test_the_verdicts_tolerances_can_be_set_per_call(reference):
    """A branch limit of 1e-9 rad (rrps.defaults.Tolerances) fails the run that crosses
    with the defaults."""
    import dataclasses

    from rrps.defaults import TOLERANCES

    law = ctl.make("crossing", reference)
    assert ver.closed_loop(law).success
    r = ver.closed_loop(law, tol=dataclasses.replace(TOLERANCES, branch_r=1e-9))
    assert not r.success and r.reason.startswith("platform off its planned branch")
    assert r.failure == "platform off its planned branch"


@pytest.mark.slow
def test_the_convex_plan_crosses_at_five_percent_model_error(reference):
    """The planner's Config III plan (the convex core's) crosses in closed loop with the
    crossing law in at least 95 % of 20 draws of 5 % model error (measured: 20 of 20)."""
    from rrps.sweeps.cluster import dask_client

    with dask_client(2) as client:
        res = ver.study(ctl.make("crossing", reference), [(0.05, 0.0)], 20, seed=1, client=client)
    assert res.levels[0].success_rate >= 0.95
