"""Planner benchmarks (never timed in tests).

    python benchmarks/bench_planner.py [--repeat 5] [--cases KEY,...] [--slack]

1. The median wall time of ``rrps.planning.plan`` per case (:func:`cases`): the convex
   planner (the default) beside the multi-start NLP it replaced
   (``PlannerSettings(method='multistart')``, one timed run: it takes seconds), with the
   peak |tau| found (the duration for the time objective), the certified bound, the gap,
   the static floor and the force ripple, after one warm-up call (compilation).
2. The local solver of the multi-start NLP, measured and chosen: SLSQP (its default) and
   with trust-constr, and what a user would otherwise write, Nelder-Mead on a penalty
   (peak + 1e3 x the largest violation) from the best-screened start of the same NLP.
3. The peak slack (``--slack`` alone): each convex peak plan at the default slack and at
   0, its gap to the certified bound (what a local polish could still gain) and ripple.
"""

import argparse
import math
import statistics
import time
import warnings

import numpy as np
from scipy.optimize import minimize

from rrps import paper
from rrps.described.mechanisms import three_rpr
from rrps.planning import Limits, PlannerSettings, path_knots, plan, single_dof_knots
from rrps.planning import solve as S
from rrps.planning.planner import problems
from rrps.report.reproduction import CROSSING_CASES, case_question, planner_cases
from rrps.rrps3.model import Mechanism, Params


def cases():
    """(key, mechanism, knots, varied, the convex run's keyword arguments): the
    reproduction's five crossings, Config III past its goal (theta up to 120 deg) and at the
    paper's rate 1.42 rad/s, II 30/30 at the knot times of the best plan, the shortest
    crossings of Config III under 30 N and 50 N, the five-bar, the 3-RPR (phi through 0),
    and the paper's polynomial."""
    paths = {c["key"]: c for c in paper.paper_paths()}
    for key, _, _ in CROSSING_CASES:
        yield (key, *case_question(Params(), key), (1,), {})
    D = math.radians
    further = {c[0]: c for c in planner_cases()}  # the report's planner table's
    yield further["III_wide"]
    yield further["III_rate_1.42"]
    iii = Mechanism(Params(), paths["III"]["config"])
    fix = paths["III"]["fixed"]
    kn = single_dof_knots(fix, 1, [D(30), D(60), D(90)], (0, 1, 2))
    ii = Mechanism(Params(), paths["II_30_30"]["config"])
    yield (
        "II_30_30_best",
        ii,
        single_dof_knots(
            paths["II_30_30"]["fixed"],
            1,
            [D(v) for v in (-60, -31.2089822351, 32.0869632876, 60)],
            (0, 0.875, 1.209, 2),
        ),
        (1,),
        {},
    )
    for lim in (30.0, 50.0):
        yield (
            f"III_time_{lim:g}N",
            iii,
            kn,
            (1,),
            {"objective": "time", "limits": Limits(tau=(lim,) * 3)},
        )
    yield further["five_bar"]
    yield (
        "three_rpr",
        three_rpr(),
        path_knots((0.0, 0.0, 0.0), [2], [[-0.3, 0.0, 0.3]], [0.0, 1.0, 2.0]),
        (2,),
        {},
    )
    yield (
        "III_theta_z",
        iii,
        path_knots(
            (0.0, 0.0, 0.0), (1, 2), [[D(30), D(60), D(90)], [0.33799, 0.33799, 0.32]], (0, 1, 2)
        ),
        (1, 2),
        {},
    )
    kn = single_dof_knots(fix, 1, [D(30), D(60), D(90)], (0, 0.634, 1.0))
    yield "III_0.634_wide", iii, kn, (1,), {"family": "polynomial", "bounds": {1: (D(0.5), D(120))}}


def _runs(key, kw):
    """(label, keyword arguments) of the planner runs of one case: the convex planner
    (the default) beside the multi-start NLP it replaced (the time objective's and the
    polynomial's only)."""
    if kw.get("family") == "polynomial":
        return [("polynomial", kw)]
    return [
        ("convex", kw),
        ("multistart", {**kw, "settings": PlannerSettings(method="multistart")}),
    ]


def _value(p, c, objective):
    """(the plan's figure, the certified bound, the gap %) as text: N, or s for the time
    objective."""
    if objective == "time":
        bound, own = c.get("shortest_duration_s"), p.duration
    else:
        bound, own = c.get("lower_bound_N"), p.peak
    gap = c.get("gap_rel")
    return (
        f"{own:9.4g}",
        f"{bound:9.4g}" if bound else f"{'-':>9s}",
        f"{100 * gap:6.2f}" if gap is not None else f"{'-':>6s}",
    )


