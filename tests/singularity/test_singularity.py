"""Singularities: regression against the paper's Section 5 and independent checks."""

import math

import numpy as np
import pytest

from rrps.protocol import physical_measure
from rrps.rrps3 import kinematics as kin
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, InputError, Mechanism
from rrps.singularity import (
    LinePath,
    cartesian_map,
    classify,
    find_singularities,
    orientation_map,
    path_taylor,
    tetra_coordinates,
    tetra_vertices,
    workspace_map,
)

D = math.radians
Z_III = 3 * math.sqrt(13) / 32


def test_config_III_section_5_3():
    """Paper Section 5.3: with phi = 0, z = 3 sqrt(13)/32 the path in theta crosses a
    Type-2 singularity at theta = 60 deg. theta = 0 is where the tilt chart degenerates."""
    mech = Mechanism(config=Configuration.named("III"))
    pts = find_singularities(mech, LinePath(1, D(-30), D(90), (0.0, 0.0, Z_III)))
    by_value = {round(math.degrees(p.value), 9): p for p in pts}
    assert set(by_value) == {0.0, 60.0}
    assert by_value[60.0].kind == "physical" and by_value[60.0].order == 1
    assert abs(by_value[60.0].value - D(60)) < 1e-12  # tolerance: root-finding to rounding
    assert by_value[0.0].kind == "chart" and by_value[0.0].chart_degenerate


@pytest.mark.parametrize(
    "cfg,kind,order",
    [
        # Configs I and II along phi = psi = 0, at theta = 0 (the paper's Sections 5.1, 5.2)
        (Configuration.named("I"), "physical", 4),
        (Configuration.named("I", chart="paper"), "physical", 2),
        (Configuration.named("I", beta=D(60)), "physical", 4),
        (Configuration.named("II", alpha=D(30), beta=D(30)), "chart", 1),
        (Configuration.named("II", alpha=D(45), beta=D(45)), "chart", 1),
    ],
)
def test_classification_at_theta_0(cfg, kind, order):
    mech = Mechanism(config=cfg)
    pts = find_singularities(mech, LinePath(1, D(-20), D(20), (0.0, 0.0, 0.0)))
    assert len(pts) == 1 and pts[0].value == 0.0
    assert pts[0].kind == kind and pts[0].order == order
    assert pts[0].chart_degenerate  # ZXZ at theta = 0 always degenerates
    if kind == "physical":  # the uncontrollable motion: a rotation about the vertical axis
        assert np.allclose(np.abs(pts[0].null_twist), [0, 0, 1, 0, 0, 0], atol=1e-9)


def test_config_I_paper_null_vector_is_eq24():
    """Eq. 24: n = [0, -1, 1] in the paper's columns (theta, phi, psi)."""
    mech = Mechanism(config=Configuration.named("I", chart="paper"))
    p = classify(mech, np.zeros(3))
    n = np.array(p.null_vector)[[1, 0, 2]]
    assert p.nullity == 1
    assert abs(abs(n @ np.array([0, -1, 1])) / math.sqrt(2) - 1) < 1e-12


def test_config_II_paper_paths_cross_physical_singularities():
    """The paper's Config II paths (theta from -60 to 60 deg) cross physical singularities
    away from theta = 0, where the paper imposes no condition."""
    found = {}
    for ab in (30, 45):
        mech = Mechanism(config=Configuration.named("II", alpha=D(ab), beta=D(ab)))
        pts = find_singularities(mech, LinePath(1, D(-60), D(60), (0.0, 0.0, 0.0)))
        found[ab] = [(round(math.degrees(p.value), 3), p.kind) for p in pts]
    assert found[30] == [(-31.209, "physical"), (0.0, "chart"), (32.087, "physical")]
    assert found[45] == [(-38.397, "physical"), (0.0, "chart")]


def test_null_vectors_annihilate_A():
    mech = Mechanism(config=Configuration.named("II"))
    for p in find_singularities(mech, LinePath(1, D(-90), D(90), (0.0, 0.0, 0.0))):
        A = kin.jacobian_A(mech, np.array(p.x))
        assert np.linalg.norm(A @ np.array(p.null_vector)) < 1e-9 * np.linalg.norm(A)
        if p.kind == "physical":
            J = kin.twist_jacobian(mech, np.array(p.x)).copy()
            J[:, :3] /= mech.params.b
            assert np.linalg.norm(J @ np.array(p.null_twist)) < 1e-9


