"""Benchmark: what Dask's worker profiler costs rrps' sweeps, in one run.

Run: python benchmarks/bench_cluster.py [--designs 8]
Reported: the seconds of one design sweep with the crossing metric (the planner's work)
on a one-worker LocalCluster with Dask's statistical profiler on (Dask's default: every
worker samples its threads' stacks each 10 ms, for the dashboard's Profile page), then off
(what :func:`rrps.sweeps.cluster.dask_client` starts), twice in turn, and the worker's CPU
seconds in each. A warm-up sweep of two designs runs first on each cluster, so start-up
and compilation are left out.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import dask
import psutil
from distributed import Client, LocalCluster

from rrps.sweeps import design as ds

SMALL = Path(__file__).resolve().parents[1] / "examples" / "sweep_small.toml"


def _run(grid, profile: bool) -> tuple[float, float]:
    with (
        dask.config.set({"distributed.worker.profile.enabled": profile}),
        LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        ds.sweep(replace(grid, designs=grid.designs[:2]), client)  # warm the worker
        proc = psutil.Process(next(iter(client.run(os.getpid).values())))
        c0, t0 = sum(proc.cpu_times()[:2]), time.perf_counter()
        ds.sweep(grid, client)
        return time.perf_counter() - t0, sum(proc.cpu_times()[:2]) - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=8)
    a = ap.parse_args()
    grid = ds.grid_from_dict(tomllib.loads(SMALL.read_text()))
    grid = replace(grid, designs=grid.designs[: a.designs], chunk=1)
    for profile in (True, False, True, False):
        wall, cpu = _run(grid, profile)
        print(
            f"profiler {'on ' if profile else 'off'}: {a.designs} designs in {wall:.1f} s "
            f"(worker CPU {cpu:.1f} s)"
        )


if __name__ == "__main__":
    main()
