"""Stage 1 of planning: the knots a user gives, and the singular ones among them.

A knot is a time, a pose and derivative values (nan = chosen by the planner). Interior
knots within Tolerances.snap of a zero of det A along the first moving coordinate are moved onto it
and classified: ``physical`` (the chart-free J loses rank: crossing conditions needed) or
``chart`` (only the chart degenerates: no condition). Units: s, rad (m for z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rrps import crossing as cr
from rrps._doc import shared
from rrps.defaults import TOLERANCES, Tolerances
from rrps.errors import BadValue
from rrps.protocol import is_physical
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import InputError, Mechanism
from rrps.singularity import LinePath, line_along, root_cluster, scan_zeros
from rrps.trajectory import PolynomialMotion

__all__ = [
    "INTERVAL_MIN_S",
    "Knot",
    "KNOT_LIMITS",
    "KNOT_SCAN",
    "TIME_MAX_S",
    "knot_kind",
    "path_knots",
    "physical_knots",
    "single_dof_knots",
    "snap",
]


@dataclass(frozen=True)
class Knot:
    """One knot of a planned motion: time t (s), position x (n,), and x^(j)(t) for
    j = 1..len(derivatives) (each (n,); nan = free, chosen by the planner). The default
    derivatives (rest) are the 3-(rR)PS's n = 3; :func:`path_knots` makes them for any n."""

    t: float
    x: tuple[float, ...]
    derivatives: tuple[tuple[float, ...], ...] = ((0.0,) * 3,) * 3


#: the ranges of knot values the planner accepts (the API refuses others, so the command
#: line and Python give the same one-line error): |velocity| rad/s or m/s, |acceleration|
#: rad/s^2 or m/s^2, |jerk| rad/s^3 or m/s^3, times s, and the shortest interval, s
KNOT_LIMITS = {"rate": 1e3, "accel": 1e5, "jerk": 1e7}
KNOT_UNITS = {
    "rate": "rad/s (m/s for z)",
    "accel": "rad/s^2 (m/s^2 for z)",
    "jerk": "rad/s^3 (m/s^3 for z)",
}
TIME_MAX_S = 3600.0
INTERVAL_MIN_S = 1e-3


def _check_times(ts) -> list[float]:
    ts = [float(v) for v in ts]
    if (
        not all(math.isfinite(v) for v in ts)
        or ts[0] < 0
        or ts[-1] > TIME_MAX_S
        or any(b - a < INTERVAL_MIN_S for a, b in zip(ts, ts[1:]))
    ):
        raise BadValue(
            "times",
            ts,
            f"0 <= t_0 < t_1 < ... <= {TIME_MAX_S:g} s, at least {INTERVAL_MIN_S:g} s apart",
        )
    return ts


def _check_varied(varied, dof: int = 3) -> list[int]:
    out = [int(v) for v in varied]
    if not out or len(set(out)) != len(out) or not all(0 <= v < dof for v in out):
        raise BadValue(
            "vary",
            list(varied),
            f"distinct coordinate indices {', '.join(map(str, range(dof)))} (at least one)",
        )
    return out


def path_knots(fixed, varied, through, times, rates=None, accels=None, jerks=None) -> list[Knot]:
    """Knots of a path on which several coordinates move.

    Parameters
    ----------
    fixed : sequence of 3 float
        Values of the other coordinates (entries at ``varied`` ignored).
    varied : sequence of int
        The coordinates that move.
    through : list of lists
        One list of positions per varied coordinate (rad or m), at ``times``.
    times : sequence of float
        s, increasing.
    rates, accels, jerks : list of lists, optional
        One list per varied coordinate over the interior knots (None or nan = free);
        None: all free.

    Returns
    -------
    list of Knot
        At rest (zero velocity, acceleration, jerk) at both ends.
    """
    varied = _check_varied(varied, len(fixed))
    ts = _check_times(times)
    if len(through) != len(varied):
        raise InputError(
            f"through = {len(through)} lists is out of range: one per varied "
            f"coordinate ({len(varied)})"
        )
    for pos in through:
        if len(pos) != len(ts):
            raise InputError(
                f"through/times = {len(pos)}/{len(ts)} values are out of "
                "range: one time per position"
            )
    if len(ts) < 2:
        raise InputError(f"through = {len(ts)} positions is out of range: at least 2")
    n_int = len(ts) - 2

    def per(vals, name):
        if vals is None:
            return [[math.nan] * n_int for _ in varied]
        if len(vals) != len(varied):
            raise InputError(
                f"{name} is out of range: one list per varied coordinate ({len(varied)})"
            )
        out = []
        for row in vals:
            row = [math.nan if v is None else float(v) for v in row]
            if len(row) != n_int:
                raise InputError(
                    f"{name} = {len(row)} values is out of range: one per interior knot ({n_int})"
                )
            bad = [v for v in row if not (math.isnan(v) or abs(v) <= KNOT_LIMITS[name])]
            if bad:
                raise BadValue(
                    name, bad[0], f"|{name}| <= {KNOT_LIMITS[name]:g} {KNOT_UNITS[name]}, or free"
                )
            out.append(row)
        return out

    ders = [per(rates, "rate"), per(accels, "accel"), per(jerks, "jerk")]
    knots = []
    for j, t in enumerate(ts):
        x = [float(v) for v in fixed]
        rows = [[0.0] * len(x) for _ in range(3)]  # rate, accel, jerk
        for a, i in enumerate(varied):
            x[i] = float(through[a][j])
            if 0 < j < len(ts) - 1:
                for o in range(3):
                    rows[o][i] = ders[o][a][j - 1]
        knots.append(Knot(t, tuple(x), tuple(tuple(r) for r in rows)))
    return knots


