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
    diffs = paper.compare_printed("23")
    assert [(d.row, d.col) for d in diffs] == [(2, 1)]


def test_eq23_entry_2_1_correct_value():
    """The paper prints its (1, 3) entry again at (2, 1); the correct entry is
    3 (4 s + 4 c - 2 c2). They agree at theta = 0, so the singularity is unaffected."""
    th = np.linspace(-math.pi, math.pi, 101)
    ours = paper.ours_eq23_layout(th)[:, 1, 0]
    assert np.allclose(ours, 3 * (4 * np.sin(th) + 4 * np.cos(th) - 2 * np.cos(2 * th)), atol=1e-12)
    printed = paper.eq23(th)[:, 1, 0]
    assert abs(printed[50] - ours[50]) < 1e-12  # theta = 0
    assert np.max(np.abs(printed - ours)) == pytest.approx(3 * (1 + math.sqrt(2)), rel=1e-3)


def test_eq34_agrees_except_one_entry():
    # Machines 2023, 11(3), 361, Eq. 34 (Config III, phi = 0, z = 3 sqrt(13)/32)
    diffs = paper.compare_printed("34")
    assert [(d.row, d.col) for d in diffs] == [(2, 1)]


def test_eq34_entry_2_1_is_off_by_a_constant():
    """Paper: + 21 sqrt(3)/4; correct: - 21 sqrt(3)/4 (a constant 21 sqrt(3)/2 apart)."""
    th = np.linspace(-math.pi, math.pi, 101)
    delta = paper.eq34(th)[:, 1, 0] - paper.ours_eq34_layout(th)[:, 1, 0]
    assert np.allclose(delta, 21 * math.sqrt(3) / 2, atol=1e-12)


# --------------------------------------------------------------------------- Section 5 plans
# Machines 2023, 11(3), 361: the 11th-degree polynomials of Eqs. 26, 30, 31, 36, printed to
# three significant figures, against the polynomial through the boundary values the paper
# states (Eqs. 25, 28, 29, 35) with rest at both ends.


@pytest.mark.parametrize("key, tol", [("I_54.7_paper", 0.045), ("III", 0.008)])
def test_eqs_26_36_follow_from_their_boundary_values(key, tol):
    """Eq. 26 within 4.5 % per coefficient (t^4..t^11), Eq. 36 within 0.8 %; the constant
    term is the start angle. Wider than 3-figure rounding: the paper solved with unrounded
    boundary values (the closest ones are within 5 % of Eqs. 25 and 35)."""
    ours = paper.plan_polynomial(key)
    printed = np.array(paper.PAPER_PLANS[key]["printed"])
    rel = np.abs(ours[4:] - printed[4:]) / np.abs(printed[4:])
    assert rel.max() < tol
    assert abs(ours[0] - printed[0]) < 1e-3
    assert np.allclose(ours[1:4], 0, atol=1e-8)
    fit = paper.printed_polynomial_check(key)
    assert np.allclose(fit["fitted_boundary"], paper.PAPER_PLANS[key]["boundary"], rtol=0.15)
    assert fit["fit_max_rel"] < 0.02


@pytest.mark.parametrize("key", ["II_30_30", "II_45_45"])
def test_eqs_30_31_are_for_a_90_degree_path(key):
    """Eqs. 30 and 31 do not follow from Eqs. 28 and 29 on the stated -60..60 deg path
    (constant -1.57 = -90 deg, coefficients 35-40 % off); on -90..90 deg they agree within
    0.7 %."""
    printed = np.array(paper.PAPER_PLANS[key]["printed"])
    stated = paper.plan_polynomial(key)
    assert np.max(np.abs(stated[4:] - printed[4:]) / np.abs(printed[4:])) > 0.3
    alt = paper.plan_polynomial(key, through=(-90.0, 0.0, 90.0))
    assert np.max(np.abs(alt[4:] - printed[4:]) / np.abs(printed[4:])) < 0.007
    assert alt[0] == pytest.approx(printed[0], abs=1e-3)
