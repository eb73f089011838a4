"""rrps plan: the issue's commands, the JSON, the exit codes, and the refusals."""

import json

import numpy as np
import pytest

from rrps.cli import run
from tests.conftest import III_PATH, III_PLAN, MIXED_PLAN

III = III_PLAN


def strict_json(text):
    """JSON as RFC 8259 has it: NaN and Infinity refused."""

    def refuse(name):
        raise ValueError(f"{name} in JSON output")

    return json.loads(text, parse_constant=refuse)


FAST = [*III_PATH, "--times", "0,0.634,1"]  # Configuration III's crossing in 1 s


@pytest.fixture(scope="module")
def spline_plan(tmp_path_factory):
    """`rrps plan` at the paper's times with the default family: (exit code, JSON, dir)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("spline") / "p"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = run(["plan", *III, "--out", str(out), "--json"])
    return code, strict_json(buf.getvalue()), out


def _comments(out) -> int:
    """plan.csv's certificate lines ('#') before its header."""
    lines = (out / "plan.csv").read_text().splitlines()
    return next(i for i, ln in enumerate(lines) if not ln.startswith("#"))


def test_plan_json_schema(spline_plan):
    code, d, out = spline_plan
    assert code == 0 and d["status"] == "bounded" and d["bounded"]
    for key in (
        "family",
        "solver",
        "objective",
        "status",
        "limits",
        "piecewise",
        "boundary",
        "residuals",
        "tau_max",
        "tau_ts",
        "other_singular_crossings",
        "files",
        "static_lower_bound_N",
        "peak_over_lower_bound",
        "peak_qdd_m_s2",
    ):
        assert key in d
    assert d["family"] == "spline" and d["objective"]["name"] == "peak"
    sv = d["solver"]
    assert sv["name"] == "convex (Clarabel)" and sv["grid_points"] > 100 and sv["feasible"]
    c = d["certificate"]
    assert c["status"] == "optimal" and c["lower_bound_N"] <= d["peak_N"]
    assert c["gap_rel"] == pytest.approx(1 - c["lower_bound_N"] / d["peak_N"])
    assert c["grid_change_rel"] < 1e-3 and c["static_floor_N"] == d["static_lower_bound_N"]
    assert len(d["ripple"]) == 3 and all(r >= 0.5 for r in d["ripple"])
    b = d["boundary"]
    assert set(("t_s", "rate", "accel", "jerk")) <= set(b) and b["t_s"] == 1.0
    assert all(r["met"] for r in d["residuals"])
    assert len(d["tau_max"]) == 3 and len(d["tau_ts"]) == 3
    assert not [o for o in d["other_singular_crossings"] if o["kind"] != "chart"]
    assert (
        1.0 <= d["peak_over_lower_bound"] == pytest.approx(d["peak_N"] / d["static_lower_bound_N"])
    )
    for f in d["files"]:
        assert (out / f.split("/")[-1]).exists() and "//" not in f
    # the knot was moved onto the zero of det A at z = 0.33799 (3e-5 m off the paper's z)
    assert abs(b["position_given"] - b["position"]) < 1e-3


def test_piecewise_form_evaluates_to_the_plan(spline_plan):
    """The JSON's piecewise coefficients (powers of t - breakpoint) reproduce plan.csv."""
    _, d, out = spline_plan
    pw = d["piecewise"]
    tb = np.array(pw["breakpoints"])
    rows = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1 + _comments(out))
    t, theta = rows[:, 0], rows[:, 2]
    seg = np.clip(np.searchsorted(tb, t, side="right") - 1, 0, len(tb) - 2)
    val = np.array(
        [np.polyval(pw["coefficients"][s][0][::-1], tt - tb[s]) for s, tt in zip(seg, t)]
    )
    assert np.max(np.abs(val - theta)) < 1e-9
    assert pw["coordinates"] == ["theta"] and tb[0] == 0.0 and tb[-1] == 2.0


