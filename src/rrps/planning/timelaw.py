"""The convex core of planning: the best time law along a fixed path, and its certificate.

Along a path x(s) that the knots fix (one moving coordinate: s is that coordinate's
distance along the path, rad or m; several: a C^3 curve through the knots, s its chord
length), only the time law s(t) is free. With a = s-ddot and
b = s-dot^2, x-dot = x' s-dot and x-ddot = x' a + x'' b, so the generalised forces W_a of
paper Eq. 10 are affine in (a, b) and so is sigma = adj(A)^T W_a:

    tau_i(s) = beta_i(s) (m_i(s) a + n_i(s) b + c_i(s)) / delta(s),    db/ds = 2 a,

(paper Eqs. 15-16; beta = -dg_i/dq_i). Three kernel evaluations per sample give m, n and
c exactly. "The least peak |tau| over every monotone time law of a given duration" is then
a convex program (the time-scaling convexification of path following: Verscheure et al.,
IEEE TAC 2009; Lipp and Boyd, IJC 2014; toppra's (u, x) = (s-ddot, s-dot^2)):

* on a grid s_0 < ... < s_N with every knot and every physical zero of the chart-free
  det J on the path a grid point, a_k and b_k at the grid points, a linear in s on each
  interval (so b is quadratic: b_(k+1) - b_k = (a_k + a_(k+1)) h_k), and b >= 0 between
  the samples (its middle Bernstein coefficient b_k + a_k h_k >= 0);
* |beta_i sigma_i| <= F |delta| at the grid points, each row scaled to unit norm (linear
  in a, b and F; the sign of delta does not matter; between the points the fine check of
  the plan measures what the grid misses, and the grid is refined until it is small);
* at a physical singular grid point the consistency condition as one linear equality
  (the dominant left singular vector of the rank-one coefficient matrix [m n c]), and the
  force there, the limit beta sigma'/delta' (L'Hopital, with the one-sided slopes of a),
  bounded by F on both sides; at a zero of order k >= 2 the k conditions and the limit
  N_k / delta_k as linear rows in (b, a, a') there (:mod:`rrps.planning.jetrows`);
* each half interval's duration h/(sqrt b_l + sqrt b_r) (exact where b is linear) as
  second-order cones, through u <= sqrt b; each stretch between two timed knots takes at
  most its time. Where the stretch begins or ends at rest this loses nothing: a plan that
  is early waits at rest (provided the static forces there are below the peak, which is
  checked); between two crossings the second stage pulls the stretch to its time
  (:func:`_exact`).

The optimum is global for the discretised program, and the conic solver's dual objective
is a lower bound on the peak of every time law the program admits: the **certificate**.
Two programs are solved: the *bound* program (rest ends with a free s-ddot, a jerk that may
jump at t_s: the widest class) gives the certificate, and the *plan* program (the family's
rest, s ~ t^(m+1) on the end intervals, and a continuous jerk through each t_s, so that the
force is continuous there) gives the time law that becomes the plan, followed by a second
stage that keeps the peak within a slack of its optimum and minimises the integral of the
squared force rate along the path plus a speed term, so that the answer is unique and
smooth, and pulls each stretch towards its mean speed. The grid is refined until the peak
moves by less than ``GRID_REL``. The time objective (least duration within force and
motion limits) solves the same programs with the roles of F and the duration exchanged;
the effort (least integral of |tau|^2 dt) adds a rotated cone per half interval
(:func:`_effort_cones`), and its bound counts no time waited at rest (the least effort at
a fixed duration is not convex: the planner compares its plan with the NLP's).

Units: s, rad (m for Config III's z), N. The solver is Clarabel (interior point, conic,
deterministic: no random starts, one thread, the QDLDL factorisation).
"""

from __future__ import annotations

import enum
import gc
import itertools
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from rrps.planning.jetrows import (
    Coeffs,
    PathSeries,
    coefficients,
    condition_rows,
    force_rows,
    path_series,
)

if TYPE_CHECKING:
    from rrps.trajectory import PiecewiseMotion

__all__ = [
    "GRID_REL",
    "Certificate",
    "LawStatus",
    "Station",
    "TimeLaw",
    "TimeLawPath",
    "best_time_law",
    "bound_peak",
    "high_jet_free",
    "law_motion_jets",
    "node_times",
    "solve_law",
]

#: the grid is refined until the peak moves by less than this fraction
GRID_REL = 1e-3
#: grid points of the first solve, and the most the refinement goes to
GRID_START, GRID_MAX = 160, 2560
#: tie-break weight on the duration (scaled): picks one plan on a flat optimal face
TIE_BREAK = 1e-6
#: weight of the second stage's smoothing term (the integral of |d tau/ds~|^2 / F0^2, the
#: force rate along the path) against its speed term (the integral of B ds~ relative to
#: its value at the first stage's optimum, which makes the motion use the time it has)
SMOOTH = 1.0
#: the least speed through a physical singular point, as a fraction of the mean speed L/T
#: (a law that stops there does not cross: det A would stay 0 to every order)
CROSS_SPEED = 0.1


