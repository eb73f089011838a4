"""The command line runs the whole pipeline for the built-in five-bar and
3-RPR (``--mechanism``): pose, singularities, map, dynamics, verify, plan, export-mjcf;
their checks fail when they should (exit 3) and bad input is refused (exit 2)."""

import json

import numpy as np
import pytest

from rrps.cli import run
from rrps.described.mechanisms import five_bar_locus
from rrps.inputs import trajectory_columns

Y_S = repr(five_bar_locus())


def call(capsys, *args):
    code = run(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def _trajectory(path, x0, x1, T=1.0):
    from rrps.trajectory import rest_to_rest

    t = np.linspace(0.0, T, 51)
    x, xd, xdd = rest_to_rest(x0, x1, T)(t)
    rows = np.column_stack([t, x, xd, xdd])
    path.write_text(
        ",".join(trajectory_columns(len(x0)))
        + "\n"
        + "\n".join(",".join(repr(float(v)) for v in r) for r in rows)
        + "\n"
    )
    return path


def test_five_bar_pose_and_singularities(capsys):
    code, out, err = call(capsys, "pose", "--mechanism", "five-bar", "--x", f"0,{Y_S}", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["kind"] == "physical" and d["rank_A"] == 1 and len(d["q"]) == 2
    assert np.allclose(np.abs(d["null_vector"]), [0, 1], atol=1e-9)
    code, out, err = call(
        capsys,
        "singularities",
        "--mechanism",
        "five-bar",
        "--vary",
        "y=0.06:0.11",
        "--fix",
        "x=0",
        "--json",
    )
    assert code == 0, err
    pts = json.loads(out)["points"]
    assert len(pts) == 1 and abs(pts[0]["value"] - float(Y_S)) < 1e-9
    assert pts[0]["kind"] == "physical"


def test_a_path_that_leaves_the_workspace_is_scanned_where_it_is_inside(capsys):
    """The five-bar reaches y up to 0.135 m at x = 0: a path to 0.3 m still finds its
    crossing (it failed in the SVD on the poses outside); one wholly outside exits 2."""
    args = ("singularities", "--mechanism", "five-bar", "--fix", "x=0", "--json")
    code, out, err = call(capsys, *args, "--vary", "y=0.0:0.3")
    assert code == 0, err
    pts = json.loads(out)["points"]
    assert len(pts) == 1 and abs(pts[0]["value"] - float(Y_S)) < 1e-9
    code, _, err = call(capsys, *args, "--vary", "y=0.3:0.4")
    assert code == 2 and err.count("\n") == 1 and "outside the workspace" in err


def test_mechanism_input_errors(capsys, tmp_path):
    code, _, err = call(
        capsys, "pose", "--mechanism", "five-bar", "--config", "II", "--x", "0,0.08"
    )
    assert code == 2 and "config" in err and "--mechanism five-bar" in err
    code, _, err = call(capsys, "pose", "--mechanism", "five-bar", "--x", "0,0.08,0")
    assert code == 2 and "two comma-separated numbers" in err
    code, _, err = call(capsys, "pose", "--mechanism", "five-bar", "--x", "0,0.5")
    assert code == 2 and "no real solution" in err
    code, _, err = call(
        capsys, "jacobian", "--mechanism", "3-rpr", "--vary", "phi=-10:10", "--fix", "x=0,y=0"
    )
    assert code == 2 and "3-(rR)PS only" in err
    code, _, err = call(
        capsys, "view", "--mechanism", "3-rpr", "--x", "0,0,0", "--out", str(tmp_path / "v.png")
    )  # any mechanism is drawn
    assert code == 0 and "physical" in _ and (tmp_path / "v.png").exists()


def test_five_bar_export_and_map(capsys, tmp_path):
    import mujoco

    code, out, err = call(
        capsys, "export-mjcf", "--mechanism", "five-bar", "--out", str(tmp_path / "fb.xml")
    )
    assert code == 0, err
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "fb.xml"))
    assert (m.nv, m.nu, m.neq) == (4, 2, 1)
    code, out, err = call(
        capsys,
        "map",
        "--mechanism",
        "five-bar",
        "--vary",
        "x=-0.1:0.1",
        "--fix",
        "y=0.09",
        "--resolution",
        "41",
        "--out",
        str(tmp_path / "m"),
    )
    assert code == 0, err
    table = np.genfromtxt(tmp_path / "m" / "workspace_slice.csv", delimiter=",", skip_header=1)
    inside = np.isfinite(table[:, 2])
    assert 0.2 < inside.mean() < 0.9  # the workspace, not the whole square
    # the singular locus crosses the slice: det A changes sign inside the workspace
    assert np.nanmin(table[:, 2]) < 0 < np.nanmax(table[:, 2])


