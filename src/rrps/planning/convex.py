"""The convex planner: knots -> path -> certified time law -> C^3 spline -> checked plan.

The knots fix a path (one moving coordinate: the motion reverses, at rest, at a knot
where the knots turn back; several: the C^3 curve through the knots, :func:`_curve_path`).
:func:`rrps.planning.timelaw.best_time_law` finds the time law of least peak |tau| along
it and the certificate (the lower bound no time law along that path and timing can
beat). The law becomes a C^3 piecewise polynomial (degree 7) through its
jets (x, x-dot, x-ddot, jerk) at every grid node, which holds it exactly on the end
intervals (s ~ t^4 from rest) and to the grid's accuracy elsewhere; where the law reaches
a station early it waits there at rest (the first and last knots only). The motion is then
checked like every other plan (:func:`rrps.planning.finish.checked_plan`): the crossing
conditions and tau(t_s) from its Taylor series at each t_s, and the forces, strokes,
bounds and limits on 4001 samples.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from rrps.defaults import TOLERANCES
from rrps.errors import InputError, NoCrossing
from rrps.planning.finish import checked_plan, exceeded_limits
from rrps.planning.jetrows import path_series, prove_no_crossing
from rrps.planning.knots import Knot
from rrps.planning.result import Plan
from rrps.planning.timelaw import (
    GRID_REL,
    GRID_START,
    LawStatus,
    Station,
    TimeLawPath,
    best_time_law,
    bound_peak,
    high_jet_free,
    law_motion_jets,
)
from rrps.protocol import physical_det
from rrps.trajectory import hermite_spline

__all__ = ["certified", "convex_plan", "law_path", "prove_crossings", "unsupported", "with_turn"]


def unsupported(ctx) -> str | None:
    """Why the convex planner cannot take a question (None: it can).

    Parameters
    ----------
    ctx : rrps.planning.planner._Context

    Returns
    -------
    str or None
    """
    if len(ctx.varied) > 1:
        return _curve_refused(ctx)
    if ctx.objective == "effort" and sum(s.physical for s in ctx.sites) > 1:
        return (
            "the effort objective through two crossings (the stretch between them "
            "cannot wait at rest, and holding it to its time is not convex for the "
            "effort, which favours crossing fast)"
        )
    c = ctx.varied[0]
    model, L, T = _scales(ctx)
    for s in ctx.sites:
        if (
            s.physical
            and s.k > 1
            and not high_jet_free(path_series(model, s.x, np.eye(len(s.x))[c], s.k), s.k, L, T)
        ):
            return (
                f"a zero of det A of order {s.k} whose crossing conditions need the "
                "time law's s-ddot' or higher (the convex core holds the jet to the jerk)"
            )
    for kn in ctx.knots[1:-1]:
        if np.isfinite(_fixed(kn, 2, c)) and not np.isfinite(_fixed(kn, 0, c)):
            return (
                "an interior knot with a fixed jerk and a free rate (the jerk is "
                "s-ddot'(s) s-dot there, not linear in the time law)"
            )
    return None


#: the note of a plan along the curve through the knots (several coordinates moving)
CURVE_NOTE = (
    "several coordinates move: the path is the C^3 curve through the knots "
    "(shape-preserving slopes, no bending at the knots; docs/planner.md), the "
    "certificate holds for that path, and a motion off it may peak lower"
)


def _curve_refused(ctx) -> str | None:
    """Why the convex core cannot plan several moving coordinates along the curve through
    the knots (:func:`_curve_path`), or None."""
    if ctx.objective == "effort":
        return "several coordinates move with the effort objective"
    if any(s.physical and s.k != 1 for s in ctx.sites):
        return "several coordinates move through a zero of det A of order above 1"
    fixed = [
        np.isfinite(_fixed(kn, r, c))
        for kn in ctx.knots[1:-1]
        for r in range(3)
        for c in ctx.varied
    ]
    if any(fixed):
        return (
            "several coordinates move with a fixed rate, acceleration or jerk (the "
            "curve through the knots fixes their ratios)"
        )
    return None


def _scales(ctx):
    """(model, path length L in rad or m, duration T in s) of a one-coordinate question."""
    c = ctx.varied[0]
    L = float(np.sum(np.abs(np.diff([k.x[c] for k in ctx.knots]))))
    return ctx.mech, L, ctx.knots[-1].t - ctx.knots[0].t


def prove_crossings(ctx) -> None:
    """Raise the proof where no motion along a one-coordinate path crosses a singular knot
    of order k >= 2 with bounded forces (:func:`rrps.planning.jetrows.prove_no_crossing`:
    the conditions' linear rows in the time law's jet there; order 1 is the convex core's).

    Parameters
    ----------
    ctx : rrps.planning.planner._Context

    Returns
    -------
    None
        Where every such knot admits a crossing (or the path is not one coordinate's).

    Raises
    ------
    NoCrossing
        Naming the knot, the conditions and why; its certificate the proof.
    """
    if len(ctx.varied) != 1:
        return
    c = ctx.varied[0]
    model, L, T = _scales(ctx)
    v = np.array([k.x[c] for k in ctx.knots], float)
    for site in ctx.sites:
        if not site.physical or site.k < 2 or not L > 0:
            continue
        e = np.zeros(len(site.x))
        e[c] = np.sign(v[site.index + 1] - v[site.index]) or 1.0
        ser = path_series(model, site.x, e, site.k + 1)
        found = prove_no_crossing(
            ser, site.k, L, T, model.weight_force(), (site.tol or TOLERANCES).met_rel
        )
        if found is None:
            continue
        name, unit = model.coordinate_names[c], model.coordinate_units[c]
        why = (
            f"no motion along this path crosses det A = 0 at {name} = "
            f"{_shown_coordinate(site.x[c], unit)} (knot {site.index}, t = {site.t:g} s, "
            f"a zero of order {site.k}) with bounded forces: {found[1]}"
        )
        raise NoCrossing(
            why,
            {
                "status": "infeasible",
                "reason": why,
                "lower_bound_N": None,
                "peak_N": None,
                "gap_rel": None,
            },
        )


def _shown_coordinate(value: float, unit: str) -> str:
    """A coordinate as a message shows it: deg for an angle (rad in the model)."""
    v = round(math.degrees(value) if unit == "rad" else value, 9) + 0.0  # no "-0"
    return f"{v:.6g} deg" if unit == "rad" else f"{v:.6g} {unit}"


def law_path(ctx, free_ts: bool = False, max_duration: float | None = None) -> TimeLawPath:
    """The path through the knots as straight runs along the moving coordinate (several
    moving: the curve of :func:`_curve_path`).

    Parameters
    ----------
    ctx : rrps.planning.planner._Context
    free_ts : bool
        The singular knots' times are free (only the first and last knots' are kept).
    max_duration : float, optional
        s: every interior knot's time is free and the motion takes at most this long.

    Returns
    -------
    TimeLawPath
        Stations at every knot (times from the first knot; singular where the knot is on
        a physical zero of det A; a turn where the knots turn back; a fixed rate where the
        knot gives one).

    Raises
    ------
    InputError
        Two neighbouring knots at the same place, or a rate against the motion.
    """
    if len(ctx.varied) > 1:
        return _curve_path(ctx, free_ts, max_duration)
    c = ctx.varied[0]
    names = ctx.mech.coordinate_names
    v = np.array([k.x[c] for k in ctx.knots], float)
    steps = np.diff(v)
    if np.any(steps == 0):
        raise InputError(
            f"through {names[c]} is out of range: neighbouring knots at the "
            "same place (the convex planner needs the motion to move)"
        )
    sign = np.sign(steps)
    phys = {s.index: s.k for s in ctx.sites if s.physical}
    s = np.concatenate([[0.0], np.cumsum(np.abs(steps))])
    t0 = ctx.knots[0].t
    st = []
    for i, kn in enumerate(ctx.knots):
        interior = 0 < i < len(ctx.knots) - 1
        turn = interior and sign[i - 1] != sign[i]
        rate, acc, jerk = (_fixed(kn, r, c) if interior else math.nan for r in range(3))
        if interior and np.isfinite(rate):
            if turn and rate != 0 or not turn and rate * sign[i] < 0:
                raise InputError(
                    f"rate {names[c]} at knot {i} = {rate:.6g} is out of range: "
                    "the path moves the other way there"
                )
            rate = abs(rate)
        if turn and (np.isfinite(acc) or np.isfinite(jerk)):
            raise InputError(
                f"accel {names[c]} at knot {i} is out of range: the path turns "
                "back there (at rest); leave it free"
            )
        # along the path: s-ddot = x-ddot / x' and s-dddot = x-dddot / x' (x' = +/-1)
        s_acc, s_jerk = (None if not np.isfinite(v) else float(v * sign[i]) for v in (acc, jerk))
        t = None if (free_ts and i in phys or max_duration and interior) else float(kn.t - t0)
        if max_duration and i == len(ctx.knots) - 1:
            t = float(max_duration)
        st.append(
            Station(
                float(s[i]),
                t,
                i in phys,
                bool(turn),
                None if turn or not np.isfinite(rate) else float(rate),
                phys.get(i, 1),
                s_acc,
                s_jerk,
            )
        )
    e = np.zeros(len(ctx.knots[0].x))
    e[c] = sign[0]
    return TimeLawPath(np.array(ctx.knots[0].x, float), e, tuple(st))


def _curve_path(ctx, free_ts: bool, max_duration: float | None) -> TimeLawPath:
    """Several coordinates moving: the path through the knots as a C^3 curve in s (the
    chord length over the moving coordinates, rad and m alike), degree-7 Hermite pieces
    with the shape-preserving (PCHIP) slope of each coordinate at each knot and no
    curvature or third derivative there, so that no coordinate runs past the knots' range
    between two knots and each knot is a point of rest for the curve's bending."""
    from scipy.interpolate import PchipInterpolator

    X = np.array([k.x for k in ctx.knots], float)
    s = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(X[:, list(ctx.varied)], axis=0), axis=1))]
    )
    if np.any(np.diff(s) <= 0):
        raise InputError(
            "through is out of range: neighbouring knots at the same place "
            "(the convex planner needs the motion to move)"
        )
    jets = np.zeros((len(s), 4, X.shape[1]))
    jets[:, 0] = X
    for c in ctx.varied:
        jets[:, 1, c] = PchipInterpolator(s, X[:, c]).derivative()(s)
    phys = {site.index for site in ctx.sites if site.physical}
    t0, last = ctx.knots[0].t, len(ctx.knots) - 1
    st = []
    for i, kn in enumerate(ctx.knots):
        interior = 0 < i < last
        t = None if (free_ts and i in phys or max_duration and interior) else float(kn.t - t0)
        st.append(
            Station(
                float(s[i]), float(max_duration) if max_duration and i == last else t, i in phys
            )
        )
    return TimeLawPath(X[0], np.zeros(X.shape[1]), tuple(st), hermite_spline(s, jets))