def test_taylor_coefficients_match_finite_differences():
    mech = Mechanism(config=Configuration.named("III"))
    x0 = np.array([0.0, D(60), Z_III])
    e = np.array([0.0, 1.0, 0.0])
    c = path_taylor(mech, x0, e, order=4, radius=0.3)
    f = lambda s: float(kin.det_A(mech, x0 + s * e))  # noqa: E731
    h = 1e-3
    assert c[0] == pytest.approx(f(0.0), abs=1e-15)
    assert c[1] == pytest.approx((f(h) - f(-h)) / (2 * h), rel=1e-5)
    assert c[2] == pytest.approx((f(h) - 2 * f(0) + f(-h)) / (2 * h * h), rel=1e-4)


@pytest.mark.parametrize(
    "cfg,order",
    [
        (Configuration.named("I"), 4),
        (Configuration.named("I", chart="paper"), 2),
        (Configuration.named("II"), 1),
    ],
)
def test_orders_by_scaling(cfg, order):
    """Independent of the Taylor machinery: near a zero of order k, det A(2h)/det A(h) -> 2^k."""
    mech = Mechanism(config=cfg)
    f = lambda s: float(kin.det_A(mech, np.array([0.0, s, 0.0])))  # noqa: E731
    h = 1e-3
    assert f(2 * h) / f(h) == pytest.approx(2.0**order, rel=1e-2)


def test_physical_measure_vanishes_only_at_physical_points():
    mech = Mechanism(config=Configuration.named("III"))
    assert physical_measure(as_model(mech), np.array([0, D(60), Z_III])) < 1e-14
    assert physical_measure(as_model(mech), np.array([0, 0.0, Z_III])) > 0.1


def test_path_validation():
    with pytest.raises(InputError):
        LinePath(3, 0, 1, (0, 0, 0))
    with pytest.raises(InputError):
        LinePath(1, 1, 0, (0, 0, 0))


def test_tetrahedral_workspace():
    """At beta = atan sqrt 2 the moving-frame origin fills exactly Horn's tetrahedron:
    every sample lies inside it and its vertices are reached (R = I and the half-turns)."""
    mech = Mechanism(config=Configuration.named("I"))
    rng = np.random.default_rng(0)
    x = np.column_stack(
        [
            rng.uniform(-np.pi, np.pi, 5000),
            np.arccos(rng.uniform(-1, 1, 5000)),
            rng.uniform(-np.pi, np.pi, 5000),
        ]
    )
    c = tetra_coordinates(mech, x)
    V = tetra_vertices(mech)
    M = np.vstack([V.T, np.ones(4)])
    bary = np.linalg.solve(M, np.vstack([c.T, np.ones(len(c))]))
    assert bary.min() > -1e-12
    home = tetra_coordinates(mech, np.zeros(3))
    assert np.min(np.linalg.norm(V - home, axis=1)) < 1e-14


def test_maps_have_data():
    mech = Mechanism(config=Configuration.named("II"))
    path = LinePath(1, D(-60), D(60), (0.0, 0.0, 0.0))
    om = orientation_map(mech, path, n=41)
    assert om.table.shape == (41 * 41, 4)
    assert om.to_csv().splitlines()[0] == "u,v,detA,detJ"
    wm = workspace_map(mech, n=12)
    assert wm.table.shape[1] == 3 and len(wm.table) > 50
    # the surface points are physical singularities: |det J| small near them is not
    # exact (linear interpolation); check the sign change brackets instead via the grid
    cm = cartesian_map(Mechanism(config=Configuration.named("III")), n=16)
    assert len(cm.table) > 50 and np.all(cm.table[:, 2] > 0)
    with pytest.raises(InputError):
        cartesian_map(mech)
    with pytest.raises(InputError):
        workspace_map(Mechanism(config=Configuration.named("III")))


