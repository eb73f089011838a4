"""The mechanism seam: crossing and planning run on any
rrps.protocol.MechanismModel. The test mechanism is deliberately unlike the 3-(rR)PS: a
point mass on three massless legs from anchors in the plane z = 0 (a translational
tripod), in Cartesian coordinates with no chart, written here with NumPy only.

It is Type-2 singular where the mass is in the anchors' plane: the three legs are then
coplanar and hold no vertical force. A bounded crossing of z = 0 needs the mass in free
fall there (z-ddot(t_s) = -g, paper Eq. 14 with n = e_z), which the planner must find.
"""

import math

import numpy as np
import pytest

from rrps.crossing import conditions, motion_taylor, null_vector
from rrps.errors import InputError, Unreachable
from rrps.planning import PlanStatus, plan, single_dof_knots
from rrps.protocol import InverseDynamics, KernelTerms, KernelTermsA, MechanismModel, is_physical
from rrps.rrps3.builtin import ThreeRRPS, as_model
from rrps.rrps3.model import Configuration, Mechanism
from rrps.trajectory import rest_to_rest

G = 9.81


class PointMassTripod:
    """Mass m (kg) at x = (x, y, z) m; anchors a_i = r (cos g_i, sin g_i, 0); leg i's length
    q_i = |x - a_i|; g_i = |x - a_i|^2 - q_i^2 (B = -2 diag q, as the protocol says)."""

    coordinate_names = ("x", "y", "z")
    coordinate_units = ("m", "m", "m")
    stroke = (0.05, 2.0)
    length_scale = 1.0

    def __init__(self, m: float = 2.0, r: float = 0.5):
        self.m = m
        ang = 2 * np.pi * np.arange(3) / 3
        self.a = r * np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], axis=1)

    def weight_force(self):
        return self.m * G

    def _legs(self, x):
        L = np.asarray(x)[..., None, :] - self.a  # (N, 3 legs, 3)
        return L, np.sqrt(np.sum(L * L, axis=-1))

    @staticmethod
    def _det(A):  # triple product, not an LU: independent of rrps' cofactor code
        return np.sum(A[..., 0, :] * np.cross(A[..., 1, :], A[..., 2, :]), axis=-1)

    def terms(self, x, xd, xdd, with_A=False):
        x, xd, xdd = (np.atleast_2d(v) for v in (x, xd, xdd))
        L, q = self._legs(x)
        A = 2 * L
        Wa = self.m * (xdd + np.array([0.0, 0.0, G]))
        cof = np.stack([np.cross(A[:, (i + 1) % 3], A[:, (i + 2) % 3]) for i in range(3)], 1)
        sigma = np.einsum("nij,nj->ni", cof, Wa)  # adj(A)^T W_a
        qd = np.einsum("nik,nk->ni", L, xd) / q
        qdd = (np.sum(xd * xd, axis=-1)[:, None] - qd**2 + np.einsum("nik,nk->ni", L, xdd)) / q
        out = (Wa, sigma, self._det(A), q, qd, qdd)
        return KernelTermsA(*out, A) if with_A else KernelTerms(*out)

    def inverse_kinematics(self, x):
        return self._legs(x)[1]

    def check_stroke(self, x, what="x is unreachable"):
        q = self.inverse_kinematics(x)
        bad = np.argwhere((q < self.stroke[0]) | (q > self.stroke[1]))
        if len(bad):
            i = int(bad[0][-1])
            raise Unreachable(what, i + 1, float(q[tuple(bad[0])]), *self.stroke)
        return q

    def jacobian_A(self, x):
        return 2 * self._legs(x)[0]

    def det_A(self, x):
        return self._det(self.jacobian_A(x))

    def det_A_derivative(self, x, e):
        A, dA = self.jacobian_A(x), 2 * np.broadcast_to(e, np.shape(x))
        out = 0.0
        for i in range(3):
            Ai = A.copy().astype(np.result_type(A, dA))
            Ai[..., i, :] = dA
            out = out + self._det(Ai)
        return out

    def inverse_dynamics(self, x, xd, xdd, t=None):
        x, xd, xdd = (np.atleast_2d(np.asarray(v, float)) for v in (x, xd, xdd))
        T = self.terms(x, xd, xdd)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = 2 * T.q * T.sigma / T.delta[:, None]
        t = np.arange(len(x), dtype=float) if t is None else np.asarray(t, float)
        return InverseDynamics(t, x, xd, xdd, T.q, T.qd, T.qdd, T.Wa, T.sigma, T.delta, tau)

    def force_factor(self, x, q):
        return 2 * q

    def x_from_pose(self, R, p, near=None):
        return np.asarray(p, float)

    def q_velocity(self, x, xd):
        L, q = self._legs(x)
        return np.einsum("...ik,...k->...i", L, xd) / q

    def physical_jacobian(self, x):
        L, q = self._legs(x)
        return L / q[..., None]  # unit leg directions u_i

    def describe(self):
        return {"mechanism": "point mass on three legs", "m": self.m}


