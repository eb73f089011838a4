"""Stage 6 of planning: the planned motion checked on a fine grid, as a typed result.

Forces near each singular knot come from the Taylor series of sigma, delta and q with
(t - t_s)^k divided out (exact, never 0/0), from the piece of the motion on each side of
t_s. Every other zero of det A on the motion is located and classified. The status says
what a user may run: ``bounded`` (every crossing bounded, no other physical crossing, legs
in their strokes, coordinates in their bounds, within the limits), ``no_bounded_plan``
(the smallest violation found is reported) or ``forced`` (values the user fixed break a
condition, planned anyway with ``force``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from rrps import crossing as cr
from rrps._doc import shared
from rrps.planning.knots import Knot
from rrps.planning.settings import MAX_LOCATED, REPORT_SAMPLES, SERIES_WINDOW
from rrps.protocol import InverseDynamics, MechanismModel, actuator_units, is_physical
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Mechanism
from rrps.singularity import MAX_ORDER, Along, scan_zeros
from rrps.tables import csv_text, plotting
from rrps.trajectory import PiecewiseMotion, PolynomialMotion

__all__ = [
    "ORDERS",
    "CrossingResult",
    "OtherCrossing",
    "Plan",
    "PlanStatus",
    "certificate_lines",
    "forces",
    "motion_along",
    "order_name",
    "other_crossings",
    "series_force",
]


class PlanStatus(str, enum.Enum):
    """What a plan is (toppra-style return code); the value is the JSON string."""

    BOUNDED = "bounded"
    NO_BOUNDED_PLAN = "no_bounded_plan"
    FORCED = "forced"


@dataclass(frozen=True)
class CrossingResult:
    """What happens at one singular interior knot.

    kind: 'physical' or 'chart'; order: order k of the zero of det A along the motion;
    snapped_from: the position given, where the knot was moved onto the zero of det A;
    jet: (m+1, 3) x and its derivatives at t; conditions: residuals
    (:class:`rrps.crossing.Condition`) under the rule used; other_rule: the same under the
    other rule; tau_ts: tau at t (the exact limit, N) or None when unbounded there;
    chosen: names of the values the planner chose or solved."""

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
    kind ('physical', 'chart' or 'unclassified'), order k along the motion."""

    t: float
    x: tuple[float, ...]
    kind: str
    order: int


