"""Stage 2 of planning: the crossing conditions at each singular knot (equality constraints).

At a knot t_s on det A = 0 the conditions (:mod:`rrps.crossing`; paper Eqs. 14-21, or the
general order-k rule) depend only on the jet of the motion at t_s: x, x-dot, ..., x^(m).
They are handled by elimination: the free jet entries are split into *dependent* ones,
solved from the conditions (Gauss-Newton, least squares) at every evaluation, and *choices*
left to the optimiser, with the dependents' sensitivity to the choices from the implicit
function theorem. Residuals are in force units (N s^(k-j); N m for Eq. 14).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from rrps import crossing as cr
from rrps._doc import shared
from rrps.planning.settings import GN_STOP, RANK_REL
from rrps.rrps3.model import InputError, Mechanism

__all__ = [
    "Site",
    "classify_dependence",
    "condition_vector",
    "fd_jacobian",
    "jet_order",
    "refuse_broken",
    "relevant_rows",
    "sensitivity",
    "solve_site",
]


def jet_order(rule: str, k: int, family: str = "polynomial") -> int:
    """The highest derivative pinned at a zero of order k.

    Parameters
    ----------
    rule : {'general', 'paper'}
    k : int
        The order of the zero of det A.
    family : {'polynomial', 'spline'}

    Returns
    -------
    int
        max(3, k + 1) for the single polynomial (at least the jerk, as the paper);
        max(3, k + 2) for a spline, which must be C^(k+2) there for tau to be
        continuous through t_s.

    Notes
    -----
    sigma_j needs x^(j+2), so the conditions need x^(k+1) and the limit tau(t_s)
    x^(k+2).
    """
    if rule != "general":
        return 3
    return max(3, k + 2) if family == "spline" else max(3, k + 1)


def relevant_rows(rule: str, k: int) -> int:
    """The highest jet row the conditions depend on.

    Parameters
    ----------
    rule : {'general', 'paper'}
    k : int
        The order of the zero.

    Returns
    -------
    int
        k + 1 for the general rule (sigma_j needs x^(j+2), delta_k x^(k)); the paper's
        Eq. 20 (sigma') needs the jerk.
    """
    return k + 1 if rule == "general" else 3


@dataclass
class Site:
    """A knot on det A = 0 while planning: knot index, t (s), x (3,), kind, order k of the
    zero along the motion, m (jet order pinned), jet (m+1, 3) (nan = free), free entries
    (row, col), dependent / choice split of them, automatic (conditions met whatever the
    jet), snapped_from (the position given, if the knot was moved), varied (3,) mask."""

    index: int
    t: float
    x: np.ndarray
    kind: str
    k: int
    m: int
    jet: np.ndarray
    free: list
    varied: np.ndarray
    snapped_from: np.ndarray | None = None
    dependent: list = field(default_factory=list)
    choice: list = field(default_factory=list)
    automatic: list = field(default_factory=list)
    tol: object = None  #: the call's Tolerances (None: the defaults)

    @property
    def physical(self) -> bool:
        return self.kind == "physical"


@shared
def condition_vector(mech: Mechanism, site: Site, jet, rule, duration):
    """The conditions at a site for a jet, each component scaled by its tolerance.

    @@mech_only
    @site,jet,rule,duration

    Returns
    -------
    vector : ndarray
    conditions : list of Condition
    """
    tay = cr.motion_taylor(mech, cr.jet_motion(site.t, jet), site.t, order=site.k + 1)
    conds = cr.conditions(mech, tay, rule, duration, x_s=site.x, k=site.k, tol=site.tol)
    vec = [v / c.tolerance for c in conds for v in c.values]
    return np.array(vec, float), conds


def _set(jet, entries, values):
    jet = np.array(jet, float, copy=True)
    for (r, c), v in zip(entries, values):
        jet[r, c] = v
    return jet


def fd_jacobian(F, u: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Forward-difference Jacobian of F at u.

    Parameters
    ----------
    F : callable
        u -> ndarray.
    u : ndarray
    f : ndarray
        F(u).

    Returns
    -------
    ndarray, shape (len(f), len(u))
        Steps 1e-6 max(1, |u_i|).
    """
    h = 1e-6 * np.maximum(1.0, np.abs(u))
    return np.column_stack([(F(u + h[i] * np.eye(len(u))[i]) - f) / h[i] for i in range(len(u))])


@shared
def solve_site(mech, site: Site, jet, rule, duration, entries):
    """Solve the conditions at a site for chosen jet entries.

    @@mech_only
    @site,jet,rule,duration
    entries : sequence of (int, int)
        The entries (row, col) to solve for.

    Returns
    -------
    jet : ndarray
    conditions : list of Condition

    Notes
    -----
    Gauss-Newton from the values in ``jet``, least squares if it stalls.
    """
    last = {}

    def F(u):
        vec, last["conds"] = condition_vector(mech, site, _set(jet, entries, u), rule, duration)
        return vec

    u = np.array([jet[r, c] for r, c in entries], float)
    f = F(u)
    if not entries:
        return jet, last["conds"]
    best = (u, f, last["conds"])
    for _ in range(8):
        if not np.all(np.isfinite(f)) or np.max(np.abs(f), initial=0.0) < GN_STOP:
            break
        step = np.linalg.lstsq(fd_jacobian(F, u, f), -f, rcond=None)[0]
        f_new = F(u + step)
        if not np.linalg.norm(f_new) < np.linalg.norm(f):
            break
        u, f = u + step, f_new
        best = (u, f, last["conds"])
    u, f, conds = best
    if np.all(np.isfinite(f)) and np.max(np.abs(f), initial=0.0) >= GN_STOP:
        u = least_squares(
            F, u, method="trf", x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=200
        ).x
        F(u)
        conds = last["conds"]
    return _set(jet, entries, u), conds


@shared
def sensitivity(mech, site: Site, jet, rule, duration, choice) -> np.ndarray:
    """d(dependent entries)/d(choice entries) at a solved jet (implicit function theorem).

    @@mech_only
    @site,jet,rule,duration
    choice : sequence of (int, int)
        The choice entries (row, col) to differentiate by.

    Returns
    -------
    ndarray, shape (n_dep, len(choice))
        -pinv(dC/d dep) dC/d choice, C the scaled conditions (central differences of the
        exact Taylor machinery).
    """
    ent = site.dependent + list(choice)
    u0 = np.array([jet[r, c] for r, c in ent], float)

    def F(u):
        return condition_vector(mech, site, _set(jet, ent, u), rule, duration)[0]

    h = 1e-6 * np.maximum(1.0, np.abs(u0))
    J = np.column_stack(
        [
            (F(u0 + h[i] * np.eye(len(u0))[i]) - F(u0 - h[i] * np.eye(len(u0))[i])) / (2 * h[i])
            for i in range(len(u0))
        ]
    )
    nd = len(site.dependent)
    return -np.linalg.pinv(J[:, :nd]) @ J[:, nd:]


@shared
def classify_dependence(mech, site: Site, rule, duration) -> None:
    """Split a site's free entries into those its conditions determine and those left to choose.

    @@mech_only
    @site,rule,duration

    Returns
    -------
    None
        ``site`` is updated: dependent entries (highest derivative first), choice
        entries, and the conditions met whatever the jet.
    """
    rng = np.random.default_rng(0)
    vecs = []
    for _ in range(3):  # a condition met at random jets is met by the path itself
        jet = site.jet.copy()
        jet[1:, :] = rng.normal(size=jet[1:].shape) * site.varied[None, :]
        vecs.append(condition_vector(mech, site, jet, rule, duration)[1])
    site.automatic = [all(v[i].met for v in vecs) for i in range(len(vecs[0]))]
    if not site.free or not site.physical:
        site.choice = list(site.free)
        return

    def F(u):
        return condition_vector(mech, site, _set(site.jet, site.free, u), rule, duration)[0]

    u0 = np.array([site.jet[r, c] for r, c in site.free])
    J = fd_jacobian(F, u0, F(u0))
    order = sorted(range(len(site.free)), key=lambda i: (-site.free[i][0], site.free[i][1]))
    chosen: list[int] = []
    scale = np.max(np.abs(J)) if J.size and np.all(np.isfinite(J)) else 0.0
    for i in order:
        trial = chosen + [i]
        sv = np.linalg.svd(J[:, trial], compute_uv=False)
        if scale > 0 and sv[-1] > RANK_REL * scale:
            chosen = trial
    site.dependent = [site.free[i] for i in chosen]
    site.choice = [site.free[i] for i in range(len(site.free)) if i not in chosen]


@shared
def refuse_broken(mech, site: Site, conds) -> None:
    """Refuse given values that break the conditions at a physical site.

    @@mech_only
    @site
    conds : list of Condition

    Returns
    -------
    None

    Raises
    ------
    InputError
        Naming the conditions broken.
    """
    bad = [c for c in conds if not c.met]
    if not bad:
        return
    what = (
        "with the values given; leave a value free (rate, accel or jerk) or pass "
        "--force to plan it anyway"
        if not site.dependent
        else "by any values (least-squares best shown); pass --force to plan the best anyway"
    )
    raise InputError(
        f"condition{'s' if len(bad) > 1 else ''} "
        + ", ".join(
            f"{c.name} (residual {c.residual:.4g} {c.units}, tolerance {c.tolerance:.2g})"
            for c in bad
        )
        + f" at t = {site.t:g} s cannot be met {what}"
    )
