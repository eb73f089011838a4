"""A mechanism from a TOML or YAML file of joints and links
(rrps.described.linkage, rrps.inputs.load_mechanism, ``--mechanism FILE``), with R, P, U and S
joints.

The file path is checked against what it must equal: a table that describes the built-in
3-RPR gives its forces to rounding; the spatial legs' universal joints agree with MuJoCo's
inverse dynamics to 1e-9; the docs' tripod is planned, verified and simulated from the
command line, and every bad field is refused, named, with exit 2."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rrps.cli import run
from rrps.described.linkage import from_table
from rrps.described.mechanisms import three_rpr
from rrps.errors import BadValue, InputError
from rrps.inputs import load_mechanism

TRIPOD = Path(__file__).parents[2] / "docs" / "examples" / "tripod.toml"
ANG = [math.pi / 2 + 2 * math.pi * i / 3 for i in range(3)]


def rpr_table():
    """The built-in 3-RPR's defaults as a table (rrps.described.mechanisms.three_rpr)."""
    legs = [
        {
            "type": "RPR",
            "base": [0.5 * math.cos(a), 0.5 * math.sin(a), 0.0],
            "platform": [0.2 * math.cos(a), 0.2 * math.sin(a), 0.0],
            "lower": {"mass": 0.3, "length": 0.25, "radius": 0.01},
            "upper": {"mass": 0.2, "length": 0.25, "radius": 0.005},
        }
        for a in ANG
    ]
    return {
        "name": "3-RPR table",
        "platform": {
            "coordinates": ["x", "y", "yaw"],
            "mass": 1.0,
            "inertia": [0.01, 0.01, 0.02],
            "length_scale": 0.2,
            "reference": [0.02, -0.01, math.degrees(0.3)],
        },
        "actuators": {"stroke": [0.1, 0.9]},
        "legs": legs,
    }


def rus_table():
    """A spatial 3-RUS with a point platform: cranks turned about horizontal axes, links on
    universal joints at the elbows."""
    legs = [
        {
            "type": "RUS",
            "base": [0.4 * math.cos(a), 0.4 * math.sin(a), 0.0],
            "axis": [-math.sin(a), math.cos(a), 0.0],
            "zero": [math.cos(a), math.sin(a), 0],
            "crank": {"mass": 0.2, "length": 0.2},
            "link": {"mass": 0.1, "length": 0.45},
        }
        for a in ANG
    ]
    return {
        "name": "3-RUS",
        "platform": {
            "coordinates": ["x", "y", "z"],
            "mass": 1.0,
            "inertia": [1e-4] * 3,
            "reference": [0.02, 0.01, 0.25],
        },
        "actuators": {"stroke": [-170, 170]},
        "legs": legs,
    }


def motion(x0, x1, n=41):
    from rrps.trajectory import rest_to_rest

    return rest_to_rest(np.asarray(x0), np.asarray(x1), 1.0)(np.linspace(0, 1, n))


def test_a_table_of_the_3rpr_gives_the_built_in_forces():
    """tau to 1e-10 relative on random states, A and the singular point to rounding."""
    m, b = from_table(rpr_table()), three_rpr()
    rng = np.random.default_rng(0)
    x = np.array([0.02, -0.01, 0.3]) + rng.normal(0, 0.03, (30, 3))
    xd, xdd = rng.normal(0, 0.3, (30, 3)), rng.normal(0, 1.0, (30, 3))
    ta, tb = m.inverse_dynamics(x, xd, xdd).tau, b.inverse_dynamics(x, xd, xdd).tau
    assert np.max(np.abs(ta - tb)) <= 1e-10 * np.max(np.abs(tb))
    assert np.allclose(m.jacobian_A(x), b.jacobian_A(x), rtol=0, atol=1e-12)
    assert abs(float(m.det_A(np.zeros((1, 3)))[0])) < 1e-15  # the centre is singular


@pytest.mark.simulator
@pytest.mark.parametrize("table", ["tripod", "rus"])
def test_spatial_legs_agree_with_mujoco(table):
    """The universal joints (at the base of UPS legs, at the elbow of RUS ones) in MuJoCo's
    tree: its inverse dynamics give rrps' forces to 1e-9 N (or N m)."""
    from rrps.sim.verify import mujoco_inverse

    m = load_mechanism(TRIPOD) if table == "tripod" else from_table(rus_table())
    x0 = np.asarray(m.desc.reference)
    chk = mujoco_inverse(m, *motion(x0, x0 + [0.03, -0.03, 0.05]))
    assert np.max(chk.mae) < 1e-9
    assert m.mujoco().mjcf().count('type="hinge"') >= 6  # two hinges per universal joint