def test_plan_csv_feeds_dynamics(spline_plan, tmp_path, capsys):
    """plan.csv is in the `rrps dynamics` input format: its forces agree with the plan's
    away from t_s (which the file leaves out; tau_ts holds the limit), and near t_s,
    where the plan's come from the series, to the rounding of the direct formula."""
    _, d, out = spline_plan
    dyn = tmp_path / "forces.csv"
    assert (
        run(
            [
                "dynamics",
                "--config",
                "III",
                "--trajectory",
                str(out / "plan.csv"),
                "--out",
                str(dyn),
            ]
        )
        == 0
    )
    capsys.readouterr()
    plan_rows = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1 + _comments(out))
    dyn_rows = np.loadtxt(dyn, delimiter=",", skiprows=1)
    gap = np.abs(plan_rows[:, 0] - d["boundary"]["t_s"])
    far = gap > 0.05  # outside the window where the plan's forces come from the series
    assert np.allclose(dyn_rows[far, 10:13], plan_rows[far, 13:16], rtol=1e-9, atol=1e-9)
    near = (gap > 1e-4) & ~far
    assert np.allclose(dyn_rows[near, 10:13], plan_rows[near, 13:16], rtol=1e-6, atol=1e-5)
    assert not np.any(plan_rows[:, 0] == d["boundary"]["t_s"])


def test_polynomial_at_the_papers_times_exits_3(tmp_path, capsys):
    """The single polynomial has no bounded plan at the paper's times: exit 3, the plan on
    stdout, one stderr line saying what failed, and no files (a failed run writes none)."""
    out = tmp_path / "p"
    code = run(["plan", *III, "--family", "polynomial", "--out", str(out), "--json"])
    cap = capsys.readouterr()
    d = strict_json(cap.out)
    assert code == 3 and d["status"] == "no_bounded_plan" and not d["bounded"]
    assert cap.err.count("\n") == 1 and "no_bounded_plan" in cap.err
    assert not out.exists()
    assert d["coefficients"] and len(d["coefficients"]) == 12  # degree 11


