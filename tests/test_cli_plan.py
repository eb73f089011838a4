"""rrps plan: the issue's command, its JSON, and its refusals."""

import json

import pytest

from rrps.cli import run

III = ["--config", "III", "--vary", "theta", "--fix", "phi=0,z=0.33799",
       "--through", "30,60,90", "--times", "0,1,2"]


def test_plan_json_schema(tmp_path, capsys):
    out = tmp_path / "p"
    assert run(["plan", *III, "--free-times", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("boundary", "coefficients", "residuals", "tau_max", "tau_ts",
                "other_singular_crossings", "files"):
        assert key in d
    b = d["boundary"]
    assert set(("t_s", "rate", "accel", "jerk")) <= set(b)
    assert len(d["coefficients"]) == 12  # degree 11, ascending powers of t
    assert all(r["met"] for r in d["residuals"])
    assert d["bounded"] and len(d["tau_max"]) == 3 and len(d["tau_ts"]) == 3
    assert not [o for o in d["other_singular_crossings"] if o["kind"] != "chart"]
    for f in d["files"]:
        assert (tmp_path / "p" / f.split("/")[-1]).exists()
    # the knot was moved onto the zero of det A at z = 0.33799 (3e-5 m off the paper's z)
    assert abs(b["position_given"] - b["position"]) < 1e-3


def test_plan_rate_given_reports_other_crossings(tmp_path, capsys):
    """With the paper's rate and times, the condition needs ~83 rad/s^2 at t_s and the
    polynomial then crosses det A = 0 again: planned, and said."""
    assert run(["plan", *III, "--rate", "1.42", "--out", str(tmp_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert 80 < d["boundary"]["accel"] < 90 and d["boundary"]["rate"] == 1.42
    assert d["other_singular_crossings"] and d["tau_max"] is None and not d["bounded"]
    assert any("away from the planned knots" in n for n in d["notes"])


def test_contradicting_values_exit_2(tmp_path, capsys):
    """The paper's Eq. 35 values violate sigma_0 = 0: exit 2, the condition and its
    residual named, nothing written; --force plans them and reports unbounded forces."""
    out = tmp_path / "p"
    code = run(["plan", *III, "--rate", "1.42", "--accel", "0.67", "--jerk", "9.1",
                "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "sigma_0 = 0" in err and "residual 2.35" in err
    assert err.count("\n") == 1 and not out.exists()
    assert run(["plan", *III, "--rate", "1.42", "--accel", "0.67", "--jerk", "9.1",
                "--force", "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert not d["bounded"] and d["tau_ts"] is None


@pytest.mark.parametrize("args, field", [
    (["--through", "30,60"], "through"),
    (["--rate", "1,2"], "rate"),
    (["--rule", "mine"], "rule"),
    (["--vary", "psi"], "vary"),
])
def test_bad_input_exit_2(tmp_path, capsys, args, field):
    base = dict(zip(III[::2], III[1::2]))
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    argv = ["plan"] + [a for kv in base.items() for a in kv] + ["--out", str(tmp_path / "x")]
    assert run(argv) == 2
    err = capsys.readouterr().err
    assert field in err and err.count("\n") == 1


def test_multi_dof_plan(tmp_path, capsys):
    """theta and z move together (one --through per --vary): the crossing is planned in
    both coordinates and its boundary values are given per coordinate."""
    argv = ["plan", "--config", "III", "--vary", "theta", "--vary", "z", "--fix", "phi=0",
            "--through", "30,60,90", "--through", "0.33799,0.33799,0.32",
            "--times", "0,0.25,0.5", "--out", str(tmp_path), "--json"]
    assert run(argv) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["boundary"]["rate"]) == {"theta", "z"}
    assert set(d["coefficients"]) == {"theta", "z"}
    assert d["bounded"] and all(r["met"] for r in d["residuals"])


@pytest.mark.simulator
def test_plan_verify(tmp_path, capsys):
    """--verify: MuJoCo's inverse dynamics agree on the crossing (MAE < 0.01 N per leg) and
    the forward run crosses following the plan."""
    assert run(["plan", *III, "--free-times", "--verify", "--out", str(tmp_path),
                "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    mj = d["mujoco"]
    assert max(mj["mae_N"]) < 0.01 and mj["excluded_s"] == [d["boundary"]["t_s"]]
    assert mj["forward"]["drift_q_m"] < 1e-3
    assert (tmp_path / "plan_forces_after_mujoco.png").exists()
