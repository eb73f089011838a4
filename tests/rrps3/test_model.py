import math

import numpy as np
import pytest

from rrps.inputs import load_params
from rrps.rrps3.model import BETA_ORTHOGONAL, Configuration, InputError, Mechanism, Params


def test_table1_defaults():
    # Machines 2023, 11(3), 361, Table 1
    p = Params()
    assert (p.a, p.b, p.m_p, p.t_p) == (0.25, 0.125, 1.5, 0.01)
    assert (p.m_1, p.m_2, p.e_1, p.e_2, p.d_1, p.d_2, p.g) == (
        0.166,
        0.166,
        0.09,
        0.1,
        0.01,
        0.015,
        10.0,
    )


@pytest.mark.parametrize(
    "field,value",
    [
        ("a", 0.0),
        ("b", -0.1),
        ("e_1", 0),
        ("d_2", -1),
        ("m_p", -1.0),
        ("m_1", -0.1),
        ("g", -9.81),
        ("a", float("nan")),
        ("q_max", 0.01),
    ],
)
def test_params_refused(field, value):
    with pytest.raises(InputError, match=field):
        Params(**{field: value})


def test_configuration_names():
    assert Configuration.named("I").name == "I"
    assert Configuration.named("I").beta == pytest.approx(math.atan(math.sqrt(2)))
    assert Configuration.named("ii", alpha=0.3, beta=0.4).name == "II"
    assert Configuration.named("III").alpha == math.pi / 2
    assert Configuration.named("III").coordinate_names == ("phi", "theta", "z")


@pytest.mark.parametrize(
    "kw",
    [
        dict(alpha=math.radians(120)),
        dict(alpha=-0.1),
        dict(beta=0.0),
        dict(beta=math.pi / 2),
        dict(chart="other"),
    ],
)
def test_configuration_refused(kw):
    with pytest.raises(InputError):
        Configuration(**kw)


def test_named_refuses_inconsistent_alpha():
    with pytest.raises(InputError, match="alpha"):
        Configuration.named("I", alpha=0.2)
    with pytest.raises(InputError, match="alpha"):
        Configuration.named("II", alpha=math.pi / 2)
    with pytest.raises(InputError, match="config"):
        Configuration.named("IV")


def test_paper_chart_only_where_defined():
    Configuration.named("I", chart="paper")
    Configuration.named("III", chart="paper")
    with pytest.raises(InputError, match="chart"):
        Configuration.named("II", chart="paper")


@pytest.mark.parametrize("beta_deg", [30.0, math.degrees(BETA_ORTHOGONAL), 60.0, 75.0])
def test_paper_chart_generalised(beta_deg):
    """At any beta the paper's chart F has first axis t_2 and t_3 in its first two axes'
    plane (Gram-Schmidt), is a rotation, and at atan(sqrt 2) equals [t_2, t_3, t_1]."""
    m = Mechanism(config=Configuration.named("I", beta=math.radians(beta_deg), chart="paper"))
    F, t = m.chart_frame, m.t_axes
    assert abs(F.T @ F - np.eye(3)).max() < 1e-15 and np.linalg.det(F) == pytest.approx(1)
    assert abs(F[:, 0] - t[1]).max() < 1e-15
    assert abs(F[:, 2] @ t[2]) < 1e-15
    if abs(math.radians(beta_deg) - BETA_ORTHOGONAL) < 1e-9:
        assert abs(F - np.stack([t[1], t[2], t[0]], axis=1)).max() < 1e-12


def test_geometry_conventions():
    m = Mechanism(config=Configuration.named("I"))
    t, s = m.t_axes, m.s_axes
    # t_i orthogonal to s_i; at beta = atan sqrt 2 the t_i are orthonormal (spec)
    assert (abs((t * s).sum(axis=1)) < 1e-15).all()
    assert abs(t @ t.T - np.eye(3)).max() < 1e-15
    # the t_i lines pass through Q with angle OQA_i = beta
    Q = m.intersection_point
    for i in range(3):
        v = m.base_points[i] - Q
        assert abs(abs(v @ t[i]) / (v @ v) ** 0.5 - 1) < 1e-14
        assert math.acos(-Q[2] / (v @ v) ** 0.5) == pytest.approx(BETA_ORTHOGONAL, abs=1e-14)
    F = Mechanism(config=Configuration.named("I", chart="paper")).chart_frame
    assert abs(F.T @ F - np.eye(3)).max() < 1e-15 and np.linalg.det(F) == pytest.approx(1)


def test_toml(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("a = 0.3\nm_p = 2\n")
    p = load_params(f)
    assert p.a == 0.3 and p.m_p == 2.0 and p.b == 0.125
    f.write_text("[params]\nb = 0.1\n")
    assert load_params(f).b == 0.1


@pytest.mark.parametrize(
    "text,match",
    [
        ("a = \n", "not valid TOML"),
        ("c = 1\n", "'c'"),
        ("a = -1\n", "a = -1"),
        ("a = 'x'\n", "a = 'x'"),
        ("[params]\na = 1\n[other]\n", "other"),
    ],
)
def test_toml_refused(tmp_path, text, match):
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(InputError, match=match):
        load_params(f)


def test_per_leg_alpha_configurations():
    """One alpha per leg. Three equal values are Configuration I, II or
    III; different ones a mixed configuration whose axes are, leg by leg, those of the
    configuration each alpha names; dependent axes, the paper's chart, a wrong count or an
    angle outside [0, 90] deg are refused, naming alpha."""
    d = math.radians
    assert Configuration.per_leg([0.0] * 3) == Configuration.named("I")
    assert Configuration.per_leg([d(30)] * 3, d(30)) == Configuration.named("II", d(30), d(30))
    assert Configuration.per_leg([d(90)] * 3).name == "III"
    mixed = Configuration.per_leg([0.0, d(90), d(90)])
    assert mixed.name == "mixed" and mixed.chart_kind.value == "zxz"
    assert mixed.label() == "Mixed configuration (alpha = 0, 90, 90 deg, beta = 54.7356 deg)"
    t = Mechanism(config=mixed).t_axes
    assert np.array_equal(t[0], Mechanism(config=Configuration.named("I")).t_axes[0])
    assert np.array_equal(t[1:], Mechanism(config=Configuration.named("III")).t_axes[1:])
    with pytest.raises(InputError, match="alpha = 90, 90, 89.99 is out of range"):
        Configuration.per_leg([d(90), d(90), d(89.99)])
    with pytest.raises(InputError, match="chart"):
        Configuration.per_leg([0.0, d(90), d(90)], chart="paper")
    for bad in ([0.0, 0.0], [0.0, d(100), 0.0], [0.0, float("nan"), 0.0]):
        with pytest.raises(InputError, match="alpha"):
            Configuration.per_leg(bad)
