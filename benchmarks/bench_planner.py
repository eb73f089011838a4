"""Planner benchmarks (never timed in tests).

    python benchmarks/bench_planner.py [--repeat 5]

1. The median wall time of ``rrps.planning.plan`` per case of the reproduction (every
   value free but Config I's rate, the paper's 2 s): the convex planner (the default),
   the multi-start NLP it replaced (``PlannerSettings(method='multistart')``) and the
   paper's polynomial, with the peak |tau| found, the certified lower bound, the gap and
   the force ripple, after one warm-up call (compilation).
2. The local solver, measured and chosen: the whole planner with SLSQP (the default) and
   with trust-constr, and what a user would otherwise write, Nelder-Mead on a penalty
   (peak + 1e3 x the largest violation) from the best-screened start of the same NLP.
"""

import argparse
import math
import statistics
import time
import warnings

import numpy as np
from scipy.optimize import minimize

from rrps import paper
from rrps.model import Mechanism, Params
from rrps.planning import PlannerSettings, plan, single_dof_knots
from rrps.planning import solve as S
from rrps.planning.planner import problems
from rrps.reproduction import CROSSING_CASES, case_knots


def cases():
    paths = {c["key"]: c for c in paper.paper_paths()}
    for key, pkey, how in CROSSING_CASES:
        mech = Mechanism(Params(), paths[key]["config"])
        yield key, mech, case_knots(mech, paths[key], paper.PAPER_PLANS[pkey], how)
    mech = Mechanism(Params(), paths["III"]["config"])
    D = math.radians
    kn = single_dof_knots(paths["III"]["fixed"], 1, [D(30), D(60), D(90)], (0, 0.634, 1.0))
    yield "III_0.634_wide", mech, kn


def _runs(key):
    """(label, keyword arguments) of the planner runs of one case: the convex planner
    (the default) beside the multi-start NLP it replaced, and the paper's polynomial."""
    if key == "III_0.634_wide":
        return [("polynomial", {"family": "polynomial",
                                "bounds": {1: (math.radians(0.5), math.radians(120))}})]
    return [("convex", {}), ("multistart", {"settings": PlannerSettings(method="multistart")}),
            ("polynomial", {"family": "polynomial"})]


def planning_times(repeat: int) -> None:
    print("case, method: median plan time (s) over", repeat, "runs (the convex core's own "
          "share); status; peak |tau|, certified lower bound, gap (N, N, %); ripple")
    for key, mech, kn in cases():
        for label, kw in _runs(key):
            plan(mech, kn, (1,), **kw)
            ts, core = [], []
            for _ in range(repeat):
                t0 = time.perf_counter()
                p = plan(mech, kn, (1,), **kw)
                ts.append(time.perf_counter() - t0)
                core.append(p.certificate.get("seconds", math.nan))
            c = p.certificate
            cert = (f"{c['lower_bound_N']:9.4g} {100 * c['gap_rel']:6.2f}"
                    if c.get("gap_rel") is not None else f"{'-':>9s} {'-':>6s}")
            rip = " ".join(f"{v:.2f}" for v in p.ripple)
            print(f"{key:16s} {label:10s} {statistics.median(ts):6.2f} s "
                  f"({statistics.median(core):5.2f} s)  {p.status.value:16s} {p.peak:9.4g} "
                  f"{cert}  {rip}")


def solvers() -> None:
    D = math.radians
    mech = Mechanism(Params(), [c for c in paper.paper_paths() if c["key"] == "III"][0]["config"])
    kn = single_dof_knots((0.0, 0.0, paper.EQ34_Z), 1, [D(30), D(60), D(90)], (0, 1, 2))
    print("\nthe whole planner with each local solver (Config III spline, 0, 1, 2 s):")
    for name, st in (("slsqp", PlannerSettings()),
                     ("trust-constr", PlannerSettings(maxiter=25, probe_iter=6))):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            p = plan(mech, kn, (1,), solver=name, settings=st)
        print(f"  {name:14s} {time.perf_counter() - t0:6.2f} s, {p.solver['iterations']:4d} "
              f"iterations, {p.status.value}, peak {p.peak:8.4g} N")
    probs = problems(mech, kn, (1,))
    pool = [(pr, u) for pr in probs for u in S._candidates(pr, 48)]
    pr, u0 = min(pool, key=lambda q: S._screen(*q))

    def penalty(u):
        viol, _ = pr.violation(u)
        pk = pr.peak(u)
        return (pk if np.isfinite(pk) else 1e9) / pr.F0 + 1e3 * viol

    t0 = time.perf_counter()
    with np.errstate(all="ignore"):
        res = minimize(penalty, u0, method="Nelder-Mead",
                       options={"maxfev": 3000, "xatol": 1e-4, "fatol": 1e-6})
    print(f"  {'nelder-mead':14s} {time.perf_counter() - t0:6.2f} s, {res.nfev:4d} evaluations "
          f"of a penalty (peak + 1e3 x violation) from the best screened start: peak "
          f"{pr.peak(res.x):8.4g} N, violation {pr.violation(res.x)[0]:.2g}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    planning_times(args.repeat)
    solvers()


if __name__ == "__main__":
    main()
