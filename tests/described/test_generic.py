"""Mechanisms described through rrps.described.generic run the same pipeline. The five-bar
(rrps.described.mechanisms.five_bar) is checked against its closed forms, against an energy balance,
planned through its Type-2 singularity, and checked in MuJoCo through the same
rrps.sim.verify functions as the 3-(rR)PS."""

import dataclasses
import math

import numpy as np
import pytest

from rrps.described.generic import Body, GenericModel
from rrps.described.mechanisms import five_bar, five_bar_locus, three_rpr, three_rrps
from rrps.errors import InputError
from rrps.planning import PlanStatus, path_knots, plan
from rrps.protocol import MechanismModel, SimulationBinding, is_physical

FB = five_bar()
Y_S = five_bar_locus()


def _elbows(x, q, l1=0.09, d=0.118):
    return [
        np.stack([bx + l1 * np.cos(q[:, i]), l1 * np.sin(q[:, i])], 1)
        for i, bx in enumerate((-d, d))
    ]


def test_five_bar_is_a_model_with_a_binding():
    assert isinstance(FB, MechanismModel) and isinstance(FB.mujoco(), SimulationBinding)
    x = np.array([[0.01, 0.07], [-0.02, 0.1]])
    q = FB.inverse_kinematics(x)
    for C in _elbows(x, q):  # the distal links are l2 long: IK and closure agree
        assert np.allclose(np.linalg.norm(x - C, axis=1), 0.09, rtol=0, atol=1e-14)


def test_five_bar_singular_locus_matches_the_closed_form():
    """det A = 0 exactly where the distal links align, (P - C_1) x (P - C_2) = 0 (to 1e-9),
    at sampled points; the symmetric point y_s is physical, others are not singular."""
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(-0.02, 0.02, 40), rng.uniform(0.05, 0.11, 40)])
    q = FB.inverse_kinematics(x)
    C1, C2 = _elbows(x, q)
    u, v = x - C1, x - C2
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    assert np.allclose(FB.det_A(x), 4 * cross, rtol=1e-9, atol=1e-15)
    assert abs(FB.det_A(np.array([0.0, Y_S]))) < 1e-15
    assert np.all(is_physical(FB, np.array([[0.0, Y_S]])))
    assert not np.any(is_physical(FB, x[np.abs(cross) > 1e-4]))


def test_five_bar_energy_balance():
    """The generic dynamics path against energy: x-dot . W_a = dE/dt, E the bodies'
    kinetic energy (gravity does no work in the horizontal plane), by central differences
    of E along a motion (independent of W_a's virtual-work formula)."""
    t = np.linspace(0.0, 1.0, 9)[1:-1]
    x0, a = np.array([0.0, 0.07]), np.array([0.02, 0.03])

    def motion(t):
        w = 2.0
        return (
            x0 + a * np.sin(w * t)[:, None],
            a * w * np.cos(w * t)[:, None],
            -a * w * w * np.sin(w * t)[:, None],
        )

    def energy(t):
        x, xd, _ = motion(t)
        Z = np.zeros_like(x)
        # E = 1/2 x-dot^T M x-dot with M from W_a's dependence on x-ddot (W_a is linear in
        # it): M e_j = W_a(x, 0, e_j) - W_a(x, 0, 0)
        W0 = FB.terms(x, Z, Z).Wa
        M = np.stack([FB.terms(x, Z, Z + e).Wa - W0 for e in np.eye(2)], axis=2)
        return 0.5 * np.einsum("ni,nij,nj->n", xd, M, xd)

    h = 1e-5
    dE = (energy(t + h) - energy(t - h)) / (2 * h)
    x, xd, xdd = motion(t)
    P = np.sum(FB.terms(x, xd, xdd).Wa * xd, axis=1)
    assert np.allclose(P, dE, rtol=1e-6, atol=1e-9 * np.max(np.abs(P)))


def _crossing_plan():
    kn = path_knots((0.0, 0.0), [1], [[0.06, Y_S, 0.11]], [0.0, 1.0, 2.0])
    return plan(FB, kn, (1,))


