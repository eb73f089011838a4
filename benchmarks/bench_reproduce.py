"""Where `rrps reproduce` spends its time, cold and warm (never timed in tests).

    python benchmarks/bench_reproduce.py [--quick]

Runs ``rrps reproduce`` twice in fresh processes: first with empty caches (a new
``RRPS_CACHE_DIR`` for JAX's compiled and exported kernels and a new ``NUMBA_CACHE_DIR``),
then again with those caches filled. For each: the wall time, the CPU time of the whole
process tree, and the stages the report records in ``summary.json`` (the main process's
maps, Jacobians and dynamics; each crossing worker's cases and its kernel compile or
wait), beside the host's speed: a plain Python loop (``x += i * i`` for i < 10^7) in the
same run. The issue's budgets (120 s cold after ``pip install .``, 60 s with compiled
kernels cached) hold on a host where that loop takes 1.6 s or less.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

LOOP = "x = 0\nfor i in range(10**7):\n    x += i * i"


def timed(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall s, CPU s of the child processes) of one command; exits when it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed ({r.returncode}): {r.stderr.strip()[-300:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def stages(summary: dict) -> list[str]:
    """The stage times the report records (s)."""
    out = [f"main process stages {summary.get('seconds_main_stages', float('nan')):.1f} s"]
    for k, v in sorted(summary.get("crossings", {}).get("seconds_worker", {}).items()):
        out.append(f"worker {k}: {v:.1f} s")
    out.append(f"report total {summary.get('seconds', float('nan')):.1f} s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="rrps reproduce --quick")
    quick = ap.parse_args().quick
    loop, _ = timed([sys.executable, "-c", LOOP], dict(os.environ))
    print(f"host: the plain loop takes {loop:.2f} s (budgets hold at 1.6 s or less)")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, RRPS_CACHE_DIR=os.path.join(tmp, "jax"),
                   NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        for run in ("empty caches", "caches filled"):
            out = os.path.join(tmp, run.replace(" ", "_"))
            wall, cpu = timed(["rrps", "reproduce", "--out", out]
                              + (["--quick"] if quick else []), env)
            with open(os.path.join(out, "summary.json")) as fh:
                summary = json.load(fh)
            print(f"rrps reproduce{' --quick' if quick else ''}, {run}: {wall:.1f} s wall, "
                  f"{cpu:.1f} s CPU", flush=True)
            for line in stages(summary):
                print(f"    {line}")


if __name__ == "__main__":
    main()
