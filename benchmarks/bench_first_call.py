"""Benchmark: the first call of rrps' JAX kernels in a new process whose caches are warm,
with the traced kernels kept (rrps.runtime.SharedJit's ``jax.export`` files, the default)
against traced again in every process (the XLA cache alone), in one run.

Run: python benchmarks/bench_first_call.py [--repeat 3]
Each variant gets its own cache folder, filled by one process first; then fresh
processes time each kernel's first call (trace or load, then XLA's cache, then the run)
on 4001 samples, then the best of 5 warm calls: the 3-(rR)PS twist Jacobian (real and
complex), d(det A) and the
Lagrangian inverse dynamics. Reported: seconds per first call and milliseconds per warm
call (best over the repeats), and whether the two variants' values are the same bits.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
import numpy as np
import rrps.runtime as C
if sys.argv[1] == "traced":
    C._exported = lambda *a: None  # the kernels traced in every process
C.configure(sys.argv[2])
from rrps.rrps3.builtin import as_model
from rrps.rrps3.dynamics import inverse_dynamics
from rrps.rrps3.model import Configuration, Mechanism
rng = np.random.default_rng(0)
mech = Mechanism(config=Configuration.named("II", alpha=0.5, beta=0.5))
model = as_model(mech)
X = rng.uniform(-0.5, 0.5, (4001, 3))
kernels = {
    "twist Jacobian": lambda: model.physical_jacobian(X),
    "twist Jacobian, complex": lambda: model.physical_jacobian(X + 1e-20j),
    "d(det A)": lambda: model.det_A_derivative(X, X),
    "Lagrangian inverse dynamics": lambda: inverse_dynamics(mech, X, X, X, method="lagrange").tau,
}
out = {"first_s": {}, "run_ms": {}, "values": {}}
for name, f in kernels.items():
    t0 = time.perf_counter()
    v = np.asarray(f())
    out["first_s"][name] = time.perf_counter() - t0
    ts = []
    for _ in range(5):
        t0 = time.perf_counter(); f(); ts.append(time.perf_counter() - t0)
    out["run_ms"][name] = 1e3 * min(ts)
    out["values"][name] = [np.real(v).ravel().tolist(), np.imag(v).ravel().tolist()]
json.dump(out, sys.stdout)
"""


def _child(variant: str, cache: str) -> dict:
    p = subprocess.run(
        [sys.executable, "-c", CHILD, variant, cache], capture_output=True, text=True, check=True
    )
    return json.loads(p.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="measured processes per variant")
    args = ap.parse_args()
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for variant in ("traced", "exported"):
            cache = f"{tmp}/{variant}"
            _child(variant, cache)  # fills XLA's cache (and the exported files)
            runs = [_child(variant, cache) for _ in range(args.repeat)]
            res[variant] = {
                m: {k: min(r[m][k] for r in runs) for k in runs[0][m]}
                for m in ("first_s", "run_ms")
            }
            res[variant]["values"] = runs[0]["values"]
    print(f"{'kernel':32s} {'first call, s':>20s} {'warm call, ms':>20s} same bits")
    print(f"{'':32s} {'traced':>9s} {'exported':>10s} {'traced':>9s} {'exported':>10s}")
    for k, t in res["traced"]["first_s"].items():
        e = res["exported"]["first_s"][k]
        rt, re_ = res["traced"]["run_ms"][k], res["exported"]["run_ms"][k]
        same = res["traced"]["values"][k] == res["exported"]["values"][k]
        print(f"{k:32s} {t:9.3f} {e:10.3f} {rt:9.2f} {re_:10.2f} {same}")
    tt, te = (sum(res[v]["first_s"].values()) for v in ("traced", "exported"))
    print(f"{'all four':32s} {tt:9.3f} {te:11.3f}")


if __name__ == "__main__":
    main()
