"""The mechanism seam: what crossing, planning and their checks need of a mechanism.

Crossing (:mod:`rrps.crossing`), planning (:mod:`rrps.planning`) and the planner's checks
use a mechanism only through :class:`MechanismModel`. The 3-(rR)PS in its three
configurations is one implementation (:class:`rrps.rrps3.builtin.ThreeRRPS`, which
:func:`rrps.rrps3.builtin.as_model` wraps a :class:`~rrps.rrps3.model.Mechanism` in); any
object with these members is another, and plugs in without a change to those layers (the tests plan
a crossing for a deliberately different one, a point mass on three legs).

Contract (n output coordinates x and n actuated coordinates q (the 3-(rR)PS: n = 3); SI
units; arrays of samples have a leading dimension N; every method that takes x accepts
complex x where the contract says so, and then returns the holomorphic extension, for the
Taylor machinery):

* ``coordinate_names`` (n str) and ``coordinate_units`` (n str: 'rad' or 'm').
* ``stroke``: (q_min, q_max), m, every leg's allowed length.
* ``length_scale``: m, a length that turns the moment-like entries of W_a (N m) into
  forces (the 3-(rR)PS: the platform radius b).
* ``weight_force()``: N, the whole mechanism's weight; residuals are judged against it.
* ``terms(x, xd, xdd, with_A=False)``: :class:`KernelTerms` (or :class:`KernelTermsA`):
  W_a (the generalised forces of paper Eq. 10, d/dt dL/dx-dot - dL/dx), sigma =
  adj(A)^T W_a, delta = det A, q, q-dot, q-ddot; real or complex samples (N, n).
  The actuator forces are tau = beta sigma / delta (paper Eqs. 15-16; ``force_factor``).
* ``inverse_kinematics(x)`` -> q (..., n); ``check_stroke(x, what)`` -> q, raising
  :class:`rrps.errors.Unreachable` outside the stroke.
* ``jacobian_A(x)`` (..., n, n); ``det_A(x)`` (...), real or complex;
  ``det_A_derivative(x, e)``: d(det A)/ds along x + s e.
* ``inverse_dynamics(x, xd, xdd, t=None)`` -> :class:`rrps.protocol.InverseDynamics`,
  finite wherever only the chart degenerates.
* ``physical_jacobian(x)`` (..., m, m): a dimensionless chart-free Jacobian of the
  output twist (real or complex); it loses rank exactly at physical Type-2 singularities.
  Where det A = 0 but it has full rank, only the chart degenerates.
* ``force_factor(x, q)`` -> beta (..., n) = -dg_i/dq_i, so that tau = beta sigma / delta
  (the closure equations g_i depend on q through q_i alone: B = -diag(beta); the
  3-(rR)PS's g_i = h_i(x) - q_i^2 gives beta = 2 q); real or complex.
* ``q_velocity(x, xd)`` -> q-dot (..., n).
* ``x_from_pose(R, p, near)`` (for the controllers of :mod:`rrps.sim.control`): x of a
  measured pose of the output body (the one nearest ``near``), or None.
* ``describe()``: a JSON-ready dict naming the mechanism and its parameters.
* ``actuator_units`` (optional, default ('m', 'N')): the units of q and of tau
  (:func:`actuator_units`; a revolute motor's are ('rad', 'N m')).
* ``coordinate_defaults`` (optional, default 0 for every coordinate): the value a
  coordinate a path does not move takes when the user does not fix it, or None where no
  value makes sense (the 3-(rR)PS's height z in Configuration III) and the user must
  (:func:`coordinate_defaults`).
* ``chart_measure(x)`` (optional) -> float: sigma_min / sigma_max of the chart's
  Jacobian at one pose x (n,), the map from x-dot to the output twist; it tells a chart
  singularity (only the chart degenerates) from a physical one where the chart-free test
  alone is close to its tolerance (:func:`chart_measure`; without it, unknown).
* ``pose_details(x)`` (optional) -> dict: what the mechanism adds to the record of one
  pose, JSON-ready (the 3-(rR)PS: the platform's p and R, the leg-plane residual; a
  described mechanism: its joints' names and units; :func:`pose_details`).
* ``skeleton(x)`` (for the drawings: ``rrps view``, ``rrps animate``) -> :class:`Skeleton`,
  the mechanism at one pose as line segments.
* ``mujoco()`` (for :mod:`rrps.sim.verify`): the mechanism's :class:`SimulationBinding`.
* ``perturbed(rng, rel, geometry)`` (for :func:`rrps.sim.verify.study`): the same kind of
  model as built rather than as modelled: masses, inertias and centres of mass scaled by
  (1 + rel u), the geometry moved by geometry u (m), u drawn from the NumPy ``Generator``
  ``rng`` (the 3-(rR)PS: :func:`rrps.rrps3.model.perturbed`).

A :class:`SimulationBinding` is what the MuJoCo checks need of a mechanism
(:mod:`rrps.rrps3.mjcf`):

* ``default_reference()`` -> x (n,), the pose the model is assembled at by default;
* ``mjcf(x_ref=None, timestep=1e-4)`` -> the MJCF text: an open tree, its loop closures
  as ``<connect>`` equalities with an explicit ``solref``, one motor (gear 1) per
  actuated joint in the order of q;
* ``load(x_ref=None, timestep=1e-4)`` -> :class:`rrps.core.mujoco.Loaded`: the compiled model
  and its addresses (actuated joints, q offsets, connects, the output body);
* ``state(loaded, x, xd, xdd)`` -> (qpos, qvel, qacc) of the tree along a motion;
* ``output_pose(x)`` -> (p (N, 3) m, R (N, 3, 3)), the planned pose of the output body.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from rrps._doc import shared
from rrps.defaults import TOLERANCES, Tolerances
from rrps.tables import csv_text, plotting

__all__ = [
    "DynamicsStatus",
    "InverseDynamics",
    "actuator_units",
    "chart_measure",
    "coordinate_defaults",
    "pose_details",
    "Skeleton",
    "skeleton",
    "COMPLEX_STEP",
    "complex_step_gradient",
    "KernelTerms",
    "KernelTermsA",
    "MechanismModel",
    "SimulationBinding",
    "SimulatedModel",
    "simulated",
    "is_physical",
    "open_loop_rates",
    "tau_jacobian",
    "physical_det",
    "physical_det_gradient",
    "physical_measure",
    "sigma_ratio",
]


class KernelTerms(NamedTuple):
    """A mechanism's kernel outputs at N samples (``MechanismModel.terms``), by name."""

    Wa: np.ndarray  #: (N, n) the generalised forces W_a, N m or N
    sigma: np.ndarray  #: (N, n) adj(A)^T W_a
    delta: np.ndarray  #: (N,) det A
    q: np.ndarray  #: (N, n) leg lengths, m
    qd: np.ndarray  #: (N, n) m/s
    qdd: np.ndarray  #: (N, n) m/s^2