def _fixed(kn, row: int, c: int) -> float:
    """A knot's fixed derivative (row 0 the rate, 1 the acceleration, 2 the jerk) of
    coordinate c, or nan where free."""
    d = kn.derivatives
    return float(d[row][c]) if d and len(d) > row and len(d[row]) > c else math.nan


def _motion(ctx, path: TimeLawPath, law, wait: bool = True):
    """(motion, station times (s, absolute), pads (start, end) at rest) of a solved law;
    with ``wait`` False (the time objective, a free duration) it never waits."""
    tn, jets = law_motion_jets(path, law)
    t0, t1 = ctx.knots[0].t, ctx.knots[-1].t
    nodes = law.nodes
    st = path.stations
    timed = [k for k, s in enumerate(st) if s.t is not None]
    if ctx.objective == "time" or not wait:
        pad0, pad1 = 0.0, 0.0
    else:
        first = timed[1] if len(timed) > 2 else timed[-1]
        pad0 = max(0.0, st[first].t - tn[nodes[first]])
        pad1 = max(0.0, (t1 - t0) - (pad0 + tn[nodes[-1]]))
    keep = np.ones(len(tn), bool)
    keep[1:] = np.diff(tn) > 0  # a turn's second node: the same instant
    tb = t0 + pad0 + tn[keep]
    J = jets[keep]
    if pad0 > 0:
        tb = np.concatenate([[t0], tb])
        J = np.concatenate([_rest(jets[0])[None], J])
    if pad1 > 0:
        tb = np.concatenate([tb, [tb[-1] + pad1]])
        J = np.concatenate([J, _rest(jets[-1])[None]])
    times = t0 + pad0 + tn[list(nodes)]
    return hermite_spline(tb, J), times, (pad0, pad1), jets