TRIPOD = PointMassTripod()
KNOTS = single_dof_knots((0.0, 0.0, 0.0), 2, [0.3, 0.0, -0.3], [0.0, 1.0, 2.0])


def test_both_implementations_satisfy_the_protocol():
    assert isinstance(TRIPOD, MechanismModel)
    m = as_model(Mechanism())
    assert isinstance(m, ThreeRRPS) and isinstance(m, MechanismModel)
    assert as_model(TRIPOD) is TRIPOD and as_model(Mechanism()) is m
    with pytest.raises(TypeError, match="lacks"):
        as_model(object())


def test_tripod_model_is_right():
    """The test mechanism itself, checked independently: tau balances the mass's
    d'Alembert force along the legs, and det A vanishes (physically) at z = 0 only."""
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.2, 0.2, (20, 3))
    x[:, 2] = np.where(np.abs(x[:, 2]) < 0.05, 0.1, x[:, 2])
    xdd = rng.normal(size=(20, 3))
    tau = TRIPOD.inverse_dynamics(x, 0 * x, xdd).tau
    u = TRIPOD.physical_jacobian(x)
    want = TRIPOD.m * (xdd + [0, 0, G])
    assert np.allclose(np.einsum("ni,nik->nk", tau, u), want, rtol=1e-10, atol=1e-10)
    assert np.all(is_physical(TRIPOD, [[0.1, -0.05, 0.0]]))
    assert not np.any(is_physical(TRIPOD, x))
    h = 1e-6
    e = np.array([0.3, -0.2, 1.0])
    fd = (TRIPOD.det_A(x + h * e) - TRIPOD.det_A(x - h * e)) / (2 * h)
    assert np.allclose(TRIPOD.det_A_derivative(x, e), fd, rtol=1e-6)


def test_the_force_jacobian_is_the_tripods_mass_over_its_legs():
    """tau_jacobian against the tripod's closed form: tau = m (x-ddot + g) u^-1, so
    d tau / d x-ddot = m u^-T, nothing depends on x-dot, and one block asked alone is
    that block of all three."""
    from rrps.protocol import tau_jacobian

    rng = np.random.default_rng(5)
    x = rng.uniform(-0.2, 0.2, (6, 3))
    x[:, 2] = 0.12
    xd, xdd = rng.normal(size=(6, 3)), rng.normal(size=(6, 3))
    full = tau_jacobian(TRIPOD, x, xd, xdd)
    assert full.shape == (6, 3, 9)
    want = TRIPOD.m * np.swapaxes(np.linalg.inv(TRIPOD.physical_jacobian(x)), 1, 2)
    assert np.allclose(full[:, :, 6:], want, rtol=1e-6, atol=1e-8)
    assert np.allclose(full[:, :, 3:6], 0.0, atol=1e-6)
    alone = tau_jacobian(TRIPOD, x, xd, xdd, wrt=("xdd",))
    assert np.array_equal(alone, full[:, :, 6:])


def test_crossing_conditions_on_the_tripod():
    """rrps.crossing on the new mechanism: the null vector is e_z, and Eq. 14 (n^T W_a = 0)
    holds exactly when the mass is in free fall at t_s."""
    n = null_vector(TRIPOD, [0.05, 0.0, 0.0])
    assert np.allclose(np.abs(n), [0, 0, 1], atol=1e-12)
    for zdd, met in ((-G, True), (-G + 0.5, False)):
        from rrps.crossing import jet_motion

        jet = np.array([[0, 0, 0], [0, 0, -0.6], [0, 0, zdd]], float)
        tay = motion_taylor(TRIPOD, jet_motion(1.0, jet), 1.0, order=3)
        assert tay.order == 1
        conds = conditions(TRIPOD, tay, "paper", 2.0, x_s=np.zeros(3), k=1)
        assert all(c.met for c in conds) is met


