"""The paper's printed Jacobians (Eqs. 23 and 34) against rrps.

Regression tests: each pins the paper's expression where it agrees with rrps (to 1e-12
relative) and, where the paper is wrong, pins the correct value with the size of the error.
"""

import math

import numpy as np
import pytest

from rrps import paper


def test_eq23_agrees_except_one_entry():
    # Machines 2023, 11(3), 361, Eq. 23 (Config I, beta = 54.7 deg, phi = psi = 0)
    diffs = paper.compare_eq23()
    assert [(d.row, d.col) for d in diffs] == [(2, 1)]


def test_eq23_entry_2_1_correct_value():
    """The paper prints its (1, 3) entry again at (2, 1); the correct entry is
    3 (4 s + 4 c - 2 c2). They agree at theta = 0, so the singularity is unaffected."""
    th = np.linspace(-math.pi, math.pi, 101)
    ours = paper.ours_eq23_layout(th)[:, 1, 0]
    assert np.allclose(ours, 3 * (4 * np.sin(th) + 4 * np.cos(th) - 2 * np.cos(2 * th)),
                       atol=1e-12)
    printed = paper.eq23(th)[:, 1, 0]
    assert abs(printed[50] - ours[50]) < 1e-12  # theta = 0
    assert np.max(np.abs(printed - ours)) == pytest.approx(3 * (1 + math.sqrt(2)), rel=1e-3)


def test_eq34_agrees_except_one_entry():
    # Machines 2023, 11(3), 361, Eq. 34 (Config III, phi = 0, z = 3 sqrt(13)/32)
    diffs = paper.compare_eq34()
    assert [(d.row, d.col) for d in diffs] == [(2, 1)]


def test_eq34_entry_2_1_is_off_by_a_constant():
    """Paper: + 21 sqrt(3)/4; correct: - 21 sqrt(3)/4 (a constant 21 sqrt(3)/2 apart)."""
    th = np.linspace(-math.pi, math.pi, 101)
    delta = paper.eq34(th)[:, 1, 0] - paper.ours_eq34_layout(th)[:, 1, 0]
    assert np.allclose(delta, 21 * math.sqrt(3) / 2, atol=1e-12)
