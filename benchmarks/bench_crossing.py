"""Crossing benchmarks: Taylor coefficients at t_s and whole plans (never timed in tests).

python benchmarks/bench_crossing.py
"""

import math
import time

import numpy as np

from rrps import crossing as cr
from rrps.paper import EQ34_Z
from rrps.planning import plan, single_dof_knots
from rrps.rrps3.model import Configuration, Mechanism


def best(fn, n=5):
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    D = math.radians
    mech = Mechanism(config=Configuration.named("III"))
    jet = np.zeros((4, 3))
    jet[0] = (0.0, D(60), EQ34_Z)
    jet[1:, 1] = (1.42, 83.3, 0.0)
    mo = cr.jet_motion(1.0, jet)
    cr.motion_taylor(mech, mo, 1.0)
    t = best(lambda: [cr.motion_taylor(mech, mo, 1.0) for _ in range(100)])
    print(
        f"Taylor coefficients of delta, sigma, W_a, q at t_s (64-point Cauchy FFT): "
        f"{t / 100 * 1e3:.2f} ms per call"
    )
    kn = single_dof_knots(
        (0.0, 0.0, EQ34_Z), 1, [D(30), D(60), D(90)], (0, 1, 2), [None], [None], [None]
    )
    for label, kw in (("spline", {}), ("polynomial", {"family": "polynomial"})):
        plan(mech, kn, (1,), **kw)
        t = best(lambda: plan(mech, kn, (1,), **kw), n=3)
        print(
            f"plan, Config III 30 -> 60 -> 90 deg at 0, 1, 2 s, every value free, {label}: "
            f"{t:.2f} s (benchmarks/bench_planner.py: every case)"
        )


if __name__ == "__main__":
    main()