@dataclass(frozen=True)
class Plan:
    """A planned motion and its forces.

    motion: :class:`rrps.trajectory.PolynomialMotion` or :class:`~rrps.trajectory.
    PiecewiseMotion`; family: 'polynomial' or 'spline'; knots (free values filled in);
    crossings: one per singular knot; other: every other zero of det A on the motion;
    samples: inverse dynamics on REPORT_SAMPLES points plus t_s and t_s +/- 1e-6 s (at t_s
    the exact limit); tau_max (3,) N per leg (inf when unbounded); status; solver,
    objective, limits, bounds: what was asked and how it went (dicts, SI units);
    static (3,): max |tau| per leg at rest at the end poses, N (no rest-to-rest plan can
    peak lower); notes: plain-language findings; varied: the moving coordinates' indices
    (what :meth:`to_dict` and plan.json describe)."""

    mech: MechanismModel
    motion: PolynomialMotion | PiecewiseMotion
    family: str
    knots: tuple[Knot, ...]
    crossings: tuple[CrossingResult, ...]
    other: tuple[OtherCrossing, ...]
    samples: InverseDynamics
    tau_max: np.ndarray
    rule: str
    stroke_ok: bool
    status: PlanStatus
    static: np.ndarray
    solver: dict = field(default_factory=dict)
    objective: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    notes: tuple[str, ...] = field(default=())
    series: dict = field(default_factory=dict, repr=False)
    certificate: dict = field(default_factory=dict)
    varied: tuple[int, ...] = ()

    @property
    def ripple(self) -> np.ndarray:
        """Per actuator, the total variation of tau over twice its range (1: it rises and
        falls once, or moves monotonically; each extra swing adds about 1), on the fine
        samples; nan where tau is constant, and for a plan whose forces are unbounded
        (its ripple would measure the blow-up at t_s)."""
        tau = self.samples.tau
        if not self.bounded:
            return np.full(tau.shape[1], np.nan)
        ok = np.all(np.isfinite(tau), axis=1)
        tau = tau[ok]
        tv = np.sum(np.abs(np.diff(tau, axis=0)), axis=0)
        rng = np.ptp(tau, axis=0) if len(tau) else np.zeros(tau.shape[1])
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(rng > 0, tv / (2 * rng), np.nan)

    def forces_at(self, t) -> np.ndarray:
        """tau (N, 3), N, at times t along the planned motion, exact near each t_s."""
        return forces(self.mech, self.motion, t, self.series).tau

    @property
    def bounded(self) -> bool:
        """Every crossing bounded and no unbounded force anywhere (limits aside)."""
        return bool(np.all(np.isfinite(self.tau_max))) and all(c.bounded for c in self.crossings)

    @property
    def duration(self) -> float:
        return float(self.motion.t_end - self.motion.t_start)

    @property
    def peak(self) -> float:
        return float(np.max(self.tau_max))

    @property
    def lower_bound(self) -> float:
        """Largest static force at the end poses, N: a floor for the peak of any plan that
        starts and ends at rest."""
        return float(np.max(self.static))

    def plot(self, title: str | None = None):
        """The crossing figure: x, det A and tau against t, or the failure of a plan that
        found no bounded motion (:func:`rrps.plotting.plot_plan`).

        Returns
        -------
        matplotlib.figure.Figure
        """
        return plotting().plot_plan(self, title)

    def to_csv(self) -> str:
        """Columns t, x1..xn, xd1..xdn, xdd1..xddn (the ``rrps dynamics`` input format),
        q1..qm, tau1..taum for n coordinates and m actuators (s; rad or m; per s; per
        s^2; m or rad; N or N m). The singular instants themselves are left out (only the
        series gives tau there; see ``tau_ts``), so the file feeds ``rrps dynamics`` and
        ``rrps verify`` as it is. A convex plan's file opens with its certificate as '#'
        lines (numpy's and pandas' ``comments='#'``)."""
        s = self.samples
        keep = ~np.isin(s.t, [c.t for c in self.crossings])
        n, m = s.x.shape[1], s.q.shape[1]
        cols = (
            "t",
            *(f"{p}{i + 1}" for p in ("x", "xd", "xdd") for i in range(n)),
            *(f"{p}{i + 1}" for p in ("q", "tau") for i in range(m)),
        )
        body = csv_text(cols, np.column_stack([s.t, s.x, s.xd, s.xdd, s.q, s.tau])[keep], digits=15)
        return "".join(f"# {line}\n" for line in certificate_lines(self)) + body

    def to_dict(self, varied=None) -> dict:
        """The plan as JSON-ready data, SI units (rad, m, s, N); see ``rrps plan``.

        ``varied``: the moving coordinates described (default: the plan's own,
        :attr:`varied`).

        ``boundary``: one dict (t_s, rate, accel, jerk and any higher derivative at t_s)
        for a single singular knot, else a list; values are numbers for one moving
        coordinate and {name: value} for several. ``coefficients`` (single polynomial
        only): ascending powers of t. ``piecewise``: every family, {'breakpoints',
        'coefficients' indexed by segment, moving coordinate, power} in powers of
        t - breakpoint.
        Unbounded values are null."""
        names = self.mech.coordinate_names
        varied = tuple(self.varied if varied is None else varied)
        val = lambda row: (
            float(row[varied[0]]) if len(varied) == 1 else {names[c]: float(row[c]) for c in varied}
        )
        bnd = [_boundary(c, val) for c in self.crossings]
        pw = self.motion.piecewise()
        pw["coefficients"] = [[seg[c] for c in varied] for seg in pw["coefficients"]]
        pw["coordinates"] = [names[c] for c in varied]
        pw["units"] = [self.mech.coordinate_units[c] for c in varied]
        finite = bool(np.all(np.isfinite(self.tau_max)))
        d = {
            **self.mech.describe(),
            "family": self.family,
            "rule": self.rule,
            "status": self.status.value,
            "degree": self.motion.degree,
            "duration_s": self.duration,
            "knots": [{"t": k.t, "x": [float(v) for v in k.x]} for k in self.knots],
            "boundary": bnd[0] if len(bnd) == 1 else bnd,
            "piecewise": pw,
            "residuals": [
                dict(t_s=c.t, **r.to_dict()) for c in self.crossings for r in c.conditions
            ],
            ("paper_rule" if self.rule == "general" else "general_rule"): [
                dict(t_s=c.t, **r.to_dict()) for c in self.crossings for r in c.other_rule
            ],
            "bounded": self.status is PlanStatus.BOUNDED,
            "tau_max": [float(v) for v in self.tau_max] if finite else None,
            "tau_ts": _tau_ts(self.crossings),
            "peak_N": self.peak if finite else None,
            "static_lower_bound_N": self.lower_bound,
            "peak_over_lower_bound": (
                self.peak / self.lower_bound if finite and self.lower_bound > 0 else None
            ),
            "peak_qdd_m_s2": float(np.max(np.abs(self.samples.qdd))),
            "other_singular_crossings": [
                {"t": o.t, "kind": o.kind, "order": o.order, "x": list(o.x)} for o in self.other
            ],
            "actuator_units": list(actuator_units(self.mech)),
            "certificate": self.certificate or None,
            "ripple": [None if not np.isfinite(v) else float(v) for v in self.ripple],
            "stroke_ok": self.stroke_ok,
            "solver": self.solver,
            "objective": self.objective,
            "limits": self.limits,
            "bounds": self.bounds,
            "notes": list(self.notes),
        }
        if self.family == "polynomial" and isinstance(self.motion, PolynomialMotion):
            pc = self.motion.power_coefficients()
            d["coefficients"] = (
                [float(v) for v in pc[:, varied[0]]]
                if len(varied) == 1
                else {names[c]: [float(v) for v in pc[:, c]] for c in varied}
            )
        return d