class LawStatus(str, enum.Enum):
    """What a convex solve ended with (toppra-style return code)."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    FAILED = "failed"


@dataclass(frozen=True)
class Station:
    """A point of the path the grid must hold: its place s (rad or m, from the start),
    the knot time t (s, or None when untimed), whether it is a physical singularity, a
    turning point (the motion reverses there, at rest), a fixed rate (|s-dot|, or None),
    the order of delta's zero there (singular stations), and a fixed s-ddot and s-dddot
    (per s^2 and s^3 along the path; a jerk only with a rate: s-dddot = a'(s) s-dot)."""

    s: float
    t: float | None
    singular: bool = False
    turn: bool = False
    rate: float | None = None
    order: int = 1
    accel: float | None = None
    jerk: float | None = None


@dataclass(frozen=True)
class TimeLawPath:
    """A path made of straight runs in the coordinates: ``x0`` (n,) the start, ``e`` (n,)
    the unit direction of the moving coordinate(s), ``stations`` in increasing s. Between
    turning points the pose is x0 + fold(s) e, fold(s) the signed distance, which reverses
    at each turn. With ``curve`` (several coordinates moving) the pose is curve(s) instead:
    a C^3 piecewise polynomial in s (:class:`rrps.trajectory.PiecewiseMotion`, evaluated
    at real or complex s), without turns."""

    x0: np.ndarray
    e: np.ndarray
    stations: tuple[Station, ...]
    curve: PiecewiseMotion | None = None

    def derivatives(self, s, j: int) -> np.ndarray:
        """d^j x / ds^j of the curve at s (N, n), real or complex s (a path with a curve
        only: straight runs take e from :func:`_directions`)."""
        if self.curve is None:
            raise ValueError("a path of straight runs has no curve (see _directions)")
        return self.curve.derivative(np.atleast_1d(s), j)

    @property
    def length(self) -> float:
        return float(self.stations[-1].s)

    def direction(self, s) -> np.ndarray:
        """+1 or -1 per s: the sign of dx/ds along e (flips at each turn)."""
        s = np.asarray(s, float)
        sign = np.ones_like(s)
        for st in self.stations:
            if st.turn:
                sign = np.where(s > st.s, -sign, sign)
        return sign

    def position(self, s) -> np.ndarray:
        """x(s), (N, n)."""
        if self.curve is not None:
            return np.real(self.curve.derivative(np.atleast_1d(np.asarray(s, float)), 0))
        s = np.atleast_1d(np.asarray(s, float))
        fold = np.zeros_like(s)
        turns = [0.0] + [st.s for st in self.stations if st.turn] + [np.inf]
        sign, base = 1.0, 0.0
        for lo, hi in zip(turns[:-1], turns[1:]):
            sel = (s >= lo) & (s <= hi) if lo == 0.0 else (s > lo) & (s <= hi)
            fold[sel] = base + sign * (s[sel] - lo)
            base += sign * (min(hi, self.length) - lo)
            sign = -sign
        return self.x0[None, :] + fold[:, None] * self.e[None, :]


@dataclass(frozen=True)
class Certificate:
    """The convex core's answer about a path and its timing: ``bound`` the certified lower
    bound on the peak |tau| over monotone time laws (N; None when none exists), ``status``,
    grid points used and how far the last refinement moved the bound, ``static`` the
    largest static force at the end poses (N), ``reason`` in words where infeasible, and
    ``count`` the grid asked of the last solve (the plan programs solve on it)."""

    status: LawStatus
    bound: float | None
    static: float
    grid: int
    grid_change: float
    seconds: float
    reason: str = ""
    count: int = GRID_START

    def to_dict(self) -> dict:
        return {
            "status": self.status.value,
            "lower_bound_N": self.bound,
            "static_floor_N": self.static,
            "grid_points": self.grid,
            "grid_change_rel": self.grid_change,
            "seconds": self.seconds,
            "reason": self.reason,
        }


@dataclass
class TimeLaw:
    """A solved time law on a grid: s (N,), a = s-ddot (N,) and b = s-dot^2 (N,) at the
    grid points (per unit of s), the peak F (N), the dual bound (N; N^2 s for the effort
    objective), the node of each station, and the rest law on the end intervals (p:
    s ~ t^p; 0 for the linear law)."""

    status: LawStatus
    s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    a: np.ndarray = field(default_factory=lambda: np.zeros(0))
    b: np.ndarray = field(default_factory=lambda: np.zeros(0))
    F: float = math.inf
    bound: float = math.nan
    nodes: tuple = ()
    rest_power: int = 0
    duration: float = math.nan
    message: str = ""
    grid: _Grid | None = None  #: the _Grid solved on
    laws: tuple = ()  #: per interval: 0 linear, +p / -p rest law (see _interval_laws)
    effort: float = math.nan  #: the program's effort, N^2 s (the effort objective)

    @property
    def solved_grid(self) -> _Grid:
        """The grid the law was solved on (a law that failed before any grid has none)."""
        if self.grid is None:
            raise ValueError(f"this time law ({self.status.value}) was solved on no grid")
        return self.grid


@contextmanager
def _paused_gc():
    """Python's cyclic garbage collector paused, and restored on exit (a decorator too).
    A program's rows are tens of thousands of small dicts, alive until its solve, which
    the collector would scan again and again: a third of the core's time on Configuration
    III at the rate 1.42 rad/s (benchmarks/README.md). Reference counting still frees
    everything at once; only cycles wait for the next collection."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


# --------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class _Grid:
    """Nodes of the program: s (N,), the piece of each node (turns start a new piece),
    the node of each station, and the intervals (i, i + 1) inside a piece."""

    s: np.ndarray
    piece: np.ndarray
    station_nodes: tuple
    intervals: np.ndarray


def _grid(path: TimeLawPath, count: int, cluster: float = 0.8, ends: int = 0) -> _Grid:
    """About ``count`` nodes: each stretch between stations gets a share by length (at
    least 8 intervals), clustered towards its ends (spacing 1 - cluster of the mean there),
    where singular points, rest and turns sit; with ``ends`` > 0 the first and last
    intervals are split again at 4^-1 ... 4^-ends of their length (:data:`END_LEVELS`)."""
    st = path.stations
    s, piece, nodes = [st[0].s], [0], [0]
    p = 0
    for a, b in zip(st[:-1], st[1:]):
        n = max(8, int(round(count * (b.s - a.s) / path.length)))
        u = np.linspace(0.0, 1.0, n + 1)[1:]
        w = u - cluster * np.sin(2 * np.pi * u) / (2 * np.pi)
        s.extend(a.s + (b.s - a.s) * w)
        piece.extend([p] * n)
        nodes.append(len(s) - 1)
        if b.turn:  # the same place again, as the first node of the next piece
            p += 1
            s.append(b.s)
            piece.append(p)
    s, piece, nodes = _split_ends(np.array(s), np.array(piece), nodes, ends)
    i = np.arange(len(s) - 1)
    intervals = i[piece[i] == piece[i + 1]]
    return _Grid(s, piece, tuple(nodes), intervals)


#: levels of geometric refinement at the rest ends for the time objective: the plan's
#: rest law (s ~ t^p) spends a time that scales as h^(1/p) on the end interval h, against
#: h^(1/2) for the bound program's widest class, so the end interval is what the plan
#: loses to the bound. On Configuration III at 30 N the plan program's duration is 4.9 %
#: above the bound unsplit, 0.6 % with 3 levels (h / 64), 0.1 % with 6 (h / 4096); at 6 the
#: end intervals are below Clarabel's accuracy (the smoothing stage's law then has b < 0
#: between nodes and no finite time), so 3
END_LEVELS = 3


def _split_ends(s, piece, nodes, ends: int):
    """``s`` with the first and last intervals split at 4^-k of their length, k = 1..ends
    (nodes: the station nodes, shifted)."""
    if ends <= 0:
        return s, piece, tuple(nodes)
    k = 4.0 ** -np.arange(ends, 0, -1)
    head = s[0] + (s[1] - s[0]) * k
    tail = s[-1] - (s[-1] - s[-2]) * k[::-1]
    s = np.concatenate([s[:1], head, s[1:-1], tail, s[-1:]])
    piece = np.concatenate(
        [piece[:1], np.full(ends, piece[0]), piece[1:-1], np.full(ends, piece[-1]), piece[-1:]]
    )
    nodes = [0] + [n + ends for n in nodes[1:-1]] + [len(s) - 1]
    return s, piece, tuple(nodes)


# --------------------------------------------------------------------------- coefficients
def _slope(model, path: TimeLawPath, s, x, d, h: float = 1e-20) -> tuple[np.ndarray, np.ndarray]:
    """d K / ds and d delta / ds at samples s, by complex steps along the path (exact to
    rounding): x + i h x' on a straight run, the curve's own x, x', x'' at s + i h."""
    if path.curve is None:
        co = coefficients(model, x + 1j * h * d, d.astype(complex))
    else:
        sc = np.asarray(s, float) + 1j * h
        co = coefficients(
            model, path.curve.derivative(sc, 0), path.derivatives(sc, 1), path.derivatives(sc, 2)
        )
    return np.imag(co.K) / h, np.imag(co.delta) / h


# --------------------------------------------------------------------------- the program
class _Conic:
    """A conic program for Clarabel: min 1/2 x'Px + q'x s.t. A x + s = b, s in K, built
    row by row (rows given as {variable: coefficient} dicts)."""

    def __init__(self, nvar: int):
        self.nvar = nvar
        self.eq: list = []
        self.le: list = []
        self.soc: list = []  # each a list of 3 rows (s_0 >= ||(s_1, s_2)||)
        self.q = np.zeros(nvar)
        self.squares: list = []  # (row, c, weight): + weight (row . x + c)^2 in the objective

    def copy(self) -> _Conic:
        """Another program with the same rows (the rows themselves shared: never changed
        once added)."""
        out = _Conic(self.nvar)
        out.eq, out.le, out.soc = list(self.eq), list(self.le), list(self.soc)
        out.q, out.squares = self.q.copy(), list(self.squares)
        return out

    def equal(self, row: dict, rhs: float = 0.0) -> None:
        """sum row = rhs."""
        self.eq.append((row, rhs))

    def less(self, row: dict, rhs: float = 0.0) -> None:
        """sum row <= rhs."""
        self.le.append((row, rhs))

    def cone(self, rows) -> None:
        """(r_0, c_0), (r_1, c_1), ...: r_0 + c_0 >= ||(r_1 + c_1, r_2 + c_2, ...)||."""
        self.soc.append([({k: -v for k, v in r.items()}, c) for r, c in rows])

    def hyperbolic(self, x: dict, y: dict, w2: float) -> None:
        """x y >= w2 with x, y >= 0 (both affine rows, no constants)."""
        s = _add(x, y)
        dlt = _add(x, {k: -v for k, v in y.items()})
        self.cone([(s, 0.0), (dlt, 0.0), ({}, 2.0 * math.sqrt(w2))])

    def root(self, u: int, b: dict) -> None:
        """u^2 <= b (b an affine row): ||(2u, b - 1)|| <= b + 1."""
        self.cone([(b, 1.0), ({u: 2.0}, 0.0), (b, -1.0)])

    def solve(self, verbose: bool = False):
        import clarabel

        rows, rhs, cones = [], [], []
        if self.eq:
            rows += [r for r, _ in self.eq]
            rhs += [c for _, c in self.eq]
            cones.append(clarabel.ZeroConeT(len(self.eq)))
        if self.le:
            rows += [r for r, _ in self.le]
            rhs += [c for _, c in self.le]
            cones.append(clarabel.NonnegativeConeT(len(self.le)))
        for trio in self.soc:
            rows += [r for r, _ in trio]
            rhs += [c for _, c in trio]
        cones += [clarabel.SecondOrderConeT(len(trio)) for trio in self.soc]
        A = _sparse(rows, self.nvar)
        P = sp.csc_matrix((self.nvar, self.nvar))
        q = self.q.copy()
        if self.squares:
            R = _sparse([r for r, _, _ in self.squares], self.nvar)
            w = np.array([2.0 * wt for _, _, wt in self.squares])
            c = np.array([c for _, c, _ in self.squares])
            P = sp.triu(R.T @ sp.diags(w) @ R, format="csc")
            q += R.T @ (w * c)
        sol = None
        for reg in RETRY_REGULARISATION:
            st = clarabel.DefaultSettings()
            st.verbose = verbose
            st.max_iter = 200
            st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = SOLVER_TOL
            st.max_threads = 1  # the same arithmetic on every machine
            st.direct_solve_method = "qdldl"
            st.static_regularization_constant = reg
            sol = clarabel.DefaultSolver(P, q, A, np.array(rhs, float), cones, st).solve()
            if str(sol.status) in ("Solved", "AlmostSolved") or "Infeasible" in str(sol.status):
                break
        return sol


#: Clarabel's gap and feasibility tolerances (its default: 1e-8). The certificate is
#: reported to 4 digits and the grid converges to GRID_REL = 1e-3; at 1e-7 the bounds
#: move by at most 7e-7 relative and Configuration III's core took a third less time
#: (benchmarks/README.md)
SOLVER_TOL = 1e-7

#: Clarabel's static regularisation, then the one tried again where it stops on a
#: numerical error or without progress (the plan programs with the rest law and the jerk
#: continuity at t_s sometimes stall at the default 1e-8; 1e-7 solves them to the same
#: optimum, on Configuration II 30/30 to 1e-6 of it)
RETRY_REGULARISATION = (1e-8, 1e-7)


def _add(x: dict, y: dict) -> dict:
    out = dict(x)
    for k, v in y.items():
        out[k] = out.get(k, 0.0) + v
    return out


def _scale(row: dict, f: float) -> dict:
    return {k: f * v for k, v in row.items()}


def _sparse(rows, nvar: int) -> sp.csc_matrix:
    """The rows (dicts {variable: coefficient}) as a sparse matrix (len(rows), nvar)."""
    lens = np.fromiter((len(r) for r in rows), int, len(rows))
    cols = np.fromiter(itertools.chain.from_iterable(rows), int, int(lens.sum()))
    vals = np.fromiter(
        itertools.chain.from_iterable(r.values() for r in rows), float, int(lens.sum())
    )
    return sp.csc_matrix(
        (vals, (np.repeat(np.arange(len(rows)), lens), cols)), shape=(len(rows), nvar)
    )


@dataclass(frozen=True)
class _Scales:
    """Scaled variables: a = a_ref A, b = b_ref B, sqrt b = u_ref U, time = T Theta,
    tau = F0 Phi (L the path length, T the duration)."""

    L: float
    T: float
    F0: float

    @property
    def a_ref(self) -> float:
        return self.L / self.T**2

    @property
    def b_ref(self) -> float:
        return (self.L / self.T) ** 2


@dataclass(frozen=True)
class _Layout:
    """Variable indices of a program on a grid of N nodes and M intervals (with
    ``effort``, an epigraph variable of the effort on each half interval)."""

    N: int
    M: int
    effort: bool = False

    def A(self, i):
        return int(i)

    def B(self, i):
        return self.N + int(i)

    def U(self, i):
        return 2 * self.N + int(i)

    def Um(self, j):
        return 3 * self.N + int(j)

    def T1(self, j):
        return 3 * self.N + self.M + int(j)

    def T2(self, j):
        return 3 * self.N + 2 * self.M + int(j)

    @property
    def Phi(self) -> int:
        return 3 * self.N + 3 * self.M

    def E1(self, j):
        return 3 * self.N + 3 * self.M + 1 + int(j)

    def E2(self, j):
        return 3 * self.N + 4 * self.M + 1 + int(j)

    @property
    def size(self) -> int:
        return 3 * self.N + (5 if self.effort else 3) * self.M + 1


@dataclass(frozen=True)
class _Spec:
    """What a program asks: kind 'bound' or 'plan' (see the module), objective 'peak',
    'effort' or 'time', rest power p on the end intervals of a plan, per-leg limits
    (tau N, qd m/s, qdd m/s^2, or None), and the second stage's cap on Phi (or None)."""

    kind: str = "bound"
    objective: str = "peak"
    rest_power: int = 4
    tau: tuple | None = None
    qd: tuple | None = None
    qdd: tuple | None = None
    cap: float | None = None  #: N
    speed_ref: float = 1.0  #: the second stage's speed reference (scaled)
    budget: tuple = ()  #: per timed stretch, a factor on its time (1: as given)
    T_ref: float | None = None  #: the time scale, s (None: the knots' duration, or
    #: for the time objective :func:`_time_estimate`)
    pull_weight: float = 0.0  #: the weight of the pull towards each stretch's
    #: mean speed on the stretches ``pull`` (:func:`_exact`)
    pull: tuple = ()  #: (station, next timed station) pairs pulled


def _interval_laws(grid: _Grid, path: TimeLawPath, spec: _Spec) -> list:
    """Per interval: 0 (linear s-ddot), +p (rest at its start, s ~ t^p) or -p (at its
    end), the plan program's rest law on the intervals next to the end stations."""
    laws = [0] * len(grid.intervals)
    if spec.kind != "plan" or spec.rest_power <= 2:
        return laws
    first, last = grid.station_nodes[0], grid.station_nodes[-1]
    for j, i in enumerate(grid.intervals):
        if i == first:
            laws[j] = spec.rest_power
        elif i + 1 == last:
            laws[j] = -spec.rest_power
    return laws


def _force_rows(prob: _Conic, K, delta, a: dict, b: dict, bound) -> None:
    """|K_i . (a, b, 1)| <= bound_i |delta| per leg i, each row scaled to unit norm; K (n, 3)
    scaled (a, b rows of the program's variables, tau in F0); ``bound`` the index of Phi
    or per-leg limits (n,) in F0."""
    for leg, r in enumerate(K):
        _limit_rows(
            prob, _add(_scale(a, r[0]), _scale(b, r[1])), r[2], abs(delta), _leg(bound, leg)
        )


def _leg(bound, leg: int):
    return bound if isinstance(bound, int) else float(bound[leg])


def _scaled(K: np.ndarray, sc: _Scales) -> np.ndarray:
    return K * np.array([sc.a_ref, sc.b_ref, 1.0]) / sc.F0


def _side_slopes(prob, grid, lay, sc, i, spec) -> list[dict]:
    """dA/ds~ at node i as rows, from the right and from the left: both in the bound
    program (the jerk may jump there); in a plan the right one only, the two made equal
    (a continuous jerk, so that the force is continuous through the node)."""
    hl = (grid.s[i] - grid.s[i - 1]) / sc.L
    hr = (grid.s[i + 1] - grid.s[i]) / sc.L
    right = {lay.A(i + 1): 1.0 / hr, lay.A(i): -1.0 / hr}
    left = {lay.A(i): 1.0 / hl, lay.A(i - 1): -1.0 / hl}
    if spec.kind == "plan":
        prob.equal(_add(right, _scale(left, -1.0)))
        return [right]
    return [right, left]


def _singular_rows(prob, grid, lay, sc, i, K, dK, ddelta, spec, bounds) -> list:
    """At a physical singular node i: the consistency condition (one equality), and the
    force limit beta sigma'/delta' on both sides bounded (continuous jerk in a plan)."""
    Ks, dKs = _scaled(K, sc), _scaled(dK, sc)
    U, _, _ = np.linalg.svd(Ks)
    ell = U[:, 0]
    r = ell @ Ks
    nu = float(np.linalg.norm(r[:2]))
    prob.equal({lay.A(i): r[0] / nu, lay.B(i): r[1] / nu}, -r[2] / nu)
    prob.less({lay.B(i): -1.0}, -(CROSS_SPEED**2))
    for slope in _side_slopes(prob, grid, lay, sc, i, spec):
        # the limit's numerator times L: L dK . (A, B, 1) + K_a dA/ds~ + 2 K_b A, against
        # Phi L |delta'| (s~ = s / L)
        limit = []
        for l in range(len(Ks)):
            expr = _add(
                {lay.A(i): sc.L * dKs[l, 0] + 2.0 * Ks[l, 1], lay.B(i): sc.L * dKs[l, 1]},
                _scale(slope, Ks[l, 0]),
            )
            for bound in bounds:
                _limit_rows(prob, expr, sc.L * dKs[l, 2], sc.L * abs(ddelta), _leg(bound, l))
            g = 1.0 / (sc.L * ddelta)
            limit.append((_scale(expr, g), sc.L * dKs[l, 2] * g))
    # tau / F0 at the node as affine rows, from the last side: in a plan (the only program
    # whose second stage uses them) the one slope, both sides being equal there
    return limit


def _singular_rows_k(prob, grid, lay, sc, i, ser: PathSeries, spec, bounds) -> list:
    """At a physical singular node i where delta has a zero of order k >= 2: the
    conditions N_j = 0, j < k (:func:`rrps.planning.jetrows.condition_rows`, reduced to
    their independent rows) and the force there, N_k / delta_k, bounded on each side. The
    rows hold (b, a, a') at the node; the convex planner takes a zero of order k only
    where the law's higher derivatives do not enter them (:func:`high_jet_free`)."""
    k = len(ser.delta) - 1
    sides = _side_slopes(prob, grid, lay, sc, i, spec)
    # z = (b, a, a') in real units from the scaled variables: b_ref B, a_ref A, a_ref/L dA/ds~
    col = np.array([sc.b_ref, sc.a_ref, sc.a_ref / sc.L])
    M, c = condition_rows(ser, k)
    G, g = force_rows(ser, k)
    Ms = M[:, :3] * col
    U, S, _ = np.linalg.svd(Ms, full_matrices=False)  # the same rows on either side
    for slope in sides:
        z = [{lay.B(i): 1.0}, {lay.A(i): 1.0}, slope]
        for r in range(int(np.count_nonzero(S > RANK_REL_ROWS * S[0]))):
            w = U[:, r] @ Ms
            row: dict = {}
            for zc, coef in zip(z, w):
                row = _add(row, _scale(zc, coef / S[r]))
            prob.equal(row, -(U[:, r] @ c) / S[r])
        limit = []
        for leg in range(len(G)):
            expr: dict = {}
            for zc, coef in zip(z, G[leg, :3] * col / sc.F0):
                expr = _add(expr, _scale(zc, coef))
            for bound in bounds:
                _limit_rows(prob, expr, g[leg] / sc.F0, 1.0, _leg(bound, leg))
            limit.append((expr, g[leg] / sc.F0))
    prob.less({lay.B(i): -1.0}, -(CROSS_SPEED**2))
    return limit


#: the conditions' rows at a zero of order k >= 2 kept as equalities: singular values
#: above this fraction of the largest (the rest vanish identically, to rounding)
RANK_REL_ROWS = 1e-8


def high_jet_free(ser: PathSeries, k: int, L: float, T: float) -> bool:
    """Whether the conditions and the force at a zero of order k depend on the law's jet
    only through (b, a, a') at the point (not on a'' or higher), to ``RANK_REL_ROWS`` of
    the rows' scale: then the convex core's rows (:func:`_singular_rows_k`) and its C^3
    spline hold them exactly.

    Parameters
    ----------
    ser : PathSeries
        To order k at least.
    k : int
    L, T : float
        The path's length (rad or m) and duration (s): the jet's scales.

    Returns
    -------
    bool
    """
    col = np.r_[L * L / T**2, [1.0 / (T * T * L ** (l - 1)) for l in range(k + 1)]]
    M, _ = condition_rows(ser, k)
    G, _ = force_rows(ser, k)
    for X in (M, G):
        Xs = X * col[: X.shape[1]]
        big = float(np.max(np.abs(Xs))) if Xs.size else 0.0
        if Xs.shape[1] > 3 and float(np.max(np.abs(Xs[:, 3:]))) > RANK_REL_ROWS * big:
            return False
    return True


def _limit_rows(prob: _Conic, expr: dict, const: float, g: float, bound) -> None:
    """|expr + const| <= bound g, scaled to unit norm (bound: Phi's index or a float)."""
    nu = float(np.sqrt(sum(v * v for v in expr.values()) + const**2))
    if not nu > 0:
        return
    e, c, g = _scale(expr, 1 / nu), const / nu, g / nu
    if isinstance(bound, float):
        prob.less(e, bound * g - c)
        prob.less(_scale(e, -1.0), bound * g + c)
    else:
        prob.less(_add(e, {bound: -g}), -c)
        prob.less(_add(_scale(e, -1.0), {bound: -g}), c)


def _structure(prob: _Conic, grid: _Grid, lay: _Layout, laws, sc: _Scales, resting: set) -> None:
    """b' = 2a on every interval, b >= 0 between samples, sqrt b and the durations. At the
    nodes at rest (``resting``) u = 0 is an equality: the cone u^2 <= b = 0 would hold only
    on its boundary, where interior-point steps stall."""
    for i in range(lay.N):
        if i in resting:
            prob.equal({lay.U(i): 1.0})
        else:
            prob.root(lay.U(i), {lay.B(i): 1.0})
    for j, (i, p) in enumerate(zip(grid.intervals, laws)):
        h = (grid.s[i + 1] - grid.s[i]) / sc.L
        if p == 0:
            prob.equal({lay.B(i + 1): 1.0, lay.B(i): -1.0, lay.A(i): -h, lay.A(i + 1): -h})
            prob.less({lay.B(i): -1.0, lay.A(i): -h})
            prob.root(lay.Um(j), {lay.B(i): 1.0, lay.A(i): 0.75 * h, lay.A(i + 1): 0.25 * h})
            prob.hyperbolic({lay.T1(j): 1.0}, {lay.U(i): 1.0, lay.Um(j): 1.0}, h)
            prob.hyperbolic({lay.T2(j): 1.0}, {lay.Um(j): 1.0, lay.U(i + 1): 1.0}, h)
            continue
        pa, k, rest = abs(p), (i + 1 if p > 0 else i), (i if p > 0 else i + 1)
        sign = 1.0 if p > 0 else -1.0  # s-ddot > 0 leaving rest, < 0 arriving
        prob.equal({lay.B(k): 1.0, lay.A(k): -sign * pa * h / (pa - 1)})
        prob.equal({lay.A(rest): 1.0})
        prob.equal({lay.Um(j): 1.0})
        prob.equal({lay.T2(j): 1.0})
        prob.hyperbolic({lay.T1(j): 1.0}, {lay.U(k): 1.0}, pa * h)


def _resting(path: TimeLawPath, grid: _Grid) -> set:
    """The nodes at rest: the ends and both nodes of every turn."""
    nodes = grid.station_nodes
    out = {nodes[0], nodes[-1]}
    for k, st in enumerate(path.stations):
        if st.turn:
            out |= {nodes[k], nodes[k] + 1}
    return out


def _build(
    path: TimeLawPath,
    grid: _Grid,
    laws: list,
    co: Coeffs,
    slopes: dict,
    spec: _Spec,
    sc: _Scales,
    cache: dict | None = None,
) -> tuple[_Conic, _Layout]:
    """The conic program on a grid (see the module); ``laws`` per interval
    (:func:`_interval_laws`). Its body (:func:`_body`: every row but the stations' and
    the objective's) is taken from ``cache`` where a program of the same kind, limits
    and scales on this grid built it already (the second stage solves several)."""
    key = (
        spec.kind,
        spec.objective,
        spec.rest_power,
        spec.tau,
        spec.qd,
        spec.qdd,
        sc.T,
        sc.F0,
        tuple(laws),
    )
    hit = cache.get(key) if cache is not None else None
    if hit is None:
        hit = _body(path, grid, laws, co, slopes, spec, sc)
        if cache is not None:
            cache[key] = hit
    body, lay, taus = hit
    prob = body.copy()
    _stations(prob, path, grid, lay, spec, sc)
    _objective(
        prob,
        grid,
        lay,
        spec,
        sc,
        taus,
        _pulled_intervals(path, grid, spec.pull),
        _weightless_ends(grid, laws, taus, spec, sc),
    )
    return prob, lay


def _body(
    path: TimeLawPath, grid: _Grid, laws: list, co: Coeffs, slopes: dict, spec: _Spec, sc: _Scales
) -> tuple[_Conic, _Layout, dict]:
    """The program's structure, force and motion limits and singular rows, and the force
    at each node as affine rows (for the second stage's smoothing)."""
    N, M = len(grid.s), len(grid.intervals)
    effort = spec.objective == "effort"
    lay = _Layout(N, M, effort)
    prob = _Conic(lay.size)
    _structure(prob, grid, lay, laws, sc, _resting(path, grid))
    singular = {grid.station_nodes[k] for k, st in enumerate(path.stations) if st.singular}
    # the peak's epigraph Phi (0 for the effort, which bounds no peak)
    bounds = ([] if effort else [lay.Phi]) + (
        [np.asarray(spec.tau, float) / sc.F0] if spec.tau is not None else []
    )
    Ks = _scaled(co.K, sc)
    taus = {}
    for i in range(N):
        if i in singular:
            continue
        a, b = {lay.A(i): 1.0}, {lay.B(i): 1.0}
        for bound in bounds:
            _force_rows(prob, Ks[i], co.delta[i], a, b, bound)
        _motion_limits(prob, spec, co.dq[i], co.ddq[i], a, b, sc)
        if abs(co.delta[i]) > 0:
            taus[i] = [
                ({lay.A(i): r[0] / co.delta[i], lay.B(i): r[1] / co.delta[i]}, r[2] / co.delta[i])
                for r in Ks[i]
            ]
    for i in sorted(singular):
        if isinstance(slopes[i], PathSeries):
            taus[i] = _singular_rows_k(prob, grid, lay, sc, i, slopes[i], spec, bounds)
            continue
        dK, dd = slopes[i]
        taus[i] = _singular_rows(prob, grid, lay, sc, i, co.K[i], dK, dd, spec, bounds)
    if effort:
        prob.equal({lay.Phi: 1.0})
        _effort_cones(prob, grid, lay, laws, sc, taus)
    return prob, lay, taus


def _effort_cones(prob, grid, lay, laws, sc, taus) -> None:
    """The effort, the integral of |tau|^2 dt, per half interval: |tau|^2 times the half's
    time h / (u_l + u_m), through its rate per unit of s~, E (u_l + u_m) >= |tau|^2 (a
    rotated cone; tau at the half's grid node, in F0; the objective sums h E, in F0^2 T),
    which the minimum makes tight (u <= sqrt b then sqrt b). On a rest law's interval the
    mean of its two nodes' forces over its whole time p h / u_k, E u_k >= |tau|^2 weighted
    p h. E is per unit of s~ so that both sides of each cone are O(1)."""
    for j, (i, p) in enumerate(zip(grid.intervals, laws)):
        h = (grid.s[i + 1] - grid.s[i]) / sc.L
        if p == 0:
            halves = [
                (lay.E1(j), {lay.U(i): 1.0, lay.Um(j): 1.0}, taus[i], h),
                (lay.E2(j), {lay.Um(j): 1.0, lay.U(i + 1): 1.0}, taus[i + 1], h),
            ]
        else:
            k = i + 1 if p > 0 else i
            mean = [
                (_scale(_add(r0, r1), 0.5), 0.5 * (c0 + c1))
                for (r0, c0), (r1, c1) in zip(taus[i], taus[i + 1])
            ]
            halves = [(lay.E1(j), {lay.U(k): 1.0}, mean, abs(p) * h)]
            prob.equal({lay.E2(j): 1.0})
        for e, y, tau, w in halves:
            prob.q[e] = w
            # x y >= |z|^2 (x, y >= 0): ||(2 z, x - y)|| <= x + y
            prob.cone(
                [(_add({e: 1.0}, y), 0.0)]
                + [(_scale(r, 2.0), 2.0 * c) for r, c in tau]
                + [(_add({e: 1.0}, _scale(y, -1.0)), 0.0)]
            )


def _motion_limits(prob, spec: _Spec, dq, ddq, a: dict, b: dict, sc: _Scales) -> None:
    """|q'| s-dot <= qd (as q'^2 b <= qd^2) and |q' a + q'' b| <= qdd, per leg."""
    for leg in range(len(dq)):
        if spec.qd is not None and dq[leg] ** 2 > 0:
            prob.less(b, spec.qd[leg] ** 2 / (dq[leg] ** 2 * sc.b_ref))
        if spec.qdd is not None:
            expr = _add(_scale(a, dq[leg] * sc.a_ref), _scale(b, ddq[leg] * sc.b_ref))
            prob.less(expr, spec.qdd[leg])
            prob.less(_scale(expr, -1.0), spec.qdd[leg])


def _stations(prob, path, grid, lay, spec, sc) -> None:
    """Rest at the ends, turns (rest, s-ddot reversing), fixed rates, the time budgets."""
    nodes = grid.station_nodes
    for k, st in enumerate(path.stations):
        i = nodes[k]
        if k in (0, len(nodes) - 1) or st.turn:
            prob.equal({lay.B(i): 1.0})
        if st.turn:
            prob.equal({lay.B(i + 1): 1.0})
            prob.equal({lay.A(i + 1): 1.0, lay.A(i): 1.0})
        if st.rate is not None:
            prob.equal({lay.B(i): 1.0}, st.rate**2 / sc.b_ref)
        if st.accel is not None:
            prob.equal({lay.A(i): 1.0}, st.accel / sc.a_ref)
        if st.jerk is not None:  # a' = jerk / rate on both sides (scaled: dA/ds~)
            slope = st.jerk / st.rate * sc.L / sc.a_ref
            for lo in (i - 1, i):
                h = (grid.s[lo + 1] - grid.s[lo]) / sc.L
                prob.equal({lay.A(lo + 1): 1.0 / h, lay.A(lo): -1.0 / h}, slope)
    timed = [k for k, st in enumerate(path.stations) if st.t is not None]
    if spec.objective == "time":
        return
    for n, (ka, kb) in enumerate(zip(timed[:-1], timed[1:])):
        lo, hi = nodes[ka], nodes[kb]
        row = {}
        for j, i in enumerate(grid.intervals):
            if lo <= i < hi:
                row[lay.T1(j)] = 1.0
                row[lay.T2(j)] = 1.0
        # the plan's margin (never the bound's, which must stay a relaxation)
        f = spec.budget[n] if spec.budget else (BUDGET_MARGIN if spec.kind == "plan" else 1.0)
        prob.less(row, f * (path.stations[kb].t - path.stations[ka].t) / sc.T)


def _pulled_intervals(path: TimeLawPath, grid: _Grid, pairs) -> dict:
    """{interval (its first node): b of the stretch's mean speed, (rad/s)^2 or (m/s)^2}
    on the stretches ``pairs`` ((station, next timed station))."""
    nodes, st = grid.station_nodes, path.stations
    return {
        i: ((st[kb].s - st[ka].s) / (st[kb].t - st[ka].t)) ** 2
        for ka, kb in pairs
        for i in range(nodes[ka], nodes[kb])
    }


def _weightless_ends(grid: _Grid, laws: list, taus: dict, spec: _Spec, sc: _Scales) -> set:
    """The rest intervals the second stage's smoothing leaves out: those of a peak plan
    whose rest node's static force is below WEIGHTLESS of the cap. There the force must
    rise from about 0 to near the peak across the end interval (the five-bar: no gravity),
    a difference the smoothing weighs by 1 / h on the grid's shortest interval; Clarabel
    stalled on it at 200 iterations (ripple 1.95: the force swung to make up). Elsewhere
    the term stays: it keeps the force between a rest interval's nodes, which the force
    rows do not see, under the cap (left out everywhere, Configuration I's plan rose 0.7 %
    within its slack and the shortest crossing at 30 N took 1.2 % longer)."""
    if spec.objective != "peak" or spec.cap is None:
        return set()
    cap = spec.cap / sc.F0
    out = set()
    for i, law in zip(grid.intervals, laws):
        rest = i if law > 0 else i + 1
        if law and rest in taus and max(abs(c) for _, c in taus[rest]) < WEIGHTLESS * cap:
            out.add(int(i))
    return out


#: a rest node's static force, as a fraction of the second stage's cap, below which its
#: rest interval is left out of the smoothing (:func:`_weightless_ends`)
WEIGHTLESS = 0.02


def _objective(prob, grid, lay, spec, sc, taus: dict, pulled: dict, rough=()) -> None:
    """Peak (with a tie-break on the duration), or the duration; the second stage's cap,
    its smoothing term (the integral of |d tau/ds~|^2 / F0^2, ``taus`` the force at each
    node as affine rows, on every interval but those in ``rough``:
    :func:`_weightless_ends`), its speed term (the integral of B ds~) and, with
    ``spec.pull_weight`` > 0, the pull of b towards the mean speed's on the stretches
    in ``pulled`` (:func:`_pulled_intervals`; the integral of (B - B_mean)^2 ds~)."""
    times = [lay.T1(j) for j in range(lay.M)] + [lay.T2(j) for j in range(lay.M)]
    if spec.objective == "effort":  # the effort's weights are the body's (_effort_cones)
        prob.q[times] = TIE_BREAK
        return
    first, tie = (times, lay.Phi) if spec.objective == "time" else (lay.Phi, times)
    prob.q[tie] = TIE_BREAK
    if spec.cap is None:
        prob.q[first] = 1.0
        return
    if spec.objective == "time":  # the cap is on the duration, s
        prob.less({t: 1.0 for t in times}, spec.cap / sc.T)
    else:  # on the peak, N; and a speed term
        prob.less({lay.Phi: 1.0}, spec.cap / sc.F0)
    wb = 0.0 if spec.objective == "time" else 1.0 / spec.speed_ref
    for i in grid.intervals:
        h = (grid.s[i + 1] - grid.s[i]) / sc.L
        prob.q[lay.B(i)] += wb * h
        if spec.pull_weight > 0 and i in pulled:
            prob.squares.append(({lay.B(i): 1.0}, -pulled[i] / sc.b_ref, spec.pull_weight * h))
        if i in taus and i + 1 in taus and i not in rough:
            for (r0, c0), (r1, c1) in zip(taus[i], taus[i + 1]):
                prob.squares.append((_add(r1, _scale(r0, -1.0)), c1 - c0, SMOOTH / h))


# --------------------------------------------------------------------------- solving
def _directions(path: TimeLawPath, grid: _Grid) -> np.ndarray:
    """dx/ds at every node (N, n): e, reversed on every other piece (or the curve's)."""
    if path.curve is not None:
        return np.real(path.derivatives(grid.s, 1))
    sign = np.where(grid.piece % 2 == 0, 1.0, -1.0)
    return sign[:, None] * path.e[None, :]


def _force_scale(co: Coeffs, L: float, T: float, F0: float) -> float:
    """The program's force unit, N: the static force, or where that is far smaller (no
    gravity along the motion) the median force of the constant-acceleration reference
    (a = L/T^2, b = (L/T)^2) over the grid."""
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.abs(co.K @ np.array([L / T**2, (L / T) ** 2, 1.0])) / np.abs(co.delta)[:, None]
    f = f[np.all(np.isfinite(f), axis=1)]
    ref = float(np.median(np.max(f, axis=1))) if len(f) else 0.0
    return max(F0, 0.1 * ref, 1e-12)


def _time_estimate(co: Coeffs, L: float, tau, F0: float) -> float:
    """The time scale of the time objective, s: the duration at which the median node's
    inertial force at a = L/T^2, b = (L/T)^2 uses the room the force limit leaves above
    the static force (the program is badly scaled with the knots' duration when the
    shortest one is far shorter; a factor of a few off is harmless)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.abs(co.K[:, :, :2] @ np.array([L, L * L])) / np.abs(co.delta)[:, None]
    f = f[np.all(np.isfinite(f), axis=1)]
    if tau is None or not len(f):
        return 1.0
    room = max(min(tau) - F0, 0.1 * min(tau))
    return float(np.sqrt(np.median(np.max(f, axis=1)) / room))


@dataclass(frozen=True)
class _Sampled:
    """A path sampled on a grid: the grid, the force coefficients at its nodes and their
    slopes at the physical singular nodes (what every program on that grid shares)."""

    grid: _Grid
    co: Coeffs
    slopes: dict
    bodies: dict = field(default_factory=dict, compare=False, repr=False)  #: _build's cache


def _ends(spec: _Spec) -> int:
    """The end refinement a program's grid gets (:data:`END_LEVELS`; the time objective
    only: for the peak the end intervals, at the static force, cost nothing that counts)."""
    return END_LEVELS if spec.objective == "time" else 0


def _sample(model, path: TimeLawPath, count: int, ends: int = 0) -> _Sampled:
    """The grid of about ``count`` nodes (``ends``: :func:`_grid`) and the coefficients on
    it (3 kernel evaluations per node, and complex steps at the singular nodes)."""
    grid = _grid(path, count, ends=ends)
    d = _directions(path, grid)
    x = path.position(grid.s)
    co = coefficients(
        model, x, d, None if path.curve is None else np.real(path.derivatives(grid.s, 2))
    )
    sing = [
        grid.station_nodes[k] for k, st in enumerate(path.stations) if st.singular and st.order == 1
    ]
    slopes: dict[int, Any] = {}
    if sing:
        dK, dd = _slope(model, path, grid.s[sing], x[sing], d[sing])
        slopes = {i: (dK[n], dd[n]) for n, i in enumerate(sing)}
    for k, st in enumerate(path.stations):  # higher orders: the Taylor series
        if st.singular and st.order > 1:
            i = grid.station_nodes[k]
            slopes[i] = path_series(model, x[i], d[i], st.order)
    return _Sampled(grid, co, slopes)


def solve_law(
    model, path: TimeLawPath, count: int, spec: _Spec, F0: float, sampled: _Sampled | None = None
) -> TimeLaw:
    """One convex solve on a grid of about ``count`` nodes.

    Parameters
    ----------
    model : MechanismModel
    path : TimeLawPath
    count : int
        Grid nodes (about).
    spec : _Spec
        The program (bound or plan, objective, limits, second-stage cap).
    F0 : float
        Force scale, N (the static force; raised to a tenth of the reference motion's
        median force where that is larger, :func:`_force_scale`).
    sampled : _Sampled, optional
        :func:`_sample` of this path and count, where the caller has it already.

    Returns
    -------
    TimeLaw
        a, b per unit of s (rad or m), F and the dual bound in N.
    """
    smp = sampled or _sample(model, path, count, _ends(spec))
    grid, co, slopes = smp.grid, smp.co, smp.slopes
    laws = _interval_laws(grid, path, spec)
    T = spec.T_ref or (
        _time_estimate(co, path.length, spec.tau, F0)
        if spec.objective == "time"
        else _duration(path)
    )
    sc = _Scales(path.length, T, _force_scale(co, path.length, T, F0))
    prob, lay = _build(path, grid, laws, co, slopes, spec, sc, smp.bodies)
    sol = prob.solve()
    status = str(sol.status)
    nodes = tuple(grid.station_nodes)
    if "Infeasible" in status:
        return TimeLaw(LawStatus.INFEASIBLE, grid.s, nodes=nodes, message=status)
    if status not in ("Solved", "AlmostSolved"):
        return TimeLaw(LawStatus.FAILED, grid.s, nodes=nodes, message=status)
    xv = np.array(sol.x)
    N = lay.N
    a, b = xv[:N] * sc.a_ref, np.maximum(xv[N : 2 * N], 0.0) * sc.b_ref
    times = xv[3 * N + lay.M : 3 * N + 3 * lay.M]
    tie = TIE_BREAK * float(np.sum(times)) if spec.objective != "time" else 0.0
    # the tie-break on the scaled duration adds at most TIE_BREAK (every stretch timed)
    unit = {"peak": sc.F0, "effort": sc.F0**2 * T}.get(spec.objective)
    bound = (float(sol.obj_val_dual) - TIE_BREAK) * unit if unit and spec.cap is None else math.nan
    E = slice(lay.E1(0), lay.E2(lay.M - 1) + 1)
    effort = float(prob.q[E] @ xv[E]) * sc.F0**2 * T if lay.effort else math.nan
    return TimeLaw(
        LawStatus.OPTIMAL,
        grid.s,
        a,
        b,
        float(xv[lay.Phi]) * sc.F0,
        bound,
        nodes,
        spec.rest_power if spec.kind == "plan" else 0,
        float(np.sum(times)) * T,
        status + f" (tie {tie:.2e})",
        grid,
        tuple(laws),
        effort,
    )


# --------------------------------------------------------------------------- the motion
#: Gauss-Legendre nodes and weights on [0, 1] for the durations of the intervals
_GL = np.polynomial.legendre.leggauss(12)
_GL = (0.5 * (_GL[0] + 1.0), 0.5 * _GL[1])


def _interval_times(s, a, b, intervals, laws) -> np.ndarray:
    """The duration of each interval, s (M,): p h / sqrt(b) on a rest law; else the
    integral of ds / sqrt(b(s)), b quadratic, on each half with s = h/2 v^2 from its outer
    end (smooth where b vanishes there), by 12-point Gauss-Legendre."""
    i = np.asarray(intervals, int)
    p = np.asarray(laws, int)
    h = s[i + 1] - s[i]
    a0, a1, b0, b1 = a[i], a[i + 1], b[i], b[i + 1]
    v, w = _GL
    hv = 0.5 * h[:, None] * v[None, :] ** 2

    def bq(sig):
        return b0[:, None] + 2 * a0[:, None] * sig + ((a1 - a0) / h)[:, None] * sig**2

    f = w[None, :] * h[:, None] * v[None, :]
    out = np.sum(f / np.sqrt(np.maximum(bq(hv), 1e-300)), axis=1) + np.sum(
        f / np.sqrt(np.maximum(bq(h[:, None] - hv), 1e-300)), axis=1
    )
    rest = p != 0
    if np.any(rest):
        bk = np.where(p > 0, b1, b0)[rest]
        with np.errstate(divide="ignore"):
            out[rest] = np.where(
                bk > 0, np.abs(p[rest]) * h[rest] / np.sqrt(np.where(bk > 0, bk, 1.0)), np.inf
            )
    return out


@_paused_gc()
def bound_peak(
    model, path: TimeLawPath, count: int, F0: float, limits: dict | None = None
) -> float:
    """The least peak (N) of the bound program on about ``count`` nodes (inf where it has
    no solution): a quick comparison of paths.

    Parameters
    ----------
    model : MechanismModel
    path : TimeLawPath
    count : int
    F0 : float
        Force scale, N.
    limits : dict, optional
        'tau', 'qd', 'qdd' as in :func:`best_time_law`.

    Returns
    -------
    float
    """
    lim = limits or {}
    spec = _Spec(kind="bound", tau=lim.get("tau"), qd=lim.get("qd"), qdd=lim.get("qdd"))
    law = solve_law(model, path, count, spec, F0)
    return law.F if law.status is LawStatus.OPTIMAL else math.inf


def node_times(law: TimeLaw) -> np.ndarray:
    """t at every node of a solved law, by integrating dt = ds / s-dot
    (:func:`_interval_times`).

    Parameters
    ----------
    law : TimeLaw
        Solved (status OPTIMAL).

    Returns
    -------
    ndarray, shape (N,)
        s from the law's start; a turn's two nodes share one time.
    """
    g = law.solved_grid
    # a turn's second node follows its first without an interval: no time between them
    dt = np.zeros(max(len(law.s) - 1, 0))
    dt[np.asarray(g.intervals, int)] = _interval_times(law.s, law.a, law.b, g.intervals, law.laws)
    return np.concatenate([[0.0], np.cumsum(dt)])


def _jerk_slopes(law: TimeLaw) -> np.ndarray:
    """da/ds at each node: the mean of its intervals' slopes (a rest law's own slope on
    that side)."""
    g = law.solved_grid
    acc = np.zeros(len(law.s))
    cnt = np.zeros(len(law.s))
    for i, p in zip(g.intervals, law.laws):
        h = law.s[i + 1] - law.s[i]
        if p == 0:
            sl = (law.a[i + 1] - law.a[i]) / h
            for k in (i, i + 1):
                acc[k] += sl
                cnt[k] += 1
        else:
            k = i + 1 if p > 0 else i
            pa = abs(p)
            acc[k] += (1 if p > 0 else -1) * law.a[k] * (pa - 2) / (pa * h)
            cnt[k] += 1
    return acc / np.maximum(cnt, 1)


def law_motion_jets(path: TimeLawPath, law: TimeLaw) -> tuple[np.ndarray, np.ndarray]:
    """The jets (x, x-dot, x-ddot, jerk) of a solved law at its nodes, and their times.

    Parameters
    ----------
    path : TimeLawPath
    law : TimeLaw

    Returns
    -------
    t : ndarray, shape (N,)
        s from the start (a turn's two nodes share one instant).
    jets : ndarray, shape (N, 4, n)
        rad or m per s^j: x'(s) (sqrt b, a, a' sqrt b) times the direction.
    """
    g = law.solved_grid
    t = node_times(law)
    sign = np.where(g.piece % 2 == 0, 1.0, -1.0)
    u = np.sqrt(np.maximum(law.b, 0.0))
    da = _jerk_slopes(law)
    x = path.position(law.s)
    if path.curve is not None:  # x-dot = x' u, x-ddot = x' a + x'' b, and the jerk
        d1, d2, d3 = (np.real(path.derivatives(law.s, j)) for j in (1, 2, 3))
        col = [v[:, None] for v in (u, law.a, da * u)]
        jets = np.stack(
            [
                x,
                d1 * col[0],
                d1 * col[1] + d2 * col[0] ** 2,
                d1 * col[2] + 3 * d2 * col[0] * col[1] + d3 * col[0] ** 3,
            ],
            axis=1,
        )
        return t, jets
    rows = np.stack([np.zeros_like(u), u, law.a, da * u], axis=1) * sign[:, None]
    jets = rows[:, :, None] * path.e[None, None, :]
    jets[:, 0] = x
    return t, jets


def _speed_ref(law: TimeLaw, sc_L: float, sc_T: float) -> float:
    """The integral of B ds~ of a solved law in the program's scaled variables: the second
    stage's speed reference (its speed term is then O(1))."""
    i = law.solved_grid.intervals
    h = (law.s[i + 1] - law.s[i]) / sc_L
    B = law.b / (sc_L / sc_T) ** 2
    return max(float(np.sum(h * B[i])), 1e-12)