@pytest.mark.simulator
def test_five_bar_dynamics_verify(capsys, tmp_path):
    traj = _trajectory(tmp_path / "t.csv", [0.0, 0.06], [0.01, 0.08])
    code, out, err = call(
        capsys,
        "dynamics",
        "--mechanism",
        "five-bar",
        "--trajectory",
        str(traj),
        "--out",
        str(tmp_path / "d.csv"),
    )
    assert code == 0 and "N m" in out, err
    head = (tmp_path / "d.csv").read_text().splitlines()[0]
    assert head == "t,q1,q2,qd1,qd2,qdd1,qdd2,tau1,tau2"
    code, out, err = call(
        capsys,
        "verify",
        "--mechanism",
        "five-bar",
        "--trajectory",
        str(traj),
        "--out",
        str(tmp_path / "v"),
        "--json",
    )
    assert code == 0, err
    d = json.loads(out)
    assert max(d["inverse"]["mae_N"]) < 1e-6 and d["forward"]["passed"]
    assert d["forward"]["status"] == "passed"
    head = (tmp_path / "v" / "forces_rrps_mujoco.csv").read_text().splitlines()[0]
    assert head == "t,tau1,tau2,tau1_mujoco,tau2_mujoco"
    # the check can fail: a tolerance below what the run achieves exits 3
    code, out, err = call(
        capsys,
        "verify",
        "--mechanism",
        "five-bar",
        "--trajectory",
        str(traj),
        "--out",
        str(tmp_path / "v2"),
        "--tol-q",
        "1e-15",
        "--json",
    )
    assert code == 3 and "forward check failed" in err and "rad" in err
    assert json.loads(out)["forward"]["status"] == "the legs drifted beyond tol_q"


@pytest.mark.simulator
def test_a_five_bar_plan_is_simulated_and_animated(capsys, tmp_path):
    """The five-bar's crossing planned at the command line (bounded, torques in N m), and
    plan.json keeps the built-in's arguments: simulate and animate rebuild it (one test:
    the plan costs 50 s on a slow CPU)."""
    code, out, err = call(
        capsys,
        "plan",
        "--mechanism",
        "five-bar",
        "--vary",
        "y",
        "--fix",
        "x=0",
        "--through",
        f"0.06,{Y_S},0.11",
        "--times",
        "0,1,2",
        "--family",
        "polynomial",
        "--out",
        str(tmp_path / "p"),
    )
    assert code == 0, err
    assert "bounded" in out and "N m" in out
    d = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert d["bounded"] and d["actuator_units"] == ["rad", "N m"]
    assert max(d["tau_max"]) < 0.05
    plan = str(tmp_path / "p" / "plan.json")
    code, out, err = call(
        capsys,
        "simulate",
        "--plan",
        plan,
        "--controller",
        "pd",
        "--perturb",
        "0.05",
        "--out",
        str(tmp_path / "s"),
        "--json",
    )
    assert code == 0, err
    one = json.loads(out)["per_draw"][0]
    assert one["success"] and one["peak_over_plan"] < 2
    # the run's table and figure: two joints, in rad and N m
    lines = (tmp_path / "s" / "first_draw.csv").read_text().splitlines()
    assert lines[0] == "t,q1_ref,q2_ref,q1_sim,q2_sim,tau1,tau2,p_err,R_err,gap"
    tab = np.loadtxt(lines[1:], delimiter=",")
    assert np.max(np.abs(tab[:, 3:5] - tab[:, 1:3])) == pytest.approx(one["max_error"], rel=1e-12)
    assert np.max(np.abs(tab[:, 5:7])) == pytest.approx(one["peak_tau"], rel=1e-12)
    assert (tmp_path / "s" / "first_draw.png").exists()
    code, _, err = call(
        capsys, "simulate", "--plan", plan, "--geometry", "0.001", "--out", str(tmp_path / "g")
    )
    assert code == 2 and "geometry" in err and not (tmp_path / "g").exists()
    code, out, err = call(
        capsys, "animate", "--plan", plan, "--out", str(tmp_path / "a.mp4"), "--fps", "5"
    )
    assert code == 0, err
    assert (tmp_path / "a.mp4").stat().st_size > 10_000 and "five-bar" not in err


def test_three_rpr_at_the_command_line(capsys):
    """phi is in deg at the command line like every angle; the centre is singular."""
    code, out, err = call(capsys, "pose", "--mechanism", "3-rpr", "--x", "0,0,0", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["kind"] == "physical" and d["x"] == [0.0, 0.0, 0.0]
    code, out, err = call(
        capsys,
        "singularities",
        "--mechanism",
        "3-rpr",
        "--vary",
        "phi=-20:20",
        "--fix",
        "x=0,y=0",
        "--json",
    )
    assert code == 0, err
    pts = json.loads(out)["points"]
    assert len(pts) == 1 and abs(pts[0]["value"]) < 1e-7 and pts[0]["kind"] == "physical"
