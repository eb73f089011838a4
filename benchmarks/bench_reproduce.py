"""Where `rrps reproduce` spends its time, cold and warm (never timed in tests).

    python benchmarks/bench_reproduce.py [--quick] [--before REV]

Runs ``rrps reproduce`` four times in fresh processes: first with empty caches (a new
``RRPS_CACHE_DIR`` for JAX's compiled and exported kernels, a new ``NUMBA_CACHE_DIR`` and a
new ``RRPS_REPORT_CACHE``), then again with nothing changed (the report comes from the
results cache), then with ``--formats png,svg`` (the report is not cached in those
formats: its computed stages come from the cache, the figures are drawn), then with
``--no-cache`` (computed afresh, the compiled kernels cached).
For each: the wall time, the CPU time of the whole process tree, and the stages the report
records in ``summary.json`` (the main process's maps, Jacobians and dynamics; each crossing
worker's cases and its kernel compile or wait), beside the host's speed: a plain Python
loop (``x += i * i`` for i < 10^7) in the same run, and the issue's budgets (120 s, 10 s
and 60 s), which hold on a host where that loop takes 1.6 s or less. With ``--before
REV`` the same runs of that git revision's source come first (``benchmarks/_revision.py``;
a revision without a results cache or ``--no-cache`` computes every run afresh).
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

from _revision import checkout, rrps_command, short

LOOP = "x = 0\nfor i in range(10**7):\n    x += i * i"

#: (run, extra arguments, budget s or None)
RUNS = (
    ("from empty caches", [], 120.0),
    ("again, nothing changed", [], 10.0),
    ("--formats png,svg, the stages cached", ["--formats", "png,svg"], None),
    ("--no-cache, compiled kernels cached", ["--no-cache"], 60.0),
)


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


def series(label: str, src: str | None, tmp: str, quick: bool, cached: bool) -> None:
    """The three runs of one rrps (``src`` None: the installed one) in fresh caches."""
    env = dict(
        os.environ,
        RRPS_CACHE_DIR=os.path.join(tmp, label, "jax"),
        NUMBA_CACHE_DIR=os.path.join(tmp, label, "numba"),
        RRPS_REPORT_CACHE=os.path.join(tmp, label, "reports"),
    )
    prefix, env = rrps_command(src, env)
    for i, (run, extra, budget) in enumerate(RUNS):
        if not cached and extra:
            continue  # an rrps without a results cache: its second run is this one
        out = os.path.join(tmp, label, f"out{i}")
        wall, cpu = timed(
            prefix + ["reproduce", "--out", out] + extra + (["--quick"] if quick else []), env
        )
        with open(os.path.join(out, "summary.json")) as fh:
            summary = json.load(fh)
        verdict = (
            "no budget"
            if budget is None
            else f"budget {budget:g} s: {'met' if wall <= budget else 'MISSED'}"
        )
        print(
            f"{label}: rrps reproduce{' --quick' if quick else ''}, {run}: {wall:.1f} s "
            f"wall, {cpu:.1f} s CPU ({verdict})",
            flush=True,
        )
        if i != 1 or not cached:  # a copied report records the run it was made by
            for line in stages(summary):
                print(f"    {line}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="rrps reproduce --quick")
    ap.add_argument("--before", default=None, help="a git revision to time first")
    a = ap.parse_args()
    loop, _ = timed([sys.executable, "-c", LOOP], dict(os.environ))
    print(f"host: the plain loop takes {loop:.2f} s (budgets hold at 1.6 s or less)")
    with tempfile.TemporaryDirectory() as tmp:
        if a.before:
            src = checkout(a.before, os.path.join(tmp, "rev"))
            series(f"before ({short(a.before)})", src, tmp, a.quick, False)
        series("now", None, tmp, a.quick, True)


if __name__ == "__main__":
    main()