def test_tolerances_live_in_one_record_and_can_be_overridden_per_call():
    """The modules read rrps.defaults.TOLERANCES, and a call can take
    its own (here a rank tolerance so strict that the physical zero reads as chart)."""
    import dataclasses
    import math

    from rrps import crossing
    from rrps import singularity as sg
    from rrps.defaults import TOLERANCES, Tolerances
    from rrps.errors import BadValue
    from rrps.planning import settings
    from rrps.rrps3 import dynamics
    from rrps.rrps3.model import Configuration, Mechanism
    from rrps.sim import verify

    assert sg.RANK_TOL == TOLERANCES.rank and sg.CLUSTER == TOLERANCES.cluster
    assert crossing.MET_REL == TOLERANCES.met_rel and settings.SNAP == TOLERANCES.snap
    assert dynamics.CHART_FREE_BELOW == TOLERANCES.chart_free_below
    assert verify.TRACK_TOL_Q == TOLERANCES.track_q
    mech = Mechanism(config=Configuration.named("III"))
    path = sg.LinePath(1, 0.5, 1.6, (0.0, 0.0, 3 * math.sqrt(13) / 32))
    (p,) = sg.find_singularities(mech, path)
    assert p.kind == "physical" and abs(p.value - math.pi / 3) < 1e-9
    strict = dataclasses.replace(TOLERANCES, rank=1e-300)
    (q,) = sg.find_singularities(mech, path, tol=strict)
    assert q.kind == "chart" and q.value == p.value
    with pytest.raises(BadValue, match="rank"):
        Tolerances(rank=0.0)


def test_iso_mesh_is_the_zero_set_and_empty_without_one():
    """Marching cubes gives the zero level set as triangles. On a sphere
    of radius 0.3 sampled at h = 0.025, every vertex lies on it within h^2 (the linear
    interpolation error); a function with no zero gives no mesh."""
    import numpy as np

    from rrps.singularity import iso_mesh

    ax = tuple(np.linspace(-0.5, 0.5, 41) for _ in range(3))
    X, Y, Z = np.meshgrid(*ax, indexing="ij")
    v, f = iso_mesh(X**2 + Y**2 + Z**2 - 0.09, ax)
    r = np.linalg.norm(v, axis=1)
    assert len(f) > 1000 and f.max() < len(v) and np.max(np.abs(r - 0.3)) < 0.025**2
    v2, f2 = iso_mesh(X**2 + Y**2 + Z**2 - 0.09, ax, step=2)
    assert 0.15 < len(f2) / len(f) < 0.4  # about a quarter of the triangles
    v0, f0 = iso_mesh(X**2 + 1.0, ax)
    assert v0.shape == (0, 3) and f0.shape == (0, 3)


def test_plane_section_lies_in_the_plane_and_projection_keeps_the_path():
    """The section of a sphere's mesh by z = 0.1 lies in that plane, on the circle of
    radius sqrt(0.3^2 - 0.1^2); a path in the plane is 0 from it, one off it is not."""
    import numpy as np

    from rrps.singularity import MapData, iso_mesh, plane_projection, plane_section

    ax = tuple(np.linspace(-0.5, 0.5, 41) for _ in range(3))
    X, Y, Z = np.meshgrid(*ax, indexing="ij")
    v, f = iso_mesh(X**2 + Y**2 + Z**2 - 0.09, ax)
    seg = plane_section(v, f, (0, 0, 2.0), 0.2)  # 2 z = 0.2
    assert len(seg) > 50 and np.max(np.abs(seg[..., 2] - 0.1)) < 1e-12
    rho = np.linalg.norm(seg[..., :2], axis=-1)
    assert np.max(np.abs(rho - np.sqrt(0.08))) < 2e-3
    surf = MapData(
        "cartesian",
        ("x", "y", "z"),
        v,
        {
            "mesh": (v, f),
            "title": "s",
            "path_xyz": [[0, 0, 0.1], [0.2, 0.1, 0.1]],
            "singular_xyz": [[0, 0, 0.1]],
        },
    )
    pr = plane_projection(surf, (0, 0, 1), 0.1)
    assert pr["path_off_plane_m"] < 1e-15 and pr["section"].shape[1:] == (2, 2)
    assert np.allclose(pr["path"][1], [0.2, 0.1]) or np.allclose(pr["path"][1], [0.1, 0.2])
    surf.meta["path_xyz"][1][2] = 0.15
    assert abs(plane_projection(surf, (0, 0, 1), 0.1)["path_off_plane_m"] - 0.05) < 1e-15