class KernelTermsA(NamedTuple):
    """:class:`KernelTerms` and A (N, n, n)."""

    Wa: np.ndarray
    sigma: np.ndarray
    delta: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    A: np.ndarray


@runtime_checkable
class MechanismModel(Protocol):
    """What crossing and planning need of a mechanism (the module docstring is the
    contract)."""

    coordinate_names: tuple[str, ...]
    coordinate_units: tuple[str, ...]
    stroke: tuple[float, float]
    length_scale: float

    def weight_force(self) -> float: ...

    def terms(self, x, xd, xdd, with_A: bool = False): ...

    def inverse_kinematics(self, x) -> np.ndarray: ...

    def check_stroke(self, x, what: str = "x is unreachable") -> np.ndarray: ...

    def jacobian_A(self, x) -> np.ndarray: ...

    def det_A(self, x) -> np.ndarray: ...

    def det_A_derivative(self, x, e) -> np.ndarray: ...

    def inverse_dynamics(self, x, xd, xdd, t=None): ...

    def physical_jacobian(self, x) -> np.ndarray: ...

    def q_velocity(self, x, xd) -> np.ndarray: ...

    def force_factor(self, x, q) -> np.ndarray: ...

    def describe(self) -> dict: ...


@runtime_checkable
class SimulationBinding(Protocol):
    """What the MuJoCo checks need of a mechanism (the module docstring is the
    contract)."""

    def default_reference(self) -> np.ndarray: ...

    def mjcf(self, x_ref=None, timestep: float = 1e-4) -> str: ...

    def load(self, x_ref=None, timestep: float = 1e-4): ...

    def state(self, loaded, x, xd, xdd): ...

    def output_pose(self, x): ...


