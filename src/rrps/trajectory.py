"""Motions x(t) for the dynamics: sampled motions and simple polynomial time laws.

A motion is a callable ``traj(t) -> (x, xd, xdd)`` for an array of times t (s), each of
shape (len(t), 3) (rad, or m for Config III's z).

The planner's two trajectory families share one richer interface (:class:`PolynomialMotion`
and :class:`PiecewiseMotion`): ``derivative(t, order)`` at any real or complex t,
``jet(t, order)``, ``segment(t, side)`` (the polynomial piece that holds t, for the Taylor
machinery of :mod:`rrps.crossing`, which evaluates it at complex times), ``t_start``,
``t_end``, ``degree`` and ``piecewise()`` (breakpoints and per-segment coefficients in
ascending powers of t - breakpoint, a form any tool can evaluate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rrps.rrps3.model import InputError

__all__ = [
    "Constraint",
    "PiecewiseMotion",
    "PolynomialMotion",
    "hermite_motion",
    "hermite_spline",
    "polynomial_through",
    "rest_to_rest",
]


def hermite_motion(t, x, xd, xdd):
    """The C^2 motion through samples of position, velocity and acceleration.

    Parameters
    ----------
    t : array_like, shape (N,)
        s, increasing.
    x, xd, xdd : array_like, shape (N, 3)

    Returns
    -------
    callable
        ``traj(t)`` -> (x, xd, xdd): on each interval the quintic Hermite polynomial
        matching all six values; exact at the samples; times outside [t_0, t_N] clamped.
    """
    t = np.asarray(t, float)
    x, xd, xdd = (np.asarray(a, float) for a in (x, xd, xdd))

    def traj(tt):
        tt = np.clip(np.asarray(tt, float), t[0], t[-1])
        k = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        h = (t[k + 1] - t[k])[:, None]
        s = ((tt - t[k])[:, None]) / h
        p0, v0, a0 = x[k], xd[k] * h, xdd[k] * h * h
        p1, v1, a1 = x[k + 1], xd[k + 1] * h, xdd[k + 1] * h * h
        # quintic Hermite basis on [0, 1]: value, first and second derivative in s
        s2, s3, s4, s5 = s * s, s**3, s**4, s**5
        H = [
            1 - 10 * s3 + 15 * s4 - 6 * s5,
            s - 6 * s3 + 8 * s4 - 3 * s5,
            0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5,
            10 * s3 - 15 * s4 + 6 * s5,
            -4 * s3 + 7 * s4 - 3 * s5,
            0.5 * s3 - s4 + 0.5 * s5,
        ]
        dH = [
            -30 * s2 + 60 * s3 - 30 * s4,
            1 - 18 * s2 + 32 * s3 - 15 * s4,
            s - 4.5 * s2 + 6 * s3 - 2.5 * s4,
            30 * s2 - 60 * s3 + 30 * s4,
            -12 * s2 + 28 * s3 - 15 * s4,
            1.5 * s2 - 4 * s3 + 2.5 * s4,
        ]
        ddH = [
            -60 * s + 180 * s2 - 120 * s3,
            -36 * s + 96 * s2 - 60 * s3,
            1 - 9 * s + 18 * s2 - 10 * s3,
            60 * s - 180 * s2 + 120 * s3,
            -24 * s + 84 * s2 - 60 * s3,
            3 * s - 12 * s2 + 10 * s3,
        ]
        coef = (p0, v0, a0, p1, v1, a1)
        pos = sum(b * c for b, c in zip(H, coef))
        vel = sum(b * c for b, c in zip(dH, coef)) / h
        acc = sum(b * c for b, c in zip(ddH, coef)) / (h * h)
        return pos, vel, acc

    return traj


def rest_to_rest(x0, x1, t_f: float):
    """Quintic rest-to-rest motion (zero velocity and acceleration at both ends).

    Parameters
    ----------
    x0, x1 : array_like, shape (3,)
        Start and end (rad, m).
    t_f : float
        Duration, s.

    Returns
    -------
    callable
        ``traj(t)`` -> (x, xd, xdd): the time law rrps uses for the paper's paths before
        any crossing condition is imposed (Figs. 7, 8a-10a, 17a).
    """
    x0, x1 = np.asarray(x0, float), np.asarray(x1, float)
    d = x1 - x0

    def traj(t):
        s = np.clip(np.asarray(t, float) / t_f, 0.0, 1.0)[:, None]
        pos = x0 + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
        vel = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / t_f
        acc = d * (60 * s - 180 * s**2 + 120 * s**3) / t_f**2
        return pos, vel, acc

    return traj


# --------------------------------------------------------------------------- polynomials
@dataclass(frozen=True)
class Constraint:
    """x^(order)(t) = value: one boundary condition of a polynomial motion.

    t in s; order 0 (position), 1 (velocity), 2 (acceleration), 3 (jerk), ...; value (3,)
    in rad (m for Config III's z) per s^order."""

    t: float
    order: int
    value: tuple[float, float, float]


@dataclass(frozen=True)
class PolynomialMotion:
    """x(t) = sum_k coefficients[k] (t - center)^k, one polynomial per coordinate.

    coefficients: (degree + 1, 3), rad (m for z) per s^k. ``center`` (s) is where the
    derivatives are held exactly (a singular knot: there the coefficients are the planned
    values divided by k!); :meth:`power_coefficients` gives the ascending powers of t
    itself, the form of the paper's Eqs. 26, 30, 31, 36. Works at complex t too (for
    Cauchy's formula). A motion in the sense of this module: ``motion(t) -> (x, xd, xdd)``.
    """

    coefficients: np.ndarray
    t_start: float
    t_end: float
    center: float = 0.0

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    def derivative(self, t, order: int = 0) -> np.ndarray:
        """d^order x / dt^order at times t (shape (N,)), (N, 3); complex t allowed."""
        t = np.atleast_1d(np.asarray(t)) - self.center
        c = np.asarray(self.coefficients)
        n = len(c)
        if order >= n:
            return np.zeros(t.shape + c.shape[1:], dtype=np.result_type(t, float))
        k = np.arange(order, n)
        fall = np.ones(len(k))
        for j in range(order):
            fall = fall * (k - j)
        d = c[order:] * fall[:, None]  # coefficients of the derivative, ascending
        out = np.zeros(t.shape + c.shape[1:], dtype=np.result_type(t, float))
        for row in d[::-1]:  # Horner
            out = out * t[:, None] + row
        return out

    def __call__(self, t):
        return self.derivative(t, 0), self.derivative(t, 1), self.derivative(t, 2)

    def jet(self, t: float, order: int) -> np.ndarray:
        """(order + 1, 3): x and its derivatives 1..order at the time t."""
        return np.array([self.derivative(t, j)[0] for j in range(order + 1)])

    def recentred(self, t_c: float, jet=None) -> PolynomialMotion:
        """The same polynomial in powers of (t - t_c); with ``jet`` ((m+1, 3), the values
        it was planned to take at t_c), its first m+1 coefficients are set to exactly those
        (they agree to the rounding of the solve)."""
        n = len(self.coefficients)
        a = np.array([self.derivative(t_c, j)[0] / math.factorial(j) for j in range(n)])
        if jet is not None:
            jet = np.asarray(jet, float)
            a[: len(jet)] = jet / np.array([math.factorial(j) for j in range(len(jet))])[:, None]
        return PolynomialMotion(a, self.t_start, self.t_end, float(t_c))

    def power_coefficients(self) -> np.ndarray:
        """(degree + 1, 3): coefficients of ascending powers of t itself."""
        return _shift(np.asarray(self.coefficients, float), self.center, 1.0)

    def segment(self, t: float, side: int = 1) -> PolynomialMotion:
        """The polynomial piece holding t: the motion itself (one piece)."""
        return self

    def piecewise(self) -> dict:
        """{'breakpoints': [t_start, t_end], 'coefficients': coefficients[coordinate, power]}: one
        segment, ascending powers of (t - t_start)."""
        a = self.recentred(self.t_start).coefficients
        return {
            "breakpoints": [float(self.t_start), float(self.t_end)],
            "coefficients": [np.asarray(a, float).T.tolist()],
        }


def _shift(a: np.ndarray, t0: float, T: float) -> np.ndarray:
    """Coefficients in powers of t of sum_k a_k ((t - t0)/T)^k."""
    n = len(a)
    coef = np.zeros_like(a)
    for k in range(n):
        for j in range(k + 1):
            coef[j] += a[k] * math.comb(k, j) * (-t0) ** (k - j) / T**k
    return coef


def polynomial_through(constraints: list[Constraint]) -> PolynomialMotion:
    """The polynomial of least degree through every condition (paper Section 4.2).

    Parameters
    ----------
    constraints : list of Constraint
        Position, velocity, acceleration, jerk... at each knot.

    Returns
    -------
    PolynomialMotion
        Of degree (number of conditions - 1), e.g. the 11th-degree polynomial through 12
        conditions (Eqs. 25-26), held in powers of t - t_mid.

    Raises
    ------
    InputError
        Two conditions fix the same derivative at the same time.

    Notes
    -----
    Solved in the scaled time s = (t - t_mid)/(T/2) in [-1, 1], which keeps the system
    well conditioned, with one step of iterative refinement.
    """
    if not constraints:
        raise InputError("constraints = [] is out of range: at least one condition")
    keys = [(round(c.t, 12), c.order) for c in constraints]
    if len(set(keys)) != len(keys):
        raise InputError(
            "constraints are out of range: two conditions on one derivative at one time"
        )
    ts = np.array([c.t for c in constraints], float)
    lo, hi = float(ts.min()), float(ts.max())
    tc, h = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-300)
    n = len(constraints)
    V = np.zeros((n, n))
    Y = np.array([c.value for c in constraints], float)
    for r, c in enumerate(constraints):
        s = (c.t - tc) / h
        for k in range(c.order, n):
            fall = math.prod(range(k - c.order + 1, k + 1))
            V[r, k] = fall * s ** (k - c.order) / h**c.order
    a = np.linalg.solve(V, Y)  # coefficients in powers of s = (t - tc)/h, s in [-1, 1]
    a = a + np.linalg.solve(V, Y - V @ a)  # one step of iterative refinement
    a = a / h ** np.arange(n)[:, None]  # in powers of t - tc
    return PolynomialMotion(a, lo, hi, tc)