@pytest.mark.simulator
def test_five_bar_crossing_planned_and_checked_in_mujoco():
    """The classic crossing: the end effector up the symmetry axis through y_s, where the
    distal links align. The plan is bounded through t_s, its peak of the order of the torque
    that accelerates the links at all (the default spline family, planned by the convex
    core).

    MuJoCo's inverse dynamics of the plan agrees with the generic path to 0.01 N m (mean;
    in fact to rounding), and the open-loop forward run with rrps' torques crosses: it ends
    on the planned branch past the singularity. 20 % more torque does not."""
    from rrps.sim.verify import mujoco_forward, mujoco_inverse

    p = _crossing_plan()
    assert p.status is PlanStatus.BOUNDED, p.notes
    assert p.bounded and np.all(np.isfinite(p.tau_max))
    assert p.crossings[0].kind == "physical" and abs(p.crossings[0].t - 1.0) < 1e-12
    # revolute motors: the residuals are in N m s^k (legs: N s^k)
    assert [c.units for c in p.crossings[0].conditions] == ["N m s"]
    assert np.max(p.tau_max) < 0.05  # N m; the links weigh 0.05 kg at 0.09 m
    # converged (first-order residual below STALLED), so kept
    assert p.solver["optimality"] < 0.1 and len(p.motion.breakpoints) > 3, p.solver
    assert np.max(p.tau_max) < 2.0e-3, p.tau_max
    t = np.linspace(0.0, 2.0, 41)
    t = t[np.abs(t - 1.0) > 0.02]
    x, xd, xdd = p.motion(t)
    chk = mujoco_inverse(FB, x, xd, xdd)
    assert np.all(chk.mae < 0.01) and chk.residual < 1e-9, chk.mae
    assert np.max(chk.mae) < 1e-6, chk.mae  # the same rigid bodies: rounding and solref
    fw = mujoco_forward(FB, p.motion, 2.0, tau_fn=p.forces_at)
    assert fw.drift_q < 1e-6 and fw.drift_p < 1e-6, (fw.drift_q, fw.drift_p)
    C1 = fw.p_sim[-1][:2]  # distal link 1's frame is at elbow 1; the run ends past y_s:
    assert np.allclose(
        C1,
        _elbows(np.array([[0.0, 0.11]]), FB.inverse_kinematics(np.array([[0.0, 0.11]])))[0][0],
        atol=1e-6,
    )
    bad = mujoco_forward(FB, p.motion, 2.0, tau_fn=lambda t: 1.2 * p.forces_at(t))
    assert bad.drift_q > 1e-3, bad.drift_q


@pytest.mark.simulator
def test_mujoco_inverse_leaves_out_the_samples_it_cannot_split():
    """At the aligned distal links MuJoCo's split of its constraint forces is singular: that
    sample's MuJoCo torque is NaN and counted, and the MAE is over the others (it was NaN,
    printed by rrps plan --verify with exit 0)."""
    from rrps.sim.verify import mujoco_inverse

    x = np.array([[0.0, Y_S], [0.0, 0.07], [0.01, 0.1]])
    xd, xdd = np.full_like(x, 0.01), np.full_like(x, 0.02)
    chk = mujoco_inverse(FB, x, xd, xdd)
    assert np.all(np.isnan(chk.tau_mujoco[0])) and chk.undetermined == 1
    assert np.all(np.isfinite(chk.mae)) and np.all(chk.mae < 1e-9), chk.mae
    regular = mujoco_inverse(FB, x[1:], xd[1:], xdd[1:])
    assert regular.undetermined == 0 and np.allclose(regular.mae, chk.mae, rtol=0, atol=1e-15)


def test_description_errors_name_the_field():
    d = FB.desc
    bad = Body("proximal1", 0.0, (1e-5, 1e-5, 1e-5), actuated=0)
    with pytest.raises(InputError, match="mass = 0.0"):
        GenericModel(dataclasses.replace(d, bodies=(bad,) + d.bodies[1:]))
    with pytest.raises(InputError, match="stroke"):
        GenericModel(dataclasses.replace(d, stroke=(1.0, 0.0)))
    with pytest.raises(InputError, match="inverse and closure disagree"):
        GenericModel(dataclasses.replace(d, inverse=lambda x: d.inverse(x) + 0.01))


