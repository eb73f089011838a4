"""Design studies: the metrics, the sweep file, Dask against a serial run, a
worker killed mid-sweep, an interrupted sweep resumed, and the design maps."""

import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rrps.errors import BadValue
from rrps.sweeps import design as ds

SMALL = Path(__file__).resolve().parents[2] / "examples" / "sweep_small.toml"
#: columns that hold wall times: they differ from run to run
TIMING = ["planning_s"]


def _small(**override) -> dict:
    tables = tomllib.loads(SMALL.read_text())
    for k, v in override.items():
        tables.setdefault(k, {}).update(v)
    return tables


def test_the_small_sweep_file_holds_about_50_designs_with_mixed_alpha():
    g = ds.grid_from_dict(_small())
    assert 40 <= len(g.designs) <= 60 and set(g.metrics) == set(ds.METRICS)
    assert len({d.design_id for d in g.designs}) == len(g.designs)
    assert any(len(set(d.alphas_deg)) > 1 for d in g.designs)


def test_metrics_of_one_design_against_plain_loops():
    """Configuration III (Table 1): the moving mass is m_p + 3 (m_1 + m_2); the workspace
    fractions equal a point-by-point loop; the reference path meets the paper's physical
    singularity at theta = 60 deg (z = 0.33802 m, not exactly 3 sqrt(13)/32, so within
    1e-3 deg); a larger clearance frees fewer points."""
    from rrps.protocol import physical_measure
    from rrps.rrps3 import kinematics as kin
    from rrps.rrps3.builtin import as_model

    grid = ds.grid_from_dict(
        {
            "design": {"alpha": [90]},
            "metrics": {"compute": ["workspace", "singular_points", "mass"]},
        }
    )
    row = ds.design_metrics(grid.designs[0], grid)
    mech = grid.designs[0].mechanism()
    p = mech.params
    assert row["moving_mass_kg"] == pytest.approx(p.m_p + 3 * (p.m_1 + p.m_2), rel=1e-15)
    axes = [np.linspace(lo, hi, n) for lo, hi, n in grid.workspace["tilt"]]
    reach = free = 0
    for phi in axes[0]:
        for th in axes[1]:
            for z in axes[2]:
                x = np.array([math.radians(phi), math.radians(th), z])
                q = kin.inverse_kinematics(mech, x)
                ok = bool(np.all((q >= p.q_min) & (q <= p.q_max)))
                reach += ok
                free += ok and float(physical_measure(as_model(mech), x)) > grid.clearance
    n = row["workspace_points"]
    assert (row["reachable_fraction"], row["free_fraction"]) == (reach / n, free / n)
    assert row["n_physical"] == 1 and abs(row["first_physical"] - 60.0) < 1e-3
    wide = ds.design_metrics(grid.designs[0], ds.Grid(grid.designs, grid.metrics, clearance=0.2))
    assert wide["free_fraction"] < row["free_fraction"]


def test_a_design_that_is_no_mechanism_is_reported_not_raised():
    """alpha = (0, 0, 90) at beta = 54.7 deg: t_1 - t_2 is parallel to t_3, so the leg
    planes do not fix p; the row says why and holds no metric."""
    g = ds.grid_from_dict({"design": {"alpha": [[0, 0, 90]]}})
    row = ds.design_metrics(g.designs[0], g)
    assert row["status"].startswith("invalid: alpha = 0, 0, 90 is out of range")
    assert "free_fraction" not in row


@pytest.mark.parametrize(
    "tables,field",
    [
        ({"design": {"alpha": [[0, 90]]}}, "alpha"),
        ({"design": {"gamma": [1]}}, "design key"),
        ({"design": {}, "metrics": {"compute": ["speed"]}}, "metrics.compute"),
        ({"design": {}, "metrics": {"clearance": 2}}, "metrics.clearance"),
        ({"design": {}, "crossing": {"duration": 0}}, "crossing"),
        ({"design": {"a": {"start": 0.2, "stop": 0.3}}}, "a"),
        ({"design": {}, "workspace": {"zxz": {"phi": [0, 1, 2]}}}, "workspace.zxz"),
        ({"design": {}, "paths": {"zxz": {"vary": "speed"}}}, "paths.zxz"),
        ({"design": {}, "sweeps": {}}, "sweep table"),
    ],
)
def test_bad_sweep_files_name_the_field(tables, field):
    with pytest.raises(BadValue, match=f"^{field} = "):
        ds.grid_from_dict(tables)


def test_best_designs_are_only_those_that_cross():
    """The sweep page's ranking holds only designs whose reference crossing is bounded: a
    design with a larger singularity-free fraction but no bounded plan is left out, and a
    sweep with none says so."""
    import pandas as pd

    from rrps.report.sweep import _best_table

    d = pd.DataFrame(
        {
            "free_fraction": [0.9, 0.5, 0.4],
            "peak_N": [None, 30.0, 20.0],
            "crossing_status": ["no_bounded_plan", "bounded", "bounded"],
            "configuration": ["fails", "second", "third"],
        }
    )
    page = _best_table(d)
    assert "fails" not in page and page.index("second") < page.index("third")
    none = _best_table(d.assign(crossing_status="proved_infeasible"))
    assert "No design crosses" in none and "<table" not in none