def _rest(jet: np.ndarray) -> np.ndarray:
    out = np.zeros_like(jet)
    out[0] = jet[0]
    return out


def _site_jet(jets: np.ndarray, site, node: int) -> np.ndarray:
    """The law's jet (x to the jerk: (4, n), or (m+1, n) where m < 3) at a singular node, x
    exactly the site's. Past the jerk the spline's own derivatives stand (a zero of order
    k >= 2 is planned only where they do not enter the conditions)."""
    jet = np.array(jets[node][: min(4, site.m + 1)], float)
    jet[0] = site.x
    return jet


#: a knot reached off its time by more than this fraction of the duration gets a note
TIME_NOTE = 1e-4


def _time_misses(ctx, path: TimeLawPath, times) -> list[tuple[int, float, float]]:
    """(knot, reached at, asked for), s, for each interior timed knot the law's motion
    does not reach at its time (to TIME_NOTE of the duration); none for the time
    objective, whose times are the solver's."""
    if ctx.objective == "time":
        return []
    out = []
    T = ctx.knots[-1].t - ctx.knots[0].t
    for k, st in enumerate(path.stations[1:-1], start=1):
        want = ctx.knots[0].t + st.t if st.t is not None else None
        if want is not None and abs(times[k] - want) > TIME_NOTE * T:
            out.append((k, float(times[k]), want))
    return out


