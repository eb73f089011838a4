"""The crossing conditions of a zero of any order as linear rows in the time law's jet
(rrps.planning.jetrows), against the time-domain conditions of rrps.crossing, and the
proof that no motion along a path crosses where those rows leave only s-dot = 0."""

import json
import math

import numpy as np
import pytest

from rrps import crossing as cr
from rrps.cli import run
from rrps.errors import NoCrossing
from rrps.planning import plan, single_dof_knots
from rrps.planning.jetrows import condition_rows, path_series, prove_no_crossing
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, Mechanism
from rrps.sweeps.design import Design

D = math.radians
E_THETA = np.array([0.0, 1.0, 0.0])
#: Configuration I in the paper's chart: theta = 0 is a zero of order 2 along theta
I_PAPER = Mechanism(config=Configuration.named("I", chart="paper"))
#: a sweep design (examples/sweep_small.toml): Configuration I, beta 45 deg, a = 0.22 m;
#: its reference path (theta at phi = 60, psi = -60 deg) meets det A = 0 at theta = 0
#: with a zero of order 4 (3 physical, 1 from the ZXZ chart)
SWEEP_I = Design((0.0, 0.0, 0.0), 45.0, (("a", 0.22), ("m_p", 1.0))).mechanism()
SWEEP_X = np.array([D(60), 0.0, D(-60)])


def _time_conditions(mech, x0, jet_s, k):
    """The time-domain conditions (rrps.crossing) at t = 0 for the motion x0 + s(t) e with
    s-derivatives jet_s = (s-dot, s-ddot, ...) at 0."""
    jet = np.zeros((len(jet_s) + 1, 3))
    jet[0] = x0
    jet[1:, 1] = jet_s
    tay = cr.motion_taylor(mech, cr.jet_motion(0.0, jet), 0.0, order=k + 1, radius=0.02)
    return cr.conditions(mech, tay, "general", 2.0, k=k)


def _time_jet(b0, alphas, m):
    """The s-derivatives at t = 0 of the law s-ddot = a(s), a(s) = sum alpha_l s^l, from
    s-dot^2 = b0 (power series of s(t), m derivatives)."""
    c = np.zeros(m + 1)
    c[1] = math.sqrt(b0)
    for n in range(m - 1):  # (n+2)(n+1) c_(n+2) = [t^n] a(s(t))
        s_pow, acc = np.zeros(m + 1), np.zeros(m + 1)
        s_pow[0] = 1.0
        for al in alphas:
            acc += al * s_pow
            s_pow = np.convolve(s_pow, c)[: m + 1]
        c[n + 2] = acc[n] / ((n + 2) * (n + 1))
    return np.array([c[j] * math.factorial(j) for j in range(1, m + 1)])


def test_the_rows_agree_with_the_time_domain_conditions():
    """Configuration I (paper chart), theta = 0, a zero of order 2: the rows say
    sigma_1 = 0 needs s-ddot = 0 there (and leave s-dot free); a jet meeting the rows meets
    rrps.crossing's conditions on the time Taylor series, and one with s-ddot = 0.5 rad/s^2
    breaks sigma_1 = 0 there too."""
    model = as_model(I_PAPER)
    ser = path_series(model, np.zeros(3), E_THETA, 3)
    assert abs(ser.delta[2]) > 1e-6 and np.max(np.abs(ser.delta[:2])) < 1e-15
    M, c = condition_rows(ser, 2)
    good = np.array([2.5**2, 0.0, 0.3])  # b0, alpha_0, alpha_1
    assert np.max(np.abs(M @ good + c)) < 1e-12 * np.max(np.abs(M))
    for alphas, met in (((0.0, 0.3), True), ((0.5, 0.3), False)):
        conds = _time_conditions(I_PAPER, np.zeros(3), _time_jet(2.5**2, alphas, 4), 2)
        assert [c.met for c in conds] == [True, met]
    assert prove_no_crossing(ser, 2, D(180), 2.0, model.weight_force()) is None


