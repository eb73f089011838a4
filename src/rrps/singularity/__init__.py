"""Type-2 singularities: det A, null vectors, orders along a path, classification, maps.

Paper Section 3.3 (Eqs. 8-9). A point with det A = 0 is classified as

* ``physical``: the chart-free Jacobian J (:func:`rrps.rrps3.kinematics.twist_jacobian`) loses
  rank, so the platform gains a motion with the actuators locked, whatever chart x uses;
* ``chart``: J keeps full rank and only the Euler (ZXZ) or tilt chart degenerates (the
  chart Jacobian E loses rank), e.g. ZXZ at theta = 0, where phi and psi turn about one axis.

The pose analysis, the classification and the scan (:func:`analyse_pose`,
:func:`classify`, :func:`find_singularities`, :func:`model_map`) take any
:class:`rrps.protocol.MechanismModel` (or a :class:`rrps.rrps3.model.Mechanism`, which
:func:`rrps.rrps3.builtin.as_model` wraps); the 3-(rR)PS's workspace and Cartesian
surfaces (:func:`workspace_map`, :func:`cartesian_map`, :func:`path_maps`) take a
Mechanism. Angles in rad, lengths in m.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import brentq

from rrps._doc import shared
from rrps.defaults import TOLERANCES, Tolerances
from rrps.errors import InputError, SingularPose
from rrps.protocol import (
    actuator_units,
    chart_measure,
    physical_det,
    physical_measure,
    pose_details,
)
from rrps.rrps3 import kinematics as kin
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import ChartKind, Mechanism
from rrps.tables import csv_text, plotting

__all__ = [
    "Along",
    "analyse_pose",
    "cartesian_map",
    "classify",
    "find_singularities",
    "line_along",
    "line_taylor",
    "LinePath",
    "MapData",
    "MapStatus",
    "model_map",
    "orientation_map",
    "path_maps",
    "PathMaps",
    "path_taylor",
    "PoseAnalysis",
    "PoseKind",
    "root_cluster",
    "scan_zeros",
    "SingularPoint",
    "tetra_coordinates",
    "tetra_vertices",
    "workspace_map",
    "iso_mesh",
    "plane_projection",
    "plane_section",
]

#: relative smallest singular value below which J (or A, or E) counts as rank-deficient
RANK_TOL = TOLERANCES.rank
MAX_ORDER = 8
#: marching cubes' step (samples) for the drawn singularity surfaces (about 10,000 triangles)
MESH_STEP = 2


@dataclass(frozen=True)
class LinePath:
    """A one-DOF path: x(s) = fixed with coordinate ``index`` replaced by s, s in [lo, hi].

    ``fixed`` (n,) holds the values of the other coordinates (its entry at ``index`` is
    ignored). Units: rad, or m for Config III's z (a described mechanism's own).
    """

    index: int
    lo: float
    hi: float
    fixed: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.fixed)
        if not 0 <= self.index < n:
            raise InputError(
                f"vary index = {self.index} is out of range: {', '.join(map(str, range(n)))}"
            )
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise InputError(f"vary range = {self.lo}:{self.hi} is out of range: lo < hi")

    def x(self, s) -> np.ndarray:
        """x(s), shape (..., n) for s of shape (...)."""
        s = np.asarray(s, dtype=float)
        out = np.broadcast_to(
            np.asarray(self.fixed, dtype=float), s.shape + (len(self.fixed),)
        ).copy()
        out[..., self.index] = s
        return out

    @property
    def direction(self) -> np.ndarray:
        e = np.zeros(len(self.fixed))
        e[self.index] = 1.0
        return e


@dataclass(frozen=True)
class SingularPoint:
    """A zero of det A along a path.

    value: the path coordinate s (rad or m); order: order k of the zero of det A(x(s));
    kind: 'physical' or 'chart'; null_vector: unit n with A n = 0 (paper Eq. 9), sign
    chosen so that its largest component is positive; nullity: dim ker A;
    chart_degenerate: the chart Jacobian E loses rank there too (None: the model does not
    say); twist_measure: sigma_min/sigma_max of the scaled J; null_twist: unit (omega b; v)
    spanning ker J where physical, else empty.
    """

    value: float
    x: tuple[float, ...]
    order: int
    kind: str
    null_vector: tuple[float, ...]
    nullity: int
    chart_degenerate: bool | None
    twist_measure: float
    null_twist: tuple[float, ...] = field(default=())

    def to_dict(self) -> dict:
        return asdict(self)


def _signed_unit(v: np.ndarray) -> np.ndarray:
    v = v / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    v = v if v[k] > 0 else -v
    return np.where(np.abs(v) < 1e-13, 0.0, v)


@shared
def classify(
    mech, x, order: int = 1, value: float | None = None, tol: Tolerances | None = None
) -> SingularPoint:
    """Rank, null vector and kind of A at one pose (paper Eq. 9).

    @@model
    x : array_like, shape (n,)
    order : int
        The zero's order along its path (carried along).
    value : float, optional
        The path coordinate's value (default x[0]).
    tol : Tolerances, optional
        ``tol.rank`` decides rank and kind (default TOLERANCES).

    Returns
    -------
    SingularPoint
        Physical when the chart-free J loses rank (sigma ratio below ``tol.rank``), else
        chart; ``chart_degenerate`` None where the model has no chart measure
        (:func:`rrps.protocol.chart_measure`).
    """
    model = as_model(mech)
    rank_tol = (tol or TOLERANCES).rank
    x = np.asarray(x, dtype=float)
    _, s, vt = np.linalg.svd(model.jacobian_A(x))
    nullity = int(np.sum(s <= rank_tol * max(s[0], 1e-300))) if s[0] > 0 else len(x)
    meas = float(physical_measure(model, x))
    physical = meas < rank_tol  # rrps.protocol.is_physical's test
    chart = chart_measure(model, x)
    return SingularPoint(
        value=float(x[0] if value is None else value),
        x=tuple(float(c) for c in x),
        order=int(order),
        kind="physical" if physical else "chart",
        null_vector=tuple(float(c) for c in _signed_unit(vt[-1])),
        nullity=max(nullity, 1),
        chart_degenerate=None if chart is None else chart < rank_tol,
        twist_measure=meas,
        null_twist=_null_twist(model, x) if physical else (),
    )


def _null_twist(model, x) -> tuple[float, ...]:
    """The unit vector along the chart-free J's smallest singular direction (the
    3-(rR)PS: the twist (omega b; v))."""
    _, _, vt = np.linalg.svd(model.physical_jacobian(x))
    return tuple(float(c) for c in _signed_unit(vt[-1]))


class PoseKind(str, enum.Enum):
    """What a pose is (:attr:`PoseAnalysis.kind`): regular, a physical Type-2 singularity,
    or a chart singularity (only the coordinates degenerate). A str whose ``str()`` and
    format are its value, as JSON and the text outputs hold it."""

    REGULAR = "regular"
    PHYSICAL = "physical"
    CHART = "chart"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


@dataclass(frozen=True)
class PoseAnalysis:
    """Everything rrps says about one pose (:func:`analyse_pose`): the actuated
    coordinates q, A and B (paper Eq. 7), det A, rank A, the kind ('regular', 'physical'
    or 'chart'), the classification, what the mechanism adds
    (:func:`rrps.protocol.pose_details`; the 3-(rR)PS: its platform's p and R and the
    leg-plane residual) and, at a physical pose, the unit vector spanning the chart-free
    J's smallest singular direction (the 3-(rR)PS: the gained twist (omega b; v); else
    empty)."""

    q: np.ndarray
    A: np.ndarray
    B: np.ndarray
    det_A: float
    rank_A: int
    kind: PoseKind
    point: SingularPoint
    details: dict
    null_twist: tuple = ()
    model: object = field(default=None, repr=False, compare=False)  #: what was analysed

    def to_dict(self) -> dict:
        """JSON-ready, SI: q with its names and units (the mechanism's, else q_1.. in the
        actuators' unit), A, B, det_A, rank_A, kind, twist_measure, what the mechanism adds
        (:attr:`details`) and, off regular poses, null_vector."""
        d = dict(self.details)
        n = len(self.q)
        unit = actuator_units(self.model)[0] if self.model is not None else "m"
        out = {
            **d,
            "q": self.q.tolist(),
            "q_names": list(d.get("q_names") or [f"q_{i + 1}" for i in range(n)]),
            "q_units": list(d.get("q_units") or [unit] * n),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "det_A": self.det_A,
            "rank_A": self.rank_A,
            "kind": self.kind.value,
            "twist_measure": self.point.twist_measure,
        }
        if self.kind is not PoseKind.REGULAR:
            out["null_vector"] = list(self.point.null_vector)
        return out

    def plot(self):
        """The mechanism at this pose (:func:`rrps.plotting.plot_mechanism`).

        Returns
        -------
        matplotlib.figure.Figure
        """
        if self.model is None:
            raise ValueError("this analysis holds no model to draw (see analyse_pose)")
        return plotting().plot_mechanism(self.model, self)


def _kind(rank: int, n: int, point: SingularPoint) -> PoseKind:
    """'regular' at full rank; else 'chart' where only the chart degenerates (or the
    model cannot say it does not), else 'physical'.

    A = -B J_act E: with the chart E regular, a rank-deficient A means J is
    (near-)singular, even where J's own ratio is a few times the tolerance (A and J are
    scaled differently); only a degenerate chart makes it a chart singularity.
    """
    if rank == n:
        return PoseKind.REGULAR
    chart = point.kind == "chart" and point.chart_degenerate is not False
    return PoseKind.CHART if chart else PoseKind.PHYSICAL


@shared
def analyse_pose(
    mech, x, tol: Tolerances | None = None, what: str = "x is unreachable"
) -> PoseAnalysis:
    """Pose, actuated coordinates, Jacobians and singularity kind at one x.

    @@model
    x : array_like, shape (n,)
        Output coordinates (rad; m for lengths).
    tol : Tolerances, optional
        ``tol.rank`` for rank A and the kind.
    what : str
        Opens the error message of an unreachable x.

    Returns
    -------
    PoseAnalysis

    Raises
    ------
    rrps.errors.InputError
        x is outside the actuators' strokes (the model's ``check_stroke``).
    """
    model = as_model(mech)
    x = np.asarray(x, float)
    q = np.asarray(model.check_stroke(x, what), float)
    A = np.asarray(model.jacobian_A(x), float)
    sv = np.linalg.svd(A, compute_uv=False)
    rank = int(np.sum(sv > (tol or TOLERANCES).rank * sv[0]))
    info = classify(model, x, tol=tol)
    kind = _kind(rank, len(x), info)
    twist = (info.null_twist or _null_twist(model, x)) if kind == "physical" else ()
    return PoseAnalysis(
        q,
        A,
        -np.diag(np.asarray(model.force_factor(x, q), float)),
        float(np.linalg.det(A)),
        rank,
        kind,
        info,
        pose_details(model, x),
        twist,
        model,
    )


@shared
def path_taylor(
    mech: Mechanism, x0, direction, order: int = MAX_ORDER, radius: float = 0.5, points: int = 64
) -> np.ndarray:
    """Taylor coefficients of det A along a line through x0.

    @@mech
    x0 : array_like, shape (3,)
    direction : array_like, shape (3,)
    order : int
        The highest coefficient, k = 0..order.
    radius : float
        Radius of Cauchy's circle in s.
    points : int
        Trapezoid nodes on it (one FFT).

    Returns
    -------
    ndarray, shape (order + 1,)
        c_k = (1/k!) d^k/ds^k det A(x0 + s e) at s = 0.

    Notes
    -----
    det A along a line is entire in s, so the aliasing error falls like
    radius^points / points!; the rounding error is about 1e-16 max|det A| / radius^k.
    """
    return line_taylor(lambda xs: kin.det_A_complex(mech, xs), x0, direction, order, radius, points)


def line_taylor(
    det, x0, direction, order: int = MAX_ORDER, radius: float = 0.5, points: int = 64
) -> np.ndarray:
    """Taylor coefficients of any det along a line (:func:`path_taylor`'s formula).

    Parameters
    ----------
    det : callable
        Complex poses (M, n) -> complex det A (M,), holomorphic.
    x0, direction : array_like, shape (n,)
    order, radius, points
        As in :func:`path_taylor`.

    Returns
    -------
    ndarray, shape (order + 1,)
    """
    z = radius * np.exp(2j * np.pi * np.arange(points) / points)
    xs = np.asarray(x0, dtype=complex)[None, :] + z[:, None] * np.asarray(direction, float)
    c = np.fft.fft(det(xs)) / points
    return np.real(c[: order + 1]) / radius ** np.arange(order + 1)


#: zeros of det A closer than this fraction of the path's half-length count as one
CLUSTER = TOLERANCES.cluster
#: the half-length the local analysis (Cauchy circle, cluster window) uses at most: det A
#: is entire but grows like exp(|Im s|) off the real line, so on a wider circle rounding
#: swamps its Taylor coefficients (a +-720 deg path used to report no zero at all)
HALF_CAP = math.pi / 2


def root_cluster(c: np.ndarray, radius: float, window: float) -> tuple[float, int]:
    """The mean and the number of the roots of a polynomial near 0.

    Parameters
    ----------
    c : ndarray
        Coefficients, ascending powers, from a circle of ``radius``.
    radius : float
    window : float
        Roots within this distance of 0 count.

    Returns
    -------
    ds : float
        Their mean (0 if none).
    k : int
        Their number: the order of the zero (0 if none).

    Notes
    -----
    Coefficients below 1e-13 of the largest, each scaled by radius^j, are dropped. For a
    zero of order k the roots form a cluster of k (a multiple root splits under
    rounding); their mean, far more accurate than any one, locates it.
    """
    w = np.abs(c) * radius ** np.arange(len(c))
    c = np.where(w < 1e-13 * np.max(w), 0.0, c)
    nz = np.nonzero(c)[0]
    if len(nz) == 0 or nz[-1] == 0:
        return 0.0, 0
    roots = np.roots(c[: nz[-1] + 1][::-1])
    near = roots[np.abs(roots) < window]
    if len(near) == 0:
        return 0.0, 0
    return float(np.mean(near).real), int(len(near))


def _refuse_singular_path(model, path: LinePath, xs: np.ndarray, tol) -> None:
    """Refuse a path that lies in det A = 0 (sigma_min/sigma_max of A below ``tol.rank``
    at every grid point of the workspace, e.g. theta = 0 in a ZXZ chart), naming the kind
    there, and a path wholly outside the workspace (A is NaN there)."""
    A = model.jacobian_A(xs)
    inside = np.all(np.isfinite(A), axis=(-2, -1))
    if not inside.any():
        raise InputError(
            "vary is out of range: the whole path is outside the workspace; vary another "
            "coordinate or fix this one elsewhere",
            "vary",
        )
    sv = np.linalg.svd(A[inside], compute_uv=False)
    if np.all(sv[:, -1] <= tol.rank * sv[:, 0]):
        kind = classify(model, xs[inside][len(sv) // 2], tol=tol).kind
        raise SingularPose(
            "the whole path",
            kind,
            f"det A = 0 at every point of it (rank A < {len(path.fixed)}), so it has no "
            "isolated singular points; vary another "
            "coordinate or fix this one elsewhere",
        )


@dataclass(frozen=True)
class Along:
    """A motion s -> x(s), s in [lo, hi], as the zero scanner (:func:`scan_zeros`) sees it.

    Attributes
    ----------
    lo, hi : float
        The range of s (a path coordinate, rad or m; or time, s).
    x : callable
        s (N,) -> poses (N, 3).
    det : callable
        s (N,) -> det A at x(s), (N,).
    slope : callable
        s (N,) -> d(det A)/ds, (N,).
    taylor : callable
        (s0, r) -> the Taylor coefficients of det A in powers of s - s0, from a Cauchy
        circle of radius r (ascending, at least MAX_ORDER + 1 of them).
    radius : callable
        s0 -> that radius r; zeros within 2 ``tol.cluster`` r of each other are one
        (``tol.cluster`` of the half-length on a line path, where r is half of it).
    """

    lo: float
    hi: float
    x: Callable
    det: Callable
    slope: Callable
    taylor: Callable
    radius: Callable


def line_along(mech, path: LinePath, det: Callable | None = None) -> Along:
    """The :class:`Along` of a one-coordinate path (s: the coordinate).

    Parameters
    ----------
    mech : Mechanism or rrps.protocol.MechanismModel
        Its model's ``det_A`` (real or complex poses) and ``det_A_derivative``.
    path : LinePath
    det : callable, optional
        Poses (N, 3) -> det A (N,), if not the kinematics kernel's (the planner passes the
        compiled kernel's, so that its knots sit on that kernel's zeros).

    Returns
    -------
    Along
        det A by the kinematics kernel, its Taylor coefficients by :func:`path_taylor` on
        a circle of half the path's half-length (at most HALF_CAP / 2).
    """
    half = min(0.5 * (path.hi - path.lo), HALF_CAP)
    model = as_model(mech)
    det_any, deriv = model.det_A, model.det_A_derivative

    def slope(v):
        xs = path.x(v)
        return deriv(xs, np.broadcast_to(path.direction, xs.shape))

    det = det or det_any
    return Along(
        path.lo,
        path.hi,
        path.x,
        lambda v: det(path.x(v)),
        slope,
        lambda s0, r: line_taylor(det_any, path.x(s0), path.direction, radius=r),
        lambda s0: 0.5 * half,
    )


def _candidates(al: Along, s: np.ndarray, d: np.ndarray) -> list[tuple[float, bool]]:
    """Where det A may vanish: (s, located by a sign change of det A)."""

    def f(v: float) -> float:
        return float(al.det(np.array([v]))[0])

    def fd(v: float) -> float:
        return float(al.slope(np.array([v]))[0])

    scale = float(np.max(np.abs(d)))
    out = [(float(v), False) for v in s[d == 0.0]]
    for j in np.nonzero(d[:-1] * d[1:] < 0)[0]:
        if f(s[j]) * f(s[j + 1]) < 0:
            out.append((brentq(f, s[j], s[j + 1], xtol=1e-15, rtol=1e-15, maxiter=200), True))
        else:  # a sign change of rounding noise at a zero of even order
            out.append((float(s[j] if abs(d[j]) < abs(d[j + 1]) else s[j + 1]), False))
    dd = al.slope(s)
    for j in np.nonzero(dd[:-1] * dd[1:] < 0)[0]:  # zeros of even order: |det A| minimal
        if min(abs(d[j]), abs(d[j + 1])) > 1e-3 * scale:
            continue
        if fd(s[j]) * fd(s[j + 1]) < 0:
            out.append((brentq(fd, s[j], s[j + 1], xtol=1e-15, rtol=1e-15, maxiter=200), False))
        else:
            out.append((float(s[j] if abs(d[j]) < abs(d[j + 1]) else s[j + 1]), False))
    return sorted(out)


def scan_zeros(
    al: Along,
    samples: int = 4001,
    tol: Tolerances | None = None,
    skip: Callable[[float], bool] | None = None,
    max_located: int | None = None,
) -> list[tuple[float, int]]:
    """Every zero of det A along a motion, with its order: rrps' one zero scanner (used by
    :func:`find_singularities`, the planner's check of its motions and the report).

    Parameters
    ----------
    al : Along
        The motion.
    samples : int
        Grid points of the scan over [lo, hi].
    tol : Tolerances, optional
        ``tol.cluster`` (see :class:`Along`); default :data:`rrps.defaults.TOLERANCES`.
    skip : callable, optional
        s -> True for candidates to leave out (the planner's own knots).
    max_located : int, optional
        Locate at most this many; the rest are returned at their grid point, order 0.

    Returns
    -------
    list of (float, int)
        (s, order) in increasing s.

    Notes
    -----
    Candidates: grid points where det A is exactly 0, sign changes of det A and, for zeros
    of even order, sign changes of d(det A)/ds where |det A| < 1e-3 max|det A|. The order
    is the number of roots of the Taylor polynomial of det A in the cluster window
    (:func:`root_cluster`); a simple zero is located by Brent's method on det A (to
    1e-15), any other by the cluster's mean (Brent's root of a flat multiple zero is off
    by rounding^(1/k)). A candidate with no root in its
    window, or with |det A| > 1e-9 max|det A| at the zero, is not a zero.
    """
    tol = tol or TOLERANCES
    s = np.linspace(al.lo, al.hi, samples)
    d = al.det(s)
    scale = float(np.max(np.abs(d)))
    found: list[tuple[float, int]] = []
    for c, bracketed in _candidates(al, s, d):
        if skip is not None and skip(c):
            continue
        r = al.radius(c)
        window = 2 * tol.cluster * r
        if found and abs(c - found[-1][0]) < window:
            continue
        if max_located is not None and len(found) >= max_located:
            found.append((c, 0))
            continue
        ds, k = root_cluster(al.taylor(c, r), r, window)
        s_star = c if bracketed and k == 1 else c + ds  # Brent is exact at simple zeros
        if k == 0 or abs(float(al.det(np.array([s_star]))[0])) > 1e-9 * scale:
            continue
        if not al.lo - 1e-12 <= s_star <= al.hi + 1e-12:
            continue
        if found and abs(s_star - found[-1][0]) < window:
            continue
        if abs(s_star) < 2e-13 * r:
            s_star = 0.0  # below the location's accuracy: print 0, not -1e-17
        found.append((s_star, k))
    return found


@shared
def find_singularities(
    mech, path: LinePath, samples: int = 4001, tol: Tolerances | None = None
) -> list[SingularPoint]:
    """Every zero of det A along a one-coordinate path, with its order, null vector and kind.

    @@model
    path : LinePath
        The coordinate that varies, its range and the fixed values.
    samples : int
        Grid points of the scan.
    tol : Tolerances, optional
        ``tol.cluster`` (zeros closer than this fraction of the half-length are one) and
        ``tol.rank`` (the kind); default :data:`rrps.defaults.TOLERANCES`.

    Returns
    -------
    list of SingularPoint
        In path order.

    Raises
    ------
    rrps.errors.SingularPose
        The whole path lies in det A = 0.

    Notes
    -----
    :func:`scan_zeros` on :func:`line_along`, then :func:`classify` at each zero.
    """
    tol, model = tol or TOLERANCES, as_model(mech)
    _refuse_singular_path(model, path, path.x(np.linspace(path.lo, path.hi, samples)), tol)
    found = scan_zeros(line_along(model, path), samples, tol)
    return [classify(model, path.x(v), order=k, value=v, tol=tol) for v, k in found]


# --------------------------------------------------------------------------- maps
class MapStatus(str, enum.Enum):
    """Whether every sample of a map has a value (:attr:`MapData.status`)."""

    COMPLETE = "every sample has a value"
    PARTIAL = "some samples lie outside the workspace or the stroke"


@dataclass(frozen=True)
class MapData:
    """Data behind a singularity figure.

    kind: 'orientation' (a 2-D slice of x around a path), 'workspace' (Config I/II
    singular surface in the paper's tetrahedron frame) or 'cartesian' (Config III surface in
    the base frame). ``columns`` names the columns of ``table`` (rows = samples); ``meta``
    holds labels, the path and the singular points found on it.
    """

    kind: str
    columns: tuple[str, ...]
    table: np.ndarray
    meta: dict

    @property
    def status(self) -> MapStatus:
        """COMPLETE, or PARTIAL where samples have no value (outside the workspace or the
        stroke: an empty cell in the CSV)."""
        full = bool(np.all(np.isfinite(np.asarray(self.table, float))))
        return MapStatus.COMPLETE if full else MapStatus.PARTIAL

    def to_dict(self) -> dict:
        """JSON-ready: kind, title, columns, samples, status, the coordinates on its axes
        (an orientation slice's ``u_name``, ``v_name``) and the singular points found on
        its path (:meth:`SingularPoint.to_dict`)."""
        axes = {k: self.meta[k] for k in ("u_name", "v_name") if k in self.meta}
        return {
            "kind": self.kind,
            "title": self.meta.get("title", ""),
            "columns": list(self.columns),
            "samples": int(len(self.table)),
            "status": self.status.value,
            **axes,
            "points": list(self.meta.get("points", [])),
        }

    def to_csv(self) -> str:
        """The table, a column per name of ``columns`` (SI units; empty cells where a
        sample has no value)."""
        return csv_text(self.columns, self.table)

    def plot(self):
        """The map as a figure (:func:`rrps.plotting.plot_map`).

        Returns
        -------
        matplotlib.figure.Figure
        """
        return plotting().plot_map(self)


def _slice_grid(path: LinePath, other: int, other_range, n: int):
    """(U, V, X) of a 2-D slice: the path coordinate against ``other`` on an n x n grid,
    the remaining coordinates at the path's fixed values; X (n, n, dim)."""
    u = np.linspace(path.lo, path.hi, n)
    v = np.linspace(other_range[0], other_range[1], n)
    U, Vv = np.meshgrid(u, v, indexing="xy")
    X = np.broadcast_to(np.asarray(path.fixed, float), U.shape + (len(path.fixed),)).copy()
    X[..., path.index] = U
    X[..., other] = Vv
    return U, Vv, X


@shared
def orientation_map(
    mech: Mechanism,
    path: LinePath,
    other: int | None = None,
    other_range: tuple[float, float] | None = None,
    n: int = 241,
) -> MapData:
    """det A and the physical det J on a 2-D slice: the path coordinate against another.

    @@mech
    path : LinePath
    other : int, optional
        The second coordinate (default psi; z in Config III).
    other_range : (float, float), optional
        Its range (default the path's, or a stroke-wide z range).
    n : int
        Grid points per axis.

    Returns
    -------
    MapData
        Columns u, v, detA, detJ; the zero set of detA holds every Type-2 and chart
        singularity, that of detJ only the physical ones (paper Figs. 6b, 11a-14a).
    """
    if other is None:  # psi (Configs I, II) or z (III) against the path; phi if z varies
        other = 2 if path.index != 2 else 0
    if other_range is None:
        c = path.fixed[other]
        if mech.config.chart_kind is ChartKind.TILT and other == 2:
            other_range = (max(1e-3, c - 0.15), c + 0.15)
        else:
            other_range = (c - math.pi / 2, c + math.pi / 2)
    meta = {"title": mech.config.label(), "chart": mech.config.chart}
    return _slice_map(as_model(mech), path, other, other_range, n, None, False, meta)


@shared
def model_map(
    model,
    path: LinePath,
    other: int,
    other_range: tuple[float, float],
    n: int = 241,
    tol: Tolerances | None = None,
) -> MapData:
    """det A and the chart-free det J of any model on a 2-D slice, with its workspace: the
    ``orientation`` map of a described mechanism (the five-bar's or the 3-RPR's singular
    loci).

    Parameters
    ----------
    model : rrps.protocol.MechanismModel
    path : LinePath
        The first axis and the other coordinates' values.
    other : int
        The second axis.
    other_range : (float, float)
        Its range (rad or m).
    n : int
        Grid points per axis.
    @tol_rank

    Returns
    -------
    MapData
        Kind 'orientation' (u, v, detA, detJ; NaN outside the workspace or the stroke);
        ``meta['points']``: the zeros of det A on the path and their kinds;
        ``meta['lengths']``: the coordinates in m.
    """
    names, units = model.coordinate_names, model.coordinate_units
    meta = {
        "title": model.describe()["mechanism"] + ": det A = 0 in the workspace",
        "lengths": [c for c, un in zip(names, units) if un == "m"],
    }
    return _slice_map(model, path, other, other_range, n, tol, True, meta)


def _slice_map(model, path, other, other_range, n, tol, mask: bool, meta: dict) -> MapData:
    """The 'orientation' map of :func:`orientation_map` and :func:`model_map`: det A and
    the chart-free det J on the slice, NaN outside the workspace or the stroke with
    ``mask``; ``meta`` adds to the slice's own (shape, axes, the path's singular points)."""
    if other == path.index:
        raise InputError(f"map axis = {other} is out of range: must differ from the path's")
    U, Vv, X = _slice_grid(path, other, other_range, n)
    flat = X.reshape(-1, X.shape[-1])
    keep = np.ones(len(flat), bool)
    if mask:
        q = model.inverse_kinematics(flat)
        keep = np.all(np.isfinite(q) & (q >= model.stroke[0]) & (q <= model.stroke[1]), axis=1)
    dA, dJ = np.full(len(flat), np.nan), np.full(len(flat), np.nan)
    dA[keep], dJ[keep] = model.det_A(flat[keep]), physical_det(model, flat[keep])
    names = tuple(model.coordinate_names)
    pts = find_singularities(model, path, tol=tol)
    return MapData(
        "orientation",
        ("u", "v", "detA", "detJ"),
        np.column_stack([U.ravel(), Vv.ravel(), dA, dJ]),
        {
            "shape": (n, n),
            "u_name": names[path.index],
            "v_name": names[other],
            "u_index": path.index,
            "v_index": other,
            "path_other_value": path.fixed[other],
            "points": [p.to_dict() for p in pts],
            **meta,
        },
    )


@dataclass(frozen=True)
class PathMaps:
    """The maps of one path (:func:`path_maps`): the orientation slice, det A and the
    chart-free measure along the path (``s``, ``det``, ``measure`` on 1201 points), and
    the workspace (Configs I, II) or Cartesian (III) surface, with the path drawn on it
    (``surface.meta['path_xyz']``)."""

    orientation: MapData
    s: np.ndarray
    det: np.ndarray
    measure: np.ndarray
    surface: MapData


@shared
def path_maps(
    mech: Mechanism,
    path: LinePath,
    other: int | None = None,
    resolution: int = 241,
    quick: bool = False,
) -> PathMaps:
    """Every map of a path (``rrps map``).

    @@mech
    path : LinePath
    other : int, optional
        The slice's second coordinate.
    resolution : int
        Grid points per axis of the slice.
    quick : bool
        Coarser surfaces (24 or 40 points per axis instead of 32 or 48).

    Returns
    -------
    PathMaps
    """
    om = orientation_map(mech, path, other=other, n=resolution)
    s = np.linspace(path.lo, path.hi, 1201)
    xs = path.x(s)
    physical = np.array([p["x"] for p in om.meta["points"] if p["kind"] == "physical"])
    if mech.config.chart_kind is ChartKind.ZXZ:
        surf = workspace_map(mech, n=24 if quick else 32)
        where = lambda x: tetra_coordinates(mech, x)
    else:
        surf = cartesian_map(mech, n=40 if quick else 48)
        where = lambda x: kin.pose(mech, x).p
    surf.meta["path_xyz"] = where(xs[::10]).tolist()
    surf.meta["singular_xyz"] = where(physical).tolist() if len(physical) else []
    return PathMaps(om, s, kin.det_A(mech, xs), physical_measure(as_model(mech), xs), surf)


def _zero_crossings(values: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """Linear interpolation of the sign changes of ``values`` along each grid axis.

    values (n0, n1, n2); coords (n0, n1, n2, k) -> points (m, k).
    """
    out = []
    for ax in range(3):
        a = np.moveaxis(values, ax, 0)
        c = np.moveaxis(coords, ax, 0)
        v0, v1 = a[:-1], a[1:]
        mask = v0 * v1 < 0
        w = v0[mask] / (v0[mask] - v1[mask])
        out.append(c[:-1][mask] + w[:, None] * (c[1:][mask] - c[:-1][mask]))
    return np.concatenate(out, axis=0) if out else np.zeros((0, coords.shape[-1]))


def plane_section(verts: np.ndarray, faces: np.ndarray, normal, offset: float = 0.0) -> np.ndarray:
    """Where a triangle mesh crosses the plane normal . p = offset.

    Parameters
    ----------
    verts : ndarray, shape (V, 3)
    faces : ndarray of int, shape (F, 3)
    normal : array_like, shape (3,)
        The plane's normal (any length).
    offset : float
        In units of ``verts`` times |normal|.

    Returns
    -------
    ndarray, shape (S, 2, 3)
        One segment per triangle that the plane cuts (linear interpolation on its edges).
    """
    d = np.asarray(verts, float) @ np.asarray(normal, float) - offset
    F = np.asarray(faces, int)
    pts, cut = [], []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        da, db = d[F[:, a]], d[F[:, b]]
        m = da * db < 0
        w = np.where(m, da / np.where(m, da - db, 1.0), 0.0)
        pts.append(verts[F[:, a]] + w[:, None] * (verts[F[:, b]] - verts[F[:, a]]))
        cut.append(m)
    crossed, pts_ = np.stack(cut, axis=1), np.stack(pts, axis=1)
    two = crossed.sum(axis=1) == 2
    return (
        np.stack([p[c][:2] for p, c in zip(pts_[two], crossed[two])])
        if two.any()
        else np.zeros((0, 2, 3))
    )


def plane_projection(surface: MapData, normal, offset: float = 0.0) -> dict:
    """A surface map seen on a plane (paper Fig. 6a: the plane y - z = 0): the mesh's
    section by it, and the path, its singular points and the tetrahedron's vertices
    projected onto it, in plane coordinates (u, v) along two unit vectors e_u, e_v.

    Parameters
    ----------
    surface : MapData
        A workspace or Cartesian map (:func:`workspace_map`, :func:`cartesian_map`) with
        ``meta['mesh']`` and ``meta['path_xyz']``.
    normal : array_like, shape (3,)
    offset : float
        The plane is normal . p = offset, m (with ``normal`` normalised).

    Returns
    -------
    dict
        ``section`` (S, 2, 2), ``path`` (N, 2), ``singular`` (K, 2), ``vertices`` (4, 2) or
        (0, 2), all m; ``e_u``, ``e_v`` (3,); ``path_off_plane_m``: the path's largest
        distance from the plane.
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    e_u = np.eye(3)[int(np.argmin(np.abs(n)))]
    e_u = e_u - (e_u @ n) * n
    e_u /= np.linalg.norm(e_u)
    e_v = np.cross(n, e_u)
    e_v = -e_v if e_v.sum() < 0 else e_v
    uv = lambda P: np.asarray(P, float).reshape(-1, 3) @ np.stack([e_u, e_v]).T  # noqa: E731
    verts, faces = surface.meta["mesh"]
    seg = plane_section(np.asarray(verts), np.asarray(faces), n, offset)
    path = np.asarray(surface.meta.get("path_xyz", []), float).reshape(-1, 3)
    return {
        "section": uv(seg.reshape(-1, 3)).reshape(-1, 2, 2),
        "path": uv(path),
        "singular": uv(surface.meta.get("singular_xyz", [])),
        "vertices": uv(surface.meta.get("vertices", [])),
        "e_u": e_u,
        "e_v": e_v,
        "path_off_plane_m": float(np.max(np.abs(path @ n - offset))) if len(path) else float("nan"),
    }


@shared
def tetra_coordinates(mech: Mechanism, x) -> np.ndarray:
    """Coordinates of the paper's moving-frame origin P' = P - R (0, 0, b cot beta)
    along the paper's axes (our t_2, t_3, t_1), origin Q.

    @@mech
    x : array_like, shape (..., 3)
        Output coordinates (rad; m for Config III's z).

    Returns
    -------
    ndarray, shape (..., 3)
        c_j = t_j . (P' - Q), m.

    Notes
    -----
    At beta = atan(sqrt 2) they are (a - b R'_jj)/sin(beta), so by Horn's theorem on the
    diagonals of rotation matrices the workspace is exactly the tetrahedron with vertices
    (a - b v)/sin(beta), v in {(1,1,1), (1,-1,-1), (-1,1,-1), (-1,-1,1)} (Fig. 5).
    """
    P = kin.pose(mech, x)
    h = mech.params.b / math.tan(mech.config.beta)
    Pp = P.p - P.R[..., :, 2] * h
    t = mech.t_axes[[1, 2, 0]]
    return (Pp - mech.intersection_point) @ t.T


@shared
def tetra_vertices(mech: Mechanism) -> np.ndarray:
    """The workspace tetrahedron's vertices in :func:`tetra_coordinates`.

    @@mech

    Returns
    -------
    ndarray, shape (4, 3)
        m.
    """
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    return (mech.params.a - mech.params.b * v) / math.sin(mech.config.beta)


def _so3_axes(n: int) -> tuple[np.ndarray, ...]:
    return (
        np.linspace(-math.pi, math.pi, 2 * n),
        np.linspace(1e-3, math.pi - 1e-3, n),
        np.linspace(-math.pi, math.pi, 2 * n),
    )


def _grid(axes: tuple[np.ndarray, ...]) -> np.ndarray:
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def iso_mesh(
    values: np.ndarray, axes: tuple[np.ndarray, ...], step: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """The zero level set of a function sampled on a uniform grid, as a triangle mesh
    (marching cubes, :func:`skimage.measure.marching_cubes`).

    Parameters
    ----------
    values : ndarray, shape (n0, n1, n2)
        The samples, e.g. det J (:func:`rrps.protocol.physical_det`).
    axes : tuple of three ndarray
        The grid's coordinates along each axis (uniform spacing), shapes (n0,), (n1,), (n2,).
    step : int
        Marching cubes' step in samples: 2 gives about a quarter of the triangles.

    Returns
    -------
    verts : ndarray, shape (V, 3)
        The vertices in the grid's coordinates (linear interpolation between samples).
    faces : ndarray of int, shape (F, 3)
        Vertex indices of each triangle. Both are empty when ``values`` has no zero.
    """
    from skimage.measure import marching_cubes

    v = np.asarray(values, float)
    if not (np.nanmin(v) < 0 < np.nanmax(v)):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)
    lo = np.array([a[0] for a in axes])
    h = np.array([a[1] - a[0] for a in axes])
    verts, faces, _, _ = marching_cubes(v, level=0.0, spacing=tuple(h), step_size=step)
    return verts + lo, faces.astype(int)


@shared
def workspace_map(mech: Mechanism, n: int = 48) -> MapData:
    """The physical singularity surface of Configs I/II inside the workspace (paper Fig. 5).

    @@mech
    n : int
        Grid size: SO(3) is sampled on a 2n x n x 2n ZXZ grid.

    Returns
    -------
    MapData
        Points x, y, z (m, the paper's axes, :func:`tetra_coordinates`) where det J
        changes sign; ``meta['mesh']``, the surface as a triangle mesh (vertices (V, 3) in
        the same axes, faces (F, 3), :func:`iso_mesh`).
    """
    if mech.config.chart_kind is not ChartKind.ZXZ:
        raise InputError("workspace map is out of range: Configurations I and II only")
    axes = _so3_axes(n)
    X = _grid(axes)
    dJ = physical_det(as_model(mech), X)
    pts_x = _zero_crossings(dJ, X)
    coords = tetra_coordinates(mech, pts_x) if len(pts_x) else np.zeros((0, 3))
    verts, faces = iso_mesh(dJ, axes, step=MESH_STEP)
    mesh = (tetra_coordinates(mech, verts) if len(verts) else verts, faces)
    return MapData(
        "workspace",
        ("x", "y", "z"),
        coords,
        {"title": mech.config.label(), "vertices": tetra_vertices(mech).tolist(), "mesh": mesh},
    )


@shared
def cartesian_map(
    mech: Mechanism, z_range: tuple[float, float] = (0.05, 0.45), n: int = 64
) -> MapData:
    """Config III's physical singularity surface in Cartesian space (paper Fig. 16a).

    @@mech
    z_range : (float, float)
        m.
    n : int
        Grid size: (phi, theta, z) on 2n x n x n, theta in (0, pi/2].

    Returns
    -------
    MapData
        Platform centres p = (x, y, z), m, where det J changes sign; ``meta['mesh']``,
        the surface as a triangle mesh of platform centres (:func:`iso_mesh`).
    """
    if mech.config.chart_kind is not ChartKind.TILT:
        raise InputError("cartesian map is out of range: Configuration III only")
    axes = (
        np.linspace(-math.pi, math.pi, 2 * n),
        np.linspace(1e-3, math.pi / 2, n),
        np.linspace(z_range[0], z_range[1], n),
    )
    X = _grid(axes)
    dJ = physical_det(as_model(mech), X)
    pts_x = _zero_crossings(dJ, X)
    p = kin.pose(mech, pts_x).p if len(pts_x) else np.zeros((0, 3))
    verts, faces = iso_mesh(dJ, axes, step=MESH_STEP)
    mesh = (kin.pose(mech, verts).p if len(verts) else verts, faces)
    return MapData("cartesian", ("x", "y", "z"), p, {"title": mech.config.label(), "mesh": mesh})
