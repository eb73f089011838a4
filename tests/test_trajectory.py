"""Polynomial motions (rrps.trajectory): the polynomial through the knots' conditions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rrps.rrps3.model import InputError
from rrps.trajectory import Constraint, PolynomialMotion, polynomial_through


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.2, 1.0), min_size=1, max_size=3),
    st.lists(st.floats(-3, 3), min_size=24, max_size=24),
)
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
        assert np.allclose(got, c.value, atol=1e-8 * scale * 10**c.order)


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


# --------------------------------------------------------------------------- splines
@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.05, 1.0), min_size=1, max_size=4),
    st.integers(1, 4),
    st.integers(0, 2**31 - 1),
)
def test_hermite_spline_hits_every_jet_and_is_C_m(gaps, m, seed):
    """The C^m spline takes x .. x^(m) at every breakpoint from both sides, each piece has
    degree 2m+1, and it is linear in the jets."""
    from rrps.trajectory import hermite_spline

    tb = np.concatenate([[0.0], np.cumsum(gaps)])
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(len(tb), m + 1, 3))
    sp = hermite_spline(tb, J)
    assert sp.degree == 2 * m + 1 and sp.t_start == 0.0
    for i, t in enumerate(tb):
        scale = np.max(np.abs(J)) / min(gaps) ** m
        for side in (-1, 1):
            got = sp.segment(t, side).jet(t, m)
            assert np.allclose(got, J[i], atol=1e-9 * scale)
    J2 = rng.normal(size=J.shape)
    t = np.linspace(0.0, tb[-1], 17)
    a, b = hermite_spline(tb, J)(t)[0], hermite_spline(tb, J2)(t)[0]
    ab = hermite_spline(tb, 2 * J - 3 * J2)(t)[0]
    assert np.allclose(ab, 2 * a - 3 * b, atol=1e-9 * np.max(np.abs(ab)))


def test_hermite_spline_refuses_bad_breakpoints():
    from rrps.trajectory import hermite_spline

    with pytest.raises(InputError, match="breakpoints"):
        hermite_spline([0.0, 0.0, 1.0], np.zeros((3, 4, 3)))
    with pytest.raises(InputError, match="jets"):
        hermite_spline([0.0, 1.0], np.full((2, 4, 3), np.nan))


def test_piecewise_form_of_both_families():
    """piecewise() of a polynomial is one segment in powers of t - t_start; of a spline one
    per piece: evaluating the coefficients reproduces the motion."""
    from rrps.trajectory import hermite_spline

    cons = [
        Constraint(0.0, 0, (0.0, 1.0, 0.0)),
        Constraint(2.0, 0, (1.0, -1.0, 0.5)),
        Constraint(0.0, 1, (0.0, 0.0, 0.0)),
        Constraint(2.0, 1, (0.0, 0.0, 0.0)),
    ]
    rng = np.random.default_rng(1)
    for mo in (
        polynomial_through(cons),
        hermite_spline([0.0, 0.7, 2.0], rng.normal(size=(3, 4, 3))),
    ):
        pw = mo.piecewise()
        tb = np.array(pw["breakpoints"])
        t = np.linspace(0.0, 2.0, 23)
        seg = np.clip(np.searchsorted(tb, t, side="right") - 1, 0, len(tb) - 2)
        for c in range(3):
            val = [np.polyval(pw["coefficients"][s][c][::-1], tt - tb[s]) for s, tt in zip(seg, t)]
            assert np.allclose(val, mo(t)[0][:, c], atol=1e-10)