def _time_notes(misses) -> list[str]:
    """Notes for the knots reached off their times (a stretch between two crossings whose
    time budget the optimum does not use up, or the cones' estimate of a stretch's time
    falling short)."""
    out = []
    for k, got, want in misses:
        why = (
            "the least peak along this path comes sooner there, and a motion that waits "
            "cannot wait away from rest"
            if got < want
            else "the program's estimate of the time to get there (its cones, on the grid) "
            f"is short by {(got - want) / want:.2%}"
        )
        out.append(
            f"knot {k} is reached {1e3 * abs(got - want):.3g} ms "
            f"{'early' if got < want else 'late'} (t = {got:.9g} s, not {want:.9g} s): "
            f"{why}"
        )
    return out


def convex_plan(
    ctx,
    static,
    forced: bool,
    notes: list,
    started: float,
    free_ts: bool = False,
    max_duration: float | None = None,
) -> tuple[Plan | None, dict]:
    """The convex planner's checked plan (see the module).

    Parameters
    ----------
    ctx : rrps.planning.planner._Context
    static : ndarray, shape (n,)
        The largest static force per actuator at the end poses, N.
    forced : bool
    notes : list of str
    started : float
        ``time.perf_counter()`` at the call.
    free_ts : bool
        The singular knots' times are free.
    max_duration : float, optional
        s: the duration is free up to this (and so are the interior knots' times).

    Returns
    -------
    Plan or None
        With ``certificate`` (the lower bound and the gap) and ``ripple``; None where no
        monotone time law exists (the certificate then holds the proof) or the conic
        solver stopped.
    dict
        The certificate (:func:`certified`).
    """
    lim = ctx.limits
    limits = {"tau": lim.tau, "qd": lim.qd, "qdd": lim.qdd}
    path = law_path(ctx, free_ts, max_duration)
    if max_duration:
        notes = list(notes) + [
            f"--max-duration {max_duration:g} s: the knots' times are "
            "free (their order and places kept); the plan takes the "
            "least time among the plans of least peak"
        ]
    if ctx.objective == "peak" and path.curve is None:
        path, found = _turn_search(ctx, path, float(np.max(static)), limits)
        notes = list(notes) + found
    if path.curve is not None:
        notes = list(notes) + [CURVE_NOTE]
    cert = None
    for _ in range(LIMIT_REPAIRS + 1):
        first, law = best_time_law(
            ctx.mech,
            path,
            float(np.max(static)),
            ctx.settings.peak_slack,
            limits,
            ctx.objective,
            use_time=not max_duration,
            known=cert,
        )
        cert = cert or first  # the certificate holds for the limits as given
        if law.status is not LawStatus.OPTIMAL:
            d = cert.to_dict()
            return None, {
                **d,
                "reason": d["reason"]
                or f"the conic solver stopped on the plan program ({law.message})",
            }
        built = _motion(ctx, path, law, wait=not max_duration)
        misses = _time_misses(ctx, path, built[1])
        slipped = _slipped(ctx, misses)
        if slipped:
            return None, {**cert.to_dict(), "reason": slipped}
        pl = _checked(ctx, path, law, built, _time_notes(misses), static, forced, notes, started)
        limits, over = _tightened(limits, pl.samples)
        if not over:
            break
    assert cert is not None  # the loop ran at least once
    d = certified(pl, cert.to_dict(), ctx.objective)
    return replace(pl, certificate=d), d


