"""The planner: knots -> singular sites -> convex time law or family layout and NLP ->
timing -> checked plan.

The spline family goes to the convex core (:mod:`rrps.planning.convex`) where it can take
the question, and to the multi-start NLP below otherwise (a note says why).

Paper Section 4.2 and Section 5, generalised: the crossing conditions at every knot on a
physical zero of det A are equality constraints (eliminated), the legs' strokes, the
clearance from every other physical singularity, the moving coordinates' bounds and
optional actuator limits are inequality constraints, and the objective is the peak |tau|
(epigraph form), the effort (integral of tau^2) or the duration.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from rrps import crossing as cr
from rrps._doc import shared
from rrps.planning.conditions import (
    Site,
    classify_dependence,
    jet_order,
    refuse_broken,
    solve_site,
)
from rrps.planning.convex import certified, convex_plan, prove_crossings, unsupported
from rrps.planning.families import FAMILIES, build_layout, knot_jet
from rrps.planning.finish import finish
from rrps.planning.knots import Knot, knot_kind, snap
from rrps.planning.problem import Limits, Problem
from rrps.planning.result import Plan, PlanStatus
from rrps.planning.settings import STALLED, PlannerSettings
from rrps.planning.solve import SOLVERS, SolveResult, choice_names, solve
from rrps.protocol import MechanismModel, physical_det
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import InputError, Mechanism
from rrps.runtime import one_blas_thread

__all__ = ["OBJECTIVES", "plan", "problems"]

OBJECTIVES = ("peak", "effort", "time")


@dataclass
class _Context:
    """What every inner solve shares."""

    mech: MechanismModel
    knots: list
    sites: list
    varied: tuple
    rule: str
    family: str
    objective: str
    limits: Limits
    bounds: dict
    settings: PlannerSettings
    solver: str
    optimise: bool
    side0: float
    F0: float
    Dref: float


def _validate(mech, knots, varied, rule, family, objective, solver):
    if rule not in cr.RULES:
        raise InputError(f"rule = {rule!r} is out of range: one of {', '.join(cr.RULES)}")
    if family not in FAMILIES:
        raise InputError(f"family = {family!r} is out of range: one of {', '.join(FAMILIES)}")
    if objective not in OBJECTIVES:
        raise InputError(
            f"objective = {objective!r} is out of range: one of {', '.join(OBJECTIVES)}"
        )
    if solver not in SOLVERS:
        raise InputError(f"solver = {solver!r} is out of range: one of {', '.join(SOLVERS)}")
    varied = tuple(int(v) for v in varied)
    knots = list(knots)
    if len(knots) < 2:
        raise InputError(f"knots = {len(knots)} is out of range: at least 2")
    dof = len(mech.coordinate_names)
    if any(len(k.x) != dof or any(len(d) != dof for d in k.derivatives) for k in knots):
        raise InputError(
            f"knots are out of range: each x and derivative needs {dof} values "
            f"({', '.join(mech.coordinate_names)})"
        )
    if not varied or any(not 0 <= v < dof for v in varied) or len(set(varied)) != len(varied):
        raise InputError(
            f"vary = {varied} is out of range: distinct coordinates "
            f"{', '.join(map(str, range(dof)))}"
        )
    ts = [k.t for k in knots]
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise InputError(f"times = {ts} are out of range: strictly increasing")
    vmask = np.zeros(dof, bool)
    vmask[list(varied)] = True
    for kn in knots:
        for d in kn.derivatives:
            if np.any(np.isnan(d) & ~vmask):
                raise InputError(
                    "a free value is out of range: only the varied coordinates "
                    "have free derivatives"
                )
    return knots, varied, vmask


def _path_order(mech, xs, kn, varied, kpath) -> int:
    """Order of delta's zero along the motion: the line's order when one coordinate moves,
    else the order along the initial direction."""
    if len(varied) == 1:
        return kpath
    d = np.array([0.0 if np.isnan(v) else v for v in kn.derivatives[0]])
    if not np.any(d):
        d = np.zeros(len(xs))
        d[varied[0]] = 1.0
    tay = cr.motion_taylor(mech, cr.jet_motion(0.0, np.array([xs, d])), 0.0, order=8, radius=0.05)
    return max(tay.order, 1)


def _sites(mech, knots, varied, vmask, rule, family, duration, notes, tol):
    """Snap interior knots onto zeros of det A, classify them, split their free values."""
    sites, out = [], list(knots)
    for i, kn in enumerate(knots[1:-1], start=1):
        x = np.array(kn.x, float)
        xs, kpath, moved = snap(mech, x, varied[0], tol)
        if not kpath:
            continue
        if moved:
            name, unit = mech.coordinate_names[varied[0]], mech.coordinate_units[varied[0]]
            notes.append(
                f"knot {i} (t = {kn.t:g} s) moved onto the zero of det A: "
                f"{name} = {xs[varied[0]]:.10g} {unit} "
                f"(given {x[varied[0]]:.10g} {unit})"
            )
        out[i] = Knot(kn.t, tuple(xs), kn.derivatives)
        k = _path_order(mech, xs, kn, varied, kpath)
        m = jet_order(rule, k, family)
        jet = knot_jet(out[i], True, m, vmask)
        free = [(r, c) for r in range(1, m + 1) for c in varied if np.isnan(jet[r, c])]
        a, b = knots[i - 1], knots[i + 1]
        for r, c in free:
            jet[r, c] = (b.x[c] - a.x[c]) / (b.t - a.t) if r == 1 else 0.0
        site = Site(
            i,
            kn.t,
            xs,
            knot_kind(mech, xs, tol),
            k,
            m,
            jet,
            free,
            vmask,
            snapped_from=x if moved else None,
            tol=tol,
        )
        classify_dependence(mech, site, rule, duration)
        sites.append(site)
    return out, sites


def _bounds(mech, knots, varied, given) -> dict:
    """{coordinate: (lo, hi)}: the range the knots span, or the user's (which must hold
    every knot)."""
    names = mech.coordinate_names
    out = {}
    for c in varied:
        vals = [k.x[c] for k in knots]
        lo, hi = min(vals), max(vals)
        if given and c in given:
            glo, ghi = (float(v) for v in given[c])
            if not (math.isfinite(glo) and math.isfinite(ghi) and glo < ghi):
                raise InputError(f"bounds {names[c]} = {glo}:{ghi} is out of range: lo < hi")
            if glo > lo + 1e-12 or ghi < hi - 1e-12:
                raise InputError(
                    f"bounds {names[c]} = {glo:.6g}:{ghi:.6g} is out of range: "
                    f"must hold every knot ({lo:.6g} to {hi:.6g})"
                )
            lo, hi = glo, ghi
        out[c] = (lo, hi)
    for c in given or {}:
        if c not in varied:
            raise InputError(
                f"bounds {names[c]} is out of range: only moving coordinates have bounds"
            )
    return out


def _static(mech, knots) -> np.ndarray:
    """max |tau| per actuator at rest at the first and last knots, N (n,)."""
    x = np.array([knots[0].x, knots[-1].x], float)
    z = np.zeros_like(x)
    return np.max(np.abs(mech.inverse_dynamics(x, z, z).tau), axis=0)


def _check_given(ctx: _Context, force: bool, duration: float) -> bool:
    """Refuse (InputError) values the user fixed that break a condition, unless force;
    True when some physical site's conditions are broken (a forced plan)."""
    broken = False
    for s in ctx.sites:
        if not s.physical:
            continue
        _, conds = solve_site(ctx.mech, s, s.jet, ctx.rule, duration, s.dependent)
        if not force:
            refuse_broken(ctx.mech, s, conds)
        broken |= not all(c.met for c in conds)
    return broken


