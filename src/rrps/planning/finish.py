"""Stage 6b of planning: turn the solver's point into a :class:`~rrps.planning.result.Plan`,
checked on the fine grid (REPORT_SAMPLES points plus t_s and t_s +/- 1e-6 s)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from rrps import crossing as cr
from rrps.planning.knots import Knot
from rrps.planning.result import (
    CrossingResult,
    Plan,
    PlanStatus,
    forces,
    order_name,
    other_crossings,
)
from rrps.planning.settings import BOUND_REL, FINAL_REL, REPORT_SAMPLES, SERIES_ORDER

__all__ = ["checked_plan", "exceeded_limits", "finish"]


def _entry_name(mech, r, c) -> str:
    return f"{order_name(r)} {mech.coordinate_names[c]}"


def _crossing(ctx, motion, s, jet, T, notes):
    """(CrossingResult, (Taylor before, Taylor after, bounded)) at one singular knot."""
    mech = ctx.mech
    tays = [
        cr.motion_taylor(
            mech, motion.segment(s.t, side).recentred(s.t, jet), s.t, order=SERIES_ORDER
        )
        for side in (-1, 1)
    ]
    tay = tays[1]
    k = tay.order
    both = {r: cr.conditions(mech, tay, r, T, x_s=s.x, k=k, tol=s.tol) for r in cr.RULES}
    both[ctx.rule] = [
        replace(c, automatic=bool(i < len(s.automatic) and s.automatic[i]))
        for i, c in enumerate(both[ctx.rule])
    ]
    ok = all(c.met for c in both["general"])
    tau_ts = tuple(float(v) for v in cr.force_limit(tay, k)) if ok else None
    if not s.physical:
        notes.append(
            f"t = {s.t:g} s is a chart singularity (only the chart degenerates; "
            "the mechanism is not singular): no condition is needed and none "
            "was imposed; tau is bounded there whatever the boundary values"
        )
    elif not ok:
        notes.append(f"t = {s.t:g} s: the conditions are not met; the forces are unbounded there")
    other = "paper" if ctx.rule == "general" else "general"
    chosen = tuple(_entry_name(mech, r, c) for (r, c) in s.choice + s.dependent)
    res = CrossingResult(
        s.t,
        tuple(float(v) for v in s.x),
        s.kind,
        k,
        None if s.snapped_from is None else tuple(float(v) for v in s.snapped_from),
        np.asarray(jet, float),
        both[ctx.rule],
        both[other],
        tau_ts,
        chosen,
    )
    return res, (tays[0], tays[1], ok)


def _checks(ctx, samples, notes) -> tuple[bool, bool, bool]:
    """(stroke, bounds, limits) met on the fine samples, with notes where not."""
    model = ctx.mech
    q_min, q_max = model.stroke
    eps = FINAL_REL * (q_max - q_min)
    stroke = bool(np.all((samples.q >= q_min - eps) & (samples.q <= q_max + eps)))
    if not stroke:
        notes.append(f"the legs leave their stroke [{q_min:g}, {q_max:g}] m on this motion")
    names = model.coordinate_names
    inside = True
    for c, (lo, hi) in ctx.bounds.items():
        tol = BOUND_REL * (hi - lo)
        x = samples.x[:, c]
        if np.min(x) < lo - tol or np.max(x) > hi + tol:
            inside = False
            unit = model.coordinate_units[c]
            notes.append(
                f"{names[c]} leaves its bounds [{lo:.6g}, {hi:.6g}] {unit} (reaches "
                f"{np.min(x):.6g} to {np.max(x):.6g} {unit})"
            )
    lim = {"qd": ctx.limits.qd, "qdd": ctx.limits.qdd, "tau": ctx.limits.tau}
    over = exceeded_limits(lim, samples)
    for key, (peak, _) in over.items():
        notes.append(
            f"limit on {_LIMIT_NAMES[key]} exceeded: peaks "
            f"{np.round(peak, 4).tolist()} against {list(lim[key])}"
        )
    return stroke, inside, not over


_LIMIT_NAMES = {"qd": "q-dot", "qdd": "q-ddot", "tau": "tau"}


def exceeded_limits(limits: dict, samples) -> dict:
    """The per-actuator limits the samples exceed by more than FINAL_REL.

    Parameters
    ----------
    limits : dict
        'qd' (m/s), 'qdd' (m/s^2), 'tau' (N): per-actuator sequences, or None.
    samples : InverseDynamics

    Returns
    -------
    dict
        {key: (peak |value| per actuator, limit)} for each exceeded limit, arrays (n,),
        in the order qd, qdd, tau.
    """
    out = {}
    for key in ("qd", "qdd", "tau"):
        if limits.get(key) is None:
            continue
        bound = np.asarray(limits[key], float)
        peak = np.max(np.abs(getattr(samples, key)), axis=0)
        if np.any(peak > bound * (1 + FINAL_REL)):
            out[key] = (peak, bound)
    return out


def finish(ctx, prob, res, info, forced: bool, static, notes) -> Plan:
    """The checked plan at the solver's point (see the module).

    Parameters
    ----------
    ctx : _Context
        The planning question.
    prob : Problem
        The NLP of the best point.
    res : SolveResult
    info : dict
        The solver's record.
    forced : bool
        User-fixed values break a condition.
    static : float or array_like
        The static lower bound of the peak force, N.
    notes : list of str

    Returns
    -------
    Plan
        Checked on REPORT_SAMPLES samples, with its status and notes.
    """
    v, _, _ = prob.entries(res.u)
    lay = prob.layout.with_vector(v)
    motion = lay.motion()
    sites = prob.sites
    if lay.family == "polynomial" and sites:  # held exactly at the first singular knot
        motion = motion.recentred(sites[0].t, lay.jets[sites[0].index, : sites[0].m + 1])
    knots = [
        Knot(float(t), tuple(lay.jets[i, 0]), tuple(tuple(r) for r in lay.jets[i, 1:4]))
        for i, t in enumerate(lay.times)
    ]
    failure = (
        "no bounded plan within the constraints: the smallest violation the "
        f"global search found is {res.violation:.3g} on '{res.violated or 'none'}'"
        " (scaled: fraction of the stroke, bound range or limit; of |det J| at "
        "the knots for clearance)"
        if not res.feasible
        else None
    )
    return checked_plan(
        ctx,
        motion,
        lay.family,
        sites,
        [lay.jets[s.index, : s.m + 1] for s in sites],
        knots,
        info,
        forced,
        static,
        notes,
        failure,
    )


def checked_plan(
    ctx,
    motion,
    family: str,
    sites,
    site_jets,
    knots,
    info,
    forced: bool,
    static,
    notes,
    failure: str | None = None,
    clear: bool = True,
) -> Plan:
    """Any planned motion checked as a :class:`Plan` (see the module).

    Parameters
    ----------
    ctx : _Context
        The planning question.
    motion : PolynomialMotion or PiecewiseMotion
    family : str
    sites : list of Site
        The singular knots, their times as planned.
    site_jets : list of ndarray
        The planned jet (m+1, n) at each site (exact there).
    knots : list of Knot
    info : dict
        The solver's record.
    forced : bool
    static : array_like
        N.
    notes : list of str
    failure : str, optional
        Why the solver found no feasible point (None: it did).
    clear : bool
        The motion keeps its clearance from the physical singularities it does not plan
        to cross (False: no_bounded_plan, with ``failure`` saying why).

    Returns
    -------
    Plan
    """
    mech = ctx.mech
    T = float(motion.t_end - motion.t_start)
    crossings, singular = [], {}
    for s, jet in zip(sites, site_jets):
        c, series = _crossing(ctx, motion, s, jet, T, notes)
        crossings.append(c)
        singular[s.t] = series
    fine = np.linspace(motion.t_start, motion.t_end, REPORT_SAMPLES)
    extra = [ts + d for ts in singular for d in (-1e-6, 0.0, 1e-6)]
    samples = forces(mech, motion, np.unique(np.concatenate([fine, extra])), singular)
    tau_max = np.max(np.abs(samples.tau), axis=0)
    others = other_crossings(mech, motion, list(singular), ctx.settings.tol)
    phys = [o for o in others if o.kind != "chart"]
    if phys:
        notes.append(
            "the motion crosses det A = 0 away from the planned knots, where no "
            "condition holds, at t = "
            + ", ".join(f"{o.t:.6g}" for o in phys[:6])
            + (f" and {len(phys) - 6} more" if len(phys) > 6 else "")
            + " s (physical): the forces are unbounded there"
        )
        tau_max = np.full(samples.tau.shape[1], np.inf)
    stroke, inside, within = _checks(ctx, samples, notes)
    bounded = bool(np.all(np.isfinite(tau_max))) and all(c.bounded for c in crossings)
    if forced and not bounded:
        status = PlanStatus.FORCED
    elif bounded and stroke and inside and within and clear:
        status = PlanStatus.BOUNDED
    else:
        status = PlanStatus.NO_BOUNDED_PLAN
        notes.append(
            failure
            or "no bounded plan: the solver's point met every constraint on "
            "its samples but not on the fine check (see the notes above)"
        )
    objective = {
        "name": ctx.objective,
        "value": (
            float(np.max(tau_max))
            if ctx.objective == "peak"
            else T
            if ctx.objective == "time"
            else float(np.trapezoid(np.sum(samples.tau**2, axis=1), samples.t))
        ),
        "units": {"peak": "N", "time": "s", "effort": "N^2 s"}[ctx.objective],
    }
    pl = Plan(
        mech,
        motion,
        family,
        tuple(knots),
        tuple(crossings),
        tuple(others),
        samples,
        tau_max,
        ctx.rule,
        stroke,
        status,
        np.asarray(static, float),
        info,
        objective,
        ctx.limits.to_dict(),
        {mech.coordinate_names[c]: list(b) for c, b in ctx.bounds.items()},
        tuple(notes),
        singular,
        varied=tuple(ctx.varied),
    )
    return replace(pl, notes=pl.notes + tuple(_practical(pl)))


#: a plan whose peak exceeds the static lower bound by this factor gets a caveat
PRACTICAL_RATIO = 10.0
#: and one whose legs accelerate faster than this (5 g, m/s^2): beyond what most
#: laboratory linear actuators give
PRACTICAL_QDD = 5 * 9.81


def _practical(pl: Plan) -> list[str]:
    """Caveats a user running it on a robot needs."""
    if not np.all(np.isfinite(pl.tau_max)) or pl.lower_bound <= 0:
        return []
    r = pl.peak / pl.lower_bound
    out = [
        f"peak |tau| {pl.peak:.4g} N against the static lower bound {pl.lower_bound:.4g} N "
        f"(no rest-to-rest plan peaks lower): ratio {r:.3g}"
    ]
    qdd = float(np.max(np.abs(pl.samples.qdd)))
    if qdd > PRACTICAL_QDD:
        out.append(
            f"caveat: the legs accelerate at up to {qdd:.3g} m/s^2 ({qdd / 9.81:.2g} g) "
            "to cross at this timing: check the actuators can follow it"
        )
    if r > PRACTICAL_RATIO:
        out.append(
            f"caveat: the peak is {r:.3g} times the static force over a "
            f"{pl.duration:.3g} s motion (peak q-ddot "
            f"{np.max(np.abs(pl.samples.qdd)):.3g} m/s^2): check the actuators can give "
            "it before running it; a longer duration (--max-duration) or other knots "
            "may do better"
        )
    return out