@runtime_checkable
class SimulatedModel(MechanismModel, Protocol):
    """A :class:`MechanismModel` with the members the MuJoCo checks and the controllers
    need (``mujoco``, ``x_from_pose``, ``perturbed``; the module docstring is the
    contract)."""

    def mujoco(self) -> SimulationBinding: ...

    def x_from_pose(self, R, p, near=None): ...

    def perturbed(self, rng, rel: float, geometry: float) -> SimulatedModel: ...


def simulated(model) -> SimulatedModel:
    """``model`` as one the MuJoCo checks can run.

    Parameters
    ----------
    model : MechanismModel

    Returns
    -------
    SimulatedModel
        ``model`` itself.

    Raises
    ------
    TypeError
        It lacks a member the checks need (named).
    """
    missing = [n for n in ("mujoco", "x_from_pose", "perturbed") if not hasattr(model, n)]
    if missing:
        raise TypeError(
            f"{type(model).__name__} cannot be simulated: it lacks {', '.join(missing)} "
            "(see rrps.protocol.SimulatedModel)"
        )
    return model


def actuator_units(model) -> tuple[str, str]:
    """(unit of q, unit of tau) of a model: its optional ``actuator_units``, else the
    3-(rR)PS's legs, ('m', 'N').

    Parameters
    ----------
    model : MechanismModel or Mechanism

    Returns
    -------
    (str, str)
    """
    u = tuple(getattr(model, "actuator_units", ("m", "N")))
    return str(u[0]), str(u[1])


def coordinate_defaults(model) -> tuple:
    """The value each coordinate takes when a path neither moves nor fixes it: the
    model's optional ``coordinate_defaults``, else 0 for every coordinate.

    Parameters
    ----------
    model : MechanismModel

    Returns
    -------
    tuple of (float or None), length n
        SI units; None: the user must give that coordinate.
    """
    n = len(model.coordinate_names)
    return tuple(getattr(model, "coordinate_defaults", (0.0,) * n))


def chart_measure(model, x) -> float | None:
    """sigma_min / sigma_max of the chart's Jacobian at one pose, or None where the model
    does not say (its optional ``chart_measure``).

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (n,)

    Returns
    -------
    float or None
        0 where the chart degenerates; None: unknown.
    """
    fn = getattr(model, "chart_measure", None)
    return None if fn is None else float(fn(np.asarray(x, float)))


def pose_details(model, x) -> dict:
    """What a mechanism adds to the record of one pose (its optional ``pose_details``,
    JSON-ready), else nothing.

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (n,)

    Returns
    -------
    dict
    """
    fn = getattr(model, "pose_details", None)
    return {} if fn is None else dict(fn(np.asarray(x, float)))


