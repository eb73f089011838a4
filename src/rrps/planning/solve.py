"""Stage 5 of planning: the solver, a global strategy around it, and the timing search.

* **Local solver**: SciPy's SLSQP on the NLP of :mod:`rrps.planning.problem` (equality
  constraints eliminated, exact gradients, an elastic variable). Measured by
  ``benchmarks/bench_planner.py`` on the Config III spline at 0, 1, 2 s: the planner with
  SLSQP 2.0 s and 24.7 N; with trust-constr 63 s and 32.7 N; Nelder-Mead on a penalty
  from the best start 8.7 s and 27.9 N. SLSQP is the default (``solver='trust-constr'``
  is kept as the alternative).
* **Global strategy**: multi-start. ``candidates`` points (shared among the layouts, e.g.
  the spline's crossing windows) of a scrambled Sobol sequence (fixed seed) over the free
  boundary values at the knots, u = (2 r - 1)^3 SPREAD^j scales for the j-th derivative
  (dense near the chord-rate start, reaching motions SPREAD times faster), plus the
  chord-rate start, are screened by one evaluation each (largest constraint violation
  first, then peak |tau|); short SLSQP runs from the best ``starts``, of which the best
  ``finals`` run on to convergence (and the others, in order, while the best of those
  misses feasibility by less than RESCUE). The best feasible result wins; with none, the
  one of smallest violation is kept and reported.
* **Tie-break**: the peak objective is flat in most directions (a few samples set the
  peak), so a last SLSQP run picks, among the points within ``smooth_slack`` (2 %) of the
  best peak that meet every constraint, the one of least integral of |x-ddot|^2 (no
  needless back-and-forth).
* **First-order optimality**: ||grad f - G_A^T lambda|| (lambda >= 0 by NNLS over the
  active rows A), relative to max(1, ||grad f||).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import Bounds, NonlinearConstraint, minimize, nnls
from scipy.stats import qmc

from rrps.planning.problem import Problem
from rrps.planning.result import order_name
from rrps.planning.settings import FEASIBLE, RESCUE

__all__ = ["SOLVERS", "SolveResult", "choice_names", "optimality", "solve"]

SOLVERS = ("slsqp", "trust-constr")


@dataclass
class SolveResult:
    """The best point found: u (scaled choices), objective value (scaled), feasible,
    violation (largest scaled row violation) and its group, active groups, solver name,
    starts, iterations (summed), optimality (first-order residual), message."""

    u: np.ndarray
    value: float
    feasible: bool
    violation: float
    violated: str
    active: list = field(default_factory=list)
    solver: str = "slsqp"
    starts: int = 0
    iterations: int = 0
    optimality: float = float("nan")
    message: str = ""


def _boundary_mask(prob: Problem) -> np.ndarray:
    """Which choices are boundary values at the knots (not the spline's extra jets)."""
    n = prob.layout.jets.size
    return prob.choice < n


#: candidate boundary values reach +/- SPREAD^j scales for the j-th derivative (a motion up
#: to SPREAD times faster than the chord near the knot)
SPREAD = 12.0


def _candidates(prob: Problem, count: int) -> list[np.ndarray]:
    """The chord start and about ``count`` points over the boundary values, u = (2 r - 1)^3
    SPREAD^j for r in [0, 1] (dense near the chord start, reaching far): a lattice of r when
    there are one or two boundary values (every combination of scales is tried), else a
    scrambled Sobol sequence (fixed seed)."""
    nu = len(prob.choice)
    starts = [np.zeros(nu)]
    mask = _boundary_mask(prob)
    d = int(mask.sum())
    if not count or not d:
        return starts
    rows = np.array([np.unravel_index(i, prob.layout.jets.shape)[1] for i in prob.choice[mask]])
    if d <= 2:
        n = max(3, int(round(count ** (1.0 / d))))
        g = np.linspace(0.0, 1.0, n)
        r = np.stack(np.meshgrid(*([g] * d), indexing="ij"), axis=-1).reshape(-1, d)
    else:
        m = 2 ** int(np.ceil(np.log2(count)))
        r = qmc.Sobol(d, scramble=True, seed=1).random(m)[:count]
    for row in r:
        u = np.zeros(nu)
        u[mask] = (2 * row - 1) ** 3 * SPREAD**rows
        starts.append(u)
    return starts


def _screen(prob: Problem, u) -> tuple:
    try:
        viol, _ = prob.violation(u)
        pk = prob.peak(u)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        return (np.inf, np.inf)
    return (round(viol, 6) if np.isfinite(viol) else np.inf, pk)


def _w0(prob: Problem, u):
    """Start of a local solve: u, the epigraph at the peak there, e at the violation."""
    viol, _ = prob.violation(u)
    e = [min(viol, 1e3) + 1e-3 if np.isfinite(viol) else 1e3]
    if prob.objective != "peak":
        return np.concatenate([u, e])
    pk = prob.peak(u)
    return np.concatenate([u, [1.01 * pk / prob.F0 if np.isfinite(pk) else 1e3], e])


def _value(pr: Problem, u) -> float:
    """The objective (scaled, no elastic term) at u."""
    if pr.objective == "peak":
        return pr.peak(u) / pr.F0
    return pr.objective_value(np.concatenate([u, [0.0]]))[0]


def _rank(pr: Problem, w) -> tuple:
    """(infeasible, violation or objective): how good a local solve's point is."""
    u = w[: len(pr.choice)]
    viol, _ = pr.violation(u)
    return (viol > FEASIBLE, viol if viol > FEASIBLE else _value(pr, u))


def _local(prob: Problem, u0, solver: str, maxiter: int | None = None, w0=None):
    """One local solve from u0 (or the full NLP point w0): (w, iterations, message)."""
    maxiter = maxiter or prob.settings.maxiter
    fun = lambda w: prob.objective_value(w)[0]
    jac = lambda w: prob.objective_value(w)[1]
    cfun = lambda w: prob.rows(w)[0]
    cjac = lambda w: prob.rows(w)[1]
    w0 = _w0(prob, u0) if w0 is None else w0
    if solver == "slsqp":
        res = minimize(
            fun,
            w0,
            jac=jac,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": cfun, "jac": cjac}],
            options={"maxiter": maxiter, "ftol": prob.settings.ftol},
        )
    else:
        res = minimize(
            fun,
            w0,
            jac=jac,
            method="trust-constr",
            constraints=[NonlinearConstraint(cfun, 0.0, np.inf, jac=cjac)],
            bounds=Bounds(-np.inf, np.inf),
            options={"maxiter": 4 * maxiter, "gtol": 1e-8, "xtol": 1e-10},
        )
    return np.asarray(res.x, float), int(getattr(res, "nit", 0)), str(res.message)


def optimality(prob: Problem, w) -> tuple[float, list]:
    """The first-order optimality residual at a point.

    Parameters
    ----------
    prob : Problem
    w : ndarray
        The NLP's variables.

    Returns
    -------
    residual : float
    active : list
        The active constraint groups.
    """
    f, df = prob.objective_value(w)
    g, G, groups = prob.rows(w, elastic=False)
    df, G = df[:-1], G[:, :-1]
    act = np.nonzero(g <= 10 * FEASIBLE)[0]
    if len(act):
        lam, res = nnls(G[act].T, df, maxiter=50 * len(act))
    else:
        res = float(np.linalg.norm(df))
    names = [k for k, sl in groups.items() if np.any((act >= sl.start) & (act < sl.stop))]
    return float(res / max(1.0, np.linalg.norm(df))), names


def solve(probs, solver: str = "slsqp", optimise: bool = True):
    """Multi-start local solves over one or more layouts of the same question.

    Parameters
    ----------
    probs : list of Problem
    solver : {'slsqp', 'trust-constr'}
    optimise : bool
        False: the first problem's starting point only (the values given, dependents
        solved).

    Returns
    -------
    prob : Problem
        The problem of the best point.
    result : SolveResult
    """
    prob = probs[0]
    nu = len(prob.choice)
    if not optimise or nu == 0:
        u = np.zeros(nu)
        viol, name = prob.violation(u)
        w = _w0(prob, u)
        return prob, SolveResult(
            u, prob.objective_value(w)[0], viol <= FEASIBLE, viol, name, solver="none", starts=0
        )
    per = max(8, prob.settings.candidates // len(probs))
    pool = [(pr, u) for pr in probs for u in _candidates(pr, per)]
    scores = [_screen(pr, u) for pr, u in pool]
    picks = [pool[i] for i in sorted(range(len(pool)), key=lambda i: scores[i])]
    picks = picks[: prob.settings.starts]
    st = prob.settings
    probes, its, msgs = [], 0, []
    for pr, u0 in picks:  # stage 1: short runs from every start
        try:
            w, nit, msg = _local(pr, u0, solver, st.probe_iter)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            msgs.append(f"start failed: {exc}")
            continue
        its += nit
        probes.append((_rank(pr, w), pr, w))
    probes.sort(key=lambda p: p[0])
    best = None
    for k, (_, pr, w0) in enumerate(probes):  # stage 2: the best run on to convergence
        near = best is not None and best[0][0] and best[0][1] < RESCUE
        if k >= st.finals and best is not None and not near:
            break  # the rest run on only while the best final run just misses feasibility
        try:
            w, nit, msg = _local(pr, None, solver, w0=w0)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
            w, nit, msg = w0, 0, f"final run failed: {exc}"
        its += nit
        msgs.append(msg)
        key = _rank(pr, w)
        if best is None or key < best[0]:
            u = w[: len(pr.choice)]
            viol, name = pr.violation(u)
            best = (key, pr, u, key[1] if viol <= FEASIBLE else _value(pr, u), viol, name)
    if best is None:
        u = np.zeros(nu)
        viol, name = prob.violation(u)
        return prob, SolveResult(
            u,
            np.inf,
            False,
            viol,
            name,
            solver=solver,
            starts=len(picks),
            iterations=its,
            message="; ".join(msgs),
        )
    _, pr, u, val, viol, name = best
    if pr.objective == "peak" and viol <= FEASIBLE:
        u, nit = _tie_break(pr, u, solver, st.smooth_slack)
        its += nit
        val = pr.peak(u) / pr.F0
    w = np.concatenate([u, [pr.peak(u) / pr.F0] if pr.objective == "peak" else [], [0.0]])
    opt, active = optimality(pr, w)
    return pr, SolveResult(
        u,
        val,
        viol <= FEASIBLE,
        viol,
        name,
        active,
        solver,
        len(picks),
        its,
        opt,
        msgs[-1] if msgs else "",
    )


def _tie_break(pr: Problem, u, solver: str, slacks):
    """:func:`_smoothest` at each of ``slacks`` (a float: that one; 0: none) in turn, until
    one finds a point. Returns (u, iterations)."""
    its = 0
    for slack in np.atleast_1d(slacks):
        if slack > 0:
            u2, nit = _smoothest(pr, u, solver, float(slack))
            its += nit
            if u2 is not u:
                return u2, its
    return u, its


def _smoothest(pr: Problem, u, solver: str, slack: float):
    """Among the points whose peak is within ``slack`` of the one at u (and which meet every
    constraint), the one of least integral of |x-ddot|^2: the peak objective is flat in
    most directions (only a few samples set the peak), and this picks the plan without
    needless back-and-forth. Returns (u, iterations); u unchanged if that fails."""
    cap = pr.peak(u) / pr.F0 * (1 + slack)
    sm = pr.with_cap(cap, u)
    try:
        w, nit, _ = _local(
            sm, None, solver, 3 * pr.settings.probe_iter, w0=np.concatenate([u, [0.0]])
        )
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        return u, 0
    u2 = w[: len(pr.choice)]
    ok = pr.violation(u2)[0] <= FEASIBLE and pr.peak(u2) / pr.F0 <= cap * (1 + 1e-9)
    return (u2 if ok else u), nit


def choice_names(prob: Problem) -> list[str]:
    """Readable names of a problem's choices.

    Parameters
    ----------
    prob : Problem

    Returns
    -------
    list of str
        e.g. 'knot 1 rate theta', 'break 0.2 s accel theta'.
    """
    lay = prob.layout
    out = []
    n = lay.jets.size
    te = lay.extra_times()
    coords = prob.mech.coordinate_names
    for idx in prob.choice:
        if idx < n:
            k, r, c = np.unravel_index(idx, lay.jets.shape)
            out.append(f"knot {k} {order_name(int(r))} {coords[c]}")
        else:
            i, r, c = np.unravel_index(idx - n, lay.extra.shape)
            out.append(f"break t = {te[i]:.4g} s {order_name(int(r))} {coords[c]}")
    return out