# --------------------------------------------------------------------------- splines
def _hermite_segment(jet0: np.ndarray, jet1: np.ndarray, h: float) -> np.ndarray:
    """Coefficients (2m+2, 3), ascending powers of (t - t_0), of the polynomial of degree
    2m+1 with x^(j)(t_0) = jet0[j] and x^(j)(t_0 + h) = jet1[j], j = 0..m (jets (m+1, 3)).
    Solved in s = (t - t_0)/h in [0, 1], where the system is well conditioned."""
    m = len(jet0) - 1
    n = 2 * m + 2
    fact = np.array([math.factorial(j) for j in range(m + 1)], float)
    a = np.zeros((n,) + np.shape(jet0)[1:])
    a[: m + 1] = jet0 * (h ** np.arange(m + 1) / fact)[:, None]  # in powers of s
    rhs = jet1 * (h ** np.arange(m + 1))[:, None]
    V = np.zeros((m + 1, m + 1))
    for j in range(m + 1):
        for c, k in enumerate(range(m + 1, n)):
            V[j, c] = math.prod(range(k - j + 1, k + 1))
        for k in range(j, m + 1):
            rhs[j] -= math.prod(range(k - j + 1, k + 1)) * a[k]
    a[m + 1 :] = np.linalg.solve(V, rhs)
    return a / (h ** np.arange(n))[:, None]