def _clearance_reference(mech, knots, sites, margin: float) -> tuple[float, float, list]:
    """(sign of det J at the first knot, |det J| scale at the knots, notes)."""
    on_site = {s.index for s in sites}
    D = physical_det(mech, np.array([k.x for k in knots], float))
    Dref = float(np.max(np.abs([d for i, d in enumerate(D) if i not in on_site])))
    notes, side = [], float(np.sign(D[0]) or 1.0)
    flips = 0
    for i, d in enumerate(D):
        if i not in on_site and abs(d) < margin * Dref:
            notes.append(
                f"knot {i} lies within the clearance margin of a physical "
                f"singularity (|det J| {abs(d) / Dref:.2%} of its largest value at "
                f"the knots, margin {margin:.0%}): put the knot on the singularity "
                "to cross it, or move it away"
            )
    for i, d in enumerate(D[1:], start=1):
        if i in on_site:
            flips += next(s for s in sites if s.index == i).physical
            continue
        want = side * (-1) ** flips
        if np.sign(d) != want and abs(d) > 1e-9 * Dref:
            notes.append(
                f"knot {i} lies across a physical singularity from the knots before "
                "it, with no knot on it: put a knot on that singularity (rrps "
                "singularities finds it), or no plan can cross it with bounded forces"
            )
    return side, max(Dref, 1e-12), notes


