"""Benchmark: XLA compile time and run time of rrps' kernels with rrps.defaults.XLA_OPTIONS
(the CPU back end's classic fusion emitters) against XLA's defaults, in one run.

Run: python benchmarks/bench_compile.py [--repeat 2]
Each variant runs in a fresh process without a persistent cache, so every kernel is
compiled: the 3-(rR)PS twist Jacobian (real and complex), d(det A), the Lagrangian inverse
dynamics (JAX) and the five-bar's ``terms`` (the generic path, real and complex, which
keeps XLA's defaults in both variants: see rrps.defaults.XLA_OPTIONS).
Reported: XLA compile seconds (jax.monitoring), the best of 5 warm calls per kernel, and
the largest relative difference of their values between the two variants.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

CHILD = r"""
import json, sys, time, collections
import numpy as np
import rrps.defaults as D
import rrps.runtime as C
if sys.argv[1] == "default":
    D.XLA_OPTIONS = {}
C.configure(None)
import jax.monitoring as m
tot = collections.Counter()
m.register_event_duration_secs_listener(lambda n, d, **k: tot.__setitem__(n, tot[n] + d))
from rrps.rrps3.builtin import as_model
from rrps.rrps3.dynamics import inverse_dynamics
from rrps.described.mechanisms import five_bar
from rrps.rrps3.model import Configuration, Mechanism
rng = np.random.default_rng(0)
mech = Mechanism(config=Configuration.named("II", alpha=0.5, beta=0.5))
model, fb = as_model(mech), five_bar()
X = rng.uniform(-0.5, 0.5, (4001, 3))
Y = np.asarray(fb.desc.reference) + 0.005 * rng.standard_normal((4001, 2))
kernels = {
    "twist Jacobian": lambda: model.physical_jacobian(X),
    "twist Jacobian, complex": lambda: model.physical_jacobian(X + 1e-20j),
    "d(det A)": lambda: model.det_A_derivative(X, X),
    "Lagrangian inverse dynamics": lambda: inverse_dynamics(mech, X, X, X, method="lagrange").tau,
    "five-bar terms": lambda: np.concatenate([np.ravel(v) for v in fb.terms(Y, Y, Y)]),
    "five-bar terms, complex": lambda: np.concatenate(
        [np.ravel(v) for v in fb.terms(Y + 1e-20j, Y, Y)]),
}
out = {"run_ms": {}, "values": {}}
for name, f in kernels.items():
    v = np.asarray(f())
    ts = []
    for _ in range(5):
        t0 = time.perf_counter(); f(); ts.append(time.perf_counter() - t0)
    out["run_ms"][name] = 1e3 * min(ts)
    out["values"][name] = [np.real(v).ravel().tolist(), np.imag(v).ravel().tolist()]
out["compile_s"] = tot["/jax/core/compile/backend_compile_duration"]
json.dump(out, sys.stdout)
"""


def _variant(name: str) -> dict:
    res = subprocess.run(
        [sys.executable, "-c", CHILD, name], capture_output=True, text=True, check=True
    )
    return json.loads(res.stdout)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="fresh processes per variant")
    args = ap.parse_args(argv)
    runs = {v: [_variant(v) for _ in range(args.repeat)] for v in ("default", "rrps")}
    for v, rs in runs.items():
        comp = ", ".join(f"{r['compile_s']:.1f}" for r in rs)
        print(f"{v:8s} XLA compile s: {comp}")
    print(f"{'kernel':32s} {'default ms':>11s} {'rrps ms':>9s} {'max rel diff':>13s}")
    for k in runs["default"][0]["run_ms"]:
        a = min(r["run_ms"][k] for r in runs["default"])
        b = min(r["run_ms"][k] for r in runs["rrps"])
        va = np.asarray(runs["default"][0]["values"][k])
        vb = np.asarray(runs["rrps"][0]["values"][k])
        scale = np.maximum(np.abs(va), 1e-300 + np.max(np.abs(va), axis=1, keepdims=True) * 1e-3)
        rel = float(np.nanmax(np.abs(va - vb) / scale))
        print(f"{k:32s} {a:11.2f} {b:9.2f} {rel:13.1e}")


if __name__ == "__main__":
    main()