def test_planner_crosses_the_tripod_singularity():
    """rrps.planning.plan on the new mechanism: a bounded crossing of z = 0 at t = 1 s, in
    free fall there, with forces that match the model's own inverse dynamics."""
    pl = plan(TRIPOD, KNOTS, (2,))
    assert pl.status is PlanStatus.BOUNDED, pl.notes
    (c,) = pl.crossings
    assert c.t == pytest.approx(1.0) and c.bounded
    x, xd, xdd = pl.motion(np.array([c.t]))
    assert xdd[0, 2] == pytest.approx(-G, abs=1e-6 * G)
    # before any condition the same path at rest-to-rest timing is unbounded at z = 0
    mot = rest_to_rest(np.array([0, 0, 0.3]), np.array([0, 0, -0.3]), 2.0)
    near = TRIPOD.inverse_dynamics(*mot(np.array([1.0 - 1e-6])))
    assert np.max(np.abs(near.tau)) > 1e4
    assert math.isfinite(pl.peak) and pl.peak < 20 * TRIPOD.weight_force()
    t = np.linspace(0.05, 1.95, 40)
    t = t[np.abs(t - 1.0) > 0.05]
    ref = TRIPOD.inverse_dynamics(*pl.motion(t)).tau
    assert np.allclose(pl.forces_at(t), ref, rtol=1e-9, atol=1e-9)
    assert pl.to_dict((2,))["mechanism"] == "point mass on three legs"


def test_plan_files_for_any_mechanism(tmp_path):
    """rrps.report.write_plan formats a plan of the new mechanism too (plan.json, plan.csv
    and the figures), with its own coordinate names and label."""
    import json

    from rrps.report import write_plan

    pl = plan(TRIPOD, KNOTS, (2,))
    d = write_plan(pl, (2,), tmp_path)
    saved = json.loads((tmp_path / "plan.json").read_text())
    assert saved["mechanism"] == "point mass on three legs" and saved["status"] == "bounded"
    assert saved["piecewise"]["coordinates"] == ["z"]
    assert all((tmp_path / f).exists() for f in ("plan.csv", "crossing.png", "actuators.png"))
    assert len(d["files"]) >= 4


def test_the_compiled_kernel_gives_the_jax_kinematics():
    """q, A, det A, the pose, the twist Jacobian J, the chart's E and the leg vectors come
    from the compiled kernel (rrps.rrps3._fast) for any batch, real or complex (no JAX
    trace or XLA compile per size);
    the JAX kernels are the reference and agree to rounding, in every configuration and
    chart."""
    from rrps.rrps3 import kinematics as kin
    from rrps.rrps3.builtin import as_model
    from rrps.rrps3.mjcf import default_reference

    rng = np.random.default_rng(1)
    for cfg in (
        Configuration.named("I"),
        Configuration.named("I", chart="paper"),
        Configuration.named("II", np.radians(45), np.radians(45)),
        Configuration.named("III"),
        Configuration.per_leg((0.0, 0.5, 1.0)),
    ):
        mech = Mechanism(config=cfg)
        x = default_reference(mech) + rng.normal(0, 0.05, (300, 3))
        for xs in (x[0], x[:5], x, x.reshape(3, 100, 3)):
            for f in (
                kin.jacobian_A,
                kin.inverse_kinematics,
                kin.det_A,
                lambda m, v, **k: kin.pose(m, v, **k).B,
                kin.twist_jacobian,
                kin.chart_jacobian,
            ):
                a, b = f(mech, xs), f(mech, xs, backend="jax")
                assert a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-14)
        z = x[:40] + 1j * rng.normal(0, 0.01, (40, 3))
        assert np.allclose(
            kin.det_A_complex(mech, z),
            kin.det_A_complex(mech, z, backend="jax"),
            rtol=1e-12,
            atol=1e-14,
        )
        assert np.allclose(
            kin.twist_jacobian(mech, z), kin.twist_jacobian(mech, z, backend="jax"), atol=1e-14
        )
        legs = np.einsum("nij,ij->ni", kin._call(mech, "legs", x, backend="jax"), mech.t_axes)
        assert np.allclose(kin.leg_plane_residual(mech, x), legs, atol=1e-14)
        assert np.array_equal(as_model(mech).jacobian_A(x), kin.jacobian_A(mech, x))
    with pytest.raises(InputError, match="backend = 'numpy' is out of range"):
        kin.det_A(mech, x, backend="numpy")
