"""How long the command line makes a user wait (never timed in tests).

    python benchmarks/bench_cli.py [--repeat 3] [--before REV]

Each command runs in a fresh process (``rrps`` as installed, caches warm: run once first),
the median wall time over ``--repeat`` runs beside its budget and beside the host's speed,
the time of a plain Python loop (``x += i * i`` for i < 10^7) in the same run: the budgets
hold on a host where that loop takes 1.6 s or less. With ``--before REV`` each command
also runs from that git revision's source (``benchmarks/_revision.py``), in the same run.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

from _revision import checkout, rrps_command, short

LOOP = "x = 0\nfor i in range(10**7):\n    x += i * i"

#: (label, arguments after ``rrps``, budget in s)
COMMANDS = (
    ("rrps --help", ["--help"], 0.5),
    ("rrps plan --help", ["plan", "--help"], 0.5),
    ("rrps --version", ["--version"], 0.5),
    ("rrps pose (one pose)", ["pose", "--config", "III", "--x", "0,60,0.33802"], 1.5),
    (
        "rrps plan (Configuration III, 0, 1, 2 s)",
        [
            "plan",
            "--config",
            "III",
            "--vary",
            "theta",
            "--fix",
            "phi=0,z=0.33802",
            "--through",
            "30,60,90",
            "--times",
            "0,1,2",
            "--out",
            "{out}/plan",
        ],
        5.0,
    ),
)


def wall(argv: list[str], env: dict | None = None) -> float:
    """Seconds of one fresh process running ``argv``; exits on a failed command."""
    t0 = time.perf_counter()
    r = subprocess.run(argv, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed ({r.returncode}): {r.stderr.strip()[:200]}")
    return time.perf_counter() - t0


def median_wall(prefix, env, args, out: str, n: int) -> float:
    """The median of ``n`` fresh runs of ``prefix + args`` after one to warm the caches."""
    argv = prefix + [a.replace("{out}", out) for a in args]
    wall(argv, env)
    return statistics.median(wall(argv, env) for _ in range(n))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", default=None, help="a git revision to time beside")
    a = ap.parse_args()
    loop = wall([sys.executable, "-c", LOOP])
    print(f"host: the plain loop takes {loop:.2f} s (budgets hold at 1.6 s or less)")
    with tempfile.TemporaryDirectory() as out:
        runs = [("now", None)]
        if a.before:
            runs.insert(0, (f"before ({short(a.before)})", checkout(a.before, out)))
        print(f"{'command':45s} " + " ".join(f"{lab:>16s}" for lab, _ in runs) + "  budget")
        for label, args, budget in COMMANDS:
            ts = [median_wall(*rrps_command(src), args, out, a.repeat) for _, src in runs]
            print(
                f"{label:45s} "
                + " ".join(f"{t:14.2f} s" for t in ts)
                + f"  {budget:g} s: {'met' if ts[-1] <= budget else 'MISSED'}",
                flush=True,
            )


if __name__ == "__main__":
    main()