@dataclass(frozen=True)
class PiecewiseMotion:
    """x(t) = sum_k coefficients[i, k] (t - breakpoints[i])^k on [breakpoints[i],
    breakpoints[i+1]]: a piecewise polynomial motion (the planner's ``spline`` family).

    breakpoints (M+1,) s, increasing; coefficients (M, degree+1, 3), rad (m for z) per s^k.
    Times outside [t_start, t_end] use the first or last piece. Complex t is evaluated on
    the piece of its real part (for Cauchy's formula use :meth:`segment`, one polynomial).
    """

    breakpoints: np.ndarray
    coefficients: np.ndarray

    @property
    def t_start(self) -> float:
        return float(self.breakpoints[0])

    @property
    def t_end(self) -> float:
        return float(self.breakpoints[-1])

    @property
    def degree(self) -> int:
        return int(np.shape(self.coefficients)[1]) - 1

    def _index(self, t) -> np.ndarray:
        tr = np.real(np.atleast_1d(np.asarray(t)))
        return np.clip(
            np.searchsorted(self.breakpoints, tr, side="right") - 1, 0, len(self.breakpoints) - 2
        )

    def segment(self, t: float, side: int = 1) -> PolynomialMotion:
        """The piece that holds t (at a breakpoint, the one after it for side = +1, before
        it for side = -1) as a :class:`PolynomialMotion` centred at its start."""
        i = int(self._index(t)[0])
        if (
            side < 0
            and i > 0
            and abs(float(t) - self.breakpoints[i]) <= 1e-12 * max(1.0, abs(float(t)))
        ):
            i -= 1
        return PolynomialMotion(
            np.asarray(self.coefficients[i]),
            float(self.breakpoints[i]),
            float(self.breakpoints[i + 1]),
            float(self.breakpoints[i]),
        )

    def derivative(self, t, order: int = 0) -> np.ndarray:
        """d^order x / dt^order at times t (N,), (N, 3); piece by piece."""
        t = np.atleast_1d(np.asarray(t))
        idx = self._index(t)
        out = np.zeros(t.shape + np.shape(self.coefficients)[2:], dtype=np.result_type(t, float))
        for i in np.unique(idx):
            sel = idx == i
            piece = PolynomialMotion(
                np.asarray(self.coefficients[i]), 0.0, 0.0, float(self.breakpoints[i])
            )
            out[sel] = piece.derivative(t[sel], order)
        return out

    def __call__(self, t):
        return self.derivative(t, 0), self.derivative(t, 1), self.derivative(t, 2)

    def jet(self, t: float, order: int) -> np.ndarray:
        """(order + 1, 3): x and its derivatives 1..order at the time t (the piece after t)."""
        return self.segment(t).jet(t, order)

    def piecewise(self) -> dict:
        """{'breakpoints': [...], 'coefficients': coefficients[segment, coordinate, power]},
        ascending
        powers of (t - breakpoints[segment])."""
        return {
            "breakpoints": [float(v) for v in self.breakpoints],
            "coefficients": [np.asarray(c, float).T.tolist() for c in self.coefficients],
        }