#: a knot between two crossings may be reached this fraction of the duration off its time
#: (with a note); further off, the NLP plans at the knots' times instead
TIME_SLIP = 1e-3


def _slipped(ctx, misses) -> str | None:
    """Why the law cannot stand for the knots' timing (a knot reached off its time by more
    than TIME_SLIP of the duration: a stretch between two crossings that the least peak
    runs through sooner than asked), or None."""
    T = ctx.knots[-1].t - ctx.knots[0].t
    for k, got, want in misses:
        if abs(got - want) > TIME_SLIP * T:
            return (
                f"the least peak along this path reaches knot {k} at t = {got:.6g} s, "
                f"not at {want:.6g} s (a stretch between two crossings cannot wait); "
                "the certificate's bound still holds at the knots' times"
            )
    return None


#: re-solves with the limits tightened where the plan's fine check finds them exceeded
#: between grid nodes (the program holds them at the nodes)
LIMIT_REPAIRS = 3


def _tightened(limits: dict, samples) -> tuple[dict, bool]:
    """The limits scaled down by how far the fine samples exceed them (by more than
    FINAL_REL, :func:`rrps.planning.finish.exceeded_limits`), and whether any was."""
    out = dict(limits)
    over = exceeded_limits(limits, samples)
    for key, (peak, lim) in over.items():
        out[key] = tuple(np.where(peak > lim, lim * lim / peak * (1 - 1e-4), lim))
    return out, bool(over)


