"""Mechanism parameters and configuration (the first stage of the pipeline).

Everything here is plain data: frozen dataclasses with the paper's Table 1 as defaults
(Machines 2023, 11(3), 361), the configuration angles alpha and beta, and the base and
platform geometry that follows from them (``docs/conventions.md``, "Frames and
geometry"). SI units and radians throughout; the CLI converts degrees at its edge.

Loading parameters from TOML lives in :mod:`rrps.params_io`, so this module never touches
files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import Enum
from functools import cached_property
from typing import NamedTuple

import numpy as np

from rrps.errors import BadValue, CheckFailed, InputError

__all__ = [
    "ALPHA_II_RANGE_DEG",
    "leg_axes",
    "MIXED_DET_MIN",
    "BETA_ORTHOGONAL",
    "BETA_RANGE_DEG",
    "ChartKind",
    "Geometry",
    "CheckFailed",
    "Configuration",
    "InputError",
    "Mechanism",
    "PARAM_RANGES",
    "Params",
    "finite_number",
    "moving_mass",
    "perturbed",
]

#: beta = atan(sqrt 2) = 54.7356 deg: in Configuration I the three revolute axes t_i are
#: then mutually orthogonal (spec, "Frames and geometry").
BETA_ORTHOGONAL = math.atan(math.sqrt(2.0))


#: allowed range (lo, hi, unit) of every parameter: every model inside it is one that MuJoCo
#: accepts (masses and inertias above its minimum, a platform mesh of positive volume) and
#: whose numbers stay far from overflow. Stated in docs/commands.md.
PARAM_RANGES = {
    "a": (0.01, 10.0, "m"),
    "b": (0.005, 10.0, "m"),
    "m_p": (1e-4, 1e4, "kg"),
    "t_p": (1e-4, 1.0, "m"),
    "m_1": (1e-4, 1e4, "kg"),
    "m_2": (1e-4, 1e4, "kg"),
    "e_1": (1e-3, 10.0, "m"),
    "e_2": (1e-3, 10.0, "m"),
    "d_1": (1e-3, 1.0, "m"),
    "d_2": (1e-3, 1.0, "m"),
    "g": (0.0, 100.0, "m/s^2"),
    "q_min": (0.0, 10.0, "m"),
    "q_max": (0.0, 10.0, "m"),
}

#: Configuration II's alpha, deg: closer to 0 or 90 it would be Configurations I or III
#: in all but name. beta, deg: at 0 or 90 the leg planes' normals t_i are dependent.
ALPHA_II_RANGE_DEG = (0.01, 89.99)
BETA_RANGE_DEG = (1.0, 89.0)


def finite_number(v) -> bool:
    """Whether v is a real number a float can hold.

    Parameters
    ----------
    v : object

    Returns
    -------
    bool
        False for bool, NaN, inf, non-numbers and ints too large for a float.
    """
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _check(cond: bool, name: str, value: object, allowed: str) -> None:
    if not cond:
        raise BadValue(name, value, allowed)


@dataclass(frozen=True)
class Params:
    """Design parameters of the 3-(rR)PS (paper Table 1; SI units).

    Attributes:
        a: circumradius of the base, m.
        b: circumradius of the moving platform, m.
        m_p: platform mass, kg.
        t_p: platform thickness, m.
        m_1: mass of the lower leg body (turns about t_i at A_i), kg.
        m_2: mass of the upper leg body (slides along u_i, carries B_i), kg.
        e_1: distance A_i -> centre of mass of the lower body, m.
        e_2: distance B_i -> centre of mass of the upper body, m.
        d_1: diameter of the lower body (solid rod), m.
        d_2: diameter of the upper body (solid rod), m.
        g: gravitational acceleration along -z, m/s^2.
        q_min, q_max: actuator stroke, m. Not in the paper; the defaults (0.05 m, 0.6 m)
            contain every pose of its Section 5 and mark poses outside as unreachable.

    Table 1 labels m_1 "piston" and m_2 "cylinder"; the spec's bodies (lower body of length
    2 e_1 at A_i, upper body of length 2 e_2 ending at B_i) are what the toolkit uses.
    """

    a: float = 0.25
    b: float = 0.125
    m_p: float = 1.5
    t_p: float = 0.01
    m_1: float = 0.166
    m_2: float = 0.166
    e_1: float = 0.09
    e_2: float = 0.1
    d_1: float = 0.01
    d_2: float = 0.015
    g: float = 10.0
    q_min: float = 0.05
    q_max: float = 0.6

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            _check(finite_number(v), f.name, v, "a finite number")
            object.__setattr__(self, f.name, float(v))
        for name, (lo, hi, unit) in PARAM_RANGES.items():
            v = getattr(self, name)
            _check(lo <= v <= hi, name, v, f"{lo:g} to {hi:g} {unit}")
        _check(self.q_max > self.q_min, "q_max", self.q_max, f"q_max > q_min = {self.q_min} m")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


CHARTS = ("native", "paper")


class ChartKind(str, Enum):
    """The output chart's kind (one spelling of the fact): ``ZXZ`` (Configurations I and
    II: x = phi, theta, psi, R = F Rz Rx Rz F^T) or ``TILT`` (III: x = phi, theta, z). A
    str enum, so it compares equal to 'zxz' and 'tilt' and serialises as them."""

    ZXZ = "zxz"
    TILT = "tilt"

    def __str__(self) -> str:  # 'tilt' in text on every Python version, not 'ChartKind.TILT'
        return self.value


@dataclass(frozen=True)
class Configuration:
    """The metamorphic joint's setting and the output chart (spec, "Frames and geometry").

    Attributes:
        alpha: rotation of the locked axis s_i, rad, in [0, pi/2]. 0 is Configuration I,
            pi/2 is Configuration III, anything between is Configuration II.
        beta: angle OQA_i, rad, in (0, pi/2). Plays no part in Configuration III.
        chart: ``"native"`` (the spec's ZXZ or tilt chart in the base frame) or
            ``"paper"`` (the paper's own chart: Configuration I at beta = atan(sqrt 2),
            R = F Rz Rx Rz F^T with F = [t_2, t_3, t_1]; in Configuration III the paper's
            chart is the native one). At other beta in Configuration I the t_i are not
            orthogonal and the paper defines no chart; rrps generalises it as F's first
            column t_2, second t_3 made orthogonal to t_2 (Gram-Schmidt), third their cross
            product, so theta along phi = psi = 0 is again a rotation about leg 2's revolute
            axis (the paper's path), and at atan(sqrt 2) F is exactly [t_2, t_3, t_1].
        alphas: one alpha per leg, rad, each in [0, pi/2], or None. Three equal
            values give that configuration (alphas becomes None); otherwise the
            configuration is ``mixed``: name 'mixed', the native ZXZ chart (x = (phi, theta,
            psi), p from the three leg-plane constraints, which needs the t_i independent,
            |det [t_i]| >= MIXED_DET_MIN), and ``alpha`` holds leg 1's value. Build one with
            :meth:`per_leg`.
    """

    alpha: float = 0.0
    beta: float = BETA_ORTHOGONAL
    chart: str = "native"
    alphas: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.alphas is not None:
            self._set_alphas()
        for name in ("alpha", "beta"):
            v = getattr(self, name)
            _check(finite_number(v), name, v, "a finite angle")
            object.__setattr__(self, name, float(v))
        # Snap the end values so that "III" is exactly alpha = pi/2.
        if abs(self.alpha) <= 1e-12:
            object.__setattr__(self, "alpha", 0.0)
        if abs(self.alpha - math.pi / 2) <= 1e-12:
            object.__setattr__(self, "alpha", math.pi / 2)
        deg = math.degrees(self.alpha)
        lo, hi = ALPHA_II_RANGE_DEG
        _check(
            self.alphas is not None or self.alpha in (0.0, math.pi / 2) or lo <= deg <= hi,
            "alpha",
            deg,
            f"0 (I), {lo:g} to {hi:g} (II) or 90 (III) deg",
        )
        lo, hi = BETA_RANGE_DEG
        _check(
            lo <= math.degrees(self.beta) <= hi,
            "beta",
            math.degrees(self.beta),
            f"{lo:g} to {hi:g} deg",
        )
        _check(self.chart in CHARTS, "chart", self.chart, f"one of {', '.join(CHARTS)}")
        if self.alphas is not None:
            self._check_mixed()
        if self.chart == "paper" and self.name == "II":
            raise InputError(
                "chart = 'paper' is out of range: the paper's chart is defined for "
                "Configurations I and III only"
            )

    def _set_alphas(self) -> None:
        """Per-leg alphas: each in [0, pi/2] (ends snapped); all equal collapses to that
        configuration (alphas None), otherwise alpha holds leg 1's value."""
        assert self.alphas is not None  # set by the caller
        v = tuple(self.alphas)
        _check(
            len(v) == 3 and all(finite_number(a) for a in v),
            "alpha",
            v,
            "three finite angles, one per leg",
        )
        snap = tuple(
            0.0 if abs(a) <= 1e-12 else math.pi / 2 if abs(a - math.pi / 2) <= 1e-12 else float(a)
            for a in v
        )
        for a in snap:
            _check(0.0 <= a <= math.pi / 2, "alpha", math.degrees(a), "0 to 90 deg per leg")
        same = max(snap) - min(snap) <= 1e-12
        object.__setattr__(self, "alphas", None if same else snap)
        object.__setattr__(self, "alpha", snap[0])

    def _check_mixed(self) -> None:
        """A mixed configuration: the native chart, and revolute axes t_i that span space
        (p follows from the leg-plane constraints, which need them independent)."""
        if self.chart != "native":
            raise InputError(
                f"chart = {self.chart!r} is out of range: a mixed configuration "
                "(per-leg alpha) has the native chart only"
            )
        g = 2 * np.pi * np.arange(3) / 3
        e_r = np.stack([np.cos(g), np.sin(g), np.zeros(3)], axis=1)
        e_t = np.stack([-np.sin(g), np.cos(g), np.zeros(3)], axis=1)
        t = leg_axes(np.array(self.alphas), self.beta, e_r, e_t)
        if abs(np.linalg.det(t)) < MIXED_DET_MIN:
            deg = ", ".join(f"{math.degrees(a):g}" for a in self.alphas or ())
            raise InputError(
                f"alpha = {deg} is out of range: its revolute axes t_i are "
                f"(nearly) dependent, |det [t_i]| < {MIXED_DET_MIN:g}"
            )

    @classmethod
    def per_leg(cls, alphas, beta: float | None = None, chart: str = "native") -> Configuration:
        """A configuration from one alpha per leg (rad): Configuration I, II or III when the
        three are equal, a mixed one otherwise (native chart, beta default atan(sqrt 2)).

        Parameters
        ----------
        alphas : sequence of three float
            rad, each in [0, pi/2].
        beta : float, optional
            rad.
        chart : str

        Returns
        -------
        Configuration
        """
        c = cls(0.0, BETA_ORTHOGONAL if beta is None else beta, chart, tuple(alphas))
        if c.alphas is not None:
            return c
        name = "I" if c.alpha == 0.0 else "III" if c.alpha == math.pi / 2 else "II"
        return cls.named(name, c.alpha, beta, chart)

    @property
    def leg_alphas(self) -> tuple[float, float, float]:
        """alpha_i per leg, rad (three equal values outside a mixed configuration)."""
        return self.alphas if self.alphas is not None else (self.alpha,) * 3

    @classmethod
    def named(
        cls, name: str, alpha: float | None = None, beta: float | None = None, chart: str = "native"
    ) -> Configuration:
        """Configuration I, II or III by name (angles in rad).

        I: alpha = 0, beta defaults to atan(sqrt 2). II: alpha and beta default to 30 deg.
        III: alpha = 90 deg (beta is kept but plays no part).
        """
        key = str(name).strip().upper()
        for field_name, v in (("alpha", alpha), ("beta", beta)):
            _check(v is None or finite_number(v), field_name, v, "a finite angle")
        if key == "I":
            if alpha is not None and abs(alpha) > 1e-12:
                raise InputError(
                    f"alpha = {math.degrees(alpha):.10g} is out of range: Configuration I has "
                    "alpha = 0 deg"
                )
            return cls(0.0, BETA_ORTHOGONAL if beta is None else beta, chart)
        if key == "II":
            a = math.radians(30.0) if alpha is None else alpha
            lo, hi = ALPHA_II_RANGE_DEG
            _check(
                lo <= math.degrees(a) <= hi,
                "alpha",
                math.degrees(a),
                f"Configuration II has {lo:g} to {hi:g} deg",
            )
            return cls(a, math.radians(30.0) if beta is None else beta, chart)
        if key == "III":
            if alpha is not None and abs(alpha - math.pi / 2) > 1e-12:
                raise InputError(
                    f"alpha = {math.degrees(alpha):.10g} is out of range: Configuration III "
                    "has alpha = 90 deg"
                )
            return cls(math.pi / 2, BETA_ORTHOGONAL if beta is None else beta, chart)
        raise InputError(f"config = {name!r} is out of range: one of I, II, III")

    @property
    def name(self) -> str:
        """'I', 'II', 'III', or 'mixed' (per-leg alpha, not all equal)."""
        if self.alphas is not None:
            return "mixed"
        if self.alpha == 0.0:
            return "I"
        if self.alpha == math.pi / 2:
            return "III"
        return "II"

    @property
    def chart_kind(self) -> ChartKind:
        """:class:`ChartKind`: TILT in Configuration III, ZXZ otherwise."""
        return ChartKind.TILT if self.name == "III" else ChartKind.ZXZ

    @property
    def kernel(self) -> str:
        """The key of the kernels that serve this chart: the chart kind's value ('zxz' for
        both ZXZ charts, whose frame F of :attr:`Mechanism.chart_frame` is an input, or
        'tilt'). One kernel per kind keeps the number of compilations down."""
        return self.chart_kind.value

    @property
    def coordinate_names(self) -> tuple[str, str, str]:
        return (
            ("phi", "theta", "z") if self.chart_kind is ChartKind.TILT else ("phi", "theta", "psi")
        )

    def label(self) -> str:
        if self.alphas is not None:
            deg = ", ".join(f"{math.degrees(a):.4g}" for a in self.alphas)
            return (
                f"Mixed configuration (alpha = {deg} deg, beta = {math.degrees(self.beta):.6g} deg)"
            )
        if self.name == "III":
            return "Configuration III (alpha = 90 deg)"
        return (
            f"Configuration {self.name} (alpha = {math.degrees(self.alpha):.4g} deg, "
            f"beta = {math.degrees(self.beta):.6g} deg)"
        )


#: smallest |det [t_1; t_2; t_3]| of a mixed configuration (unit t_i): below it the
#: leg-plane constraints no longer fix the platform centre
MIXED_DET_MIN = 1e-3


def leg_axes(alphas: np.ndarray, beta: float, e_r: np.ndarray, e_t: np.ndarray) -> np.ndarray:
    """t_i = cos(alpha_i) (sin(beta) e_r,i + cos(beta) e_z) + sin(alpha_i) e_t,i (spec),
    exactly e_t,i where alpha_i = pi/2.

    Parameters
    ----------
    alphas : ndarray, shape (3,)
        rad.
    beta : float
        rad.
    e_r, e_t : ndarray, shape (3, 3)
        Radial and tangential unit vectors of the legs (rows).

    Returns
    -------
    ndarray, shape (3, 3)
        One unit axis per row.
    """
    ez = np.array([0.0, 0.0, 1.0])
    c, s_ = np.cos(alphas)[:, None], np.sin(alphas)[:, None]
    t = c * (np.sin(beta) * e_r + np.cos(beta) * ez) + s_ * e_t
    right = np.asarray(alphas) == np.pi / 2
    t[right] = e_t[right]
    return t


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


class Geometry(NamedTuple):
    """What the numeric kernels know of a mechanism (base frame, m), one row per leg.

    A NamedTuple, so JAX treats it as a pytree of arrays and numba-facing code reads it
    by name."""

    base: np.ndarray  #: (3, 3) base joints A_i
    platform: np.ndarray  #: (3, 3) platform joints b_i in the platform frame
    axes: np.ndarray  #: (3, 3) the revolute axes t_i
    plane_inv: np.ndarray  #: (3, 3) inverse of the leg-plane system (rows t_i)
    radius: np.ndarray  #: () the platform radius b
    frame: np.ndarray  #: (3, 3) the chart frame F (identity for the native chart)


@dataclass(frozen=True)
class Mechanism:
    """A mechanism: parameters plus configuration, with the geometry derived from them.

    All arrays are (3, 3) with one row per leg i = 1, 2, 3 (our numbering; the paper's
    leg j is our leg j + 1). Base frame, metres.
    """

    params: Params = field(default_factory=Params)
    config: Configuration = field(default_factory=Configuration)

    @cached_property
    def gammas(self) -> np.ndarray:
        """Leg angles gamma_i = 2 pi (i - 1) / 3, rad, shape (3,)."""
        return 2 * np.pi * np.arange(3) / 3

    @cached_property
    def e_r(self) -> np.ndarray:
        g = self.gammas
        return np.stack([np.cos(g), np.sin(g), np.zeros(3)], axis=1)

    @cached_property
    def e_t(self) -> np.ndarray:
        g = self.gammas
        return np.stack([-np.sin(g), np.cos(g), np.zeros(3)], axis=1)

    @cached_property
    def base_points(self) -> np.ndarray:
        """A_i = a e_r,i, m, shape (3, 3)."""
        return self.params.a * self.e_r

    @cached_property
    def platform_points(self) -> np.ndarray:
        """b_i = b e_r,i in the platform frame, m, shape (3, 3)."""
        return self.params.b * self.e_r

    @cached_property
    def s_axes(self) -> np.ndarray:
        """Locked first axes s_i = -cos(beta) e_r,i + sin(beta) e_z, shape (3, 3)."""
        be = self.config.beta
        ez = np.array([0.0, 0.0, 1.0])
        return -np.cos(be) * self.e_r + np.sin(be) * ez

    @cached_property
    def t_axes(self) -> np.ndarray:
        """Revolute axes t_i(alpha_i, beta), unit, shape (3, 3) (:func:`leg_axes`)."""
        return leg_axes(np.array(self.config.leg_alphas), self.config.beta, self.e_r, self.e_t)

    @cached_property
    def chart_frame(self) -> np.ndarray:
        """F: R = F Rz(phi) Rx(theta) Rz(psi) F^T. Identity in the native chart;
        [t_2, t_3, t_1] as columns in the paper's Configuration I chart (spec)."""
        if self.config.chart == "paper" and self.config.name == "I":
            t = self.t_axes
            e1 = _unit(t[1])
            e2 = _unit(t[2] - (t[2] @ e1) * e1)  # Gram-Schmidt: t_3 made orthogonal to t_2
            return np.stack([e1, e2, np.cross(e1, e2)], axis=1)
        return np.eye(3)

    @cached_property
    def plane_matrix_inv(self) -> np.ndarray:
        """inv([t_1; t_2; t_3]) for p from the leg-plane constraints (Configs I and II)."""
        if self.config.name == "III":
            return np.full((3, 3), np.nan)
        return np.linalg.inv(self.t_axes)

    @cached_property
    def intersection_point(self) -> np.ndarray:
        """Q = (0, 0, -a cot beta), where the t_i lines meet in Configuration I."""
        return np.array([0.0, 0.0, -self.params.a / math.tan(self.config.beta)])

    def describe(self) -> dict:
        """The mechanism, configuration and parameters, JSON-ready (the protocol's
        ``describe``: ``mechanism`` is the name titles and outputs use).

        Returns
        -------
        dict
            ``mechanism`` (the configuration's label), ``chart``, ``configuration`` (name,
            alpha_deg, alphas_deg, beta_deg, chart) and ``params`` (Table 1's fields).
        """
        cfg = self.config
        return {
            "mechanism": cfg.label(),
            "chart": cfg.chart,
            "configuration": {
                "name": cfg.name,
                "alpha_deg": math.degrees(cfg.alpha),
                "alphas_deg": [math.degrees(a) for a in cfg.leg_alphas],
                "beta_deg": math.degrees(cfg.beta),
                "chart": cfg.chart,
            },
            "params": dict(self.params.__dict__),
        }

    def geometry(self) -> Geometry:
        """The arrays the numeric kernels take (:class:`Geometry`, a JAX pytree)."""
        return Geometry(
            self.base_points,
            self.platform_points,
            self.t_axes,
            self.plane_matrix_inv,
            np.array(self.params.b),
            self.chart_frame,
        )


def moving_mass(params: Params) -> float:
    """m_p + 3 (m_1 + m_2): the platform and the three legs' two bodies, kg.

    Parameters
    ----------
    params : Params

    Returns
    -------
    float
    """
    return float(params.m_p + 3.0 * (params.m_1 + params.m_2))


#: the parameters a perturbed mechanism draws anew: relative (masses, the sizes behind the
#: inertias, the centres of mass) and absolute in m (the joint circles' radii)
PERTURB_RELATIVE = ("m_p", "m_1", "m_2", "t_p", "d_1", "d_2", "e_1", "e_2")
PERTURB_GEOMETRY = ("a", "b")


def perturbed(params: Params, rng: np.random.Generator, rel: float, geometry: float) -> Params:
    """A mechanism as built, not as modelled.

    Parameters
    ----------
    params : Params
        The model's parameters.
    rng : numpy.random.Generator
    rel : float
        Each of PERTURB_RELATIVE (masses, the sizes behind the inertias, the centres of
        mass) is multiplied by (1 + rel u).
    geometry : float
        Each of PERTURB_GEOMETRY (a, b) gets geometry u added, m.

    Returns
    -------
    Params
        u uniform in [-1, 1], independent; clipped to PARAM_RANGES.
    """
    kw = dict(params.__dict__)
    for k in PERTURB_RELATIVE:
        kw[k] = kw[k] * (1 + rel * rng.uniform(-1, 1))
    for k in PERTURB_GEOMETRY:
        kw[k] = kw[k] + geometry * rng.uniform(-1, 1)
    for k, (lo, hi, _) in PARAM_RANGES.items():
        kw[k] = min(max(kw[k], lo), hi)
    return Params(**kw)