def certificate_lines(pl: Plan) -> list[str]:
    """The plan's certificate and ripple in words (the CLI, the CSV header, the report).

    Parameters
    ----------
    pl : Plan

    Returns
    -------
    list of str
        Empty for a plan without a certificate and with unbounded forces.
    """
    c, out = pl.certificate, []
    if c and c.get("status") == "optimal":
        gap = c.get("gap_rel")
        tail = (
            f" (gap {100 * gap:.3g} %)" if gap is not None else ""
        ) + f"; static floor {c['static_floor_N']:.4g} N; grid {c['grid_points']} nodes"
        if "least_effort_N2s" in c:
            own = c.get("effort_N2s")
            out.append(
                f"certificate: effort {own:.6g} N^2 s; no monotone time law along "
                f"this path and timing takes less than {c['least_effort_N2s']:.6g} "
                "N^2 s" + tail
            )
        elif "shortest_duration_s" in c:
            out.append(
                f"certificate: duration {pl.duration:.6g} s; no monotone time law "
                f"along this path within the limits is shorter than "
                f"{c['shortest_duration_s']:.6g} s" + tail
            )
        else:
            out.append(
                f"certificate: peak {pl.peak:.6g} N; no monotone time law along this "
                f"path and timing peaks below {c['lower_bound_N']:.6g} N"
                + tail
                + f" (the last refinement moved the bound "
                f"{100 * c['grid_change_rel']:.2g} %)"
            )
    elif c:
        out.append(f"certificate: {c['status']}: {c['reason']}")
    rip = pl.ripple
    if np.any(np.isfinite(rip)):
        out.append(
            "force ripple per actuator (total variation over twice the range; 1: one "
            "rise and fall): " + ", ".join("-" if not np.isfinite(v) else f"{v:.3g}" for v in rip)
        )
    return out


ORDERS = ("rate", "accel", "jerk", "snap", "crackle", "pop")


def order_name(j: int) -> str:
    """The name of the j-th time derivative.

    Parameters
    ----------
    j : int

    Returns
    -------
    str
        'position', 'rate', 'accel', 'jerk', ... 'd7'.
    """
    if j == 0:
        return "position"
    return ORDERS[j - 1] if j <= len(ORDERS) else f"d{j}"


def _boundary(c: CrossingResult, val) -> dict:
    b = {"t_s": c.t, "kind": c.kind, "order": c.order, "position": val(c.jet[0])}
    for j in range(1, len(c.jet)):
        b[order_name(j)] = val(c.jet[j])
    if c.snapped_from is not None:
        b["position_given"] = val(np.array(c.snapped_from))
    return b


def _tau_ts(crossings):
    vals = [list(c.tau_ts) if c.tau_ts else None for c in crossings]
    if not vals:
        return None
    return vals[0] if len(vals) == 1 else vals