def _checked(ctx, path, law, built, time_notes, static, forced, notes, started) -> Plan:
    """A solved law as a checked plan: ``built`` its :func:`_motion`, ``time_notes`` what
    :func:`_time_notes` says of its timing; the crossings, clearance, limits checked."""
    motion, times, pads, jets = built
    sites = [replace(s, t=float(times[s.index])) for s in ctx.sites]
    site_jets = [_site_jet(jets, s, law.nodes[s.index]) for s in sites]
    # the station of each knot: its own, but the last knot's is the last station (past a
    # turn the path has one station more than the knots)
    at = list(range(len(ctx.knots) - 1)) + [len(path.stations) - 1]
    knots = [
        Knot(
            float(times[k]),
            tuple(jets[law.nodes[k], 0]),
            tuple(tuple(r) for r in jets[law.nodes[k], 1:4]),
        )
        for k in at
    ]
    info = {
        "name": "convex (Clarabel)",
        "starts": 0,
        "candidates": 0,
        "iterations": 0,
        "optimality": 0.0,
        "message": law.message,
        "feasible": True,
        "violation": 0.0,
        "violated": "",
        "active": [],
        "choices": [],
        "grid_points": len(law.s),
        "waits_s": list(pads),
        "wall_s": time.perf_counter() - started,
    }
    time_notes = list(time_notes) + _wait_notes(ctx, pads)
    close = _clearance(ctx, path, law)
    if close:
        info.update(feasible=False, violation=close[0], violated="clearance")
    return checked_plan(
        ctx,
        motion,
        "spline",
        sites,
        site_jets,
        knots,
        info,
        forced,
        static,
        list(notes) + time_notes,
        close[1] if close else None,
        clear=not close,
    )


#: a wait at rest longer than this fraction of the duration gets a note
WAIT_NOTE = 0.01


def _wait_notes(ctx, pads) -> list[str]:
    """A note where the motion waits at rest at its start or end for more than WAIT_NOTE
    of the duration (the least peak at this timing needs less time)."""
    T = ctx.knots[-1].t - ctx.knots[0].t
    where = [
        f"{w:.3g} s at the {end}" for w, end in zip(pads, ("start", "end")) if w > WAIT_NOTE * T
    ]
    if not where:
        return []
    return [
        "the motion waits at rest " + " and ".join(where) + ": the least peak at this "
        "timing takes less time (times shorter by the wait give the same plan)"
    ]


#: points of the turning-point scan, and golden-section steps after it
TURN_SCAN, TURN_STEPS = 5, 8


def _room(ctx) -> float:
    """How far the bounds let the motion run past its last knot (rad or m; 0: none)."""
    c = ctx.varied[0]
    v = [k.x[c] for k in ctx.knots]
    lo, hi = ctx.bounds.get(c, (min(v), max(v)))
    room = hi - v[-1] if v[-1] > v[-2] else v[-1] - lo
    return max(0.0, float(room))


def with_turn(path: TimeLawPath, over: float) -> TimeLawPath:
    """The path run past its last knot, turning there at rest and coming back to it at
    the last knot's time.

    Parameters
    ----------
    path : TimeLawPath
    over : float
        How far past the last knot, rad or m (> 0).

    Returns
    -------
    TimeLawPath
        The last station replaced by a turn and the last knot again.
    """
    st = list(path.stations)
    end = st[-1]
    turn = Station(end.s + over, None, False, True)
    back = Station(end.s + 2 * over, end.t)
    return replace(path, stations=tuple(st[:-1] + [turn, back]))