# --------------------------------------------------------------------------- the driver
def _refine(model, path: TimeLawPath, spec: _Spec, F0: float, first: tuple = ()):
    """Solve the bound program on grids of GRID_START, 2 GRID_START, ... nodes until the
    peak (the duration, for the time objective) moves by less than GRID_REL (or
    GRID_MAX): (last law, grid change, the value on each grid). ``first``: the laws of
    the first grids, solved already (:func:`_side_by_side`)."""
    n, last, change = GRID_START, None, math.inf
    seen: list[float] = []
    queue = list(first)
    while True:
        law = queue.pop(0) if queue else solve_law(model, path, n, spec, F0)
        if law.status is not LawStatus.OPTIMAL:
            return law, change, seen
        seen.append({"time": law.duration, "effort": law.effort}.get(spec.objective, law.F))
        if spec.objective == "time" and spec.T_ref is None:
            spec = replace(spec, T_ref=law.duration)  # the scale of every later solve
        if last is not None:
            change = abs(seen[-1] - seen[-2]) / max(seen[-1], 1e-300)
            if change < GRID_REL:
                return law, change, seen
        if 2 * n > GRID_MAX:
            return law, change, seen
        last, n = law, 2 * n


#: solves run side by side (Clarabel releases the GIL; each solve keeps its one thread, so
#: the results do not depend on this): the first two grids of the bound program and the
#: plan program on the second, which is the last in the common case (the time saved:
#: ``python benchmarks/bench_planner.py``)
SIDE_BY_SIDE = 2