def test_equal_descriptions_share_their_compiled_kernels():
    """Each command builds its mechanism again; a model equal to an earlier one (the same
    factory and arguments, or the same table) reuses its traced kernels, while a changed
    function, number or body gets its own."""
    from rrps.described.linkage import from_table
    from tests.described.test_linkage import rpr_table

    again = five_bar()
    assert again is not FB and again._fns is FB._fns
    assert five_bar(m1=0.06)._fns is not FB._fns and five_bar(l1=0.1)._fns is not FB._fns
    moved = dataclasses.replace(FB.desc, inverse=lambda x: FB.desc.inverse(x) * 1.0)
    assert GenericModel(moved).trace_key != FB.trace_key
    assert three_rrps()._fns is three_rrps()._fns
    assert from_table(rpr_table())._fns is from_table(rpr_table())._fns
    assert FB.mujoco()._output_fn is again.mujoco()._output_fn


def test_complex_steps_through_a_description_are_exact():
    """At real poses given as complex numbers every output of a described model is real
    (imaginary part exactly 0), so a complex step of 1e-20 reads derivatives to rounding:
    the five-bar's d theta / dx against central differences. Through the angle's old
    form -i log(w / |w|) the log's rounding gave imaginary parts near 1e-17, which the
    step read as d theta / dx = 942 rad/m where it is -11.5."""
    from rrps.planning.problem import kernel_with_gradient

    rng = np.random.default_rng(0)
    x = np.array([0.0, 0.08]) + 0.005 * rng.normal(size=(6, 2))
    xd, xdd = 0.1 * rng.normal(size=(6, 2)), rng.normal(size=(6, 2))
    T = FB.terms(*(v.astype(complex) for v in (x, xd, xdd)))
    assert all(np.all(np.imag(t) == 0.0) for t in T)
    (_, Jt), (_, Jq), _, _ = kernel_with_gradient(FB, x, xd, xdd)
    h = 1e-6
    for a in range(2):
        e = np.eye(2)[a] * h
        dq = (FB.inverse_kinematics(x + e) - FB.inverse_kinematics(x - e)) / (2 * h)
        assert np.allclose(Jq[:, :, a], dq, rtol=1e-6, atol=1e-9), (Jq[:, :, a], dq)
        tp, tm = (FB.inverse_dynamics(x + s * e, xd, xdd).tau for s in (1, -1))
        assert np.allclose(Jt[:, :, a], (tp - tm) / (2 * h), rtol=1e-5, atol=1e-9)


def test_three_rpr_singular_at_the_centre():
    r = three_rpr()
    assert abs(r.det_A(np.array([0.0, 0.0, 0.0]))) < 1e-15
    assert np.all(is_physical(r, np.array([[0.0, 0.0, 0.0]])))
    assert not np.any(is_physical(r, np.array([[0.0, 0.0, 0.3]])))


@pytest.mark.parametrize("name", ["I", "II", "III"])
def test_generic_three_rrps_matches_the_hand_written_kernels(name):
    """The 3-(rR)PS through the generic path reproduces the compiled kernel's tau
    to 1e-10 relative on random motions, and its det A (so its singular points)."""
    from rrps.rrps3.builtin import as_model
    from rrps.rrps3.model import Configuration, Mechanism

    mech = Mechanism(config=Configuration.named(name))
    gen, ref = three_rrps(mech), as_model(mech)
    rng = np.random.default_rng(5)
    x = np.asarray(ref.mujoco().default_reference()) + rng.uniform(-0.15, 0.15, (30, 3)) * (
        [1, 1, 0.1] if name == "III" else 1
    )
    xd, xdd = rng.normal(size=(30, 3)), rng.normal(size=(30, 3))
    a, b = gen.terms(x, xd, xdd), ref.terms(x, xd, xdd)
    for f in ("Wa", "delta", "q", "qd", "qdd"):
        va, vb = getattr(a, f), getattr(b, f)
        assert np.allclose(va, vb, rtol=1e-10, atol=1e-10 * np.max(np.abs(vb))), f
    ta, tb = gen.inverse_dynamics(x, xd, xdd).tau, ref.inverse_dynamics(x, xd, xdd).tau
    ok = np.abs(b.delta) > 1e-6
    assert np.allclose(ta[ok], tb[ok], rtol=1e-10, atol=1e-10 * np.max(np.abs(tb[ok])))