def test_yaml_and_toml_describe_the_same_mechanism(tmp_path):
    import tomllib

    import yaml

    table = tomllib.loads(TRIPOD.read_text())
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(table))
    a, b = load_mechanism(TRIPOD), load_mechanism(tmp_path / "t.yaml")
    x = np.array([[0.01, 0.02, -0.2], [0.0, 0.0, 0.1]])
    assert np.array_equal(a.jacobian_A(x), b.jacobian_A(x))
    assert a.describe()["params"]["table"] == table


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda t: t["legs"][1].update(type="RPS"), "legs[2].type"),
        (lambda t: t["legs"].pop(), "legs"),
        (lambda t: t["legs"][0].update(type="RPR"), "legs[1].type"),
        (lambda t: t["legs"][2]["lower"].pop("mass"), "legs[3].lower.mass"),
        (lambda t: t["legs"][0]["upper"].update(mass=-1), "legs[1].upper.mass"),
        (lambda t: t["platform"].update(coordinates=["x", "y", "w"]), "platform.coordinates"),
        (lambda t: t["legs"][0].update(platform=[0.1, 0, 0]), "legs[1].platform"),
        (lambda t: t["actuators"].update(stroke=[0.5, 0.2]), "actuators.stroke"),
        (lambda t: t["legs"][0].update(axis=[0, 0, 0]), "legs[1].axis"),
        (lambda t: t.update(colour="red"), "colour"),
    ],
)
def test_bad_fields_are_refused_by_name(edit, field):
    import tomllib

    table = tomllib.loads(TRIPOD.read_text())
    edit(table)
    with pytest.raises(BadValue) as e:
        from_table(table, "tripod.toml")
    assert e.value.field == f"tripod.toml:{field}"


