"""Stage 3 of planning: trajectory families, one motion interface.

A :class:`Layout` holds what a family needs: the knot times, the jet (x and derivatives
0..m) at every knot, and for the spline the jets of extra breakpoints (the free shape).
Each entry has a role: fixed (given), choice (the optimiser's), dependent (solved
from the crossing conditions) or unused. Both families are linear in the entries, so the
motion's samples are an affine map of them (the NLP's gradients use it).

* ``polynomial``: one polynomial through every used entry (the paper's method: degree =
  number of conditions - 1, e.g. 11 for three knots with x, x-dot, x-ddot, jerk each).
* ``spline``: a C^m piecewise polynomial of degree 2m+1 (:func:`rrps.trajectory.hermite_spline`)
  whose breakpoints are the knots plus ``breaks`` extra ones per interval, with free jets
  (the free shape). Next to a physical singular knot the extra breakpoints lie within a
  crossing window of it, so that the motion can dwell, cross fast and dwell again.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from rrps.rrps3.model import InputError
from rrps.trajectory import Constraint, hermite_spline, polynomial_through

__all__ = [
    "CHOICE",
    "DEP",
    "FAMILIES",
    "FIXED",
    "UNUSED",
    "Layout",
    "build_layout",
    "coefficient_basis",
    "knot_jet",
    "sample_basis",
]

FIXED, CHOICE, DEP, UNUSED = 0, 1, 2, -1
FAMILIES = ("spline", "polynomial")


@dataclass(frozen=True)
class Layout:
    """family; times (n_k,) knot times, s; jets (n_k, M+1, 3) (rad, m; per s^j); role like
    jets; for the spline, extra breakpoints: interval (n_e,) (index of the knot interval
    holding each), frac (n_e,) (its place in that interval, 0..1), extra (n_e, M+1, 3)
    their jets and extra_role their roles."""

    family: str
    times: np.ndarray
    jets: np.ndarray
    role: np.ndarray
    interval: np.ndarray
    frac: np.ndarray
    extra: np.ndarray
    extra_role: np.ndarray

    # ---- the flat vector of entries the NLP sees
    def vector(self) -> np.ndarray:
        return np.concatenate([self.jets.ravel(), self.extra.ravel()])

    def roles(self) -> np.ndarray:
        return np.concatenate([self.role.ravel(), self.extra_role.ravel()])

    def with_vector(self, v) -> Layout:
        v = np.asarray(v, float)
        n = self.jets.size
        return replace(
            self, jets=v[:n].reshape(self.jets.shape), extra=v[n:].reshape(self.extra.shape)
        )

    def entry(self, knot: int, row: int, col: int) -> int:
        """Index of jets[knot, row, col] in the flat vector."""
        return int(np.ravel_multi_index((knot, row, col), self.jets.shape))

    @property
    def order(self) -> int:
        return self.jets.shape[1] - 1

    def extra_times(self) -> np.ndarray:
        """(n_e,) times of the extra breakpoints, s."""
        t = self.times
        return t[self.interval] + self.frac * (t[self.interval + 1] - t[self.interval])

    def motion(self, v=None):
        """The family's motion for entries v (default the layout's own)."""
        lay = self if v is None else self.with_vector(v)
        if lay.family == "polynomial":
            cons = [
                Constraint(float(lay.times[i]), r, tuple(lay.jets[i, r]))
                for i in range(len(lay.times))
                for r in range(lay.order + 1)
                if lay.role[i, r, 0] != UNUSED
            ]
            return polynomial_through(cons)
        tb = np.concatenate([lay.times, lay.extra_times()])
        J = np.concatenate([lay.jets, lay.extra])
        order = np.argsort(tb, kind="stable")
        return hermite_spline(tb[order], J[order])


def knot_jet(kn, interior: bool, m: int, varied: np.ndarray) -> np.ndarray:
    """The jet of a knot.

    Parameters
    ----------
    kn : Knot
    interior : bool
    m : int
        The highest derivative.
    varied : ndarray of int

    Returns
    -------
    ndarray, shape (m + 1, 3)
        x, the given derivatives, then nan (free) for the varied coordinates at interior
        knots and 0 elsewhere (rest at the ends).
    """
    jet = np.zeros((m + 1, len(kn.x)))
    jet[0] = kn.x
    for j, d in enumerate(kn.derivatives[:m], start=1):
        jet[j] = d
    if interior:
        jet[len(kn.derivatives) + 1 :, varied] = np.nan
    return jet


def build_layout(knots, sites, varied, family: str, breaks: int, window: float = 0.5) -> Layout:
    """The layout of a trajectory family over the knots.

    Parameters
    ----------
    knots : list of Knot
    sites : dict
        The singular knots, with their jets and dependent/choice split.
    varied : sequence of int
    family : {'spline', 'polynomial'}
    breaks : int
        Extra spline breakpoints per interval.
    window : float
        The crossing window, a fraction of the interval, for the extra breakpoints next
        to a singular knot.

    Returns
    -------
    Layout
        Free entries start at the chord rate of the neighbouring knots (rates) and 0
        (higher derivatives).
    """
    if family not in FAMILIES:
        raise InputError(f"family = {family!r} is out of range: one of {', '.join(FAMILIES)}")
    n, dof = len(knots), len(knots[0].x)
    vm = np.zeros(dof, bool)
    vm[list(varied)] = True
    by_index = {s.index: s for s in sites}
    M = max([3] + [s.m for s in sites])
    jets = np.zeros((n, M + 1, dof))
    role = np.full((n, M + 1, dof), FIXED)
    for i, kn in enumerate(knots):
        s = by_index.get(i)
        m = M if family == "spline" else (s.m if s else 3)
        if s:
            jet = s.jet.copy()
            free = np.zeros(jet.shape, bool)
            for r, c in s.free:
                free[r, c] = True
        else:
            jet = knot_jet(kn, 0 < i < n - 1, m, vm)
            free = np.isnan(jet)
        if len(jet) < m + 1:  # a spline of higher order than this site needs: free rows
            given = len(jet)
            extra = np.zeros((m + 1 - given, dof))
            jet = np.vstack([jet, extra])
            free = np.vstack([free, np.zeros_like(extra, bool)])
            free[given:, vm] = True
        a, b = knots[max(i - 1, 0)], knots[min(i + 1, n - 1)]
        guess = np.zeros_like(jet)
        guess[1] = (np.array(b.x) - np.array(a.x)) / (b.t - a.t)
        jets[i, : m + 1] = np.where(free & np.isnan(jet), guess, jet)
        role[i, : m + 1][free] = CHOICE
        role[i, m + 1 :] = UNUSED
        for r, c in s.dependent if s else []:
            role[i, r, c] = DEP
    none = np.zeros((0, M + 1, dof))
    lay = Layout(
        family,
        np.array([k.t for k in knots], float),
        jets,
        role,
        np.zeros(0, int),
        np.zeros(0),
        none,
        none.astype(int),
    )
    return lay if family == "polynomial" else _with_breaks(lay, sites, vm, breaks, window)


def _interval_breaks(i: int, phys: set, breaks: int, window: float, jets):
    """[(fraction, dwell position or None)] of the extra breakpoints in interval i (knot i
    to i+1): evenly spaced; next to a physical singular knot, within ``window`` of it, the
    farthest at rest at the other end's position (dwell, then cross); between two singular
    knots, within window/2 of each and one at rest half-way."""
    j = np.arange(1, breaks + 1) / breaks
    a, b = i in phys, i + 1 in phys
    if a and b:
        mid = 0.5 * (jets[i, 0] + jets[i + 1, 0])
        return (
            [(0.5 * window * f, None) for f in j]
            + [(0.5, mid)]
            + [(1 - 0.5 * window * f, None) for f in j[::-1]]
        )
    if b:
        return [(1 - window, jets[i, 0])] + [(1 - window * f, None) for f in j[::-1][1:]]
    if a:
        return [(window * f, None) for f in j[:-1]] + [(window, jets[i + 1, 0])]
    return [(f * breaks / (breaks + 1), None) for f in j]


def _with_breaks(lay: Layout, sites, vm, breaks: int, window: float) -> Layout:
    """The spline layout with the extra breakpoints of :func:`_interval_breaks`; those not
    at rest start on the spline through the knots and the resting ones."""
    if not breaks:
        return lay
    phys = {s.index for s in sites if s.physical}
    spec = [
        (i, f, d)
        for i in range(len(lay.times) - 1)
        for f, d in _interval_breaks(i, phys, breaks, window, lay.jets)
    ]
    interval = np.array([i for i, _, _ in spec], int)
    frac = np.array([f for _, f, _ in spec])
    M = lay.order
    dof = lay.jets.shape[2]
    extra = np.zeros((len(spec), M + 1, dof))
    rest = [k for k, (_, _, d) in enumerate(spec) if d is not None]
    for k in rest:
        extra[k, 0] = spec[k][2]
    first = replace(
        lay,
        interval=interval[rest],
        frac=frac[rest],
        extra=extra[rest],
        extra_role=np.zeros((len(rest), M + 1, dof), int),
    ).motion()
    te = lay.times[interval] + frac * (lay.times[interval + 1] - lay.times[interval])
    for k, t in enumerate(te):
        if k not in rest:
            extra[k] = first.segment(t).jet(t, M)
    role = np.full(extra.shape, FIXED)
    role[..., vm] = CHOICE
    return replace(lay, interval=interval, frac=frac, extra=extra, extra_role=role)


def sample_basis(layout: Layout, t: np.ndarray, free: np.ndarray):
    """The motion's samples as an affine function of the free values.

    Parameters
    ----------
    layout : Layout
    t : ndarray, shape (N,)
        s.
    free : ndarray of bool
        The free entries of the layout's values v.

    Returns
    -------
    S0 : ndarray, shape (3, N, 3)
        x, x-dot, x-ddot with every free entry at 0.
    S : ndarray, shape (3, N, 3, n_free)
        Each free entry's column.
    """
    v = layout.vector().copy()
    v[free] = 0.0

    def samp(vec):
        return np.array(layout.motion(vec)(t))

    S0 = samp(v)
    cols = []
    for idx in free:
        e = v.copy()
        e[idx] = 1.0
        cols.append(samp(e) - S0)
    S = np.stack(cols, axis=-1) if cols else np.zeros(S0.shape + (0,))
    return S0, S


def _pieces(motion):
    """(coefficients (P, K, 3), origins (P,), ends (P+1,)) of a motion's polynomial pieces,
    each in powers of (t - origin)."""
    if hasattr(motion, "breakpoints"):
        b = np.asarray(motion.breakpoints, float)
        return np.asarray(motion.coefficients, float), b[:-1], b
    c = np.asarray(motion.coefficients, float)[None]
    return c, np.array([motion.center]), np.array([motion.t_start, motion.t_end])


def coefficient_basis(layout: Layout, free: np.ndarray):
    """The pieces' coefficients as an affine function of the free values.

    Parameters
    ----------
    layout : Layout
    free : ndarray of bool
        The free entries of the layout's values v.

    Returns
    -------
    C0 : ndarray, shape (P, K, 3)
    C : ndarray, shape (P, K, 3, n_free)
        Coefficients C0 + C @ v[free], powers of (t - origins[p]).
    origins : ndarray, shape (P,)
    ends : ndarray, shape (P + 1,)
        Piece p lies on [ends[p], ends[p + 1]].
    """
    v = layout.vector().copy()
    v[free] = 0.0
    C0, org, ends = _pieces(layout.motion(v))
    cols = []
    for idx in free:
        e = v.copy()
        e[idx] = 1.0
        cols.append(_pieces(layout.motion(e))[0] - C0)
    C = np.stack(cols, axis=-1) if cols else np.zeros(C0.shape + (0,))
    return C0, C, org, ends