def _times(knots, c: float, fractions: dict) -> np.ndarray:
    """Knot times scaled by c about the first, with each singular knot i in ``fractions``
    placed at that fraction of the gap between its neighbours."""
    t0 = knots[0].t
    t = np.array([t0 + c * (k.t - t0) for k in knots])
    for i, f in fractions.items():
        t[i] = t[i - 1] + f * (t[i + 1] - t[i - 1])
    return t


def _problems(ctx: _Context, times) -> list[Problem]:
    """The NLPs at knot times ``times``: one per crossing window for the spline."""
    knots = [Knot(float(t), k.x, k.derivatives) for k, t in zip(ctx.knots, times)]
    sites = [replace(s, t=float(times[s.index])) for s in ctx.sites]
    inner_obj = "peak" if ctx.objective == "time" else ctx.objective
    # the windows place the extra breakpoints: without them the layouts would be one
    windows = (
        ctx.settings.windows
        if ctx.family == "spline" and ctx.settings.breaks and any(s.physical for s in sites)
        else ctx.settings.windows[:1]
    )
    probs = [
        Problem(
            ctx.mech,
            build_layout(knots, sites, ctx.varied, ctx.family, ctx.settings.breaks, w),
            sites,
            ctx.rule,
            ctx.varied,
            ctx.limits,
            ctx.bounds,
            inner_obj,
            ctx.settings,
            ctx.side0,
            ctx.F0,
            ctx.Dref,
        )
        for w in windows
    ]
    return probs


def _inner(ctx: _Context, times) -> tuple[Problem, SolveResult]:
    """The NLPs at knot times ``times`` and their multi-start solution. A spline with extra
    breakpoints that finds no feasible point is solved again without them (one Hermite
    piece between knots): its fewer shape choices cannot wander back across the
    singularity. A feasible spline plan that stalled short of a local optimum
    (optimality residual above STALLED) is re-solved too. (The five-bar's cases that
    motivated both, in sessions 11 and 12, had wrong gradients through its motor angles,
    fixed in rrps.described.generic.angle; with them its spline converges, at 1.80e-3 N m.) A
    re-solve is taken only where it is feasible and, against a feasible first result,
    better."""
    prob, res = solve(_problems(ctx, times), ctx.solver, ctx.optimise)
    converged = res.feasible and res.optimality <= STALLED
    if converged or ctx.family != "spline" or not ctx.optimise or ctx.settings.breaks == 0:
        return prob, res
    plain = replace(ctx, settings=replace(ctx.settings, breaks=0))
    alt = solve(_problems(plain, times), ctx.solver, ctx.optimise)
    if alt[1].feasible and (not res.feasible or alt[1].value < res.value):
        return alt
    return prob, res