@dataclass(frozen=True)
class Skeleton:
    """A mechanism at one pose as lines, for drawing (the model's ``skeleton(x)``), m.

    Attributes
    ----------
    segments : ndarray, shape (S, 2, 3)
        The links, each from one end to the other.
    leg : ndarray of int, shape (S,)
        The actuated joint each link's chain holds (its colour; -1: none).
    plate : ndarray, shape (M, 3)
        The output body's polygon (one point or none: drawn as a point).
    base : ndarray, shape (K, 3)
        The joints fixed to the ground.
    origin : ndarray, shape (3,)
        The output body's reference point (where a gained twist is drawn).
    axes : ndarray, shape (K, 2, 3)
        Joint axes drawn as dashed lines through the base joints (the 3-(rR)PS's t_i;
        may be empty).
    base_outline : bool
        Whether the base joints outline a plate (drawn closed) or stand alone.
    """

    segments: np.ndarray
    leg: np.ndarray
    plate: np.ndarray
    base: np.ndarray
    origin: np.ndarray
    axes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))
    base_outline: bool = False


def skeleton(model, x) -> Skeleton:
    """The mechanism at one pose, for drawing (the model's ``skeleton``).

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (n,)

    Returns
    -------
    Skeleton

    Raises
    ------
    TypeError
        The model cannot be drawn: it has no ``skeleton``.
    """
    fn = getattr(model, "skeleton", None)
    if fn is None:
        raise TypeError(f"{type(model).__name__} cannot be drawn: it has no skeleton(x)")
    return fn(np.asarray(x, float))


def physical_measure(model: MechanismModel, x) -> np.ndarray:
    """sigma_min / sigma_max of the model's chart-free Jacobian.

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (..., n)

    Returns
    -------
    ndarray, shape (...)
        Zero exactly at physical Type-2 singularities.
    """
    return sigma_ratio(model.physical_jacobian(x))


def sigma_ratio(J: np.ndarray) -> np.ndarray:
    """sigma_min / sigma_max of matrices (..., m, m).

    Parameters
    ----------
    J : ndarray, shape (..., m, m)

    Returns
    -------
    ndarray, shape (...)
        NaN where J holds a non-finite entry (a pose the model cannot assemble).
    """
    J = np.asarray(J)
    ok = np.all(np.isfinite(J), axis=(-2, -1))
    out = np.full(J.shape[:-2], np.nan)
    if np.any(ok):
        s = np.linalg.svd(J[ok], compute_uv=False)
        out[ok] = s[..., -1] / s[..., 0]
    return out[()]  # a scalar for one matrix, as numpy's own reductions give


@shared
def is_physical(model: MechanismModel, x, tol: Tolerances | None = None) -> np.ndarray:
    """Whether the chart-free Jacobian has lost rank at each pose: the one test of a zero
    of det A's kind.

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (..., n)
    @tol_rank

    Returns
    -------
    ndarray of bool, shape (...)
    """
    return physical_measure(model, x) < (tol or TOLERANCES).rank


def physical_det(model: MechanismModel, x) -> np.ndarray:
    """det of the model's chart-free Jacobian: it changes sign across physical
    singularities.

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (..., n)
        Complex x gives the holomorphic extension.

    Returns
    -------
    ndarray, shape (...)
    """
    return np.linalg.det(model.physical_jacobian(x))


#: complex step for :func:`physical_det_gradient` (exact to rounding: no subtraction)
COMPLEX_STEP = 1e-20


def complex_step_gradient(f, x) -> tuple[np.ndarray, np.ndarray]:
    """f(x) and its gradient by complex-step differentiation (exact to rounding).

    Parameters
    ----------
    f : callable
        Holomorphic in x: complex (M, n) -> complex (M,).
    x : array_like, shape (N, n)

    Returns
    -------
    value : ndarray, shape (N,)
    gradient : ndarray, shape (N, n)
    """
    x = np.atleast_2d(np.asarray(x, float))
    n, dof = x.shape
    X = np.repeat(x[None], dof + 1, axis=0).astype(complex)
    for j in range(dof):
        X[j + 1, :, j] += 1j * COMPLEX_STEP
    D = np.asarray(f(X.reshape(-1, dof))).reshape(dof + 1, n)
    return np.real(D[0]), (np.imag(D[1:]) / COMPLEX_STEP).T


