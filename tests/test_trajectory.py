"""Polynomial motions (rrps.trajectory): the polynomial through the knots' conditions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rrps.model import InputError
from rrps.trajectory import Constraint, PolynomialMotion, polynomial_through


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.2, 1.0), min_size=1, max_size=3),
       st.lists(st.floats(-3, 3), min_size=24, max_size=24))
def test_polynomial_meets_every_condition(gaps, vals):
    """Position, velocity, acceleration and jerk at every knot are met, and the degree is
    the number of conditions minus one (paper Section 4.2: 12 conditions, degree 11)."""
    times = np.concatenate([[0.0], np.cumsum(gaps)])
    cons, it = [], iter(vals)
    for t in times:
        for order in range(4):
            cons.append(Constraint(float(t), order, (next(it), 0.0, 0.5)))
    m = polynomial_through(cons)
    assert m.degree == len(cons) - 1
    scale = max(1.0, max(abs(v) for v in vals))
    for c in cons:
        got = m.derivative(np.array([c.t]), c.order)[0]
        assert np.allclose(got, c.value, atol=1e-8 * scale * 10 ** c.order)


def test_recentred_and_power_coefficients_are_the_same_polynomial():
    rng = np.random.default_rng(1)
    m = PolynomialMotion(rng.normal(size=(12, 3)), 0.0, 2.0, 0.7)
    t = np.linspace(0, 2, 9)
    r = m.recentred(1.3)
    assert np.allclose(r.derivative(t), m.derivative(t), rtol=1e-12, atol=1e-12)
    pc = m.power_coefficients()
    plain = PolynomialMotion(pc, 0.0, 2.0, 0.0)
    assert np.allclose(plain.derivative(t, 2), m.derivative(t, 2), rtol=1e-10, atol=1e-10)
    # jet at the centre: the coefficients times k!
    j = r.jet(1.3, 4)
    assert np.allclose(j / [[math.factorial(k)] for k in range(5)], r.coefficients[:5])


def test_complex_times_are_the_analytic_continuation():
    m = PolynomialMotion(np.array([[1.0, 2, 3], [0.5, -1, 0], [0.1, 0, 2]]), 0, 1)
    z = 0.3 + 0.2j
    want = np.array([1 + 0.5 * z + 0.1 * z * z, 2 - z, 3 + 2 * z * z])
    assert np.allclose(m.derivative(np.array([z]))[0], want)


def test_duplicate_condition_is_refused():
    with pytest.raises(InputError, match="two conditions"):
        polynomial_through([Constraint(0.0, 0, (0, 0, 0)), Constraint(0.0, 0, (1, 0, 0))])