# --------------------------------------------------------------------------- forces
@shared
def forces(mech: Mechanism, motion, t, singular: dict | None = None) -> InverseDynamics:
    """Inverse dynamics along a motion, exact near each singular time (Eqs. 10-16).

    @@mech_only
    motion : callable
        t -> (x, xd, xdd).
    t : ndarray, shape (N,)
        s.
    singular : dict, optional
        t_s -> (Taylor before, Taylor after, bounded): the :class:`rrps.crossing.Taylor`
        of the pieces on each side of t_s and whether the conditions hold.

    Returns
    -------
    InverseDynamics
        Within SERIES_WINDOW of the Cauchy radius of t_s, tau comes from the series with
        (t - t_s)^k divided out (:func:`series_force`).
    """
    t = np.asarray(t, float)
    x, xd, xdd = motion(t)
    res = as_model(mech).inverse_dynamics(x, xd, xdd, t=t)
    tau = res.tau.copy()
    for ts, (left, right, bounded) in (singular or {}).items():
        for tay, side in ((left, t < ts), (right, t >= ts)):
            near = side & (np.abs(t - ts) <= SERIES_WINDOW * tay.radius)
            if np.any(near):
                tau[near] = series_force(tay, t[near] - ts, bounded)
    return InverseDynamics(
        res.t, res.x, res.xd, res.xdd, res.q, res.qd, res.qdd, res.W_a, res.sigma, res.delta, tau
    )


def series_force(tay: cr.Taylor, dt, bounded: bool) -> np.ndarray:
    """tau = beta sigma / delta near t_s from the Taylor coefficients at t_s (the
    3-(rR)PS: beta = 2 q).

    Parameters
    ----------
    tay : rrps.crossing.Taylor
    dt : ndarray, shape (N,)
        t - t_s, s.
    bounded : bool
        The conditions hold (sigma_j = 0 for j < k, to their tolerance): then the terms
        j < k are rounding and are dropped, and tau(t_s) = beta sigma_k / delta_k.
        Otherwise they are kept: tau grows like (t - t_s)^(j - k), inf at t_s.

    Returns
    -------
    ndarray, shape (N, 3)
        N, with (t - t_s)^k divided out of sigma and delta (k the order of delta's zero).
    """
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
        beta = (dt[:, None] ** pw[None, :]) @ tay.beta
        tau = beta * num / den[:, None]
    if not bounded and k:
        tau[dt == 0] = np.inf
    return tau


# --------------------------------------------------------------------------- other zeros
@shared
def motion_along(mech, motion) -> Along:
    """A planned motion as the zero scanner sees it (s: time, s).

    @@mech_only
    motion : PolynomialMotion or PiecewiseMotion

    Returns
    -------
    Along
        delta(t) from the compiled kernel, its slope grad(det A) . x-dot, and its Taylor
        coefficients on the circle of :func:`rrps.crossing.taylor_radius`.
    """

    def delta(tt):
        x, xd, xdd = motion(np.atleast_1d(tt))
        return cr.evaluate(mech, x, xd, xdd).delta

    def slope(tt):
        x, xd, _ = motion(np.atleast_1d(tt))
        return as_model(mech).det_A_derivative(x, xd)

    def taylor(t0, r):
        return cr.motion_taylor(mech, motion.segment(t0), t0, order=MAX_ORDER, radius=r).delta

    return Along(
        motion.t_start,
        motion.t_end,
        lambda tt: motion(np.atleast_1d(tt))[0],
        delta,
        slope,
        taylor,
        lambda t0: cr.taylor_radius(motion.segment(t0), t0, cr.taylor_scale(mech)),
    )


@shared
def other_crossings(mech, motion, singular_times, tol=None) -> list[OtherCrossing]:
    """Every zero of det A on the motion away from the planned knots.

    @@mech_only
    motion : callable
    singular_times : sequence of float
        The planned crossings, s.
    tol : Tolerances, optional
        ``tol.cluster`` and ``tol.rank`` (:func:`rrps.singularity.scan_zeros`).

    Returns
    -------
    list of OtherCrossing
        From :func:`rrps.singularity.scan_zeros` on REPORT_SAMPLES points, with kind and
        order along the motion; beyond the first MAX_LOCATED, 'unclassified' at their grid
        point.
    """
    step = 2 * (motion.t_end - motion.t_start) / (REPORT_SAMPLES - 1)
    zeros = scan_zeros(
        motion_along(mech, motion),
        REPORT_SAMPLES,
        tol,
        skip=lambda c: any(abs(c - ts) < step for ts in singular_times),
        max_located=MAX_LOCATED,
    )
    out = []
    for ts, k in zeros:
        xs = motion(np.array([ts]))[0][0]
        finite = bool(np.all(np.isfinite(xs)))
        kind = (
            "unclassified"
            if k == 0 or not finite
            else "physical"
            if is_physical(as_model(mech), xs[None], tol)[0]
            else "chart"
        )
        out.append(OtherCrossing(float(ts), tuple(float(v) for v in xs), kind, k))
    return out