def planning_times(repeat: int, only: set) -> None:
    print(
        "case, method: median plan time (s) over",
        repeat,
        "runs (the convex core's own "
        "share); status; peak |tau| (duration s for the time objective), certified bound, "
        "gap (%); static floor; ripple",
    )
    for key, mech, kn, varied, kw in cases():
        if only and key not in only:
            continue
        for label, args in _runs(key, kw):
            plan(mech, kn, varied, **args)
            ts, core = [], []
            for _ in range(repeat if label != "multistart" else 1):
                t0 = time.perf_counter()
                p = plan(mech, kn, varied, **args)
                ts.append(time.perf_counter() - t0)
                core.append(p.certificate.get("seconds", math.nan))
            own, bound, gap = _value(p, p.certificate, args.get("objective", "peak"))
            rip = " ".join(f"{v:.2f}" for v in p.ripple)
            print(
                f"{key:16s} {label:10s} {statistics.median(ts):6.2f} s "
                f"({statistics.median(core):5.2f} s)  {p.status.value:16s} {own} {bound} "
                f"{gap}  {p.lower_bound:8.4g}  {rip}",
                flush=True,
            )


def solvers() -> None:
    D = math.radians
    mech = Mechanism(Params(), [c for c in paper.paper_paths() if c["key"] == "III"][0]["config"])
    kn = single_dof_knots((0.0, 0.0, paper.EQ34_Z), 1, [D(30), D(60), D(90)], (0, 1, 2))
    print("\nthe multi-start NLP with each local solver (Config III spline, 0, 1, 2 s):")
    for name, st in (
        ("slsqp", PlannerSettings(method="multistart")),
        ("trust-constr", PlannerSettings(method="multistart", maxiter=25, probe_iter=6)),
    ):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            p = plan(mech, kn, (1,), solver=name, settings=st)
        print(
            f"  {name:14s} {time.perf_counter() - t0:6.2f} s, {p.solver['iterations']:4d} "
            f"iterations, {p.status.value}, peak {p.peak:8.4g} N"
        )
    probs = problems(mech, kn, (1,))
    pool = [(pr, u) for pr in probs for u in S._candidates(pr, 48)]
    pr, u0 = min(pool, key=lambda q: S._screen(*q))

    def penalty(u):
        viol, _ = pr.violation(u)
        pk = pr.peak(u)
        return (pk if np.isfinite(pk) else 1e9) / pr.F0 + 1e3 * viol

    t0 = time.perf_counter()
    with np.errstate(all="ignore"):
        res = minimize(
            penalty,
            u0,
            method="Nelder-Mead",
            options={"maxfev": 3000, "xatol": 1e-4, "fatol": 1e-6},
        )
    print(
        f"  {'nelder-mead':14s} {time.perf_counter() - t0:6.2f} s, {res.nfev:4d} evaluations "
        f"of a penalty (peak + 1e3 x violation) from the best screened start: peak "
        f"{pr.peak(res.x):8.4g} N, violation {pr.violation(res.x)[0]:.2g}"
    )


def without_slack(only: set) -> None:
    """What a local polish could still gain: each convex peak plan at the default
    peak_slack (1 %, spent on a smoother force) and at 0 (the plan program's optimum as
    it is), its gap to the certified bound and its ripple."""
    print("\nthe peak slack (convex peak plans): peak and gap at 1 % | at 0; ripple")
    for key, mech, kn, varied, kw in cases():
        if (only and key not in only) or kw.get("family") or kw.get("objective"):
            continue
        row = []
        for slack in (0.01, 0.0):
            p = plan(mech, kn, varied, settings=PlannerSettings(peak_slack=slack), **kw)
            row.append((p.peak, p.certificate.get("gap_rel", math.nan), p.ripple))
        (a, ga, ra), (b, gb, rb) = row
        rips = " -> ".join(" ".join(f"{v:.2f}" for v in r) for r in (ra, rb))
        print(
            f"{key:16s} {a:9.4g} ({100 * ga:5.2f} %) | {b:9.4g} ({100 * gb:5.2f} %)  {rips}",
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cases", default="", help="comma-separated keys (default: all)")
    ap.add_argument("--slack", action="store_true", help="only the peak-slack comparison (3.)")
    args = ap.parse_args()
    only = {k for k in args.cases.split(",") if k}
    if args.slack:
        without_slack(only)
        return
    planning_times(args.repeat, only)
    if not args.cases:
        solvers()
        without_slack(only)


if __name__ == "__main__":
    main()
