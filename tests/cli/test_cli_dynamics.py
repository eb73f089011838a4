"""rrps dynamics / verify / export-mjcf from the command line."""

import json
import os

import numpy as np
import pytest

from rrps.cli import run
from rrps.inputs import TRAJECTORY_COLUMNS


def write_traj(path, t=None, mutate=None, header=None):
    t = np.linspace(0, 1, 41) if t is None else t
    x0, A, w = np.array([0.2, 0.5, -0.1]), np.array([0.3, 0.3, 0.3]), np.array([1.3, 2.1, 1.7])
    x = x0 + A * np.sin(w * t[:, None])
    xd = A * w * np.cos(w * t[:, None])
    xdd = -A * w * w * np.sin(w * t[:, None])
    rows = [[repr(float(v)) for v in r] for r in np.column_stack([t, x, xd, xdd])]
    if mutate:
        mutate(rows)
    lines = [",".join(header or TRAJECTORY_COLUMNS)] + [",".join(r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_dynamics_writes_columns(tmp_path, capsys):
    traj = write_traj(tmp_path / "in.csv")
    out = tmp_path / "out.csv"
    assert run(["dynamics", "--config", "II", "--trajectory", str(traj), "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3,tau1,tau2,tau3"
    assert len(lines) == 42 and all(np.isfinite(np.array(lines[5].split(","), float)))
    capsys.readouterr()


@pytest.mark.parametrize(
    "mutate,header,needle",
    [
        (None, [c for c in TRAJECTORY_COLUMNS if c != "xd2"], "column 'xd2' is missing"),
        (lambda r: r[4].__setitem__(3, "nan"), None, "row 5: x3 = nan"),
        (lambda r: r[7].__setitem__(0, "0.0"), None, "row 8: t = 0"),
        (lambda r: r[2].__setitem__(1, "abc"), None, "row 3: x1 = 'abc'"),
    ],
)
def test_bad_trajectory_files(tmp_path, capsys, mutate, header, needle):
    if header is not None:
        traj = tmp_path / "in.csv"
        t = np.linspace(0, 1, 5)
        traj.write_text(
            ",".join(header) + "\n" + "\n".join(",".join(["0.1"] * len(header)) for _ in t) + "\n"
        )
    else:
        traj = write_traj(tmp_path / "in.csv", mutate=mutate)
    out = tmp_path / "out.csv"
    code = run(["dynamics", "--config", "II", "--trajectory", str(traj), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ["in.csv"]


def test_sample_outside_workspace(tmp_path, capsys):
    def far(rows):
        rows[9][3] = "0.5"  # z = 0.5 m with a tilt: a leg longer than the stroke
        rows[9][2] = "1.4"

    traj = write_traj(tmp_path / "in.csv", mutate=far)
    code = run(
        ["dynamics", "--config", "III", "--trajectory", str(traj), "--out", str(tmp_path / "o.csv")]
    )
    err = capsys.readouterr().err
    assert code == 2 and "row 10:" in err and "outside the workspace" in err
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.simulator
def test_verify_json(tmp_path, capsys):
    traj = write_traj(tmp_path / "in.csv")
    code = run(
        [
            "verify",
            "--config",
            "II",
            "--trajectory",
            str(traj),
            "--out",
            str(tmp_path / "v"),
            "--json",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    d = json.loads(out)
    assert max(d["inverse"]["mae_N"]) < 0.01
    assert d["forward"]["integrator"] == "RK4" and d["forward"]["drift_q_m"] < 1e-3
    assert (tmp_path / "v" / "forces_rrps_mujoco.png").exists()


@pytest.mark.simulator
def test_export_mjcf_loads(tmp_path, capsys):
    import mujoco

    f = tmp_path / "m.xml"
    assert run(["export-mjcf", "--config", "III", "--out", str(f)]) == 0
    m = mujoco.MjModel.from_xml_path(str(f))
    assert (m.nv, m.neq, m.nu) == (12, 3, 3)
    assert 'solref="0.0005 1"' in f.read_text()
    capsys.readouterr()