def single_dof_knots(
    fixed, index: int, positions, times, rates=None, accels=None, jerks=None
) -> list[Knot]:
    """Knots for a one-coordinate path (the paper's).

    Parameters
    ----------
    fixed : sequence of 3 float
        The other coordinates' values.
    index : int
        The coordinate that moves.
    positions : sequence of float
        rad or m, at ``times``.
    times : sequence of float
        s, increasing.
    rates, accels, jerks : sequence of float, optional
        At each interior knot (None or nan = free).

    Returns
    -------
    list of Knot
        At rest at both ends.
    """
    wrap = lambda v: None if v is None else [v]
    return path_knots(fixed, [index], [positions], times, wrap(rates), wrap(accels), wrap(jerks))


#: grid points of :func:`physical_knots`' scan
KNOT_SCAN = 2001


@shared
def physical_knots(
    mech: Mechanism, path: LinePath, duration: float, tol: Tolerances | None = None
) -> tuple[list[float], list[float]]:
    """Knot positions on every physical singularity of a line path where det A changes sign,
    with times proportional to the distance along it.

    @@mech
    path : LinePath
        The path; its ends are the first and last knots.
    duration : float
        s, the time at the last knot.
    tol : Tolerances, optional
        ``tol.cluster`` and ``tol.rank`` (:func:`rrps.singularity.scan_zeros`, ``classify``).

    Returns
    -------
    positions : list of float
        The path coordinate at each knot (rad, or m).
    times : list of float
        s.

    Notes
    -----
    The zeros are those of det A from the compiled kernel (:func:`rrps.crossing.evaluate`),
    which the planner's conditions use, scanned on KNOT_SCAN points.
    """

    def det(xs):
        return cr.evaluate(mech, xs, 0 * xs, 0 * xs).delta

    model = as_model(mech)
    zeros = scan_zeros(line_along(model, path, det=det), KNOT_SCAN, tol)
    vals = [v for v, k in zeros if k % 2 == 1 and is_physical(model, path.x(v)[None], tol)[0]]
    pos = [path.lo] + vals + [path.hi]
    return pos, [duration * (v - path.lo) / (path.hi - path.lo) for v in pos]


@shared
def snap(
    mech: Mechanism, x: np.ndarray, index: int, tol: Tolerances | None = None
) -> tuple[np.ndarray, int, bool]:
    """The zero of det A along one coordinate within ``tol.snap`` of a pose.

    @@mech
    x : ndarray, shape (3,)
    index : int
        The coordinate along which to look.
    tol : Tolerances, optional
        ``snap`` (rad or m) and ``cluster``; default :data:`rrps.defaults.TOLERANCES`.

    Returns
    -------
    x_star : ndarray, shape (3,)
        x unchanged if there is no zero.
    k : int
        Its order along the line (0: none).
    moved : bool

    Notes
    -----
    The root cluster (:func:`rrps.singularity.root_cluster`) of det A's Taylor
    polynomial along the line, its coefficients by Cauchy's formula over the compiled
    kernel.
    """
    e = np.zeros(len(x))
    e[index] = 1.0
    tol = tol or TOLERANCES
    snap_dist = tol.snap * cr.taylor_scale(mech)
    half = snap_dist / tol.cluster
    line = PolynomialMotion(np.array([x, e]), -1.0, 1.0, 0.0)
    r = 0.5 * half
    s, k = root_cluster(cr.motion_taylor(mech, line, 0.0, order=8, radius=r).delta, r, snap_dist)
    if k == 0:
        return x, 0, False
    xs = x.copy()
    xs[index] += s
    return xs, k, abs(s) > 1e-12


@shared
def knot_kind(mech: Mechanism, x, tol: Tolerances | None = None) -> str:
    """The kind of a zero of det A at one pose (:func:`rrps.singularity.classify`).

    @@mech
    x : array_like, shape (3,)
    tol : Tolerances, optional
        ``tol.rank``; default :data:`rrps.defaults.TOLERANCES`.

    Returns
    -------
    str
        'physical' or 'chart'.
    """
    return (
        "physical" if is_physical(as_model(mech), np.asarray(x, float)[None], tol)[0] else "chart"
    )
