"""Benchmark: rrps' inverse dynamics on 10^5 samples against MuJoCo's per-sample path on
the same samples (targets: rrps <= 0.1 s, and at least 20 times faster than MuJoCo).

Run: python benchmarks/bench_dynamics.py [--n 100000] [--config II]
The MuJoCo path is what `rrps verify` does per sample: set the tree's state, mj_inverse
with constraints disabled, two mj_jac per leg, one 12x12 solve. Both paths' forces are
compared, so the timing is of work that gives the same answer.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from rrps.rrps3.dynamics import inverse_dynamics
from rrps.rrps3.model import Configuration, Mechanism
from rrps.sim.verify import mujoco_inverse

TARGET_S, TARGET_RATIO = 0.1, 20.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--config", default="II")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    mech = Mechanism(config=Configuration.named(args.config))
    t = np.linspace(0.0, 2.0, args.n)[:, None]
    if mech.config.name == "III":
        x0, amp = np.array([0.1, 0.4, 0.32]), np.array([0.2, 0.3, 0.02])
    else:
        x0, amp = np.array([0.2, 0.5, -0.1]), np.array([0.3, 0.3, 0.3])
    w = np.array([1.3, 2.1, 1.7])
    x, xd, xdd = x0 + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
    t0 = time.perf_counter()
    inverse_dynamics(mech, x, xd, xdd)
    first = time.perf_counter() - t0
    best = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = inverse_dynamics(mech, x, xd, xdd)
        best = min(best, time.perf_counter() - t0)
    t0 = time.perf_counter()
    chk = mujoco_inverse(mech, x, xd, xdd, tau_rrps=res.tau)
    t_mj = time.perf_counter() - t0
    ratio = t_mj / best
    print(f"Config {mech.config.name}, {args.n:.0e} samples")
    print(
        f"rrps inverse dynamics: best {best:.3f} s of {args.repeat} (first call with "
        f"compilation {first:.2f} s) -> {'meets' if best <= TARGET_S else 'MISSES'} "
        f"the {TARGET_S:g} s target"
    )
    print(
        f"MuJoCo per-sample path: {t_mj:.2f} s; rrps is {ratio:.1f}x faster -> "
        f"{'meets' if ratio >= TARGET_RATIO else 'MISSES'} the {TARGET_RATIO:g}x target"
    )
    print(f"agreement: per-leg mean |difference| {np.array2string(chk.mae, precision=2)} N")
    return 0 if best <= TARGET_S and ratio >= TARGET_RATIO else 1


if __name__ == "__main__":
    raise SystemExit(main())
