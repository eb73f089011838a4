"""Planning motions that cross Type-2 singularities with bounded actuator forces.

Paper Section 4.2 and Section 5: the boundary values at each singular knot t_s (rate,
acceleration, jerk, and higher where the zero of det A is of higher order) are solved from
the crossing conditions (:mod:`rrps.crossing`), the free ones are chosen to keep forces low,
and one polynomial passes through position, velocity, acceleration and jerk at every knot
(degree = number of conditions - 1; 11 for the paper's 12, Eqs. 25-26).

Units: s, rad (m for Config III's z), N. A knot's derivative values are given per
coordinate; ``nan`` marks a value the planner chooses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import brentq, least_squares, minimize, minimize_scalar

from rrps import crossing as cr
from rrps.dynamics import InverseDynamics, inverse_dynamics
from rrps.model import InputError, Mechanism
from rrps.singularity import CLUSTER, RANK_TOL, physical_measure, root_cluster
from rrps.tables import csv_text
from rrps.trajectory import Constraint, PolynomialMotion, polynomial_through

__all__ = ["CrossingResult", "Knot", "OtherCrossing", "Plan", "forces", "plan",
           "plan_fixed_times", "series_force", "single_dof_knots"]

#: a knot within this distance (rad, or m) of a zero of det A along its line is snapped to it
SNAP = 0.005
#: samples of the motion for the force optimisation and for the final report
OPT_SAMPLES = 401
REPORT_SAMPLES = 4001
#: the neighbourhood of t_s (fraction of the Cauchy radius) where forces come from the series
SERIES_WINDOW = 0.125
SERIES_ORDER = 20
#: the condition solve stops at residuals this fraction of their tolerances
GN_STOP = 1e-3
#: a free value counts as determined by the conditions when its column of their Jacobian
#: is independent of the others to this relative level (finite differences, step 1e-6)
RANK_REL = 1e-5


@dataclass(frozen=True)
class Knot:
    """One knot of a planned motion: time t (s), position x (3,), and x^(j)(t) for
    j = 1..len(derivatives) (each (3,); nan = free, chosen by the planner)."""

    t: float
    x: tuple[float, float, float]
    derivatives: tuple[tuple[float, float, float], ...] = ((0.0,) * 3,) * 3


@dataclass(frozen=True)
class CrossingResult:
    """What happens at one interior knot.

    kind: 'physical', 'chart' or 'regular' (det A != 0 there); order: order k of the zero
    of det A along the motion; snapped_from: the position given, where the knot was moved
    onto the zero of det A; jet: (m+1, 3) x and its derivatives at t; conditions: residuals
    (:class:`rrps.crossing.Condition`) under the rule used; other_rule: the same under the
    other rule, for comparison; tau_ts: tau at t (the exact limit, N) or None when the
    forces are unbounded there; chosen: names of the values the planner chose."""

    t: float
    x: tuple[float, ...]
    kind: str
    order: int
    snapped_from: tuple[float, ...] | None
    jet: np.ndarray
    conditions: list
    other_rule: list
    tau_ts: tuple[float, ...] | None
    chosen: tuple[str, ...] = ()

    @property
    def bounded(self) -> bool:
        return self.tau_ts is not None


@dataclass(frozen=True)
class OtherCrossing:
    """A zero of det A on the motion away from every planned knot: time t (s), pose x,
    kind ('physical' or 'chart'), order k along the motion."""

    t: float
    x: tuple[float, ...]
    kind: str
    order: int


@dataclass(frozen=True)
class Plan:
    """A planned motion and its forces.

    motion: the polynomial; knots: as planned (free values filled in); crossings: one per
    interior knot; other: every other zero of det A on the motion; samples: inverse
    dynamics on a fine grid (including t_s and t_s +/- 1e-6 s at each crossing; at t_s,
    tau is the exact limit); tau_max (3,): max |tau| per leg over the samples, N (inf when
    unbounded); rule: 'general' or 'paper'; notes: plain-language findings."""

    mech: Mechanism
    motion: PolynomialMotion
    knots: tuple[Knot, ...]
    crossings: tuple[CrossingResult, ...]
    other: tuple[OtherCrossing, ...]
    samples: InverseDynamics
    tau_max: np.ndarray
    rule: str
    stroke_ok: bool
    notes: tuple[str, ...] = field(default=())
    series: dict = field(default_factory=dict, repr=False)

    def forces_at(self, t) -> np.ndarray:
        """tau (N, 3), N, at times t along the planned motion, exact near each t_s."""
        return forces(self.mech, self.motion, t, self.series).tau

    @property
    def bounded(self) -> bool:
        return bool(np.all(np.isfinite(self.tau_max))) and all(c.bounded for c in self.crossings)

    def to_dict(self, varied) -> dict:
        """The plan as JSON-ready data, SI units (rad, m, s, N); see ``rrps plan``.

        ``boundary`` is one dict (t_s, rate, accel, jerk and any higher derivative at t_s)
        for a single interior knot, else a list; values are numbers for one moving
        coordinate and {name: value} for several. ``coefficients``: ascending powers of t,
        a list for one moving coordinate, else {name: list}. ``tau_max`` and ``tau_ts``
        are null where the forces are unbounded."""
        names = self.mech.config.coordinate_names
        varied = tuple(varied)

        def val(row):
            return (float(row[varied[0]]) if len(varied) == 1
                    else {names[c]: float(row[c]) for c in varied})

        orders = ("rate", "accel", "jerk", "snap", "crackle", "pop")
        bnd = []
        for c in self.crossings:
            b = {"t_s": c.t, "kind": c.kind, "order": c.order,
                 "position": val(c.jet[0])}
            for j in range(1, len(c.jet)):
                b[orders[j - 1] if j <= len(orders) else f"d{j}"] = val(c.jet[j])
            if c.snapped_from is not None:
                b["position_given"] = val(np.array(c.snapped_from))
            bnd.append(b)
        pc = self.motion.power_coefficients()
        coef = ([float(v) for v in pc[:, varied[0]]] if len(varied) == 1
                else {names[c]: [float(v) for v in pc[:, c]] for c in varied})
        res = [dict(t_s=c.t, **d.to_dict()) for c in self.crossings for d in c.conditions]
        other_rule = [dict(t_s=c.t, **d.to_dict()) for c in self.crossings for d in c.other_rule]
        finite = bool(np.all(np.isfinite(self.tau_max)))
        return {
            "mechanism": self.mech.config.label(),
            "chart": self.mech.config.chart,
            "rule": self.rule,
            "degree": self.motion.degree,
            "knots": [{"t": k.t, "x": [float(v) for v in k.x]} for k in self.knots],
            "boundary": bnd[0] if len(bnd) == 1 else bnd,
            "coefficients": coef,
            "residuals": res,
            ("paper_rule" if self.rule == "general" else "general_rule"): other_rule,
            "bounded": self.bounded,
            "tau_max": [float(v) for v in self.tau_max] if finite else None,
            "tau_ts": (None if not self.crossings else
                       (list(self.crossings[0].tau_ts) if self.crossings[0].tau_ts else None)
                       if len(self.crossings) == 1 else
                       [list(c.tau_ts) if c.tau_ts else None for c in self.crossings]),
            "other_singular_crossings": [{"t": o.t, "kind": o.kind, "order": o.order,
                                          "x": list(o.x)} for o in self.other],
            "stroke_ok": self.stroke_ok,
            "notes": list(self.notes),
        }

    def to_csv(self) -> str:
        """Columns t, x1..x3, q1..q3, tau1..tau3 (s; rad or m; m; N)."""
        s = self.samples
        return csv_text(("t", "x1", "x2", "x3", "q1", "q2", "q3", "tau1", "tau2", "tau3"),
                        np.column_stack([s.t, s.x, s.q, s.tau]), digits=15)


# --------------------------------------------------------------------------- forces
def forces(mech: Mechanism, motion: PolynomialMotion, t, singular: dict | None = None
           ) -> InverseDynamics:
    """Inverse dynamics along ``motion`` at times t (N,) (paper Eqs. 10-16).

    ``singular`` maps each singular time t_s to its :class:`rrps.crossing.Taylor` (from the
    motion re-centred there) and whether the crossing conditions hold there. Within
    SERIES_WINDOW of the Cauchy radius of t_s, tau comes from the Taylor series of sigma,
    delta and q with (t - t_s)^k divided out: exact, never 0/0 (:func:`series_force`)."""
    t = np.asarray(t, float)
    x, xd, xdd = motion(t)
    res = inverse_dynamics(mech, x, xd, xdd, t=t)
    tau = res.tau.copy()
    for ts, (tay, bounded) in (singular or {}).items():
        near = np.abs(t - ts) <= SERIES_WINDOW * tay.radius
        if np.any(near):
            tau[near] = series_force(tay, t[near] - ts, bounded)
    return InverseDynamics(res.t, res.x, res.xd, res.xdd, res.q, res.qd, res.qdd, res.W_a,
                           res.sigma, res.delta, tau)


def series_force(tay: cr.Taylor, dt, bounded: bool) -> np.ndarray:
    """tau = 2 q sigma / delta at t_s + dt (dt (N,), s) from the Taylor coefficients at
    t_s, with (t - t_s)^k divided out of sigma and delta (k the order of delta's zero).
    ``bounded``: the conditions hold (sigma_j = 0 for j < k, to their tolerance); then the
    terms j < k are rounding and are dropped, and tau(t_s) = 2 q sigma_k / delta_k, the
    limit. Otherwise they are kept: tau grows like (t - t_s)^(j - k), and is inf at t_s."""
    dt = np.asarray(dt, float)
    k = tay.order
    pw = np.arange(len(tay.delta))
    sig = tay.sigma.copy()
    if bounded:
        sig[:k] = 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        P = np.where(dt[:, None] == 0, (pw[None, :] == k) * 1.0, dt[:, None] ** (pw - k)[None, :])
        Pn = P if not bounded else np.where(pw[None, :] < k, 0.0, P)
        den = P[:, k:] @ tay.delta[k:]
        num = Pn @ sig
        q = (dt[:, None] ** pw[None, :]) @ tay.q
        tau = 2 * q * num / den[:, None]
    if not bounded and k:
        tau[dt == 0] = np.inf
    return tau


# --------------------------------------------------------------------------- conditions
def _jet_order(rule: str, k: int) -> int:
    """Highest derivative the conditions involve at a zero of order k: sigma_j needs
    x^(j+2), so the general rule needs k + 1 (at least jerk, as in the paper)."""
    return max(3, k + 1) if rule == "general" else 3


@dataclass
class _Site:
    """A singular interior knot while planning."""

    index: int
    t: float
    x: np.ndarray
    kind: str
    k: int
    m: int
    jet: np.ndarray           # (m+1, 3)
    free: list                # (row, col) of the entries the planner chooses
    snapped_from: np.ndarray | None = None
    varied: np.ndarray | None = None
    dependent: list = field(default_factory=list)
    choice: list = field(default_factory=list)
    automatic: list = field(default_factory=list)


def _condition_vector(mech, site: _Site, jet, rule, duration) -> tuple[np.ndarray, list]:
    tay = cr.motion_taylor(mech, cr.jet_motion(site.t, jet), site.t, order=site.k + 1)
    conds = cr.conditions(mech, tay, rule, duration, x_s=site.x, k=site.k)
    # vector form: every component, each scaled by its tolerance
    vec = [v / c.tolerance for c in conds for v in c.values]
    return np.array(vec, float), conds


def _set(jet, entries, values):
    jet = jet.copy()
    for (r, c), v in zip(entries, values):
        jet[r, c] = v
    return jet


def _solve_site(mech, site: _Site, rule, duration, entries):
    """Solve the conditions at a site for the jet entries ``entries`` (least squares);
    returns (jet, conditions)."""
    if not entries:
        _, conds = _condition_vector(mech, site, site.jet, rule, duration)
        return site.jet, conds

    def F(u):
        return _condition_vector(mech, site, _set(site.jet, entries, u), rule, duration)[0]

    u = np.array([site.jet[r, c] for r, c in entries])
    # Gauss-Newton: the conditions are close to linear in the highest derivatives they
    # involve, so a few steps reach rounding; least squares if they do not
    f = F(u)
    for _ in range(8):
        if np.max(np.abs(f), initial=0.0) < GN_STOP:
            break
        step = np.linalg.lstsq(_fd_jacobian(F, u, f), -f, rcond=None)[0]
        u_new = u + step
        f_new = F(u_new)
        if np.linalg.norm(f_new) >= np.linalg.norm(f):
            break
        u, f = u_new, f_new
    if np.max(np.abs(f), initial=0.0) >= GN_STOP:
        sol = least_squares(F, u, method="trf", x_scale="jac", xtol=1e-14, ftol=1e-14,
                            gtol=1e-14, max_nfev=200)
        u = sol.x
    jet = _set(site.jet, entries, u)
    _, conds = _condition_vector(mech, site, jet, rule, duration)
    return jet, conds


def _fd_jacobian(F, u: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Forward-difference Jacobian of F at u (f = F(u)), steps 1e-6 max(1, |u_i|)."""
    h = 1e-6 * np.maximum(1.0, np.abs(u))
    return np.column_stack([(F(u + h[i] * np.eye(len(u))[i]) - f) / h[i] for i in range(len(u))])


def _classify_dependence(mech, site: _Site, rule, duration):
    """Split the free entries into those the conditions determine (dependent, highest
    derivative first) and those left to choose; mark conditions met whatever the jet."""
    rng = np.random.default_rng(0)
    vecs = []
    for _ in range(3):  # a condition met at random jets is met by the path itself
        jet = site.jet.copy()
        jet[1:, :] = rng.normal(size=jet[1:].shape) * site.varied[None, :]
        vecs.append(_condition_vector(mech, site, jet, rule, duration)[1])
    site.automatic = [all(v[i].met for v in vecs) for i in range(len(vecs[0]))]
    if not site.free:
        return

    def F(u):
        return _condition_vector(mech, site, _set(site.jet, site.free, u), rule, duration)[0]

    u0 = np.array([site.jet[r, c] for r, c in site.free])
    J = _fd_jacobian(F, u0, F(u0))
    order = sorted(range(len(site.free)), key=lambda i: (-site.free[i][0], site.free[i][1]))
    chosen: list[int] = []
    scale = np.max(np.abs(J)) if J.size else 0.0
    for i in order:
        trial = chosen + [i]
        sv = np.linalg.svd(J[:, trial], compute_uv=False)
        if scale > 0 and sv[-1] > RANK_REL * scale:
            chosen = trial
    site.dependent = [site.free[i] for i in chosen]
    site.choice = [site.free[i] for i in range(len(site.free)) if i not in chosen]


# --------------------------------------------------------------------------- knots
def single_dof_knots(fixed, index: int, positions, times, rates=None, accels=None,
                     jerks=None) -> list[Knot]:
    """Knots for a one-coordinate path (the paper's): coordinate ``index`` passes through
    ``positions`` (rad or m) at ``times`` (s), the others stay at ``fixed``; rest (zero
    velocity, acceleration and jerk) at both ends; at each interior knot the rate,
    acceleration and jerk given (lists over the interior knots, None/nan = free)."""
    if len(positions) != len(times):
        raise InputError(f"through/times = {len(positions)}/{len(times)} values are out of "
                         "range: one time per position")
    if len(positions) < 2:
        raise InputError(f"through = {len(positions)} positions is out of range: at least 2")
    ts = [float(v) for v in times]
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise InputError(f"times = {ts} are out of range: strictly increasing")
    n_int = len(positions) - 2

    def per_knot(vals, name):
        if vals is None:
            return [math.nan] * n_int
        vals = [math.nan if v is None else float(v) for v in vals]
        if len(vals) != n_int:
            raise InputError(f"{name} = {len(vals)} values is out of range: one per interior "
                             f"knot ({n_int})")
        return vals

    r, a, j = per_knot(rates, "rate"), per_knot(accels, "accel"), per_knot(jerks, "jerk")
    knots = []
    for i, (p, t) in enumerate(zip(positions, ts)):
        x = list(map(float, fixed))
        x[index] = float(p)
        if 0 < i < len(positions) - 1:
            ders = []
            for v in (r[i - 1], a[i - 1], j[i - 1]):
                d = [0.0, 0.0, 0.0]
                d[index] = v
                ders.append(tuple(d))
        else:
            ders = [(0.0, 0.0, 0.0)] * 3
        knots.append(Knot(t, tuple(x), tuple(ders)))
    return knots


def _snap(mech: Mechanism, x: np.ndarray, index: int) -> tuple[np.ndarray, int, bool]:
    """(x*, k, moved): the zero of det A along coordinate ``index`` within SNAP of x (k its
    order along that line; k = 0 and x unchanged if there is none): the root cluster
    (:func:`rrps.singularity.root_cluster`) of det A's Taylor polynomial along the line,
    its coefficients by Cauchy's formula over the compiled kernel."""
    e = np.zeros(3)
    e[index] = 1.0
    half = SNAP / CLUSTER
    line = PolynomialMotion(np.array([x, e]), -1.0, 1.0, 0.0)
    r = 0.5 * half
    s, k = root_cluster(cr.motion_taylor(mech, line, 0.0, order=8, radius=r).delta, r, SNAP)
    if k == 0:
        return x, 0, False
    xs = x.copy()
    xs[index] += s
    return xs, k, abs(s) > 1e-12


def _kind(mech: Mechanism, x) -> str:
    return "physical" if _physical(mech, np.asarray(x)[None], RANK_TOL)[0] else "chart"


def _constraints(knots, jets: dict) -> list[Constraint]:
    out = []
    for i, kn in enumerate(knots):
        if i in jets:
            rows = jets[i]
            for j, row in enumerate(rows):
                out.append(Constraint(kn.t, j, tuple(float(v) for v in row)))
        else:
            out.append(Constraint(kn.t, 0, kn.x))
            for j, d in enumerate(kn.derivatives, start=1):
                out.append(Constraint(kn.t, j, tuple(float(v) for v in d)))
    return out


# --------------------------------------------------------------------------- the planner
#: other zeros of det A located and classified one by one (the rest: grid interval only)
MAX_LOCATED = 24
#: duration factors tried, largest first, when the planner may choose the knot times
TIME_SCALES = (1.0, 0.5, 0.25, 0.125)


def plan(mech: Mechanism, knots: list[Knot], varied, rule: str = "general",
         force: bool = False, optimise: bool = True, free_times: bool = False) -> Plan:
    """Plan a motion through ``knots`` (see :func:`plan_fixed_times`). With ``free_times``
    the planner may also shorten the motion: every knot time after the first is scaled by
    the largest factor in TIME_SCALES whose plan is bounded, avoids every other physical
    crossing and keeps the strokes (then one factor further, keeping the better), and the
    interior knots may move in time (the optimiser varies the gaps between knots). The
    crossing conditions often ask for accelerations at t_s that only a fast motion reaches
    without overshooting back through the singularity (gravity along the gained motion
    must be balanced by inertia there)."""
    if not free_times:
        return plan_fixed_times(mech, knots, varied, rule, force, optimise)
    t0 = knots[0].t
    best, found = None, 0
    for f in TIME_SCALES:
        kn = [Knot(t0 + f * (k.t - t0), k.x, k.derivatives) for k in knots]
        p = plan_fixed_times(mech, kn, varied, rule, force, optimise, move_times=True)
        good = p.bounded and p.stroke_ok
        key = (not good, float(np.max(p.tau_max)) if good else 0.0)
        if best is None or key < best[0]:
            best = (key, p, f)
        found += good
        if found >= 2 or (found and not good):
            break
    _, p, f = best
    note = (f"knot times chosen by the planner: the given times scaled by {f:g} "
            f"(duration {p.motion.t_end - p.motion.t_start:.4g} s)")
    return Plan(p.mech, p.motion, p.knots, p.crossings, p.other, p.samples, p.tau_max,
                p.rule, p.stroke_ok, (note,) + p.notes, p.series)


def plan_fixed_times(mech: Mechanism, knots: list[Knot], varied, rule: str = "general",
                     force: bool = False, optimise: bool = True,
                     move_times: bool = False) -> Plan:
    """Plan a polynomial motion through ``knots`` that crosses every Type-2 singularity at
    an interior knot with bounded forces (paper Section 4.2, generalised).

    ``varied``: indices of the coordinates that move (the others stay at the knots'
    values). Interior knots on (or within SNAP of) a zero of det A along the first varied
    coordinate are singular knots: snapped onto the zero, and there the conditions of
    ``rule`` are solved for the free derivative values (nan). Values the user fixed that
    violate a condition raise InputError naming it and its residual, unless ``force``.
    The values still free are chosen (Nelder-Mead) to minimise the peak |tau| while avoiding
    every other physical crossing of det A = 0 and keeping the legs in their strokes; the
    plan's notes say when no choice manages that. A chart singularity (only the chart
    degenerates) needs no condition: it is detected and reported, not imposed.
    """
    if rule not in cr.RULES:
        raise InputError(f"rule = {rule!r} is out of range: one of {', '.join(cr.RULES)}")
    varied = tuple(int(v) for v in varied)
    if not varied or any(v not in (0, 1, 2) for v in varied) or len(set(varied)) != len(varied):
        raise InputError(f"vary = {varied} is out of range: distinct coordinates 0, 1, 2")
    knots = list(knots)
    if len(knots) < 2:
        raise InputError(f"knots = {len(knots)} is out of range: at least 2")
    ts = [k.t for k in knots]
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise InputError(f"times = {ts} are out of range: strictly increasing")
    duration = ts[-1] - ts[0]
    vmask = np.zeros(3, bool)
    vmask[list(varied)] = True
    for kn in knots:
        for d in kn.derivatives:
            if np.any(np.isnan(d) & ~vmask):
                raise InputError("a free value is out of range: only the varied coordinates "
                                 "have free derivatives")
    notes: list[str] = []
    sites: list[_Site] = []
    regular_free: list[tuple[int, int, int]] = []  # (knot, order, coord)
    knots_out = list(knots)
    for i, kn in enumerate(knots):
        x = np.array(kn.x, float)
        interior = 0 < i < len(knots) - 1
        xs, kpath, moved = _snap(mech, x, varied[0]) if interior else (x, 0, False)
        if interior and kpath:
            kind = _kind(mech, xs)
            if moved:
                notes.append(f"knot {i} (t = {kn.t:g} s) moved onto the zero of det A: "
                             f"coordinate {varied[0]} = {xs[varied[0]]:.10g} "
                             f"(given {x[varied[0]]:.10g})")
            knots_out[i] = Knot(kn.t, tuple(xs), kn.derivatives)
            k = _path_order(mech, xs, kn, varied, kpath)
            m = _jet_order(rule, k)
            jet = np.zeros((m + 1, 3))
            jet[0] = xs
            for j, d in enumerate(kn.derivatives[:m], start=1):
                jet[j] = d
            free = [(r, c) for r in range(1, m + 1) for c in varied if np.isnan(jet[r, c])]
            site = _Site(i, kn.t, xs, kind, k, m, jet, free,
                         snapped_from=x if moved else None, varied=vmask)
            sites.append(site)
        else:
            for j, d in enumerate(kn.derivatives, start=1):
                for c in varied:
                    if np.isnan(d[c]):
                        regular_free.append((i, j, c))
    knots = knots_out

    # initial guesses for free values: the rate of the neighbouring knots' chord, zero else
    def chord(i, c):
        a, b = knots[max(i - 1, 0)], knots[min(i + 1, len(knots) - 1)]
        return (b.x[c] - a.x[c]) / (b.t - a.t)

    for s in sites:
        for (r, c) in s.free:
            s.jet[r, c] = chord(s.index, c) if r == 1 else 0.0
        _classify_dependence(mech, s, rule, duration)
    reg_vals = np.array([chord(i, c) if j == 1 else 0.0 for (i, j, c) in regular_free])

    def build(choice_vals, reg, solve=True, times=None):
        """Fill every free value (choices given, dependents solved; the knots moved to
        ``times`` if given); the motion."""
        jets, conds = {}, {}
        pos = 0
        for s in sites:
            jet = s.jet.copy()
            for (r, c) in s.choice:
                jet[r, c] = choice_vals[pos]
                pos += 1
            if s.kind == "chart":  # no condition to impose
                s_jet = jet
                _, cs = _condition_vector(mech, s, jet, rule, duration)
            else:
                tmp = _Site(s.index, s.t, s.x, s.kind, s.k, s.m, jet, s.free, varied=vmask)
                s_jet, cs = _solve_site(mech, tmp, rule, duration,
                                        s.dependent if solve else [])
            jets[s.index] = s_jet
            conds[s.index] = cs
        kn = list(knots) if times is None else [
            Knot(float(tt), k.x, k.derivatives) for k, tt in zip(knots, times)]
        for (i, j, c), v in zip(regular_free, reg):
            d = [list(row) for row in kn[i].derivatives]
            d[j - 1][c] = v
            kn[i] = Knot(kn[i].t, kn[i].x, tuple(tuple(row) for row in d))
        motion = polynomial_through(_constraints(kn, jets))
        return motion, jets, conds, kn

    n_choice = sum(len(s.choice) for s in sites)
    c0 = np.array([s.jet[r, c] for s in sites for (r, c) in s.choice])
    motion, jets, conds, kn = build(c0, reg_vals)
    # conditions that the values given (or, where values are free, any values) break
    for s in sites:
        if s.kind == "chart" or force:
            continue
        bad = [c for c in conds[s.index] if not c.met]
        if bad:
            what = ("with the values given; leave a value free (rate, accel or jerk) or pass "
                    "--force to plan it anyway" if not s.dependent else
                    "by any values (least-squares best shown); pass --force to plan the best "
                    "anyway")
            raise InputError(
                f"condition{'s' if len(bad) > 1 else ''} "
                + ", ".join(f"{c.name} (residual {c.residual:.4g} {c.units}, tolerance "
                            f"{c.tolerance:.2g})" for c in bad)
                + f" at t = {s.t:g} s cannot be met {what}")
    n_move = len(knots) - 2 if move_times else 0
    gaps0 = np.diff([k.t for k in knots])

    def times_of(u):
        """Knot times for log-gap changes u (one per interior knot; the first gap is the
        reference and the total duration is kept)."""
        if not n_move:
            return None
        g = gaps0 * np.exp(np.concatenate([[0.0], u]))
        return knots[0].t + duration * np.concatenate([[0.0], np.cumsum(g) / np.sum(g)])

    if optimise and (n_choice or len(regular_free) or n_move):
        z0 = np.concatenate([c0, reg_vals, np.zeros(n_move)])
        scales = np.concatenate([_scales(sites, regular_free, knots, duration),
                                 np.ones(n_move)])
        n_val = n_choice + len(regular_free)

        def objective(z):
            zz = z0 + z * scales
            tt = times_of(zz[n_val:])
            try:
                mo, _, cs, kk = build(zz[:n_choice], zz[n_choice:n_val], times=tt)
            except (np.linalg.LinAlgError, ValueError):
                return 1e12
            pen = sum(0.0 if c.met else 1e6 * (1 + c.residual) for st in sites
                      if st.kind != "chart" for c in cs[st.index])
            return _cost(mech, mo, [kk[s.index].t for s in sites]) + pen

        best = minimize(objective, np.zeros(len(z0)), method="Nelder-Mead",
                        options={"xatol": 1e-3, "fatol": 1e-3, "maxfev": 40 * len(z0),
                                 "initial_simplex": _simplex(len(z0))})
        zz = z0 + best.x * scales
        motion, jets, conds, kn = build(zz[:n_choice], zz[n_choice:n_val],
                                        times=times_of(zz[n_val:]))
        for s in sites:
            s.t = kn[s.index].t
    return _finish(mech, motion, kn, sites, jets, conds, rule, duration, varied, notes,
                   bool(optimise and (n_choice or len(regular_free) or n_move)))


def _path_order(mech, xs, kn, varied, kpath) -> int:
    """Order of delta's zero along the motion: the line's order when one coordinate moves
    (rate != 0), else the order along the initial direction."""
    if len(varied) == 1:
        return kpath
    d = np.array([0.0 if np.isnan(v) else v for v in kn.derivatives[0]])
    if not np.any(d):
        d = np.zeros(3)
        d[varied[0]] = 1.0
    jet = np.array([xs, d])
    tay = cr.motion_taylor(mech, cr.jet_motion(0.0, jet), 0.0, order=8, radius=0.05)
    return max(tay.order, 1)


def _scales(sites, regular_free, knots, duration):
    """Step sizes for the optimiser: rate ~ chord rate, higher derivatives ~ rate / T^(j-1)."""
    span = max(max(abs(a - b) for a, b in zip(knots[-1].x, knots[0].x)), 1e-3)
    v = span / duration
    out = [v / duration ** (r - 1) for s in sites for (r, c) in s.choice]
    out += [v / duration ** (j - 1) for (i, j, c) in regular_free]
    return np.array(out, float)


def _simplex(n):
    return np.vstack([np.zeros(n), 0.5 * np.eye(n)])


def _cost(mech, motion, singular_times) -> float:
    """Peak |tau| over a grid (N), plus penalties for legs outside their strokes and for
    physical zeros of det A away from the planned knots."""
    t = np.linspace(motion.t_start, motion.t_end, OPT_SAMPLES)
    keep = np.ones(len(t), bool)
    for ts in singular_times:
        keep &= np.abs(t - ts) > 1e-3 * (motion.t_end - motion.t_start)
    t = t[keep]
    x, xd, xdd = motion(t)
    res = inverse_dynamics(mech, x, xd, xdd, t=t)
    peak = float(np.max(np.abs(res.tau))) if np.all(np.isfinite(res.tau)) else 1e9
    p = mech.params
    over = np.maximum(res.q - p.q_max, 0) + np.maximum(p.q_min - res.q, 0)
    pen = 1e5 * float(np.sum(over))
    others = _sign_changes(res.delta, t, singular_times)
    if len(others):
        pen += 1e4 * float(np.sum(_physical(mech, x[others], 1e-3)))
    return min(peak, 1e9) + pen


#: |sin theta| below this: the ZXZ or tilt chart degenerates (its only singular points)
CHART_SIN = 1e-2


def _physical(mech, x, tol: float) -> np.ndarray:
    """Whether each zero of det A at x (n, 3) is physical. Both charts degenerate only at
    sin theta = 0; elsewhere E has full rank, so det A = 0 means J has lost rank (A = 2 diag(q)
    J_act E): physical, no need to compute J. Near sin theta = 0, J decides."""
    x = np.atleast_2d(x)
    out = np.ones(len(x), bool)
    near = np.abs(np.sin(x[:, 1])) < CHART_SIN
    if np.any(near):
        out[near] = physical_measure(mech, x[near]) < tol
    return out


def _sign_changes(delta, t, singular_times) -> np.ndarray:
    """Indices j where delta changes sign between t_j and t_j+1, or has a near-zero local
    minimum of |delta|, away from the planned singular times."""
    d = np.asarray(delta)
    idx = list(np.nonzero(d[:-1] * d[1:] <= 0)[0])
    a = np.abs(d)
    scale = np.max(a) if len(a) else 1.0
    for j in range(1, len(a) - 1):
        if a[j] <= a[j - 1] and a[j] <= a[j + 1] and a[j] < 1e-4 * scale:
            idx.append(j)
    out = []
    for j in sorted(set(idx)):
        tj = t[j]
        tn = t[min(j + 1, len(t) - 1)]
        if any(min(tj, tn) - 1e-9 <= ts <= max(tj, tn) + 1e-9 for ts in singular_times):
            continue
        if any(abs(tj - ts) < 2 * (t[1] - t[0]) for ts in singular_times):
            continue
        out.append(j)
    return np.array(out, int)


def _delta(mech, motion, t) -> np.ndarray:
    """det A along the motion at times t (the compiled kernel)."""
    x, xd, xdd = motion(t)
    return cr._evaluate(mech, x, xd, xdd)[2]


def _other_crossings(mech, motion, singular_times) -> list[OtherCrossing]:
    """Every zero of det A on the motion away from the planned knots, located (Brent's
    method on delta(t), or the minimum of |delta| for zeros of even order), with its kind
    and its order along the motion."""
    t = np.linspace(motion.t_start, motion.t_end, REPORT_SAMPLES)
    delta = _delta(mech, motion, t)
    scale = float(np.max(np.abs(delta)))

    def f(tt):
        return float(_delta(mech, motion, np.array([tt]))[0])

    found = []
    cand = _sign_changes(delta, t, singular_times)
    for j in cand[:MAX_LOCATED]:
        a, b = t[max(j - 1, 0)], t[min(j + 1, len(t) - 1)]
        if f(t[j]) * f(t[min(j + 1, len(t) - 1)]) < 0:
            ts = brentq(f, t[j], t[j + 1], xtol=1e-14, rtol=1e-14)
        else:
            ts = minimize_scalar(lambda v: abs(f(v)), bounds=(a, b), method="bounded",
                                 options={"xatol": 1e-12}).x
            if abs(f(ts)) > 1e-8 * scale:
                continue
        if found and abs(ts - found[-1]) < 1e-6:
            continue
        found.append(float(ts))
    out = []
    for ts in found:
        xs = motion(np.array([ts]))[0][0]
        tay = cr.motion_taylor(mech, motion, ts, order=8)
        k = max(tay.order, 1)
        kind = "physical" if _physical(mech, xs[None], 1e-6)[0] else "chart"
        out.append(OtherCrossing(ts, tuple(float(v) for v in xs), kind, k))
    for j in cand[MAX_LOCATED:]:  # beyond the first MAX_LOCATED: the grid interval only
        xs = motion(np.array([t[j]]))[0][0]
        out.append(OtherCrossing(float(t[j]), tuple(float(v) for v in xs), "unclassified", 0))
    return out


def _finish(mech, motion, knots, sites, jets, conds, rule, duration, varied, notes,
            had_choice: bool) -> Plan:
    crossings = []
    singular = {}
    if sites:  # held exactly at the first singular knot
        motion = motion.recentred(sites[0].t, jets[sites[0].index])
    for s in sites:
        local = motion.recentred(s.t, jets[s.index])
        tay = cr.motion_taylor(mech, local, s.t, order=SERIES_ORDER)
        k = tay.order
        both = {r: cr.conditions(mech, tay, r, duration, x_s=s.x, k=k) for r in cr.RULES}
        both[rule] = [replace(c, automatic=bool(i < len(s.automatic) and s.automatic[i]))
                      for i, c in enumerate(both[rule])]
        ok = all(c.met for c in both["general"])
        singular[s.t] = (tay, ok)
        tau_ts = tuple(float(v) for v in cr.force_limit(tay, k)) if ok else None
        other = "paper" if rule == "general" else "general"
        chosen = tuple(_entry_name(mech, r, c) for (r, c) in s.choice + s.dependent)
        if s.kind == "chart":
            notes.append(f"t = {s.t:g} s is a chart singularity (only the chart degenerates; "
                         "the mechanism is not singular): no condition is needed and none "
                         "was imposed; tau is bounded there whatever the boundary values")
        elif not ok:
            notes.append(f"t = {s.t:g} s: the conditions are not met; the forces are "
                         "unbounded there")
        crossings.append(CrossingResult(
            s.t, tuple(float(v) for v in s.x), s.kind, k,
            None if s.snapped_from is None else tuple(float(v) for v in s.snapped_from),
            local.jet(s.t, s.m), both[rule], both[other], tau_ts, chosen))
    fine = np.linspace(motion.t_start, motion.t_end, REPORT_SAMPLES)
    extra = [ts + d for ts in singular for d in (-1e-6, 0.0, 1e-6)]
    tt = np.unique(np.concatenate([fine, extra]))
    samples = forces(mech, motion, tt, singular)
    tau_max = np.max(np.abs(samples.tau), axis=0)
    others = _other_crossings(mech, motion, list(singular))
    phys = [o for o in others if o.kind != "chart"]
    if phys:
        why = ("no choice of the free values avoided it" if had_choice
               else "every value was fixed; leave some free to let the planner avoid it")
        notes.append("the motion crosses det A = 0 away from the planned knots, where no "
                     "condition holds, at t = " + ", ".join(f"{o.t:.6g}" for o in phys[:6])
                     + (f" and {len(phys) - 6} more" if len(phys) > 6 else "")
                     + f" s (physical): the forces are unbounded there; {why}")
        tau_max = np.full(3, np.inf)
    p = mech.params
    stroke_ok = bool(np.all((samples.q >= p.q_min) & (samples.q <= p.q_max)))
    if not stroke_ok:
        notes.append(f"the legs leave their stroke [{p.q_min:g}, {p.q_max:g}] m on this motion")
    return Plan(mech, motion, tuple(knots), tuple(crossings), tuple(others), samples,
                tau_max, rule, stroke_ok, tuple(notes), singular)


def _entry_name(mech, r, c) -> str:
    names = ("rate", "accel", "jerk", "snap", "crackle", "pop")
    nm = names[r - 1] if r <= len(names) else f"d{r}"
    return f"{nm} {mech.config.coordinate_names[c]}"