def test_a_bad_file_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TRIPOD.read_text().replace('type = "UPS"', 'type = "UPU"', 1))
    for mech, words in (
        (str(bad), ["legs[1].type", "UPU", "RPR"]),
        (str(tmp_path / "none.toml"), ["none.toml"]),
        ("stewart", ["mechanism", "five-bar", ".toml"]),
    ):
        code = run(["pose", "--mechanism", mech, "--x", "0,0,-0.2"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and all(w in err for w in words), err
    (tmp_path / "y.yaml").write_text("legs: [unclosed")
    assert run(["pose", "--mechanism", str(tmp_path / "y.yaml"), "--x", "0,0,-0.2"]) == 2
    assert "not valid YAML" in capsys.readouterr().err


@pytest.fixture(scope="module")
def tripod_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("tripod") / "p"
    code = run(
        [
            "plan",
            "--mechanism",
            str(TRIPOD),
            "--vary",
            "z",
            "--fix",
            "x=0,y=0",
            "--through",
            "-0.2,0,0.2",
            "--times",
            "0,1,2",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    return out


def test_the_tripod_is_planned_through_its_singularity(tripod_plan):
    """The docs' file: z = 0 is a physical Type-2 singularity; the crossing there is
    bounded, the platform falls at t_s (the legs hold nothing vertically), and the plan
    keeps the table to rebuild the mechanism."""
    d = json.loads((tripod_plan / "plan.json").read_text())
    assert d["bounded"] and d["actuator_units"] == ["m", "N"]
    assert d["boundary"]["t_s"] == 1.0 and d["boundary"]["accel"] < -9.81
    assert d["peak_N"] < 3 * d["static_lower_bound_N"]
    assert d["params"]["table"]["name"] == "3-UPS tripod"


@pytest.mark.simulator
def test_the_tripod_crosses_in_mujoco_and_the_force_check_can_fail(tripod_plan, tmp_path, capsys):
    """pd crosses with 0.5 mm of geometry error at the forces planned; the crossing law
    also tracks, commanding about twice the planned peak just after t_s (its damped
    inverse amplifies the model error near the singularity): within the default force
    ratio (10), and the force check fails it at a ratio of 1.5 (exit 3)."""
    from tests.test_doc_numbers import CHECKED_ELSEWHERE, check_claim

    claim = CHECKED_ELSEWHERE["docs/tutorial.md"]
    plan = str(tripod_plan / "plan.json")
    args = ["simulate", "--plan", plan, "--geometry", "0.0005", "--seed", "1", "--json"]
    assert run(args + ["--controller", "pd", "--out", str(tmp_path / "pd")]) == 0
    d = json.loads(capsys.readouterr().out)["per_draw"][0]
    assert d["success"] and d["peak_tau"] < 60
    check_claim("docs/tutorial.md", claim["pd"], [d["peak_tau"], d["planned_peak_tau"]])
    assert run(args + ["--controller", "crossing", "--out", str(tmp_path / "c")]) == 0
    d = json.loads(capsys.readouterr().out)["per_draw"][0]
    assert 1.5 < d["peak_over_plan"] < 10
    check_claim("docs/tutorial.md", claim["crossing"], [d["peak_tau"], d["peak_over_plan"]])
    assert (
        run(
            args
            + ["--controller", "crossing", "--force-ratio", "1.5", "--out", str(tmp_path / "c15")]
        )
        == 3
    )  # the ratio is the user's
    out, err = capsys.readouterr()
    d = json.loads(out)
    assert d["per_draw"][0]["failure"] == "forces far above the plan's"
    assert d["per_draw"][0]["peak_over_plan"] > 1.5 and "forces far above" in err


def test_geometry_errors_need_a_table(capsys, tmp_path):
    """A mechanism described in Python keeps its geometry in its functions."""
    from rrps.described.mechanisms import five_bar

    with pytest.raises(InputError, match="geometry"):
        five_bar().perturbed(np.random.default_rng(0), 0.0, 1e-3)
    m = from_table(rpr_table()).perturbed(np.random.default_rng(0), 0.05, 1e-3)
    moved = m.desc.params["table"]["legs"][0]["base"]
    assert 0 < abs(moved[0] - 0.5 * math.cos(ANG[0])) <= 1e-3 and moved[2] == 0.0


def test_the_skeleton_joins_the_base_to_the_platform():
    """rrps view and animate draw a described mechanism from its bodies: the 3-RPR's base
    anchors, its platform triangle at the pose, every link on the leg it belongs to."""
    m = from_table(rpr_table())
    x = np.array([0.03, -0.02, 0.2])
    sk = m.skeleton(x)
    A = np.array([[0.5 * math.cos(a), 0.5 * math.sin(a), 0.0] for a in ANG])
    c, s = math.cos(0.2), math.sin(0.2)
    P = np.array(
        [
            [
                0.03 + 0.2 * (c * math.cos(a) - s * math.sin(a)),
                -0.02 + 0.2 * (s * math.cos(a) + c * math.sin(a)),
                0.0,
            ]
            for a in ANG
        ]
    )
    assert np.allclose(sk.base, A, atol=1e-12) and np.allclose(sk.plate, P, atol=1e-12)
    assert sorted(sk.leg.tolist()) == [0, 0, 1, 1, 2, 2]
    rods = sk.segments[3:]  # each rod runs from the platform joint back along its leg
    assert np.allclose(rods[:, 0], P, atol=1e-12)


def test_the_default_chart_free_jacobian_is_against_v_and_L_omega():
    """Rows of dg/d(v, L omega), unit norm: an angle's column of A divided by L (m like
    the others; multiplying by L instead would weigh it L^2 = 1/25 too little)."""
    m = from_table(rpr_table())
    x = np.array([0.03, -0.02, 0.2])
    A = m.jacobian_A(x[None])[0]
    J = A / np.array([1.0, 1.0, 0.2])
    J /= np.linalg.norm(J, axis=1)[:, None]
    assert np.allclose(m.physical_jacobian(x[None])[0], J, rtol=0, atol=1e-12)


def stewart_table():
    """A 6-UPS Gough-Stewart platform: six legs, x = (x, y, z, yaw, pitch, roll)."""
    legs = []
    for k in range(6):
        a = math.radians(120 * (k // 2) + (-10 if k % 2 == 0 else 10))
        b = math.radians(120 * (k // 2) + (-50 if k % 2 == 0 else 50))
        legs.append(
            {
                "type": "UPS",
                "base": [0.5 * math.cos(a), 0.5 * math.sin(a), 0.0],
                "platform": [0.2 * math.cos(b), 0.2 * math.sin(b), 0.0],
                "axis": [-math.sin(a), math.cos(a), 0.0],
                "lower": {"mass": 0.4, "length": 0.3},
                "upper": {"mass": 0.3, "length": 0.3},
            }
        )
    return {
        "name": "6-UPS",
        "platform": {
            "coordinates": ["x", "y", "z", "yaw", "pitch", "roll"],
            "mass": 2.0,
            "inertia": [0.02, 0.02, 0.04],
            "reference": [0.01, 0.02, 0.45, 5, 3, -2],
        },
        "actuators": {"stroke": [0.1, 1.2]},
        "legs": legs,
    }


@pytest.mark.simulator
def test_a_stewart_platform_tells_its_chart_singularity_apart():
    """Six legs and all three angles: at pitch = 90 deg the ZYX chart is singular (det A = 0)
    while the platform is not (the chart-free Jacobian against (v, L omega) is regular);
    MuJoCo's inverse dynamics on a motion of all six coordinates agree to 1e-9 N."""
    from rrps.protocol import is_physical
    from rrps.sim.verify import mujoco_inverse

    m = from_table(stewart_table())
    x0 = np.asarray(m.desc.reference)
    chart = np.array([[0.0, 0.0, 0.45, 0.0, math.pi / 2, 0.0]])
    assert abs(m.det_A(chart)[0]) < 1e-12 * abs(m.det_A(x0[None])[0])
    assert not is_physical(m, chart)[0]
    sv = np.linalg.svd(m.physical_jacobian(chart)[0], compute_uv=False)
    assert sv[-1] / sv[0] > 1e-3
    chk = mujoco_inverse(m, *motion(x0, x0 + [0.02, -0.01, 0.03, 0.1, -0.05, 0.08], 21))
    assert np.max(chk.mae) < 1e-9
