"""The paper's printed values (Machines 2023, 11(3), 361) and comparisons with rrps.

Kept in one place so that the regression tests and the reproduction report hold the same
numbers against the toolkit. Everything here is transcribed from the paper's text; where the
paper and a correct computation disagree the comparison says where and by how much, and the
toolkit keeps its own computation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rrps import kinematics as kin
from rrps.model import Configuration, Mechanism

__all__ = [
    "EQ23_SCALE",
    "EQ34_SCALE",
    "EQ34_Z",
    "PAPER_LEG_ORDER",
    "EntryDiff",
    "compare_eq23",
    "compare_eq34",
    "eq23",
    "eq34",
    "paper_paths",
]

#: The paper's leg j is our leg j + 1: paper rows (1, 2, 3) are our rows (2, 3, 1).
PAPER_LEG_ORDER = (1, 2, 0)
#: Eq. 23 has g scaled by 128 (B = -256 diag q), Eq. 34 by 64 (B = -128 diag q).
EQ23_SCALE = 128.0
EQ34_SCALE = 64.0
#: Section 5.3: the Config III path has phi = 0, z = 3 sqrt(13) / 32 m.
EQ34_Z = 3.0 * math.sqrt(13.0) / 32.0


def eq23(theta) -> np.ndarray:
    """Paper Eq. 23: A along phi = psi = 0 (Config I, beta = 54.7 deg, paper's chart),
    rows = paper legs 1-3, columns (theta, phi, psi). Shape (..., 3, 3)."""
    t = np.asarray(theta, dtype=float)
    s, c, s2, c2 = np.sin(t), np.cos(t), np.sin(2 * t), np.cos(2 * t)
    z = np.zeros_like(t)
    m = [
        [8 * s - 2 * s2, 4 - 2 * c, -c2 - 1 + 4 * c - s2 + 4 * s],
        [-c2 - 1 + 4 * c - s2 + 4 * s, -2 * c, z - 2],
        [2 * c2 + 4 * s - 4 * c, 2 * s, z],
    ]
    return 3 * np.moveaxis(np.array(m), (0, 1), (-2, -1))


def eq34(theta) -> np.ndarray:
    """Paper Eq. 34: the two printed rows of A along phi = 0, z = 3 sqrt(13)/32 (Config
    III), rows = paper legs 1, 2 (our legs 2, 3), columns (phi, theta, z). (..., 2, 3)."""
    t = np.asarray(theta, dtype=float)
    s, c, s2, c2 = np.sin(t), np.cos(t), np.sin(2 * t), np.cos(2 * t)
    r3, r13, r39 = math.sqrt(3), math.sqrt(13), math.sqrt(39)
    m = [
        [0.75 * r13 * s + 0.75 * r3 * c2 - 6 * r3 * c + 5.25 * r3,
         0.75 * r39 * c - 0.25 * s2 + 4 * s, 8 * r3 * s + 12 * r13],
        [0.75 * r13 * s - 0.75 * r3 * c2 + 6 * r3 * c + 5.25 * r3,
         -0.75 * r39 * c - 0.25 * s2 + 4 * s, -8 * r3 * s + 12 * r13],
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


def ours_eq23_layout(theta) -> np.ndarray:
    """rrps' A along the paper's Config I path, scaled by 128, in Eq. 23's layout."""
    mech = Mechanism(config=Configuration.named("I", chart="paper"))
    t = np.atleast_1d(np.asarray(theta, dtype=float))
    x = np.stack([0 * t, t, 0 * t], axis=-1)
    A = kin.jacobian_A(mech, x) * EQ23_SCALE
    return A[:, list(PAPER_LEG_ORDER)][:, :, [1, 0, 2]]


def ours_eq34_layout(theta) -> np.ndarray:
    """rrps' A rows for our legs 2 and 3 along the Config III path, scaled by 64."""
    mech = Mechanism(config=Configuration.named("III"))
    t = np.atleast_1d(np.asarray(theta, dtype=float))
    x = np.stack([0 * t, t, 0 * t + EQ34_Z], axis=-1)
    return (kin.jacobian_A(mech, x) * EQ34_SCALE)[:, [1, 2]]


def compare_eq23(n: int = 721, tol: float = 1e-9) -> list[EntryDiff]:
    """Entries of Eq. 23 that differ from rrps over theta in [-pi, pi]."""
    th = np.linspace(-math.pi, math.pi, n)
    return _diffs(eq23(th), ours_eq23_layout(th), th, tol)


def compare_eq34(n: int = 721, tol: float = 1e-9) -> list[EntryDiff]:
    """Entries of Eq. 34 that differ from rrps over theta in [-pi, pi]."""
    th = np.linspace(-math.pi, math.pi, n)
    return _diffs(eq34(th), ours_eq34_layout(th), th, tol)


def paper_paths() -> list[dict]:
    """The paper's Section 5 test paths: name, configuration, chart, the varying
    coordinate (index 1 = theta) with its range in rad, the fixed values, and what the
    paper says of the singularity on it."""
    d = math.radians
    return [
        dict(key="I_54.7_paper", config=Configuration.named("I", chart="paper"),
             lo=d(-90), hi=d(90), fixed=(0.0, 0.0, 0.0),
             claim="singular at theta = 0 with null vector n = [0, -1, 1] (Eq. 24), "
                   "columns (theta, phi, psi)", claim_value=0.0, figs="Figs. 5, 6, 11"),
        dict(key="I_54.7_native", config=Configuration.named("I"),
             lo=d(-90), hi=d(90), fixed=(0.0, 0.0, 0.0),
             claim="(our chart, same home pose) singular at theta = 0", claim_value=0.0,
             figs="Fig. 6b"),
        dict(key="I_60", config=Configuration.named("I", beta=d(60)),
             lo=d(-90), hi=d(90), fixed=(0.0, 0.0, 0.0),
             claim="singular at theta = 0", claim_value=0.0, figs="Fig. 12a"),
        dict(key="II_30_30", config=Configuration.named("II", alpha=d(30), beta=d(30)),
             lo=d(-60), hi=d(60), fixed=(0.0, 0.0, 0.0),
             claim="one singularity on the path, at theta = 0", claim_value=0.0,
             figs="Fig. 13a"),
        dict(key="II_45_45", config=Configuration.named("II", alpha=d(45), beta=d(45)),
             lo=d(-60), hi=d(60), fixed=(0.0, 0.0, 0.0),
             claim="one singularity on the path, at theta = 0", claim_value=0.0,
             figs="Fig. 14a"),
        dict(key="III", config=Configuration.named("III"),
             lo=d(30), hi=d(90), fixed=(0.0, 0.0, EQ34_Z),
             claim="singular at theta = 60 deg (phi = 0, z = 3 sqrt(13)/32)",
             claim_value=d(60), figs="Figs. 16, 17"),
    ]