@pytest.mark.parametrize(
    "name, path",
    [
        ("I", (1, -1.4, 1.4, (0.3, 0.0, 0.2))),
        ("II", (1, -1.4, 1.4, (0.3, 0.0, 0.2))),
        ("III", (1, 0.8, 1.3, (0.0, 0.0, 3 * math.sqrt(13) / 32))),
    ],
)
def test_generic_three_rrps_singular_points(name, path):
    """The zeros of det A along a path that the one scanner finds on the generic path agree
    with the hand-written path's to 1e-9 rad, in every configuration; in III that is the
    physical singularity theta = pi/3 at z = 3 sqrt(13)/32 (paper Section 5.3)."""
    from rrps.rrps3.model import Configuration, Mechanism
    from rrps.singularity import LinePath, find_singularities, line_along, scan_zeros

    mech = Mechanism(config=Configuration.named(name))
    path = LinePath(*path)
    a = [v for v, _ in scan_zeros(line_along(three_rrps(mech), path), 4001)]
    b = [p.value for p in find_singularities(mech, path)]
    assert len(a) == len(b) >= 1 and np.allclose(a, b, rtol=0, atol=1e-9), (a, b)
    if name == "III":
        assert abs(a[0] - math.pi / 3) < 1e-9


@pytest.mark.simulator
def test_three_rpr_crossing_in_mujoco():
    """The 3-RPR's Type-2 singularity at the centre (the legs meet at x = 0) is
    found by the scanner, crossed by a rotation with bounded forces, and MuJoCo agrees:
    inverse forces to 1e-6 N, and the open-loop run follows the plan through phi = 0."""
    from rrps.sim.verify import mujoco_forward, mujoco_inverse
    from rrps.singularity import LinePath, line_along, scan_zeros

    r = three_rpr()
    found = scan_zeros(line_along(r, LinePath(2, -0.3, 0.3, (0.0, 0.0, 0.0))), 801)
    assert len(found) == 1 and abs(found[0][0]) < 1e-9
    kn = path_knots((0.0, 0.0, 0.0), [2], [[-0.3, 0.0, 0.3]], [0.0, 1.0, 2.0])
    p = plan(r, kn, (2,), family="polynomial")
    assert p.status is PlanStatus.BOUNDED and np.max(p.tau_max) < 1.0, p.tau_max  # N
    t = np.linspace(0.0, 2.0, 41)
    t = t[np.abs(t - 1.0) > 0.02]
    chk = mujoco_inverse(r, *p.motion(t))
    assert np.max(chk.mae) < 1e-6, chk.mae
    fw = mujoco_forward(r, p.motion, 2.0, tau_fn=p.forces_at)
    assert fw.drift_q < 1e-6 and fw.drift_R < 1e-5, (fw.drift_q, fw.drift_R)


def test_forward_kinematics_finds_the_assembly_modes():
    """Five-bar: the two assembly modes of given motor angles (the two intersections of the
    distal links' circles, the closed form), one of them the pose q came from."""
    x = np.array([0.01, 0.07])
    q = FB.inverse_kinematics(x)
    sols = FB.forward_kinematics(q)
    C1, C2 = _elbows(x[None], q[None])
    c1, c2 = C1[0], C2[0]
    mid, d = (c1 + c2) / 2, np.linalg.norm(c2 - c1)
    h = math.sqrt(0.09**2 - (d / 2) ** 2)
    perp = np.array([-(c2 - c1)[1], (c2 - c1)[0]]) / d
    want = sorted([tuple(mid + h * perp), tuple(mid - h * perp)])
    assert len(sols) == 2 and np.allclose(sols, want, atol=1e-12)
    assert np.min(np.max(np.abs(sols - x), axis=1)) < 1e-12


def test_a_plans_csv_has_a_column_per_coordinate_and_actuator(tmp_path):
    """Plan.to_csv for two coordinates and two motors: t, x1, x2, their rates and
    accelerations, q1, q2, tau1, tau2; the file reads back as a two-coordinate motion."""
    from rrps.inputs import load_trajectory

    p = _crossing_plan()
    text = p.to_csv()
    header = next(ln for ln in text.splitlines() if not ln.startswith("#"))
    assert header.split(",") == [
        "t",
        "x1",
        "x2",
        "xd1",
        "xd2",
        "xdd1",
        "xdd2",
        "q1",
        "q2",
        "tau1",
        "tau2",
    ]
    f = tmp_path / "plan.csv"
    f.write_text(text)
    t, x = load_trajectory(f, n=2)[:2]
    keep = ~np.isin(p.samples.t, [c.t for c in p.crossings])
    assert np.allclose(t, p.samples.t[keep]) and np.allclose(x, p.samples.x[keep])