def test_polynomial_fast_with_bounds_is_bounded(tmp_path, capsys):
    code = run(
        [
            "plan",
            *FAST,
            "--family",
            "polynomial",
            "--bounds",
            "theta=0.5:120",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["status"] == "bounded"
    assert d["bounds"] == {
        "theta": [pytest.approx(np.radians(0.5)), pytest.approx(np.radians(120))]
    }


def test_contradicting_values_exit_2_and_force_exits_3(tmp_path, capsys):
    """The paper's Eq. 35 values violate sigma_0 = 0: exit 2, the condition and its
    residual named, nothing written; --force plans them, reports unbounded forces on stdout,
    exit 3 and again nothing written."""
    out = tmp_path / "p"
    code = run(
        ["plan", *III, "--rate", "1.42", "--accel", "0.67", "--jerk", "9.1", "--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2 and "sigma_0 = 0" in err and "residual 2.35" in err
    assert err.count("\n") == 1 and not out.exists()
    assert (
        run(
            [
                "plan",
                *III,
                "--rate",
                "1.42",
                "--accel",
                "0.67",
                "--jerk",
                "9.1",
                "--force",
                "--out",
                str(out),
                "--json",
            ]
        )
        == 3
    )
    cap = capsys.readouterr()
    d = strict_json(cap.out)  # valid JSON even with unbounded forces (null, never inf)
    assert d["status"] == "forced" and not d["bounded"] and d["tau_ts"] is None
    assert d["objective"]["value"] is None and d["peak_N"] is None
    assert not out.exists()  # exit 3: the report is on stdout, no file is left behind
    assert "forced" in cap.err


def test_limits_file(tmp_path, capsys):
    """--limits: a tau limit below the static lower bound cannot be met (exit 3); a bad
    file is refused (exit 2) naming the key."""
    lim = tmp_path / "lim.toml"
    lim.write_text("tau_max = 10\n")
    code = run(["plan", *III, "--limits", str(lim), "--out", str(tmp_path / "a"), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 3 and d["limits"]["tau_max_N"] == [10.0, 10.0, 10.0]
    # the convex core's proof rides along: no monotone motion meets the limit
    assert d["certificate"]["status"] == "infeasible" and "15.19 N" in d["certificate"]["reason"]
    bad = tmp_path / "bad.toml"
    bad.write_text("tau_max = -1\n")
    assert run(["plan", *III, "--limits", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "tau_max" in capsys.readouterr().err
    bad.write_text("speed = 3\n")
    assert run(["plan", *III, "--limits", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "speed" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, field",
    [
        (["--through", "30,60"], "through"),
        (["--rate", "1,2"], "rate"),
        (["--rule", "mine"], "rule"),
        (["--vary", "psi"], "vary"),
        (["--family", "bezier"], "family"),
        (["--objective", "time"], "objective"),
        (["--bounds", "theta=40:80"], "bounds"),
        (["--bounds", "theta=0"], "bounds"),
        (["--max-duration", "-1"], "max_duration"),
        (["--tau-limit", "-3"], "tau_limit"),
        (["--tau-limit", "nan"], "tau_limit"),
        (["--peak-slack", "2"], "peak-slack"),
        (["--peak-slack", "-0.1"], "peak-slack"),
    ],
)
def test_bad_input_exit_2(tmp_path, capsys, args, field):
    base = dict(zip(III[::2], III[1::2]))
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["plan"] + [a for kv in base.items() for a in kv] + ["--out", str(tmp_path / "x")]
    assert run(argv) == 2
    err = capsys.readouterr().err
    assert field in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_peak_slack_sets_the_smoothing_room(spline_plan, tmp_path, capsys):
    """--peak-slack 0: the least peak as it is, within 0.5 % of the certified bound
    (0.20 % measured) and below the default plan's, whose 1 % goes to a smoother force."""
    code = run(["plan", *III, "--peak-slack", "0", "--out", str(tmp_path / "p"), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    out = strict_json(captured.out)
    flat, smooth = out["certificate"], spline_plan[1]["certificate"]
    assert flat["gap_rel"] <= 0.005 and flat["peak_N"] < smooth["peak_N"]
    assert max(spline_plan[1]["ripple"]) < max(out["ripple"])


def test_multi_dof_plan(tmp_path, capsys):
    """theta and z move together (one --through per --vary): the crossing is planned in
    both coordinates and its boundary values are given per coordinate."""
    argv = [
        "plan",
        "--config",
        "III",
        "--vary",
        "theta",
        "--vary",
        "z",
        "--fix",
        "phi=0",
        "--through",
        "30,60,90",
        "--through",
        "0.33799,0.33799,0.32",
        "--times",
        "0,1,2",
        "--out",
        str(tmp_path),
        "--json",
    ]
    assert run(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["boundary"]["rate"]) == {"theta", "z"}
    assert d["piecewise"]["coordinates"] == ["theta", "z"]
    assert all(len(seg) == 2 for seg in d["piecewise"]["coefficients"])
    assert d["bounded"] and all(r["met"] for r in d["residuals"])


@pytest.mark.simulator
def test_plan_verify(tmp_path, capsys):
    """--verify: MuJoCo's inverse dynamics agree on the crossing (MAE < 0.01 N per leg) and
    the closed-loop run (the crossing law) crosses following the plan."""
    assert (
        run(
            [
                "plan",
                *FAST,
                "--family",
                "polynomial",
                "--bounds",
                "theta=0.5:120",
                "--verify",
                "--out",
                str(tmp_path),
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    mj = d["mujoco"]
    assert max(mj["mae_N"]) < 0.01 and mj["excluded_s"] == [d["boundary"]["t_s"]]
    assert mj["closed_loop"]["success"] and mj["closed_loop"]["rms_error_m"] < 1e-3
    assert (tmp_path / "plan_forces_after_mujoco.png").exists()
    assert (tmp_path / "plan_closed_loop.png").exists()


@pytest.mark.simulator
def test_mixed_configuration_is_planned_and_crosses_in_mujoco(tmp_path):
    """One alpha per leg (0, 90, 90 deg) through the planner and MuJoCo.
    theta about the horizontal axis at phi = 30 deg meets a physical singularity at
    theta = -29.4962 deg; the plan is bounded, MuJoCo's inverse dynamics agrees and the
    closed loop crosses (--verify: exit 3 otherwise). The plan file keeps the per-leg
    alphas, and loading it gives the same mechanism."""
    import contextlib
    import io

    from rrps.inputs import load_plan

    out = tmp_path / "p"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = run([*MIXED_PLAN, "--verify", "--out", str(out), "--json"])
    d = strict_json(buf.getvalue())
    assert code == 0 and d["bounded"], d["status"]
    assert d["configuration"]["name"] == "mixed"
    assert d["configuration"]["alphas_deg"] == [0.0, 90.0, 90.0]
    assert max(d["mujoco"]["mae_N"]) < 1e-6 and d["mujoco"]["closed_loop"]["success"]
    mech, _ = load_plan(out / "plan.json")
    assert mech.config.name == "mixed" and mech.config.leg_alphas[1] == np.pi / 2
