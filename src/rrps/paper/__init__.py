"""The paper's printed values (Machines 2023, 11(3), 361) and comparisons with rrps.

Kept in one place so that the regression tests and the reproduction report hold the same
numbers against the toolkit. Everything here is transcribed from the paper's text; where the
paper and a correct computation disagree the comparison says where and by how much, and the
toolkit keeps its own computation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rrps._doc import shared
from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import Configuration, Mechanism

__all__ = [
    "MAP_PATHS",
    "compare_printed",
    "EntryDiff",
    "eq23",
    "EQ23_SCALE",
    "eq34",
    "EQ34_SCALE",
    "EQ34_Z",
    "ours_eq23_layout",
    "ours_eq34_layout",
    "PAPER_LEG_ORDER",
    "paper_paths",
    "plan_polynomial",
    "printed_polynomial_check",
]

#: The paper's leg j is our leg j + 1: paper rows (1, 2, 3) are our rows (2, 3, 1).
PAPER_LEG_ORDER = (1, 2, 0)
#: Eq. 23 has g scaled by 128 (B = -256 diag q), Eq. 34 by 64 (B = -128 diag q).
EQ23_SCALE = 128.0
EQ34_SCALE = 64.0
#: Section 5.3: the Config III path has phi = 0, z = 3 sqrt(13) / 32 m.
EQ34_Z = 3.0 * math.sqrt(13.0) / 32.0
#: ``rrps map``'s default path per configuration (--vary, --fix in CLI units: deg, m):
#: theta over the paper's range (Figs. 6b, 11a-14a), Config III at the Section 5.3 height
MAP_PATHS = {
    "I": ("theta=-90:90", None),
    "II": ("theta=-90:90", None),
    "mixed": ("theta=-90:90", None),
    "III": ("theta=30:90", f"phi=0,z={EQ34_Z!r}"),
}


@shared
def eq23(theta) -> np.ndarray:
    """Paper Eq. 23: A along phi = psi = 0 (Config I, beta = 54.7 deg, the paper's chart).

    @@theta

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows: the paper's legs 1-3; columns (theta, phi, psi).
    """
    t = np.asarray(theta, dtype=float)
    s, c, s2, c2 = np.sin(t), np.cos(t), np.sin(2 * t), np.cos(2 * t)
    z = np.zeros_like(t)
    m = [
        [8 * s - 2 * s2, 4 - 2 * c, -c2 - 1 + 4 * c - s2 + 4 * s],
        [-c2 - 1 + 4 * c - s2 + 4 * s, -2 * c, z - 2],
        [2 * c2 + 4 * s - 4 * c, 2 * s, z],
    ]
    return 3 * np.moveaxis(np.array(m), (0, 1), (-2, -1))


@shared
def eq34(theta) -> np.ndarray:
    """Paper Eq. 34: the two printed rows of A along phi = 0, z = 3 sqrt(13)/32 (Config III).

    @@theta

    Returns
    -------
    ndarray, shape (..., 2, 3)
        Rows: the paper's legs 1, 2 (our legs 2, 3); columns (phi, theta, z).
    """
    t = np.asarray(theta, dtype=float)
    s, c, s2, c2 = np.sin(t), np.cos(t), np.sin(2 * t), np.cos(2 * t)
    r3, r13, r39 = math.sqrt(3), math.sqrt(13), math.sqrt(39)
    m = [
        [
            0.75 * r13 * s + 0.75 * r3 * c2 - 6 * r3 * c + 5.25 * r3,
            0.75 * r39 * c - 0.25 * s2 + 4 * s,
            8 * r3 * s + 12 * r13,
        ],
        [
            0.75 * r13 * s - 0.75 * r3 * c2 + 6 * r3 * c + 5.25 * r3,
            -0.75 * r39 * c - 0.25 * s2 + 4 * s,
            -8 * r3 * s + 12 * r13,
        ],
    ]
    return np.moveaxis(np.array(m), (0, 1), (-2, -1))


@dataclass(frozen=True)
class EntryDiff:
    """One printed entry against rrps over a theta grid: row/column in the paper's layout
    (1-based), the largest |paper - rrps| and where (theta, rad), and the paper's scale."""

    row: int
    col: int
    max_abs_diff: float
    at_theta: float
    rel_to_entry_scale: float


def _diffs(P: np.ndarray, O: np.ndarray, th: np.ndarray, tol: float) -> list[EntryDiff]:
    out = []
    scale = float(np.max(np.abs(O)))
    for i in range(P.shape[1]):
        for j in range(P.shape[2]):
            d = np.abs(P[:, i, j] - O[:, i, j])
            k = int(np.argmax(d))
            if d[k] > tol * scale:
                out.append(EntryDiff(i + 1, j + 1, float(d[k]), float(th[k]), float(d[k] / scale)))
    return out


@shared
def ours_eq23_layout(theta) -> np.ndarray:
    """rrps' A along the paper's Config I path, scaled by 128, in Eq. 23's layout.

    @@theta

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    mech = Mechanism(config=Configuration.named("I", chart="paper"))
    t = np.atleast_1d(np.asarray(theta, dtype=float))
    x = np.stack([0 * t, t, 0 * t], axis=-1)
    A = kin.jacobian_A(mech, x) * EQ23_SCALE
    return A[:, list(PAPER_LEG_ORDER)][:, :, [1, 0, 2]]


@shared
def ours_eq34_layout(theta) -> np.ndarray:
    """rrps' A rows for our legs 2 and 3 along the Config III path, scaled by 64.

    @@theta

    Returns
    -------
    ndarray, shape (..., 2, 3)
    """
    mech = Mechanism(config=Configuration.named("III"))
    t = np.atleast_1d(np.asarray(theta, dtype=float))
    x = np.stack([0 * t, t, 0 * t + EQ34_Z], axis=-1)
    return (kin.jacobian_A(mech, x) * EQ34_SCALE)[:, [1, 2]]


@shared
def compare_printed(eq: str, n: int = 721, tol: float = 1e-9) -> list[EntryDiff]:
    """Entries of the printed Eq. 23 or Eq. 34 that differ from rrps' A.

    Parameters
    ----------
    eq : {'23', '34'}
        The paper's equation (Configuration I's A, or Configuration III's).
    @n_theta,tol_entry

    Returns
    -------
    list of EntryDiff
    """
    printed, ours = {"23": (eq23, ours_eq23_layout), "34": (eq34, ours_eq34_layout)}[eq]
    th = np.linspace(-math.pi, math.pi, n)
    return _diffs(printed(th), ours(th), th, tol)


def paper_paths() -> list[dict]:
    """The paper's Section 5 test paths.

    Returns
    -------
    list of dict
        key, configuration, chart, the varying coordinate (index 1 = theta) with its
        range in rad, the fixed values, and what the paper says of the singularity on it.
    """
    d = math.radians
    return [
        dict(
            key="I_54.7_paper",
            config=Configuration.named("I", chart="paper"),
            lo=d(-90),
            hi=d(90),
            fixed=(0.0, 0.0, 0.0),
            claim="singular at theta = 0 with null vector n = [0, -1, 1] (Eq. 24), "
            "columns (theta, phi, psi)",
            claim_value=0.0,
            figs="Figs. 5, 6, 11",
        ),
        dict(
            key="I_54.7_native",
            config=Configuration.named("I"),
            lo=d(-90),
            hi=d(90),
            fixed=(0.0, 0.0, 0.0),
            claim="(our chart, same home pose) singular at theta = 0",
            claim_value=0.0,
            figs="Fig. 6b",
        ),
        dict(
            key="I_60",
            config=Configuration.named("I", beta=d(60), chart="paper"),
            lo=d(-90),
            hi=d(90),
            fixed=(0.0, 0.0, 0.0),
            claim="singular at theta = 0 (the paper's chart generalised: rotation about "
            "leg 2's revolute axis)",
            claim_value=0.0,
            figs="Fig. 12a",
        ),
        dict(
            key="II_30_30",
            config=Configuration.named("II", alpha=d(30), beta=d(30)),
            lo=d(-60),
            hi=d(60),
            fixed=(0.0, 0.0, 0.0),
            claim="one singularity on the path, at theta = 0",
            claim_value=0.0,
            figs="Fig. 13a",
        ),
        dict(
            key="II_45_45",
            config=Configuration.named("II", alpha=d(45), beta=d(45)),
            lo=d(-60),
            hi=d(60),
            fixed=(0.0, 0.0, 0.0),
            claim="one singularity on the path, at theta = 0",
            claim_value=0.0,
            figs="Fig. 14a",
        ),
        dict(
            key="III",
            config=Configuration.named("III"),
            lo=d(30),
            hi=d(90),
            fixed=(0.0, 0.0, EQ34_Z),
            claim="singular at theta = 60 deg (phi = 0, z = 3 sqrt(13)/32)",
            claim_value=d(60),
            figs="Figs. 16, 17",
        ),
    ]


# --------------------------------------------------------------------------- Section 5 plans
#: The paper's crossing plans: knots (deg) and times (s) of theta, the boundary values at
#: t_s (rate rad/s, accel rad/s^2, jerk rad/s^3; Eqs. 25, 28, 29, 35), the printed 11th-degree
#: polynomials (Eqs. 26, 30, 31, 36; ascending powers of t, rad; the printed "1.22^5" of
#: Eq. 30 read as 1.22e5) and the ADAMS mean absolute errors per leg (N) it reports.
PAPER_PLANS: dict[str, dict[str, Any]] = {
    "I_54.7_paper": dict(
        through=(-90.0, 0.0, 90.0),
        times=(0.0, 1.0, 2.0),
        boundary=(2.46, 3.86, -5.19),
        bc_eq="Eq. 25",
        poly_eq="Eq. 26",
        printed=(-1.57, 0, 0, 0, 74, -284, 480, -450, 260, -86, 15.9, -1.30),
        adams_mae=(0.211, 0.518, 0.891),
        figs="Figs. 8b-11b",
    ),
    "II_30_30": dict(
        through=(-60.0, 0.0, 60.0),
        times=(0.0, 0.5, 1.0),
        boundary=(2.64, 4.89, -251.2),
        bc_eq="Eq. 28",
        poly_eq="Eq. 30",
        printed=(-1.57, 0, 0, 0, 3450, -31100, 1.22e5, -2.67e5, 3.51e5, -2.72e5, 1.16e5, -21000),
        adams_mae=(0.546, 1.073, 1.657),
        figs="Figs. 13b, 15a",
    ),
    "II_45_45": dict(
        through=(-60.0, 0.0, 60.0),
        times=(0.0, 0.5, 1.0),
        boundary=(2.64, 4.51, -192.2),
        bc_eq="Eq. 29",
        poly_eq="Eq. 31",
        printed=(-1.57, 0, 0, 0, 3120, -27800, 1.08e5, -2.36e5, 3.09e5, -2.40e5, 1.02e5, -18500),
        adams_mae=(0.546, 1.073, 1.657),
        figs="Figs. 14b, 15b",
    ),
    "III": dict(
        through=(30.0, 60.0, 90.0),
        times=(0.0, 1.0, 2.0),
        boundary=(1.42, 0.67, 9.1),
        bc_eq="Eq. 35",
        poly_eq="Eq. 36",
        printed=(0.524, 0, 0, 0, -57.3, 290, -616, 703, -477, 190, -41.2, 3.79),
        adams_mae=(0.106, 0.381, 0.373),
        figs="Fig. 17b",
    ),
}


def plan_polynomial(key: str, boundary=None, through=None) -> np.ndarray:
    """The 11th-degree polynomial the paper's Eqs. 26, 30, 31, 36 should be.

    Parameters
    ----------
    key : str
        A key of PAPER_PLANS.
    boundary : (float, float, float), optional
        Rate, accel, jerk at t_s (default: the paper's).
    through : sequence of float, optional
        The knots, deg (default: the paper's).

    Returns
    -------
    ndarray, shape (12,)
        Ascending coefficients (rad, powers of t in s), with zero rate, acceleration
        and jerk at both ends.
    """
    from rrps.trajectory import Constraint, polynomial_through

    p = PAPER_PLANS[key]
    bc = p["boundary"] if boundary is None else boundary
    thr = p["through"] if through is None else through
    t0, ts, tf = p["times"]
    cons = [Constraint(t, 0, (0.0, math.radians(v), 0.0)) for t, v in zip(p["times"], thr)]
    for t in (t0, tf):
        cons += [Constraint(t, o, (0.0, 0.0, 0.0)) for o in (1, 2, 3)]
    cons += [Constraint(ts, o, (0.0, v, 0.0)) for o, v in zip((1, 2, 3), bc)]
    return polynomial_through(cons).power_coefficients()[:, 1]


def printed_polynomial_check(key: str) -> dict:
    """How a printed polynomial meets its own stated conditions.

    Parameters
    ----------
    key : str
        A key of PAPER_PLANS.

    Returns
    -------
    dict
        theta at the knots (deg) and rate, accel, jerk at t_s from the printed
        coefficients, beside the stated values; and the boundary values whose polynomial
        is closest to the printed one in least squares over the coefficients of
        t^4..t^11 (linear in them).
    """
    p = PAPER_PLANS[key]
    c = np.array(p["printed"], float)
    poly = np.polynomial.Polynomial(c)
    ts = p["times"][1]
    at_knots = [math.degrees(poly(t)) for t in p["times"]]
    ders = [float(poly.deriv(o)(ts)) for o in (1, 2, 3)]
    base = plan_polynomial(key, (0.0, 0.0, 0.0))
    cols = [
        plan_polynomial(key, tuple(1.0 if i == j else 0.0 for i in range(3))) - base
        for j in range(3)
    ]
    M = np.array(cols).T[4:]
    w = 1.0 / np.maximum(np.abs(c[4:]), 1e-12)  # relative least squares
    bc_fit = np.linalg.lstsq(M * w[:, None], (c[4:] - base[4:]) * w, rcond=None)[0]
    fit = base + np.array(cols).T @ bc_fit
    return {
        "theta_at_knots_deg": at_knots,
        "stated_knots_deg": list(p["through"]),
        "derivatives_at_ts": ders,
        "stated_boundary": list(p["boundary"]),
        "fitted_boundary": bc_fit.tolist(),
        "fit_max_rel": float(np.max(np.abs(fit[4:] - c[4:]) / np.abs(c[4:]))),
    }