def _convex_refused(ctx: _Context) -> str | None:
    """Why this question goes to the multi-start NLP (None: to the convex core)."""
    if ctx.family != "spline" or ctx.settings.method != "convex" or not ctx.optimise:
        return "not asked for"
    if ctx.solver != "slsqp":
        return "another NLP solver asked for"
    return unsupported(ctx)


def _key(res: SolveResult) -> tuple:
    return (not res.feasible, res.violation if not res.feasible else res.value)


def _outer(ctx: _Context, c_range, free_ts: bool):
    """Choose the duration scale in c_range and, with free_ts, the singular knots' places
    between their neighbours: a coarse grid, then bounded Nelder-Mead from its best."""
    phys = [s.index for s in ctx.sites if s.physical] if free_ts else []
    kn = ctx.knots
    f0 = [(kn[i].t - kn[i - 1].t) / (kn[i + 1].t - kn[i - 1].t) for i in phys]
    lo, hi = c_range
    cs = [hi] if lo == hi else list(np.geomspace(lo, hi, 4))
    seen = {}

    def run(p):
        p = tuple(float(v) for v in p)
        if p not in seen:
            c = math.exp(p[0]) if lo != hi else hi
            seen[p] = _inner(ctx, _times(kn, c, dict(zip(phys, p[1:]))))
        return seen[p]

    grid = [
        (math.log(c),) + tuple(f)
        for c in cs
        for f in ([f0] + ([[0.3] * len(phys), [0.7] * len(phys)] if phys else []))
    ]
    best = min(grid, key=lambda p: _key(run(p)[1]))
    dims = ([(math.log(lo), math.log(hi))] if lo != hi else [(best[0], best[0])]) + [
        (0.1, 0.9)
    ] * len(phys)
    if ctx.optimise and any(a < b for a, b in dims):

        def f(p):
            r = run(p)[1]
            return (1e3 + r.violation) if not r.feasible else r.value

        minimize(
            f,
            np.array(best),
            method="Nelder-Mead",
            bounds=dims,
            options={"maxfev": ctx.settings.outer, "xatol": 1e-3, "fatol": 1e-4},
        )
    p = min(seen, key=lambda q: _key(seen[q][1]))
    return seen[p]


def _min_time(ctx: _Context, c_hi: float, static):
    """The shortest duration (scale of the knot times, <= c_hi) whose plan passes the
    final check within every constraint and limit: bisection on the scale, from c_hi."""

    def run(c):
        prob, res = _inner(ctx, _times(ctx.knots, c, {}))
        ok = (
            res.feasible
            and finish(ctx, prob, res, {}, False, static, []).status is PlanStatus.BOUNDED
        )
        return ok, (prob, res)

    ok, best = run(c_hi)
    if not ok:
        return best
    lo, hi = 0.0, c_hi
    for _ in range(ctx.settings.time_steps):
        c = 0.5 * (lo + hi) if lo > 0 else hi / 2
        ok, pr = run(c)
        if ok:
            hi, best = c, pr
        else:
            lo = c
    return best