def test_no_motion_crosses_where_the_rows_need_rest():
    """The sweep's Configuration I design: sigma_0..sigma_2 = 0 hold only at s-dot = 0
    (the proof), whatever the radius of the Taylor circle; and independently, every jet
    tried with s-dot > 0 (rates 0.05 to 3 rad/s, any acceleration, jerk and snap) breaks
    rrps.crossing's sigma_2 = 0 on the time series."""
    model = as_model(SWEEP_I)
    for r in (0.05, 0.1):
        ser = path_series(model, SWEEP_X, E_THETA, 5, radius=r)
        found = prove_no_crossing(ser, 4, D(40), 2.0, model.weight_force())
        assert found is not None and found[0] == 2 and "stop on the singularity" in found[1]
    rng = np.random.default_rng(0)
    for v in (0.05, 0.5, 3.0):
        for _ in range(4):
            jet = np.r_[v, rng.normal(0, 5, 4)]
            conds = _time_conditions(SWEEP_I, SWEEP_X, jet, 4)
            assert not conds[2].met, (v, jet)


def test_the_planner_and_the_cli_give_the_proof(tmp_path, capsys):
    """plan() raises NoCrossing with the certificate's proof; `rrps plan` exits 3 with one
    line and writes nothing."""
    kn = single_dof_knots(SWEEP_X, 1, [D(-20), 0.0, D(20)], [0.0, 1.0, 2.0], [None], [None], [None])
    with pytest.raises(NoCrossing) as err:
        plan(SWEEP_I, kn, (1,))
    assert err.value.certificate["status"] == "infeasible"
    assert "theta = 0 deg" in str(err.value) and "order 4" in str(err.value)
    out = tmp_path / "p"
    code = run(
        [
            "plan",
            "--config",
            "I",
            "--beta",
            "45",
            "--params",
            str(_params(tmp_path)),
            "--vary",
            "theta",
            "--fix",
            "phi=60,psi=-60",
            "--through",
            "-20,0,20",
            "--times",
            "0,1,2",
            "--out",
            str(out),
        ]
    )
    err_text = capsys.readouterr().err
    assert code == 3 and err_text.count("\n") == 1 and "no motion along this path" in err_text
    assert not out.exists()


def _params(tmp_path):
    p = tmp_path / "params.toml"
    p.write_text("a = 0.22\nm_p = 1.0\n")
    return p


def test_the_sweep_reports_the_proof():
    """A sweep's row for that design: proved_infeasible, with the proof as its reason."""
    from rrps.sweeps import design as ds

    grid = ds.grid_from_dict(
        {
            "design": {"alpha": [0], "beta": [45], "a": [0.22]},
            "metrics": {"compute": ["singular_points", "crossing"]},
        }
    )
    row = ds.design_metrics(grid.designs[0], grid)
    assert row["crossing_status"] == "proved_infeasible"
    assert "stop on the singularity" in row["crossing_reason"] and row["peak_N"] is None
    json.dumps(row)


def test_the_convex_core_takes_an_order_two_zero_only_where_the_jerk_suffices():
    """Configuration I's zero of order 2 (the numerators vanish there, K_0 = 0): the force
    limit N_2 / delta_2 needs only (b, a, a'); the same series with K_0 != 0 (a rank-one
    numerator, as a zero of order 2 may have) brings s-ddot'' into N_2, and the convex core
    leaves it to the NLP."""
    from dataclasses import replace

    from rrps.planning.timelaw import high_jet_free

    ser = path_series(as_model(I_PAPER), np.zeros(3), E_THETA, 2)
    assert high_jet_free(ser, 2, D(180), 2.0)
    K = ser.K.copy()
    K[0] = np.outer(np.ones(3), [1e-4, 2e-4, -1e-4])
    assert not high_jet_free(replace(ser, K=K), 2, D(180), 2.0)
