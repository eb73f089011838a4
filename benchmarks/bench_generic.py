"""Benchmark: the generic path (rrps.described.generic, the description traced by JAX) against the
hand-written kernels of the 3-(rR)PS (rrps.rrps3.builtin.ThreeRRPS: the numba kernel), on the same
samples, in one run; and the built-in five-bar and 3-RPR on the generic path.

Run: python benchmarks/bench_generic.py [--n 100000] [--config II]
Reported: samples per second of ``terms`` (W_a, sigma, det A, q and rates: what crossing and
planning evaluate), after the first call (compilation) is timed on its own, and the largest
relative difference of tau between the two 3-(rR)PS paths.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rrps.described.mechanisms import five_bar, three_rpr, three_rrps
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, Mechanism


def _rate(f, repeat: int) -> tuple[float, float]:
    """(seconds of the first call, best seconds of ``repeat`` later calls)."""
    t0 = time.perf_counter()
    f()
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return first, best


def _samples(model, n: int, rng, scale):
    x0 = np.asarray(model.mujoco().default_reference(), float)
    x = x0 + rng.uniform(-1, 1, (n, len(x0))) * scale
    return x, rng.normal(size=x.shape), rng.normal(size=x.shape)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--config", default="II")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    mech = Mechanism(config=Configuration.named(args.config))
    hand, gen = as_model(mech), three_rrps(mech)
    x, xd, xdd = _samples(hand, args.n, rng, 0.1)
    for name, m in (("hand-written (numba)", hand), ("generic (JAX)", gen)):
        first, best = _rate(lambda m=m: m.terms(x, xd, xdd), args.repeat)
        print(
            f"3-(rR)PS {args.config}, {name:22s}: {args.n / best:12,.0f} samples/s "
            f"(first call {first:.2f} s)"
        )
    ta, tb = gen.inverse_dynamics(x, xd, xdd).tau, hand.inverse_dynamics(x, xd, xdd).tau
    ok = np.all(np.isfinite(tb), axis=1)
    rel = np.max(np.abs(ta[ok] - tb[ok])) / np.max(np.abs(tb[ok]))
    print(f"  tau: largest difference {rel:.2e} of the largest |tau|")
    for name, m, scale in (("five-bar", five_bar(), 0.01), ("3-RPR", three_rpr(), 0.05)):
        x, xd, xdd = _samples(m, args.n, rng, scale)
        first, best = _rate(lambda: m.terms(x, xd, xdd), args.repeat)
        print(
            f"{name:8s} generic (JAX): {args.n / best:12,.0f} samples/s (first call {first:.2f} s)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