@shared
def plan(
    mech: Mechanism | MechanismModel,
    knots,
    varied,
    rule: str = "general",
    family: str = "spline",
    objective: str = "peak",
    limits: Limits | None = None,
    bounds: dict | None = None,
    force: bool = False,
    optimise: bool = True,
    free_ts: bool = False,
    max_duration: float | None = None,
    solver: str = "slsqp",
    settings: PlannerSettings | None = None,
) -> Plan:
    """Plan a motion through ``knots`` that crosses every Type-2 singularity at an interior
    knot with bounded forces (paper Section 4.2, generalised; see the module).

    @@mech_only
    knots : list of Knot
        Times (s), poses and derivative values (nan = the planner's choice). Interior
        knots within ``settings.tolerances.snap`` of a zero of det A along the first
        varied coordinate are snapped onto it.
    varied : sequence of int
        The coordinates that move (0, 1, 2).
    rule : {'general', 'paper'}
        The order-k rule or the paper's Eqs. 14, 18, 20.
    family : {'spline', 'polynomial'}
        C^m Hermite spline with free shape, or the paper's single polynomial.
    objective : {'peak', 'effort', 'time'}
        max |tau| (N), integral of tau^2 (N^2 s), or the duration (needs ``limits``).
    limits : Limits, optional
        Per-leg limits on q-dot, q-ddot and |tau|.
    bounds : dict, optional
        {coordinate: (lo, hi)} (rad or m); default the range the knots span.
    force : bool
        Plan user-fixed values that break a condition (status ``forced``).
    optimise : bool
        False: the values given, dependents solved, no search.
    free_ts : bool
        Let each physical singular knot's time move between its neighbours.
    max_duration : float, optional
        Let the planner choose the duration up to this (s).
    solver : {'slsqp', 'trust-constr'}
    settings : PlannerSettings, optional

    Returns
    -------
    Plan
        With ``status`` bounded, no_bounded_plan or forced.

    Raises
    ------
    InputError
        Bad input, or fixed values that break a condition (unless ``force``);
        :class:`rrps.errors.Unreachable` for a knot outside the stroke.
    """
    model = as_model(mech)  # the one conversion: every stage below takes the model
    model.check_stroke(
        np.array([k.x for k in knots], float), "knot {row}: the pose is outside the workspace"
    )
    # non-finite trial points are handled as violations; one BLAS thread: the same plan on
    # any machine (rrps.runtime.one_blas_thread)
    with np.errstate(all="ignore"), one_blas_thread():
        started = time.perf_counter()
        ctx, forced, static, notes = _context(
            model,
            knots,
            varied,
            rule,
            family,
            objective,
            limits,
            bounds,
            force,
            optimise,
            max_duration,
            solver,
            settings,
        )
        return _plan(ctx, forced, static, notes, started, free_ts, max_duration)


def _plan(ctx: _Context, forced, static, notes, started, free_ts, max_duration) -> Plan:
    """The plan of a validated context: the convex core's where it applies (with its
    certificate), else, or beside it, the multi-start NLP's."""
    duration = ctx.knots[-1].t - ctx.knots[0].t
    c_hi = 1.0 if max_duration is None else max_duration / duration
    why = _convex_refused(ctx)
    cert: dict = {}
    objective = ctx.objective
    if why is None and objective == "effort" and (free_ts or max_duration is not None):
        why = "the effort objective with free knot times"
    convex = None
    if why is None:
        convex, cert = convex_plan(ctx, static, forced, notes, started, free_ts, max_duration)
        if convex is not None and len(ctx.varied) > 1 and not convex.bounded:
            # the curve through the knots is rrps' choice, not the user's: the NLP's shape
            notes.append(
                "the convex plan along the curve through the knots is "
                f"{convex.status.value}: planned by multi-start SLSQP instead"
            )
            convex, cert = None, {}
        elif convex is not None and objective != "effort":
            return convex
        if convex is None and cert:
            notes.append(
                (
                    f"the convex core proves: {cert['reason']}; the multi-start NLP "
                    "searched beyond monotone time laws"
                )
                if cert["status"] == "infeasible"
                else f"{cert['reason']}: planned by multi-start SLSQP instead"
            )
    elif ctx.family == "spline" and ctx.settings.method == "convex" and ctx.optimise:
        notes.append(f"planned by multi-start SLSQP, not the convex core: {why}")
    pl = _nlp_plan(ctx, forced, static, notes, started, free_ts, max_duration, c_hi, ctx.solver)
    pl = replace(pl, certificate=certified(pl, cert, objective) if cert else {})
    return pl if convex is None else _less_effort(convex, pl)


