"""Benchmark: a design sweep (rrps.sweeps.design.sweep) in one process, and on Dask LocalClusters
of 1 and 2 worker processes, on the same designs, in one run.

Run: python benchmarks/bench_sweep.py [--designs 240] [--crossing] [--cores]
Reported: designs per second of each (the cluster's start-up and its workers' first
compilation are left out: a warm-up sweep of a few designs runs first on each cluster),
and the scaling efficiency (2-worker rate / (2 x 1-worker rate)). One rrps process keeps
about 1.6 cores busy (JAX runs its kernels on its own threads beside Python), so on a
2-core machine a second worker gains little; --cores pins the one-process and 1-worker
runs to one core and the 2-worker run to two (os.sched_setaffinity, inherited by the
workers), which measures the scaling per core. Without --crossing the metrics are the
workspace fractions, the singular points on the reference path and the moving mass; with
it, the reference crossing is planned too (about 2 s per design).
"""

from __future__ import annotations

import argparse
import os
import time
import tomllib
from dataclasses import replace
from pathlib import Path

from rrps.sweeps import design as ds
from rrps.sweeps.cluster import dask_client

SMALL = Path(__file__).resolve().parents[1] / "examples" / "sweep_small.toml"


def _grid(n: int, crossing: bool) -> ds.Grid:
    tables = tomllib.loads(SMALL.read_text())
    tables["design"]["a"] = {"start": 0.2, "stop": 0.3, "num": max(1, n // 24)}
    if not crossing:
        tables["metrics"]["compute"] = ["workspace", "singular_points", "mass"]
    g = ds.grid_from_dict(tables)
    return replace(g, designs=g.designs[:n], chunk=4)


def _rate(grid: ds.Grid, client) -> float:
    if client is not None:
        ds.sweep(replace(grid, designs=grid.designs[:4]), client)  # warm the workers
    t0 = time.perf_counter()
    ds.sweep(grid, client)
    return len(grid.designs) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=240)
    ap.add_argument("--crossing", action="store_true")
    ap.add_argument(
        "--cores",
        action="store_true",
        help="one core for one process or worker, two for two workers",
    )
    a = ap.parse_args()
    grid = _grid(a.designs, a.crossing)
    cores = sorted(os.sched_getaffinity(0))
    if a.cores:
        os.sched_setaffinity(0, cores[:1])
    ds.sweep(replace(grid, designs=grid.designs[:4]))  # compile here first
    serial = _rate(grid, None)
    rates = {}
    for w in (1, 2):
        if a.cores:
            os.sched_setaffinity(0, cores[:w])
        with dask_client(w) if w > 1 else _one_worker() as client:
            rates[w] = _rate(grid, client)
    print(
        f"{len(grid.designs)} designs, metrics {', '.join(grid.metrics)}"
        + (" (pinned: 1 core, 1 core, 2 cores)" if a.cores else "")
    )
    print(f"  one process (no Dask): {serial:.3g} designs/s")
    for w, r in rates.items():
        print(f"  LocalCluster, {w} worker(s): {r:.3g} designs/s")
    print(f"  scaling efficiency 2 workers: {rates[2] / (2 * rates[1]):.0%}")


def _one_worker():
    """A LocalCluster of one worker process (rrps.sweeps.cluster.dask_client(1) runs in-process)."""
    import logging
    from contextlib import contextmanager

    from distributed import Client, LocalCluster

    @contextmanager
    def ctx():
        with (
            LocalCluster(
                n_workers=1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            ) as c,
            Client(c) as client,
        ):
            yield client

    return ctx()


if __name__ == "__main__":
    main()