def test_pareto_front_against_brute_force():
    """The front is exactly the designs no other design beats on both counts."""
    import pandas as pd

    from rrps.report.sweep import pareto_front

    rng = np.random.default_rng(3)
    free = rng.integers(0, 40, 200) / 40  # ties included
    df = pd.DataFrame(
        {"free_fraction": free, "peak_N": np.round(100 * free + rng.normal(0, 10, 200))}
    )
    front = set(pareto_front(df).index)
    brute = {
        i
        for i, r in df.iterrows()
        if not any(
            (o.free_fraction >= r.free_fraction and o.peak_N <= r.peak_N)
            and (o.free_fraction > r.free_fraction or o.peak_N < r.peak_N)
            for _, o in df.iterrows()
        )
    }
    # equal points: the front keeps one of them
    assert {tuple(df.loc[i]) for i in front} == {tuple(df.loc[i]) for i in brute}
    assert len(front) >= 3


@pytest.mark.slow
def test_sweep_on_two_workers_equals_a_serial_run_and_survives_a_killed_worker():
    """examples/sweep_small.toml (48 designs, mixed alpha included) on a 2-worker
    LocalCluster equals a serial run of the same designs, column by column (the crossing
    metric on two of them, one chunk per worker, the other metrics on all), although one
    worker is killed as the first chunk comes back: the scheduler runs its chunk again
    elsewhere and every design comes back exactly once. (Designs 18 and 46 plan in about
    2 s each; 9 and 24, also used before, took 9 and 5 s and tested nothing more.)"""

    from rrps.sweeps.cluster import dask_client

    cheap = ds.grid_from_dict(
        _small(metrics={"compute": ["workspace", "singular_points", "mass"]}, sweep={"chunk": 2})
    )
    full = ds.grid_from_dict(_small())
    two = ds.Grid(
        tuple(full.designs[i] for i in (18, 46)),
        full.metrics,
        full.workspace,
        full.clearance,
        full.paths,
        full.crossing,
        chunk=1,
    )
    with dask_client(2) as client:
        par2 = ds.sweep(two, client)
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one(k, rows):
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        par = ds.sweep(cheap, client, on_chunk=kill_one)
    ser, ser2 = ds.sweep(cheap), ds.sweep(two)
    assert killed and len(par) == len(cheap.designs) and par["design_id"].is_unique
    assert par.equals(ser)
    # the planner runs on one BLAS thread wherever it is (rrps.runtime.one_blas_thread), so
    # the crossing columns are equal exactly too (they differed by ~1e-5 relative when the
    # serial run's BLAS used two threads and the Dask workers' one); only timings differ
    assert par2.drop(columns=TIMING).equals(ser2.drop(columns=TIMING))
    assert (par2["crossing_status"] == "bounded").sum() == 2


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_without_computing_a_design_twice(tmp_path, capsys):
    """`rrps sweep` is killed once two chunks are written; `--resume` computes only the
    rest, and results.csv holds every design once. Without --resume the folder is
    refused (exit 2)."""
    import json

    import pandas as pd

    from rrps.cli import run

    grid = tmp_path / "grid.toml"
    grid.write_text(
        SMALL.read_text()
        .replace(
            'compute = ["workspace", "singular_points", "crossing", "mass"]',
            'compute = ["workspace", "singular_points", "mass"]',
        )
        .replace("chunk = 4", "chunk = 2")
    )
    out = tmp_path / "sweep"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rrps",
            "sweep",
            "--grid",
            str(grid),
            "--out",
            str(out),
            "--workers",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "parts").glob("part-*"))) < 2:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = len(pd.concat([pd.read_parquet(f) for f in (out / "parts").glob("part-*")]))
    assert 4 <= before < 48
    assert run(["sweep", "--grid", str(grid), "--out", str(out), "--workers", "1"]) == 2
    capsys.readouterr()
    assert (
        run(
            [
                "sweep",
                "--grid",
                str(grid),
                "--out",
                str(out),
                "--workers",
                "1",
                "--resume",
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert (d["resumed"], d["computed"]) == (before, 48 - before)
    res = pd.read_csv(out / "results.csv")
    assert len(res) == 48 and res["design_id"].is_unique
    page = (out / "index.html").read_text()
    assert "Best designs" in page and "map_free_fraction_alpha_beta.png" in page


def test_sweep_command_refuses_a_bad_grid_with_one_line(tmp_path, capsys):
    from rrps.cli import run

    g = tmp_path / "g.toml"
    g.write_text("[design]\nalpha = [[0, 90]]\n")
    assert run(["sweep", "--grid", str(g), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rrps: error: alpha = ") and err.count("\n") == 1
    assert not (tmp_path / "o").exists()
    g.write_text("not toml [")
    assert run(["sweep", "--grid", str(g), "--out", str(tmp_path / "o")]) == 2