def physical_det_gradient(model: MechanismModel, x) -> tuple[np.ndarray, np.ndarray]:
    """:func:`physical_det` and its gradient, by complex-step differentiation.

    Parameters
    ----------
    model : MechanismModel
    x : array_like, shape (N, n)

    Returns
    -------
    D : ndarray, shape (N,)
    dD_dx : ndarray, shape (N, n)
        Exact to rounding (no subtraction).
    """
    return complex_step_gradient(lambda X: physical_det(model, X), x)


#: step of the central differences in :func:`tau_jacobian` (rad, m; per s; per s^2)
RATE_STEP = 1e-6
#: the state blocks :func:`tau_jacobian` can differentiate by, in order
STATE_BLOCKS = ("x", "xd", "xdd")


def tau_jacobian(model: MechanismModel, x, xd, xdd, wrt=STATE_BLOCKS, h: float = RATE_STEP):
    """Partial derivatives of the actuator forces tau(x, x-dot, x-ddot) by central
    differences of the model's ``inverse_dynamics``.

    Parameters
    ----------
    model : MechanismModel
    x, xd, xdd : array_like, shape (N, n)
        The states (rad, m; per s; per s^2).
    wrt : sequence of {'x', 'xd', 'xdd'}
        The blocks to differentiate by, in :data:`STATE_BLOCKS` order.
    h : float
        The step.

    Returns
    -------
    ndarray, shape (N, n, n len(wrt))
        T[k, i, j] = d tau_i / d (the j-th differentiated state entry) at state k (N per
        unit of that entry).
    """
    x, xd, xdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, xd, xdd))
    N, n = x.shape
    cols = np.concatenate([np.arange(n) + n * STATE_BLOCKS.index(b) for b in wrt])
    m = len(cols)
    steps = np.zeros((2 * m, 3 * n))
    steps[np.arange(m), cols], steps[m + np.arange(m), cols] = h, -h  # +-h on each entry
    state = np.concatenate([x, xd, xdd], axis=1)[:, None, :] + steps[None]  # (N, 2m, 3n)
    s = state.reshape(-1, 3 * n)
    tau = model.inverse_dynamics(s[:, :n], s[:, n : 2 * n], s[:, 2 * n :]).tau
    tau = tau.reshape(N, 2 * m, n)
    return np.swapaxes((tau[:, :m] - tau[:, m:]) / (2 * h), 1, 2)


def open_loop_rates(model: MechanismModel, x, xd, xdd) -> np.ndarray:
    """Eigenvalues of the open-loop dynamics linearised about each state of a
    motion, with the actuator forces held at the values that produce it.

    Parameters
    ----------
    model : MechanismModel
        Its ``inverse_dynamics``.
    x, xd, xdd : array_like, shape (N, n)
        Output coordinates and their first and second time derivatives.

    Returns
    -------
    ndarray of complex, shape (N, 2 n)
        1/s; NaN on a row at a singularity, where the inertia in x is singular.

    Notes
    -----
    With tau fixed, tau(x + dx, x-dot + dx-dot, x-ddot + dx-ddot) = tau gives
    dx-ddot = -T_xdd^-1 (T_x dx + T_xd dx-dot), T_* the partial derivatives of the inverse
    dynamics (:func:`tau_jacobian`, central differences, step RATE_STEP); the
    eigenvalues are those of [[0, I], [-T_xdd^-1 T_x, -T_xdd^-1 T_xd]]. A positive real
    part r means that a motion driven by its own forces, open loop, leaves itself like
    exp(r t): physics, not a numerical defect.
    """
    T = tau_jacobian(model, x, xd, xdd)  # (N, n, 3n)
    N, n = T.shape[:2]
    out = np.full((N, 2 * n), np.nan, dtype=complex)
    for k in range(N):
        if not np.all(np.isfinite(T[k])) or np.linalg.cond(T[k, :, 2 * n :]) > 1e12:
            continue  # on a (chart or physical) singularity: no linearisation in x there
        Mi = np.linalg.inv(T[k, :, 2 * n :])
        lin = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-Mi @ T[k, :, :n], -Mi @ T[k, :, n : 2 * n]]]
        )
        out[k] = np.linalg.eigvals(lin)
    return out