def _at_once(*jobs) -> list:
    """Run the calls ``jobs`` ((function, *args) each) on SIDE_BY_SIDE threads: their
    results, in order."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(SIDE_BY_SIDE) as ex:
        futures = [ex.submit(*job) for job in jobs]
        return [f.result() for f in futures]


def _side_by_side(model, path: TimeLawPath, bound: _Spec, plan: _Spec, F0: float):
    """(the bound program's laws on GRID_START and 2 GRID_START nodes, the plan program's
    on 2 GRID_START with its sample), solved at once (the peak objective, whose later
    solves do not need the first's time scale)."""
    n = 2 * GRID_START
    smp = _sample(model, path, n, _ends(plan))
    laws = _at_once(
        (solve_law, model, path, GRID_START, bound, F0),
        (solve_law, model, path, n, bound, F0, smp),
        (solve_law, model, path, n, plan, F0, smp),
    )
    return tuple(laws[:2]), laws[2], smp


def _peak_solves(model, path: TimeLawPath, bound: _Spec, plan: _Spec, F0: float, stages: tuple):
    """The peak objective's bound refinement with the plan beside it: the first two grids
    (:func:`_side_by_side`), then, where they disagree, the bound's further grids and the
    plan's stages (:func:`_plans` with ``stages``: slack, base, rest_power, use_time) on
    the second grid, side by side. Returns (bound law, change, seen, (sample, plan
    program's law) on the second grid, the stages' law there or None)."""
    first, guess, smp = _side_by_side(model, path, bound, plan, F0)
    F = [law.F for law in first if law.status is LawStatus.OPTIMAL]
    if len(F) < 2 or abs(F[1] - F[0]) < GRID_REL * F[1]:
        return (*_refine(model, path, bound, F0, first), (smp, guess), None)
    (law, change, seen), early = _at_once(
        (_refine, model, path, bound, F0, first),
        (_plans, model, path, 2 * GRID_START, F0, (smp, guess)) + tuple(stages),
    )
    return law, change, seen, (smp, guess), early


#: where the bound program needs a grid finer than the second, the plan's stages on the
#: second grid stand when its plan program's peak is within this fraction of the bound
#: program's on the last grid (the plan's peak is measured on the fine samples all the
#: same)
PLAN_GRID_REL = 2e-3


def _diverges(seen: list) -> bool:
    """The least peak grows by half or more with every doubling of the grid (as 1/h: the
    limit problem has no bounded motion)."""
    return len(seen) >= 3 and all(b >= 1.5 * a for a, b in zip(seen[-3:], seen[-2:]))


@_paused_gc()
def best_time_law(
    model,
    path: TimeLawPath,
    F0: float,
    slack: float = 0.01,
    limits: dict | None = None,
    objective: str = "peak",
    rest_power: int = 4,
    use_time: bool = True,
    known: Certificate | None = None,
) -> tuple[Certificate, TimeLaw]:
    """The certificate and the time law a plan follows (see the module).

    Parameters
    ----------
    model : MechanismModel
    path : TimeLawPath
    F0 : float
        The static force at the end poses, N (the force scale; also reported).
    slack : float
        The second stage keeps the peak within this fraction of the plan program's
        optimum while it smooths the forces.
    limits : dict, optional
        'tau' (N), 'qd' (m/s), 'qdd' (m/s^2): per-leg tuples or None.
    objective : {'peak', 'effort', 'time'}
    rest_power : int
        s ~ t^p on the end intervals of the plan (p = m + 1 for a C^m family at rest).
    use_time : bool
        The second stage pulls every stretch towards taking its time (False: only those
        between two crossings, which must; :func:`_exact`).
    known : Certificate, optional
        An optimal certificate of this path (the limits as first given): the bound
        program is not solved again, the plan programs solve on its grid (the planner's
        re-solves with limits tightened between the grid's nodes).

    Returns
    -------
    Certificate
        The bound program's answer: the lower bound, or the proof that none exists.
    TimeLaw
        The plan's time law (status OPTIMAL), or the failed one.
    """
    started = time.perf_counter()
    lim = limits or {}
    base: dict[str, Any] = dict(
        objective=objective, tau=lim.get("tau"), qd=lim.get("qd"), qdd=lim.get("qdd")
    )
    F0 = float(F0)
    plan_spec = _Spec(kind="plan", rest_power=rest_power, **base)
    if known is not None and known.status is LawStatus.OPTIMAL:
        if objective == "time":
            base["T_ref"] = known.bound
        return known, _plans(model, path, known.count, F0, None, slack, base, rest_power, use_time)
    stages = (slack, base, rest_power, use_time)
    first_plan, early = None, None
    if objective == "peak" and 2 * GRID_START <= GRID_MAX:
        law, change, seen, first_plan, early = _peak_solves(
            model, path, _Spec(kind="bound", **base), plan_spec, F0, stages
        )
    else:
        law, change, seen = _refine(model, path, _Spec(kind="bound", **base), F0)
    count = GRID_START * 2 ** max(len(seen) - 1, 0)  # asked of the last grid solved
    n = len(law.s) if len(law.s) else count  # its nodes
    if law.status is LawStatus.OPTIMAL and objective == "peak" and _diverges(seen):
        return Certificate(
            LawStatus.INFEASIBLE,
            None,
            F0,
            n,
            change,
            time.perf_counter() - started,
            _infeasible_reason(path, objective, lim, F0) + " (the least peak "
            "grows as the grid is refined: " + ", ".join(f"{v:.4g}" for v in seen) + " N)",
        ), replace(law, status=LawStatus.INFEASIBLE)
    if law.status is not LawStatus.OPTIMAL:
        cert = Certificate(
            law.status,
            None,
            F0,
            n,
            change,
            time.perf_counter() - started,
            _infeasible_reason(path, objective, lim, F0)
            if law.status is LawStatus.INFEASIBLE
            else f"the conic solver stopped: {law.message}",
        )
        return cert, law
    # the program lets s-ddot jump at rest, so its dual bound can fall below the static
    # force at the end poses, which every motion from and to rest holds there: the larger
    bound = {"peak": max(law.bound, F0), "effort": law.bound}.get(objective, law.duration)
    if objective == "time":
        base["T_ref"] = law.duration  # the plan programs' time scale
    cert = Certificate(LawStatus.OPTIMAL, bound, F0, n, change, 0.0, count=count)
    if (
        early is not None
        and early.status is LawStatus.OPTIMAL
        and first_plan is not None
        and first_plan[1].F <= law.F * (1 + PLAN_GRID_REL)
    ):
        return _timed(cert, started), early  # the plan on the second grid stands
    # else the plan programs solve on the bound's last grid
    law = _plans(model, path, count, F0, first_plan if count == 2 * GRID_START else None, *stages)
    return _timed(cert, started), law


def _plans(model, path, count, F0, first_plan, slack, base, rest_power, use_time):
    """The plan program on ``count`` nodes (``first_plan``: (sample, law) solved already,
    or None) and its second stage: the time law a plan follows."""
    plan_spec = _Spec(kind="plan", rest_power=rest_power, **base)
    if first_plan is not None:
        smp, plan1 = first_plan
    else:
        smp = _sample(model, path, count, _ends(plan_spec))
        plan1 = solve_law(model, path, count, plan_spec, F0, smp)
    if slack <= 0 and _exact_stretches(path):
        slack = MIN_SLACK  # a stretch between two crossings must take its time
    if plan1.status is not LawStatus.OPTIMAL or slack <= 0 or base["objective"] == "effort":
        return plan1  # the least effort is unique and smooth already
    if base["objective"] == "time":  # the second stage: within slack of the shortest
        plan2 = solve_law(
            model, path, count, replace(plan_spec, cap=plan1.duration * (1 + slack)), F0, smp
        )
        return plan2 if plan2.status is LawStatus.OPTIMAL else plan1
    return _second_stage(model, path, count, F0, smp, plan1, slack, plan_spec, use_time)


#: the second stage's slack where none is asked but a stretch lies between two crossings
#: (the plan program alone may run through it early, and a motion cannot wait there)
MIN_SLACK = 1e-6


def _second_stage(model, path, count, F0, smp, plan1, slack, spec, use_time):
    """The peak capped at (1 + slack) times the plan program's, the forces smoothed and
    each stretch pulled to its time (:func:`_exact`); where the law's exact time overruns
    a budget, that budget shortened (:func:`_budget_fix`) and the stage solved again, the
    plan program first only where the capped stage then has no solution."""
    spec = replace(
        spec, cap=plan1.F * (1 + slack), speed_ref=_speed_ref(plan1, path.length, _duration(path))
    )
    law = plan1
    for _ in range(BUDGET_REPAIRS + 1):
        spec, plan2 = _exact(model, path, count, F0, smp, spec, use_time)
        if plan2.status is not LawStatus.OPTIMAL:
            again = solve_law(model, path, count, replace(spec, cap=None), F0, smp)
            if again.status is not LawStatus.OPTIMAL or spec.cap >= again.F * (1 + slack):
                break  # the cap was already the plan program's at these budgets
            plan1, spec = again, replace(spec, cap=again.F * (1 + slack))
            continue
        law = plan2
        budget = _budget_fix(path, law, spec.budget)
        if budget is None:
            break
        spec = replace(spec, budget=budget)
    if use_time and _late(path, law):
        # the cones keep misjudging a pulled stretch: pull only those that cannot wait,
        # so that the others arrive early and wait at rest
        base = replace(spec, budget=(), cap=None, pull_weight=PULL_WEIGHTS[0], pull=())
        return _second_stage(model, path, count, F0, smp, plan1, slack, base, False)
    return law


def _stretch_times(path: TimeLawPath, law: TimeLaw, pairs) -> list[tuple[float, float]]:
    """(the law's exact time, the knots' time), s, of each stretch of ``pairs``."""
    t = node_times(law)
    return [
        (t[law.nodes[kb]] - t[law.nodes[ka]], path.stations[kb].t - path.stations[ka].t)
        for ka, kb in pairs
    ]


def _late(path: TimeLawPath, law: TimeLaw) -> bool:
    """Whether the law reaches any timed station later than its time by more than
    EXACT_REL of its stretch."""
    return any(
        got > (1 + EXACT_REL) * want
        for got, want in _stretch_times(path, law, _timed_stretches(path))
    )


#: the weights the second stage tries on its pull towards each stretch's mean speed
#: (:func:`_exact`), and how close to its time each stretch must come (relative)
PULL_WEIGHTS, EXACT_REL = (1.0, 10.0, 100.0, 1e3), 1e-4


def _timed_stretches(path: TimeLawPath) -> list[tuple[int, int]]:
    """(station, next timed station) for every stretch with a time."""
    timed = [k for k, st in enumerate(path.stations) if st.t is not None]
    return list(zip(timed[:-1], timed[1:]))


def _exact_stretches(path: TimeLawPath) -> list[tuple[int, int]]:
    """The timed stretches that cannot wait: both ends moving (interior, not a turn), so
    the motion cannot arrive early and wait at rest."""
    last = len(path.stations) - 1
    return [
        (ka, kb)
        for ka, kb in _timed_stretches(path)
        if 0 < ka and kb < last and not path.stations[ka].turn and not path.stations[kb].turn
    ]


def _exact(
    model, path: TimeLawPath, count: int, F0: float, smp, spec: _Spec, use_time: bool = True
):
    """The second stage, with each stretch brought to its time where it can be: the
    budget is a <= (the >= is not convex), so where the law runs through a stretch early,
    a pull of b towards the stretch's mean speed (weight 1) grows (PULL_WEIGHTS) while a
    stretch between two crossings is early, until it takes its time to EXACT_REL (the
    budget keeps it from taking more): a motion cannot wait away from rest. A stretch that
    ends at rest may still arrive early and wait, but pulled it rarely does, and a motion
    that uses its time is gentler than one that rushes and waits. With ``use_time`` False
    (a free duration) only the stretches between crossings are pulled. Starts from the
    weight ``spec`` has. Returns (the spec, its law); the law may still be early, which
    the caller finds."""
    exact = _exact_stretches(path)
    pairs = tuple(_timed_stretches(path) if use_time else exact)
    start = PULL_WEIGHTS.index(spec.pull_weight) if spec.pull_weight in PULL_WEIGHTS else 0
    for w in PULL_WEIGHTS[start:] if exact else PULL_WEIGHTS[:1]:
        spec = replace(spec, pull_weight=w, pull=pairs)
        law = solve_law(model, path, count, spec, F0, smp)
        if law.status is not LawStatus.OPTIMAL or not _early(path, law, exact):
            break
    return spec, law


def _early(path: TimeLawPath, law: TimeLaw, pairs) -> bool:
    """Whether the law runs through any of the stretches ``pairs`` early by more than
    EXACT_REL of its time."""
    return any(got < (1 - EXACT_REL) * want for got, want in _stretch_times(path, law, pairs))


#: each stretch's budget at first, a fraction of its time: the cones' estimate of a law's
#: time often falls short of its exact time by about 1e-5 (by up to 1 % where the law
#: nearly stops: the five-bar), and a law pulled to its budget would otherwise overrun it
#: and be solved again
BUDGET_MARGIN = 1.0 - 0.5 * EXACT_REL

#: re-solves with a stretch's time budget shortened where the law's exact time (the
#: integral of ds / s-dot) overruns it: the cones measure each half interval with s-dot
#: linear in s, which is exact only to second order in the grid spacing
BUDGET_REPAIRS = 3


def _budget_fix(path: TimeLawPath, law: TimeLaw, budget: tuple) -> tuple | None:
    """Per timed stretch, the budget factor that brings the law's exact time back to the
    knot times: smaller where it overruns (by the square of the overrun where the stretch
    can wait at rest); larger again (up to 1) where a stretch between
    two crossings, its budget shortened before, now comes early by more than EXACT_REL
    (None: nothing to change)."""
    pairs = _timed_stretches(path)
    exact = set(_exact_stretches(path))
    old = list(budget) if budget else [BUDGET_MARGIN] * len(pairs)
    new = []
    for f, (ka, kb), (got, want) in zip(old, pairs, _stretch_times(path, law, pairs)):
        if got > want * (1 + 1e-9):
            # overcorrected where the stretch can arrive early and wait at rest (the
            # law, pulled to the new budget, misses it by a similar fraction again)
            f = f * (want / got) ** (1 if (ka, kb) in exact else 2)
        elif (ka, kb) in exact and f < 1 and got < want * (1 - EXACT_REL):
            f = min(1.0, f * want / got)
        new.append(f)
    return tuple(new) if new != old else None


def _timed(cert: Certificate, started: float) -> Certificate:
    return replace(cert, seconds=time.perf_counter() - started)


def _duration(path: TimeLawPath) -> float:
    timed = [st.t for st in path.stations if st.t is not None]
    return (timed[-1] - timed[0]) if len(timed) > 1 else 1.0


def _infeasible_reason(path: TimeLawPath, objective: str, limits: dict, F0: float) -> str:
    given = [f"{k} {list(v)}" for k, v in limits.items() if v is not None]
    within = f" within the limits ({'; '.join(given)})" if given else " with bounded forces"
    if objective == "time":
        return f"no monotone motion along this path crosses{within}, however long it takes"
    out = (
        f"no monotone motion along this path of duration {_duration(path):.6g} s (at the "
        f"knot times given) crosses{within}"
    )
    tau = limits.get("tau")
    if tau is not None and min(tau) < F0:
        out += f"; the static force at the end poses alone is {F0:.4g} N"
    return out
