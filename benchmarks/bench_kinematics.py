"""Benchmark: det A over 10^6 poses in each configuration (target: <= 1 s on 2 cores).

Run: python benchmarks/bench_kinematics.py [--n 1000000] [--repeat 5]
Prints the best wall time of ``repeat`` runs after one warm-up (compilation excluded and
reported separately), and whether it meets the target.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import Configuration, Mechanism

TARGET_S = 1.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    ok = True
    cases = {
        "I (beta 54.7356)": Configuration.named("I"),
        "I (paper chart)": Configuration.named("I", chart="paper"),
        "II (30, 30)": Configuration.named("II", alpha=math.radians(30), beta=math.radians(30)),
        "III": Configuration.named("III"),
    }
    for name, cfg in cases.items():
        mech = Mechanism(config=cfg)
        x = rng.uniform(-1.5, 1.5, (args.n, 3))
        if cfg.name == "III":
            x[:, 2] = rng.uniform(0.2, 0.45, args.n)
        t0 = time.perf_counter()
        kin.det_A(mech, x)
        first = time.perf_counter() - t0
        best = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            d = kin.det_A(mech, x)
            best = min(best, time.perf_counter() - t0)
        assert d.shape == (args.n,) and np.all(np.isfinite(d))
        met = best <= TARGET_S
        ok &= met
        print(
            f"det A, {args.n:.0e} poses, Config {name}: best {best:.3f} s "
            f"(first call with compilation {first:.2f} s) -> "
            f"{'meets' if met else 'MISSES'} the {TARGET_S:g} s target"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