def _nlp_plan(ctx, forced, static, notes, started, free_ts, max_duration, c_hi, solver):
    """The multi-start NLP's plan (the time objective, free times or the knots' times)."""
    if ctx.objective == "time":
        prob, res = _min_time(ctx, c_hi, static)
    elif free_ts or max_duration is not None:
        prob, res = _outer(ctx, (c_hi / 16 if max_duration is not None else 1.0, c_hi), free_ts)
    else:
        prob, res = _inner(ctx, _times(ctx.knots, 1.0, {}))
    info = {
        "name": "SLSQP" if solver == "slsqp" else solver,
        "starts": res.starts,
        "candidates": ctx.settings.candidates if ctx.optimise else 0,
        "iterations": res.iterations,
        "optimality": res.optimality,
        "message": res.message,
        "feasible": res.feasible,
        "violation": res.violation,
        "violated": res.violated,
        "active": res.active,
        "choices": choice_names(prob),
        "wall_s": time.perf_counter() - started,
    }
    return finish(ctx, prob, res, info, forced, static, notes)


def _less_effort(convex: Plan, nlp: Plan) -> Plan:
    """The effort objective's plan: the convex core's or the multi-start NLP's, whichever
    takes less effort on its fine samples (the least effort at a fixed duration is not a
    convex program: the convex law may finish early and wait at rest, holding its static
    force, where the NLP's moves all the time), with the other's effort in a note; both
    carry the convex core's certified bound."""

    def value(p):
        return p.objective["value"] if p.bounded else math.inf

    win, other = (convex, nlp) if value(convex) <= value(nlp) else (nlp, convex)
    what = "the convex core's" if other is convex else "the multi-start NLP's"
    note = (
        f"least effort: {what} plan takes {value(other):.6g} N^2 s"
        if math.isfinite(value(other))
        else f"least effort: {what} plan is not bounded"
    )
    return replace(win, notes=win.notes + (note,))


@shared
def problems(mech: Mechanism | MechanismModel, knots, varied, **kw) -> list[Problem]:
    """The NLPs :func:`plan` solves at the knots' own times.

    @@mech_only
    knots : list of Knot
    varied : sequence of int
    **kw
        The keywords of :func:`plan`.

    Returns
    -------
    list of Problem
        For inspection and for brute-force checks of the optimiser.
    """
    kw.pop("free_ts", None)
    ctx = _context(
        as_model(mech),
        knots,
        varied,
        **{"force": True, "optimise": True, "max_duration": None, **kw},
    )[0]
    return _problems(ctx, _times(ctx.knots, 1.0, {}))


def _context(
    mech: MechanismModel,
    knots,
    varied,
    rule="general",
    family="spline",
    objective="peak",
    limits=None,
    bounds=None,
    force=False,
    optimise=True,
    max_duration=None,
    solver="slsqp",
    settings=None,
):
    """(context, forced, static forces, notes): everything the solves share."""
    settings = settings or PlannerSettings()
    knots, varied, vmask = _validate(mech, knots, varied, rule, family, objective, solver)
    duration = knots[-1].t - knots[0].t
    if max_duration is not None and not (math.isfinite(max_duration) and max_duration > 0):
        raise InputError(f"max_duration = {max_duration} is out of range: > 0 s")
    limits = limits or Limits()
    if objective == "time" and not limits.any:
        raise InputError(
            "objective = time is out of range without limits: give --limits "
            "(q-dot, q-ddot or tau), or the shortest motion has unbounded forces"
        )
    notes: list[str] = []
    knots, sites = _sites(
        mech, knots, varied, vmask, rule, family, duration, notes, settings.tolerances
    )
    side0, Dref, cnotes = _clearance_reference(mech, knots, sites, settings.clearance)
    notes += cnotes
    static = _static(mech, knots)
    ctx = _Context(
        mech,
        knots,
        sites,
        varied,
        rule,
        family,
        objective,
        limits,
        _bounds(mech, knots, varied, bounds),
        settings,
        solver,
        optimise,
        side0,
        max(float(np.max(static)), 1e-3),
        Dref,
    )
    if not force:
        prove_crossings(ctx)
    forced = _check_given(ctx, force, duration)
    return ctx, forced, static, notes
