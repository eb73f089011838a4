"""Crossing a Type-2 singularity: the conditions at t_s and the exact forces there.

Paper Section 4.1 (Eqs. 14-21) and ``docs/conventions.md`` ("Lagrange's equations and
the crossing"). Along a motion x(t), lambda(t) = sigma(t) / delta(t) with
sigma = adj(A)^T W_a and delta = det A (Eqs. 15-17), and tau = 2 q lambda (N).

Everything here works on Taylor coefficients at t_s. delta, sigma and q are analytic in t
along a polynomial motion, so Cauchy's integral formula on a small circle |t - t_s| = r in
the complex plane, by the trapezoid rule (one FFT over the compiled kernel evaluated at
complex times), gives each coefficient to rounding. No 0/0 is ever evaluated:

* the order k of the zero of delta at t_s is the index of its first non-zero coefficient;
* the general rule: tau is bounded through t_s exactly when sigma_0 .. sigma_{k-1} vanish,
  and then tau(t_s) = 2 q(t_s) sigma_k / delta_k (L'Hopital k times);
* the paper's rule: Eq. 14, n^T W_a(t_s) = 0; Eq. 18, sigma(t_s) = 0; Eq. 20,
  sigma'(t_s) = 0 (with delta'(t_s) = 0 presumed), as the paper states them.

Residuals are reported in force units: a non-zero sigma_j (j < k) makes
tau ~ r_j / (t - t_s)^(k - j) with r_j = max_i |2 q_i sigma_j,i / delta_k|, in N s^(k-j).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from rrps._doc import shared
from rrps.defaults import TOLERANCES
from rrps.protocol import KernelTerms, KernelTermsA, MechanismModel, actuator_units
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import InputError, Mechanism
from rrps.trajectory import PolynomialMotion

__all__ = [
    "Condition",
    "KernelTerms",
    "KernelTermsA",
    "conditions",
    "evaluate",
    "force_limit",
    "jet_motion",
    "motion_taylor",
    "null_vector",
    "RULES",
    "Taylor",
    "taylor_radius",
    "taylor_scale",
    "weight_force",
]

RULES = ("general", "paper")
#: coefficients below this fraction of the largest (each scaled by r^j) count as zero
ZERO_REL = TOLERANCES.zero_rel
#: a condition is met when its residual is below this fraction of the mechanism's weight
#: times T^(k - j) (T: the motion's duration)
MET_REL = TOLERANCES.met_rel
POINTS = 64


@shared
def weight_force(mech: Mechanism | MechanismModel) -> float:
    """The whole mechanism's weight: the force scale residuals are judged against.

    @@model

    Returns
    -------
    float
        N.
    """
    return as_model(mech).weight_force()


@shared
def evaluate(mech: Mechanism | MechanismModel, x, xd, xdd, with_A: bool = False):
    """W_a, sigma, delta, q and its rates (and A) at samples, from the compiled kernel.

    @@model
    x, xd, xdd : array_like, shape (N, 3)
        A motion's samples (rad, m; per s; per s^2); complex samples give the
        holomorphic extension.
    with_A : bool
        Also return A.

    Returns
    -------
    KernelTerms or KernelTermsA
        W_a (N, 3), sigma = adj(A)^T W_a (N, 3), delta = det A (N,), q, q-dot, q-ddot
        (N, 3)[, A (N, 3, 3)] (:func:`rrps.rrps3._fast.run`); a tuple, by name or in
        that order.
    """
    return as_model(mech).terms(x, xd, xdd, with_A)


@dataclass(frozen=True)
class Taylor:
    """Taylor coefficients at t_s (ascending powers of t - t_s, s): delta (K+1,), sigma,
    W_a, q (K+1, n); radius r (s) of the circle they came from; beta (K+1, n), the force
    factor -dg_i/dq_i (the 3-(rR)PS: 2 q), so that tau = beta sigma / delta."""

    t_s: float
    delta: np.ndarray
    sigma: np.ndarray
    W_a: np.ndarray
    q: np.ndarray
    radius: float
    beta: np.ndarray | None = None

    @property
    def order(self) -> int:
        """Order k of the zero of delta at t_s (0: delta(t_s) != 0)."""
        w = np.abs(self.delta) * self.radius ** np.arange(len(self.delta))
        nz = np.nonzero(w > ZERO_REL * np.max(w))[0]
        return int(nz[0]) if len(nz) else len(self.delta)

    def derivative(self, name: str, j: int) -> np.ndarray:
        """d^j/dt^j of 'delta', 'sigma', 'W_a' or 'q' at t_s."""
        return getattr(self, name)[j] * math.factorial(j)


def taylor_radius(motion: PolynomialMotion, t_s: float, scale: float = 1.0) -> float:
    """The radius of :func:`motion_taylor`'s default circle.

    Parameters
    ----------
    motion : PolynomialMotion
    t_s : float
        The circle's centre, s.
    scale : float
        The model's ``taylor_scale`` (:func:`taylor_scale`): the excursion is 0.3 scale.

    Returns
    -------
    float
        s: the largest r <= T/10 with sum_j |a_j| r^j <= 0.3 (a_j the coefficients in
        powers of t - t_s, j >= 1), so that x stays within 0.3 (rad, or m) of x(t_s) on the
        circle and the kernel far from the branch points of q = sqrt(...).
    """
    T = max(motion.t_end - motion.t_start, 1e-6)
    a = motion.coefficients if motion.center == t_s else motion.recentred(t_s).coefficients
    w = np.max(np.abs(np.asarray(a)[1:]), axis=1)
    # r = 0.1 T shrunk by 0.8 until the bound holds (at most 80 times), every candidate at
    # once: cumprod multiplies in the loop's order, so r is the same to the last bit
    rs = np.cumprod(np.r_[0.1 * T, np.full(80, 0.8)])
    ok = np.sum(w * rs[:80, None] ** np.arange(1, len(w) + 1), axis=1) <= 0.3 * scale
    return float(rs[np.argmax(ok)] if ok.any() else rs[80])


def taylor_scale(mech) -> float:
    """How far, in the units of x (rad or m), the model's holomorphic extension may be taken
    from a real pose for the Taylor circles: the model's ``taylor_scale`` (optional in the
    protocol; a mechanism much smaller than a metre sets it to keep the circles inside its
    workspace, away from the branch points of its inverse kinematics), default 1.

    Parameters
    ----------
    mech : Mechanism or MechanismModel

    Returns
    -------
    float
    """
    return float(getattr(as_model(mech), "taylor_scale", 1.0))


@shared
def motion_taylor(
    mech: Mechanism | MechanismModel,
    motion: PolynomialMotion,
    t_s: float,
    order: int = 6,
    radius: float | None = None,
    points: int = POINTS,
) -> Taylor:
    """Taylor coefficients of delta, sigma, W_a and q at t_s along a motion.

    @@model
    motion : PolynomialMotion
    t_s : float
        s.
    order : int
    radius : float, optional
        Cauchy's circle |t - t_s| = r, s.
    points : int
        Trapezoid nodes (one FFT).

    Returns
    -------
    Taylor

    Notes
    -----
    The aliasing error falls like (r/R)^points, the rounding error is about
    1e-16 max|f| / r^j.
    """
    r = taylor_radius(motion, t_s, taylor_scale(mech)) if radius is None else float(radius)
    z = t_s + r * np.exp(2j * np.pi * np.arange(points) / points)
    x, xd, xdd = motion(z)
    Wa, sig, dlt, q, _, _ = evaluate(mech, x, xd, xdd)
    beta = as_model(mech).force_factor(x, q)
    scale = r ** np.arange(order + 1)
    # one FFT over every column (each column's transform is computed alone, as before)
    c = np.fft.fft(np.column_stack([dlt, sig, Wa, q, beta]), axis=0) / points
    c = np.real(c[: order + 1]) / scale[:, None]
    d, sig, Wa, q, beta = (
        np.ascontiguousarray(v)
        for v in np.split(c, np.cumsum([1, sig.shape[1], Wa.shape[1], q.shape[1]]), axis=1)
    )
    return Taylor(float(t_s), d[:, 0], sig, Wa, q, r, beta)


def jet_motion(t_s: float, jet) -> PolynomialMotion:
    """The Taylor polynomial at t_s of a motion with given derivatives there.

    Parameters
    ----------
    t_s : float
        s.
    jet : array_like, shape (m + 1, 3)
        x^(j)(t_s), j = 0..m.

    Returns
    -------
    PolynomialMotion
        Centred at t_s (for :func:`motion_taylor`).
    """
    jet = np.asarray(jet, float)
    a = jet / np.array([math.factorial(j) for j in range(len(jet))])[:, None]
    return PolynomialMotion(a, t_s - 1.0, t_s + 1.0, float(t_s))


@dataclass(frozen=True)
class Condition:
    """One crossing condition at t_s and how far the motion is from meeting it.

    name: e.g. 'sigma_0 = 0' (general rule) or 'Eq. 14: n^T W_a = 0' (paper's rule);
    residual: N s^power for sigma conditions (the coefficient of the blow-up
    tau ~ residual / (t - t_s)^power), N m for Eq. 14; power: that exponent; tolerance:
    the residual below which it counts as met; automatic: met whatever the values at t_s
    (set by the caller that knows, else False); values: the signed components whose
    largest magnitude is the residual (what a solver drives to zero); force_unit: the
    actuators' (N for legs, N m for revolute motors), the unit of the residual with
    s^power."""

    name: str
    residual: float
    power: int
    tolerance: float
    automatic: bool = False
    values: tuple = ()
    force_unit: str = "N"

    @property
    def met(self) -> bool:
        return self.residual <= self.tolerance

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "residual": self.residual,
            "units": self.units,
            "tolerance": self.tolerance,
            "met": self.met,
            "automatic": self.automatic,
        }

    @property
    def units(self) -> str:
        if self.name.startswith("Eq. 14"):
            return "N m"
        f = self.force_unit
        return f if self.power == 0 else (f"{f} s" if self.power == 1 else f"{f} s^{self.power}")


@shared
def null_vector(mech: Mechanism | MechanismModel, x) -> np.ndarray:
    """The unit n with A(x) n = 0 (paper Eq. 9).

    @@model
    x : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (3,)
        The last right singular vector of A.
    """
    key = tuple(float(v) for v in np.asarray(x, float))
    return _null_cached(mech, key)  # type: ignore[arg-type]  # models hash by identity


@lru_cache(maxsize=256)
def _null_cached(mech: Mechanism | MechanismModel, x: tuple) -> np.ndarray:
    z = np.zeros((1, len(x)))
    A = evaluate(mech, np.array([x]), z, z, with_A=True).A[0]
    _, _, vt = np.linalg.svd(A)
    return vt[-1]


@shared
def conditions(
    mech: Mechanism | MechanismModel,
    tay: Taylor,
    rule: str,
    duration: float,
    x_s=None,
    k: int | None = None,
    tol=None,
) -> list[Condition]:
    """The crossing conditions at t_s with their residuals (see the module).

    @@model
    tay : Taylor
        The Taylor coefficients at t_s (:func:`motion_taylor`).
    rule : {'general', 'paper'}
        k conditions sigma_j = 0, j < k; or the paper's Eqs. 14, 18 and 20.
    @duration
    x_s : array_like, shape (3,), optional
        The pose at t_s (Eq. 14's null vector of A(t_s)).
    k : int, optional
        The order of the zero of delta to judge against (default: found in ``tay``).
    tol : Tolerances, optional
        ``tol.met_rel``: a condition is met below this fraction of the weight times
        T^(k - j) (default TOLERANCES).

    Returns
    -------
    list of Condition
    """
    met_rel = (tol or TOLERANCES).met_rel
    if rule not in RULES:
        raise InputError(f"rule = {rule!r} is out of range: one of {', '.join(RULES)}")
    k = tay.order if k is None else k
    if k == 0:
        return []
    assert tay.beta is not None, "the motion's Taylor series carries beta"
    dk = tay.delta[k]
    b0 = tay.beta[0]
    Fw = weight_force(mech)
    unit = actuator_units(as_model(mech))[1]

    def sigma_cond(name, j):
        v = b0 * tay.sigma[j] / dk
        return Condition(
            name,
            float(np.max(np.abs(v))),
            k - j,
            met_rel * Fw * duration ** (k - j),
            values=tuple(v),
            force_unit=unit,
        )

    if rule == "general":
        return [sigma_cond(f"sigma_{j} = 0", j) for j in range(k)]
    if x_s is None:
        raise InputError("x_s is out of range: the paper's rule needs the singular pose")
    w = float(null_vector(mech, x_s) @ tay.W_a[0])
    scale = met_rel * Fw * as_model(mech).length_scale
    out = [
        Condition("Eq. 14: n^T W_a(t_s) = 0", abs(w), 0, scale, values=(w,)),
        sigma_cond("Eq. 18: sigma(t_s) = 0", 0),
    ]
    if len(tay.sigma) > 1:
        out.append(sigma_cond("Eq. 20: sigma'(t_s) = 0", 1))
    return out


def force_limit(tay: Taylor, k: int | None = None) -> np.ndarray:
    """The exact force at t_s, tau(t_s) = beta(t_s) sigma_k / delta_k (Eqs. 19, 21; the
    3-(rR)PS: beta = 2 q).

    Parameters
    ----------
    tay : Taylor
    k : int, optional
        The order of the zero (default: found in ``tay``).

    Returns
    -------
    ndarray, shape (3,)
        N; the limit when sigma_j = 0 for every j < k (L'Hopital's rule k times).
    """
    k = tay.order if k is None else k
    assert tay.beta is not None, "the motion's Taylor series carries beta"
    return tay.beta[0] * tay.sigma[k] / tay.delta[k]