def _count(mask) -> int:
    """True entries of a sample mask (0 where it was not computed)."""
    return 0 if mask is None else int(np.count_nonzero(mask))


class DynamicsStatus(str, enum.Enum):
    """Whether an inverse-dynamics run's forces are finite (:attr:`InverseDynamics.status`).
    A str: its value is what JSON holds."""

    FINITE = "finite"
    UNBOUNDED = "unbounded at a physical singularity"


@dataclass(frozen=True)
class InverseDynamics:
    """Inverse dynamics along samples (N of them).

    t (N,) s; x, xd, xdd (N, 3) the motion; q, qd, qdd (N, 3) m, m/s, m/s^2; W_a (N, 3)
    generalised forces on x (N m per rad, N for z); sigma (N, 3) = adj(A)^T W_a and
    delta (N,) = det A, so lambda = sigma / delta; tau (N, 3) actuator forces, N (positive
    extends the leg). ``chart_free`` (N,) marks the samples on or next to a chart
    singularity, where tau comes from :func:`chart_free_tau`; ``physical`` (N,) the samples
    on a physical singularity (the chart-free J singular too), where tau is not finite or
    is rounding (see the crossing stage). Empty masks (all False) when not computed.
    """

    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    W_a: np.ndarray
    sigma: np.ndarray
    delta: np.ndarray
    tau: np.ndarray
    chart_free: np.ndarray | None = None
    physical: np.ndarray | None = None

    COLUMNS = (
        "t",
        "q1",
        "q2",
        "q3",
        "qd1",
        "qd2",
        "qd3",
        "qdd1",
        "qdd2",
        "qdd3",
        "tau1",
        "tau2",
        "tau3",
    )

    @property
    def columns(self) -> tuple[str, ...]:
        """The CSV columns for n actuators (:data:`COLUMNS` when n = 3)."""
        n = np.shape(self.q)[1]
        return ("t",) + tuple(f"{k}{i + 1}" for k in ("q", "qd", "qdd", "tau") for i in range(n))

    def table(self) -> np.ndarray:
        return np.column_stack([self.t, self.q, self.qd, self.qdd, self.tau])

    def to_csv(self) -> str:
        """Columns t,q1..qn,qd1..qdn,qdd1..qddn,tau1..taun (s, m, m/s, m/s^2, N; rad and
        N m for revolute actuators)."""
        return csv_text(self.columns, self.table(), digits=15)

    @property
    def status(self) -> DynamicsStatus:
        """FINITE, or UNBOUNDED where a sample's tau is not finite (on a physical
        singularity: no force holds the motion there)."""
        ok = bool(np.all(np.isfinite(self.tau)))
        return DynamicsStatus.FINITE if ok else DynamicsStatus.UNBOUNDED

    def to_dict(self) -> dict:
        """JSON-ready: samples, t_start_s, t_end_s, status, tau_max (max |tau| per actuator
        over the finite samples, N or N m; None where none is), and how many samples are
        chart_free and physical."""
        fin = np.all(np.isfinite(self.tau), axis=1)
        top = np.max(np.abs(self.tau[fin]), axis=0).tolist() if fin.any() else None
        t = np.asarray(self.t, float)
        return {
            "samples": int(len(t)),
            "t_start_s": float(t[0]) if len(t) else None,
            "t_end_s": float(t[-1]) if len(t) else None,
            "status": self.status.value,
            "tau_max": top,
            "chart_free_samples": _count(self.chart_free),
            "physical_samples": _count(self.physical),
        }

    def plot(self, title: str = "inverse dynamics", units: tuple[str, str] = ("m", "N")):
        """tau_i(t) (:func:`rrps.plotting.plot_forces`; ``units``: of q and of tau).

        Returns
        -------
        matplotlib.figure.Figure
        """
        return plotting().plot_forces(self.t, self.tau, title, units=units)