def hermite_spline(breakpoints, jets) -> PiecewiseMotion:
    """The C^m piecewise polynomial through jets at breakpoints.

    Parameters
    ----------
    breakpoints : array_like, shape (M + 1,)
        s, strictly increasing.
    jets : array_like, shape (M + 1, m + 1, 3)
        x and its first m derivatives at each breakpoint.

    Returns
    -------
    PiecewiseMotion
        On each interval the polynomial of degree 2m + 1 matching the jets at both ends
        (linear in the jets).

    Raises
    ------
    InputError
        Non-increasing breakpoints or non-finite jets.
    """
    tb = np.asarray(breakpoints, float)
    J = np.asarray(jets, float)
    if tb.ndim != 1 or len(tb) < 2 or np.any(np.diff(tb) <= 0):
        raise InputError(
            f"breakpoints = {tb.tolist()} are out of range: at least two, strictly increasing"
        )
    if J.shape[0] != len(tb) or J.ndim != 3 or not np.all(np.isfinite(J)):
        raise InputError(f"jets of shape {J.shape} are out of range: ({len(tb)}, m+1, n), finite")
    coef = np.array(
        [_hermite_segment(J[i], J[i + 1], tb[i + 1] - tb[i]) for i in range(len(tb) - 1)]
    )
    return PiecewiseMotion(tb, coef)