def _turn_search(ctx, path: TimeLawPath, F0: float, limits: dict):
    """The path of least certified bound among the knots' own and those that run past the
    last knot and back (a turning point within the bounds): a scan of TURN_SCAN points
    over the room the bounds give, then golden-section steps about the best, each point
    one bound program on GRID_START nodes. Deterministic (no random starts). Returns the
    path and notes."""
    room = _room(ctx)
    if room <= 1e-9 or any(st.turn for st in path.stations):
        return path, []
    model = ctx.mech

    def peak(over):
        return bound_peak(
            model, with_turn(path, over) if over > 0 else path, GRID_START, F0, limits
        )

    u = np.linspace(0.0, 1.0, TURN_SCAN)
    f = [peak(room * v) for v in u]
    k = int(np.argmin(f))
    a, b = u[max(k - 1, 0)], u[min(k + 1, TURN_SCAN - 1)]
    g = (math.sqrt(5) - 1) / 2
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = peak(room * x1), peak(room * x2)
    for _ in range(TURN_STEPS):
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = peak(room * x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = peak(room * x2)
    best, fb = min([(u[k], f[k]), (x1, f1), (x2, f2)], key=lambda q: (q[1], q[0]))
    if not fb < f[0] * (1 - GRID_REL) or best <= 0:
        return path, []
    c = ctx.varied[0]
    name = model.coordinate_names[c]
    sign = 1.0 if ctx.knots[-1].x[c] > ctx.knots[-2].x[c] else -1.0
    x_turn = ctx.knots[-1].x[c] + sign * room * best
    return with_turn(path, room * best), [
        f"the motion runs past its last knot to {name} = {x_turn:.6g} and back (a turning "
        f"point, searched within the bounds): the least peak along that path is "
        f"{fb / f[0]:.1%} of the knots' own path's on the search grid; the certificate "
        "holds for that path"
    ]


def _clearance(ctx, path: TimeLawPath, law) -> tuple[float, str] | None:
    """(shortfall, note) where the path comes within the clearance margin of a physical
    singularity it does not plan to cross, else None. The margin is ``clearance`` times
    |det J| at the knots, reduced linearly to 0 within ``funnel`` of the path's length of
    each planned crossing (the NLP's rule, in s instead of t)."""
    st = ctx.settings
    D = physical_det(ctx.mech, path.position(law.s)) / ctx.Dref
    margin = np.full(len(law.s), st.clearance)
    for station in path.stations:
        if station.singular:
            far = np.abs(law.s - station.s) / (st.funnel * path.length)
            margin = np.minimum(margin, st.clearance * np.minimum(1.0, far))
    short = margin - np.abs(D)
    if np.max(short) <= 0:
        return None
    i = int(np.argmax(short))
    c = ctx.varied[0]
    x = path.position(law.s[i : i + 1])[0, c]
    return float(short[i] / st.clearance), (
        f"no bounded plan within the clearance margin: the path comes within "
        f"{abs(D[i]):.2%} of |det J| at the knots of a physical singularity near "
        f"{ctx.mech.coordinate_names[c]} = {x:.6g} without a knot on it (margin "
        f"{st.clearance:.0%}): put a knot on the singularity to cross it, or move the knots "
        "away"
    )


def certified(pl: Plan, cert: dict, objective: str) -> dict:
    """The certificate as a plan reports it: the bound beside the plan's own peak.

    Parameters
    ----------
    pl : Plan
        The plan (the convex one, or the NLP's where the convex law could not stand).
    cert : dict
        :meth:`rrps.planning.timelaw.Certificate.to_dict`.
    objective : str

    Returns
    -------
    dict
        With ``peak_N`` and ``gap_rel`` (None where unbounded or no bound); for the time
        objective the bound, a duration, as ``shortest_duration_s``, beside the plan's
        ``duration_s`` (``gap_rel`` then relative to that); for the effort the bound as
        ``least_effort_N2s`` beside the plan's ``effort_N2s`` (N^2 s).
    """
    d = dict(cert)
    finite = bool(np.all(np.isfinite(pl.tau_max)))
    if objective == "effort":  # N^2 s: the plan's effort on its fine samples, waits included
        # (a certificate given again, for another plan of the same question: its bound)
        bound = d["least_effort_N2s"] = d.pop("lower_bound_N", d.get("least_effort_N2s"))
        own = d["effort_N2s"] = pl.objective["value"] if finite else None
        d["gap_rel"] = (own - bound) / own if finite and bound else None
        return d
    if objective == "time":
        bound = d["shortest_duration_s"] = d.pop("lower_bound_N")
        d["duration_s"] = pl.duration
        d["gap_rel"] = (pl.duration - bound) / pl.duration if finite and bound else None
        return d
    bound = d["lower_bound_N"]
    d["peak_N"] = pl.peak if finite else None
    d["gap_rel"] = (pl.peak - bound) / pl.peak if finite and bound else None
    return d
