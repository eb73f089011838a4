"""The paper's Section 5, computed: each case as a typed result (the report formats them).

:mod:`rrps.report` writes the figures, rows and HTML of ``rrps reproduce`` from these
results and computes nothing of its own; this module writes none of the report's files
(only, when asked by :func:`share_plans`, its plans into a folder of the run's, where
its other processes load them). The cases:

* :func:`dynamics_before` (Sections 5.1-5.3, Figs. 7-10a, 12b, 13b, 14b, 17a): the paper's
  paths at a quintic rest-to-rest timing with no crossing condition;
* :func:`crossing_case` (Figs. 8b-10b, 11, 13-17): the paper's boundary values planned as
  stated, rrps' planned crossing per trajectory family, MuJoCo's inverse check and a
  closed-loop run; Configuration III also :func:`config_III_plans` and
  :func:`gravity_terms`;
* :func:`native_I_residuals`: Configuration I in the native chart;
* :func:`robustness`: the crossing plan of ROBUSTNESS_KEY in closed loop on
  perturbed mechanisms.
"""

from __future__ import annotations

import hashlib
import math
import os
import pickle
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rrps import paper
from rrps._doc import shared
from rrps.atomic import file_lock
from rrps.defaults import TOLERANCES
from rrps.rrps3.model import Configuration, Mechanism, Params
from rrps.singularity import LinePath, find_singularities

if TYPE_CHECKING:
    from rrps.planning.result import Plan
    from rrps.protocol import InverseDynamics
    from rrps.sim.verify import ClosedLoopResult, InverseCheck

__all__ = [
    "ANIMATION_FPS",
    "ANIMATION_PACE",
    "ANIMATION_PLAY_FPS",
    "ANIMATION_PX",
    "ANIMATION_SLOW",
    "ANIMATION_WINDOW",
    "AT_TS_TOL_DEG",
    "AT_TS_TOL_Q",
    "case_knots",
    "case_plan",
    "case_question",
    "CASE_SETTINGS",
    "closed_loop_check",
    "CLOSED_LOOP_LAW",
    "compile_kernels_once",
    "config_III_plans",
    "ConfigIII",
    "crossing_case",
    "CROSSING_CASES",
    "CROSSING_DURATION",
    "crossing_frames",
    "CrossingCase",
    "dynamics_before",
    "DYNAMICS_CASES",
    "DynamicsBefore",
    "family_summary",
    "Gravity",
    "gravity_terms",
    "mujoco_crossing",
    "mujoco_inverse_plan",
    "MujocoCrossing",
    "multistart",
    "native_I_residuals",
    "paper_case",
    "paper_polynomial",
    "paper_values_plan",
    "PaperPolynomial",
    "path_points",
    "planner_cases",
    "PLANNER_CASES",
    "planner_row",
    "printed_jacobians",
    "robustness",
    "ROBUSTNESS_DRAWS",
    "ROBUSTNESS_DRAWS_QUICK",
    "ROBUSTNESS_KEY",
    "ROBUSTNESS_LAWS",
    "ROBUSTNESS_LEVELS",
    "ROBUSTNESS_SEED",
    "share_plans",
    "timed_plan",
]


def compile_kernels_once(params: Params | None = None, dtypes=(float, complex)) -> float:
    """Compile the inverse-dynamics kernel (:mod:`rrps.rrps3._fast`) for each of ``dtypes`` in
    one process at a time: the first to take that dtype's lock compiles it into numba's
    cache (measured: 8.9 s real, 14.5 s complex), the others wait and then load it (well
    under a second). The reproduction's processes ask for the dtypes in different
    orders, so that a cold start compiles the two side by side, each once; without the
    locks every process compiled both.

    Parameters
    ----------
    params : Params, optional
        Default: Table 1.
    dtypes : sequence of {float, complex}
        In this order.

    Returns
    -------
    float
        Seconds spent, waiting included.
    """
    import tempfile

    from rrps import crossing as cr

    t0 = time.perf_counter()
    mech = Mechanism(params or Params(), Configuration.named("III"))
    x = np.array([[0.0, 0.9, 0.33]])
    for dt in dtypes:
        with file_lock(
            os.path.join(tempfile.gettempdir(), f"rrps-kernel-compile-{dt.__name__}.lock")
        ):
            cr.evaluate(mech, x.astype(dt), x.astype(dt), x.astype(dt))
    return time.perf_counter() - t0


def paper_case(key: str) -> dict:
    """The paper's path ``key`` (:func:`rrps.paper.paper_paths`)."""
    return next(c for c in paper.paper_paths() if c["key"] == key)


@shared
def path_points(params: Params, case: dict):
    """The paper's path of ``case`` and the zeros of det A on it.

    Parameters
    ----------
    params : Params
    case : dict
        A path of :func:`rrps.paper.paper_paths`.

    Returns
    -------
    @mech_only
    path : LinePath
        theta over the paper's range, the other coordinates fixed.
    points : list of SingularPoint
        :func:`rrps.singularity.find_singularities`.
    """
    mech = Mechanism(params, case["config"])
    path = LinePath(1, case["lo"], case["hi"], case["fixed"])
    return mech, path, find_singularities(mech, path)


def printed_jacobians() -> dict:
    """The entries of the paper's printed Jacobians that differ from rrps' A.

    Returns
    -------
    dict
        {'23': ..., '34': ...}, :func:`rrps.paper.compare_printed` of each.
    """
    return {eq: paper.compare_printed(eq) for eq in ("23", "34")}


# --------------------------------------------------------------------------- before
#: the paper's three test motions before any crossing condition (Sections 5.1-5.3):
#: key of the path in paper.paper_paths(), duration (s); quintic rest-to-rest time law
DYNAMICS_CASES = (
    ("I_54.7_paper", 2.0, "Figs. 7, 8a, 9a, 10a"),
    ("I_60", 2.0, "Fig. 12b"),
    ("II_30_30", 1.0, "Figs. 13b (before the conditions)"),
    ("II_45_45", 1.0, "Fig. 14b (before the conditions)"),
    ("III", 2.0, "Fig. 17a"),
)


@dataclass(frozen=True)
class DynamicsBefore:
    """A paper path's forces with no crossing condition (:func:`dynamics_before`).

    ``res`` the inverse dynamics on midpoint samples; ``points`` the zeros of det A on the
    path and ``t_s`` the instants the motion passes them (s); ``unbounded`` per instant,
    |tau| grew over 10x from 1e-3 s to 1e-5 s before it (``near``: the two peaks, N);
    ``mujoco`` MuJoCo's inverse check on ``mujoco_idx``, away from the instants.
    """

    key: str
    mech: Mechanism
    duration: float
    figs: str
    res: InverseDynamics
    points: list
    t_s: list
    unbounded: list
    near: dict
    tau_far: float
    mujoco: InverseCheck
    mujoco_idx: np.ndarray

    def summary(self) -> dict:
        """The JSON-ready record of ``summary.json``'s ``dynamics_before``."""
        phys = [p for p in self.points if p.kind == "physical"]
        case = paper_case(self.key)
        s = (np.array([p.value for p in self.points]) - case["lo"]) / (case["hi"] - case["lo"])
        return {
            "key": self.key,
            "label": self.mech.config.label(),
            "duration_s": self.duration,
            "figs": self.figs,
            "singular_times_s": self.t_s,
            "singular_kinds": [p.kind for p in self.points],
            "unbounded": self.unbounded,
            "physical_count": len(phys),
            "path_fraction": s.tolist(),
            "tau_max_away_N": self.tau_far,
            "tau_near_singularity_N": self.near,
            "mujoco_mae_N": self.mujoco.mae.tolist(),
            "mujoco_samples": int(len(self.mujoco_idx)),
            "qdd_max_step": float(np.max(np.abs(np.diff(self.res.qdd, axis=0)))),
            "qdd_range": float(np.ptp(self.res.qdd)),
        }


def dynamics_before(
    params: Params, key: str, T: float, figs: str = "", quick: bool = False
) -> DynamicsBefore:
    """Inverse dynamics of a paper path with no crossing condition.

    Parameters
    ----------
    params : Params
    key : str
        A path of :func:`rrps.paper.paper_paths`.
    T : float
        s, the quintic rest-to-rest duration.
    figs : str
        The paper's figures it stands for.
    quick : bool
        800 samples instead of 2000.

    Returns
    -------
    DynamicsBefore
        The forces grow without bound at each singular instant.
    """
    from rrps.rrps3.dynamics import inverse_dynamics
    from rrps.sim import verify as ver
    from rrps.trajectory import rest_to_rest

    case = paper_case(key)
    mech = Mechanism(params, case["config"])
    x0 = np.array(case["fixed"], float)
    x1 = x0.copy()
    x0[1], x1[1] = case["lo"], case["hi"]
    motion = rest_to_rest(x0, x1, T)
    n = 800 if quick else 2000  # even: no midpoint falls on the middle instant
    t = (np.arange(n) + 0.5) * T / n  # midpoints: no sample exactly at a singular instant
    x, xd, xdd = motion(t)
    res = inverse_dynamics(mech, x, xd, xdd, t=t)
    pts = find_singularities(mech, LinePath(1, case["lo"], case["hi"], case["fixed"]))
    # the instants where theta(t) passes each zero of det A (quintic time law)
    tgrid = np.linspace(0, T, 20001)
    th = motion(tgrid)[0][:, 1]
    t_s = [float(tgrid[np.argmin(np.abs(th - p.value))]) for p in pts]
    far = np.ones(n, bool)
    for ts in t_s:
        far &= np.abs(t - ts) > 0.05 * T
    near, growth = {}, []
    for ts in t_s:
        xs, xds, xdds = motion(np.array([ts - 1e-3, ts - 1e-5]))
        peak = np.max(np.abs(inverse_dynamics(mech, xs, xds, xdds).tau), axis=1)
        near[f"{ts:.4f}"] = peak.tolist()
        growth.append(bool(peak[1] > 10 * peak[0]))  # ~1/distance: 100x over 1e-3 -> 1e-5
    idx = np.nonzero(far)[0][:: max(1, n // 400)]
    chk = ver.mujoco_inverse(mech, x[idx], xd[idx], xdd[idx], tau_rrps=res.tau[idx])
    return DynamicsBefore(
        key,
        mech,
        T,
        figs,
        res,
        pts,
        t_s,
        growth,
        near,
        float(np.max(np.abs(res.tau[far]))),
        chk,
        idx,
    )


# --------------------------------------------------------------------------- crossings
#: the crossing cases of Section 5: key of the path in paper.paper_paths(), the paper's plan
#: it follows (paper.PAPER_PLANS; Config I at 60 deg reuses the 54.7 deg plan, the paper
#: giving none), and the knots rrps plans through, all over the paper's 2 s:
#: 'paper-rate' keeps the paper's knots, times and rate and lets the planner choose the
#: rest; 'physical-knots' puts one knot on every physical singularity of the path (times in
#: proportion to the distance along it); 'free' keeps the paper's knots and times and lets
#: the planner choose every value.
CROSSING_CASES = (
    ("I_54.7_paper", "I_54.7_paper", "paper-rate"),
    ("I_60", "I_54.7_paper", "paper-rate"),
    ("II_30_30", "II_30_30", "physical-knots"),
    ("II_45_45", "II_45_45", "physical-knots"),
    ("III", "III", "free"),
)
#: the duration every crossing of the report is planned over (the paper's Configs I, III)
CROSSING_DURATION = 2.0
#: the multi-start NLP's settings per case where its defaults gave a plan a user would not
#: run (they apply where the NLP plans: the polynomial family, ``--full``'s comparison):
#: II_45_45's smoothness tie-break is tried at 10 %, then 2 % (whether its run ends
#: feasible at a given slack turned on the machine's rounding), II_30_30 takes 8 starts
#: (CHANGELOG.md, "Pinned reproduction rows", has the cases)
CASE_SETTINGS: dict[str, dict[str, Any]] = {
    "II_45_45": {"smooth_slack": (0.1, 0.02)},
    "II_30_30": {"starts": 8},
}
#: the closed-loop check of every planned crossing: the best law, and what counts as
#: tracking the crossing at t_s (0.1 mm on the legs, 0.1 deg on the platform)
CLOSED_LOOP_LAW = "crossing"
AT_TS_TOL_Q = TOLERANCES.at_ts_q
AT_TS_TOL_DEG = TOLERANCES.at_ts_deg


@shared
def case_knots(mech, case: dict, P: dict, how: str, T: float = CROSSING_DURATION):
    """The knots rrps plans a case's crossing through (see CROSSING_CASES).

    @@mech_only
    case : dict
        The paper's path (:func:`paper_case`).
    P : dict
        The paper's plan (:data:`rrps.paper.PAPER_PLANS`).
    how : {'paper-rate', 'physical-knots', 'free'}
    T : float
        s, the duration.

    Returns
    -------
    list of rrps.planning.Knot
    """
    from rrps.planning import physical_knots, single_dof_knots

    if how == "physical-knots":
        pos, times = physical_knots(mech, LinePath(1, case["lo"], case["hi"], case["fixed"]), T)
        rates = [None] * (len(pos) - 2)
    else:
        pos = [math.radians(v) for v in P["through"]]
        times = [T * t / P["times"][-1] for t in P["times"]]
        rates = [P["boundary"][0] if how == "paper-rate" else None]
    n = len(pos) - 2
    return single_dof_knots(case["fixed"], 1, pos, times, rates, [None] * n, [None] * n)


@shared
def timed_plan(mech, knots, **kw):
    """:func:`rrps.planning.plan` along theta, and its wall time.

    @@mech_only
    knots : list of rrps.planning.Knot
    **kw
        Passed to the planner.

    Returns
    -------
    plan : rrps.planning.Plan
    wall : float
        s.
    """
    from rrps.planning import plan

    t0 = time.perf_counter()
    p = plan(mech, knots, (1,), **kw)
    return p, time.perf_counter() - t0


@shared
def case_plan(mech, key: str, family: str = "spline", **kw):
    """Plan one crossing case of the reproduction.

    @@mech
    key : str
        A key of CROSSING_CASES.
    family : {'spline', 'polynomial'}
    **kw
        Passed to :func:`rrps.planning.plan`.

    Returns
    -------
    plan : rrps.planning.Plan
        Through the case's knots over CROSSING_DURATION, with CASE_SETTINGS.
    wall : float
        The planning time, s.
    """
    memo = (mech, key, family, tuple(sorted(kw.items())))
    if memo not in _PLANS:
        with _plan_file(memo) as path:
            if path is not None and os.path.exists(path):
                with open(path, "rb") as fh:  # written by one of this run's processes
                    _PLANS[memo] = pickle.load(fh)
            else:
                _PLANS[memo] = _plan_case(mech, key, family, **kw)
                if path is not None:
                    with open(path + ".part", "wb") as fh:
                        pickle.dump(_PLANS[memo], fh)
                    os.replace(path + ".part", path)
    return _PLANS[memo]


def case_question(params: Params, key: str):
    """The mechanism and the knots of one crossing case (CROSSING_CASES).

    Parameters
    ----------
    params : Params
    key : str

    Returns
    -------
    mech : Mechanism
    knots : list of rrps.planning.Knot
    """
    mech = Mechanism(params, paper_case(key)["config"])
    return mech, _case_knots(mech, key)


def _case_knots(mech, key: str):
    """The knots of crossing case ``key`` (CROSSING_CASES) for ``mech``."""
    _, pkey, how = next(c for c in CROSSING_CASES if c[0] == key)
    return case_knots(mech, paper_case(key), paper.PAPER_PLANS[pkey], how)


def _plan_case(mech, key: str, family: str, **kw):
    """:func:`case_plan`'s planning."""
    from rrps.planning import PlannerSettings

    return timed_plan(
        mech,
        _case_knots(mech, key),
        family=family,
        settings=PlannerSettings(**CASE_SETTINGS.get(key, {})),
        **kw,
    )


#: the plans of :func:`case_plan` made in this process, and the folder where the
#: reproduction's processes share theirs (:func:`share_plans`)
_PLANS: dict = {}
_PLAN_DIR: list = [None]


def share_plans(folder: str | None) -> str | None:
    """Let :func:`case_plan` share its plans through ``folder`` with other processes:
    the first to plan a case plans it (holding a lock), the others load its plan. The
    crossing stage and the robustness study both need ROBUSTNESS_KEY's plan, in
    different processes; before, each planned it (about 4 s of CPU each time).

    Parameters
    ----------
    folder : str or None
        A folder of this run's (None: plans stay in their process).

    Returns
    -------
    str or None
        The folder shared before. The plans this process kept are dropped (a new run,
        or its end).

    Notes
    -----
    :func:`rrps.report.reproduce` shares through a temporary folder of its own, unless
    its caller already shares one: then the run plans only what is not in it. The test
    suite shares one folder among its processes, so that a case the tests of
    :mod:`rrps.report.reproduction` planned is loaded by the reproduction test, not planned
    again. Plans are pickles: share only a folder that nobody else writes.
    """
    before = _PLAN_DIR[0]
    _PLAN_DIR[0] = folder
    _PLANS.clear()
    return before


@contextmanager
def _plan_file(memo):
    """The shared file of the plan ``memo`` (None when not sharing), locked while the
    block runs."""
    folder = _PLAN_DIR[0]
    if folder is None:
        yield None
        return
    path = os.path.join(folder, hashlib.sha1(repr(memo).encode()).hexdigest()[:20])
    with file_lock(path + ".lock"):
        yield path


@shared
def mujoco_inverse_plan(mech, pl, quick: bool = False):
    """MuJoCo inverse dynamics on a plan's samples, the singular instants excluded.

    @@mech_only,plan
    quick : bool
        Every 8th sample instead of every 4th (always with t_s +/- 1e-6 s).

    Returns
    -------
    idx : ndarray of int
        The sample indices.
    check : rrps.sim.verify.InverseCheck

    Notes
    -----
    At the singular instants MuJoCo's split of its constraint forces is singular.
    """
    from rrps.sim import verify as ver

    s = pl.samples
    keep = np.ones(len(s.t), bool)
    for c in pl.crossings:
        keep &= s.t != c.t
    idx = np.nonzero(keep)[0][:: 8 if quick else 4]
    beside = [c.t + d for c in pl.crossings for d in (-1e-6, 1e-6)]
    near = np.nonzero(keep & np.isin(s.t, beside))[0]
    idx = np.union1d(idx, near)
    return idx, ver.mujoco_inverse(mech, s.x[idx], s.xd[idx], s.xdd[idx], tau_rrps=s.tau[idx])


def closed_loop_check(pl, law: str = CLOSED_LOOP_LAW) -> tuple:
    """A planned crossing run in closed loop in MuJoCo (nominal model, 1 ms).

    Parameters
    ----------
    pl : rrps.planning.Plan
    law : str
        The controller (:data:`rrps.sim.control.CONTROLLERS`).

    Returns
    -------
    result : rrps.sim.verify.ClosedLoopResult
    summary : dict
        success, reason, the errors at each t_s (legs m, platform m and deg), RMS, peak
        |tau| N, and ``tracked``: success with the errors at t_s within AT_TS_TOL_Q and
        AT_TS_TOL_DEG.
    """
    from rrps.sim import control as ctl
    from rrps.sim import verify as ver

    ref = ctl.reference_from_plan(pl)
    r = ver.closed_loop(ctl.make(law, ref))
    ks = [int(np.argmin(np.abs(r.t - ts))) for ts in ref.t_s]
    legs = [float(np.max(np.abs(r.q_sim[k] - r.q_ref[k]))) for k in ks]
    rot = [math.degrees(float(r.R_err[k])) for k in ks]
    d = {
        "law": law,
        "success": r.success,
        "reason": r.reason,
        "t_s": list(ref.t_s),
        "leg_error_at_ts_m": legs,
        "platform_error_at_ts_m": [float(r.p_err[k]) for k in ks],
        "rotation_error_at_ts_deg": rot,
        "rms_error_m": r.rms_error,
        "peak_tau_N": r.peak_tau,
        "peak_over_plan": r.to_dict()["peak_over_plan"],
        "control_dt_s": ver.CONTROL_DT,
    }
    d["tracked"] = bool(
        r.success and all(v <= AT_TS_TOL_Q for v in legs) and all(v <= AT_TS_TOL_DEG for v in rot)
    )
    return r, d


@dataclass(frozen=True)
class MujocoCrossing:
    """MuJoCo's check of a planned crossing (:func:`mujoco_crossing`): the inverse check
    on the samples ``idx`` and the closed-loop run with its summary."""

    idx: np.ndarray
    inverse: InverseCheck
    closed: ClosedLoopResult
    closed_summary: dict

    def summary(self, pl) -> dict:
        """mae_N, max_N, samples, undetermined (samples MuJoCo's split leaves
        undetermined, left out of the MAE), excluded_s and closed_loop, JSON-ready."""
        return {
            "mae_N": self.inverse.mae.tolist(),
            "max_N": self.inverse.max_err.tolist(),
            "samples": int(len(self.idx)),
            "undetermined": self.inverse.undetermined,
            "excluded_s": [c.t for c in pl.crossings],
            "closed_loop": self.closed_summary,
        }


@shared
def mujoco_crossing(mech, pl, quick: bool = False) -> MujocoCrossing:
    """MuJoCo's inverse check of a planned crossing and its closed-loop run.

    @@mech_only,plan
    quick : bool
        Fewer inverse samples (:func:`mujoco_inverse_plan`).

    Returns
    -------
    MujocoCrossing
    """
    idx, chk = mujoco_inverse_plan(mech, pl, quick)
    r, cl = closed_loop_check(pl)
    return MujocoCrossing(idx, chk, r, cl)


@shared
def family_summary(key, mech, pl, wall: float) -> dict:
    """One row of the families table: status, peak beside its lower bound, q-ddot, time,
    and the MuJoCo inverse check of every bounded plan.

    Parameters
    ----------
    key : str
    @mech_only
    pl : rrps.planning.Plan
    wall : float
        Its planning time, s.

    Returns
    -------
    dict
        JSON-ready (N, m/s^2, s).
    """
    row = {
        "case": key,
        "label": mech.config.label(),
        "family": pl.family,
        "status": pl.status.value,
        "duration_s": pl.duration,
        "peak_N": pl.peak if pl.bounded else None,
        "static_lower_bound_N": pl.lower_bound,
        "peak_qdd_m_s2": float(np.max(np.abs(pl.samples.qdd))) if pl.bounded else None,
        "planning_s": wall,
        "violation": pl.solver.get("violation"),
        "violated": pl.solver.get("violated"),
        "certified_bound_N": pl.certificate.get("lower_bound_N"),
        "gap_rel": pl.certificate.get("gap_rel"),
        "ripple": [float(v) if np.isfinite(v) else None for v in pl.ripple],
    }
    row["ratio"] = row["peak_N"] / pl.lower_bound if row["peak_N"] else None
    if pl.bounded:
        _, chk = mujoco_inverse_plan(mech, pl, quick=True)
        row["mujoco_mae_N"] = chk.mae.tolist()
    return row


#: the planner table's cases beside the reproduction's five crossings (their spline rows):
#: Configuration III, 30 -> 60 -> 90 deg at 0, 1, 2 s, past its goal (theta up to 120 deg)
#: and at the paper's rate 1.42 rad/s fixed at t_s; the five-bar, y 0.06 -> its singular
#: locus -> 0.11 m at 0, 1, 2 s
PLANNER_CASES = ("III_wide", "III_rate_1.42", "five_bar")


def planner_cases(params: Params | None = None):
    """The further cases of the planner table (:data:`PLANNER_CASES`).

    Parameters
    ----------
    params : Params, optional
        Table 1 by default (the five-bar keeps its own).

    Returns
    -------
    list of (key, mechanism, knots, varied, keyword arguments of the planner)
    """
    from rrps.described.mechanisms import BUILTIN, five_bar_locus
    from rrps.planning import single_dof_knots

    d = math.radians
    case = paper_case("III")
    iii = Mechanism(params or Params(), case["config"])
    thr = [d(30), d(60), d(90)]
    return [
        (
            "III_wide",
            iii,
            single_dof_knots(case["fixed"], 1, thr, (0, 1, 2)),
            (1,),
            {"bounds": {1: (d(0.5), d(120))}},
        ),
        (
            "III_rate_1.42",
            iii,
            single_dof_knots(case["fixed"], 1, thr, (0, 1, 2), [1.42]),
            (1,),
            {},
        ),
        (
            "five_bar",
            BUILTIN["five-bar"](),
            single_dof_knots(np.zeros(2), 1, [0.06, five_bar_locus(), 0.11], (0, 1, 2)),
            (1,),
            {},
        ),
    ]


@shared
def planner_row(key: str, mech, knots, varied, kw: dict, compare: bool = False) -> dict:
    """One row of the planner table: the convex planner's plan and certificate, and with
    ``compare`` the multi-start NLP's plan of the same question beside it.

    Parameters
    ----------
    key : str
    @mech_only
    knots : list of rrps.planning.Knot
    varied : tuple of int
    kw : dict
        Passed to the planner.
    compare : bool

    Returns
    -------
    dict
        JSON-ready: case, peak_N, certified_bound_N, gap_rel, static_lower_bound_N,
        ripple, planning_s; multistart_peak_N and multistart_s (None without compare).
    """
    from rrps.planning import plan

    t0 = time.perf_counter()
    pl = plan(mech, knots, varied, **kw)
    row = {
        "case": key,
        "label": mech.describe()["mechanism"],
        "peak_N": pl.peak if pl.bounded else None,
        "certified_bound_N": pl.certificate.get("lower_bound_N"),
        "gap_rel": pl.certificate.get("gap_rel"),
        "static_lower_bound_N": pl.lower_bound,
        "ripple": [float(v) if np.isfinite(v) else None for v in pl.ripple],
        "planning_s": time.perf_counter() - t0,
        "multistart_peak_N": None,
        "multistart_s": None,
    }
    if compare:
        row.update(multistart(mech, knots, varied, kw))
    return row


@shared
def multistart(mech, knots, varied, kw: dict, **settings) -> dict:
    """The multi-start NLP's plan of a question, for the planner table.

    @@mech_only
    knots : list of rrps.planning.Knot
    varied : tuple of int
    kw : dict
        Passed to the planner.
    **settings
        PlannerSettings fields besides the method.

    Returns
    -------
    dict
        multistart_peak_N (N, None when unbounded) and multistart_s (wall time, s).
    """
    from rrps.planning import PlannerSettings, plan

    t0 = time.perf_counter()
    ms = plan(mech, knots, varied, **kw, settings=PlannerSettings(method="multistart", **settings))
    return {
        "multistart_peak_N": ms.peak if ms.bounded else None,
        "multistart_s": time.perf_counter() - t0,
    }


@dataclass(frozen=True)
class ConfigIII:
    """Configuration III at the paper's rate and times (:func:`config_III_plans`): the
    single polynomial, the spline (``widened``: with theta in [0.5, 120] deg, the default
    bounds leaving no bounded plan) and the polynomial at times 0, 0.634, 1 s."""

    poly: Plan
    spline: Plan
    widened: bool
    fast: Plan


@shared
def config_III_plans(mech, case: dict, P: dict) -> ConfigIII:
    """Plans of Configuration III at the paper's rate and times.

    @@mech_only
    case, P : dict
        The paper's path and plan.

    Returns
    -------
    ConfigIII
    """
    from rrps.planning import single_dof_knots

    d = math.radians
    thr = [d(v) for v in P["through"]]
    kn = single_dof_knots(case["fixed"], 1, thr, P["times"], [P["boundary"][0]], [None], [None])
    poly, _ = timed_plan(mech, kn, family="polynomial")
    wide = {1: (d(0.5), d(120.0))}
    spl, _ = timed_plan(mech, kn, family="spline")
    widened = not spl.bounded
    if widened:
        spl, _ = timed_plan(mech, kn, family="spline", bounds=wide)
    kn2 = single_dof_knots(case["fixed"], 1, thr, (0.0, 0.634, 1.0), [None], [None], [None])
    fast, _ = timed_plan(mech, kn2, family="polynomial", bounds=wide)
    return ConfigIII(poly, spl, widened, fast)


@dataclass(frozen=True)
class Gravity:
    """The terms of Eq. 14 at a crossing (:func:`gravity_terms`): n^T G (N m, gravity along
    the gained motion n), n^T M e_theta (kg m^2), and the acceleration (rad/s^2) n^T W_a = 0
    would need at ``rate`` (rad/s) with g = 0."""

    nG: float
    nM: float
    accel_without_g: float
    rate: float


@shared
def gravity_terms(mech, gc) -> Gravity:
    """Why the accelerations at t_s are large: the gained motion n lifts the platform.

    @@mech_only
    gc : rrps.planning.CrossingResult
        The crossing of the paper's own values.

    Returns
    -------
    Gravity
    """
    from rrps import crossing as cr
    from rrps.rrps3.dynamics import inverse_dynamics

    x = np.array(gc.x)
    n = cr.null_vector(mech, x)
    e = np.zeros(3)
    e[1] = 1.0
    z = np.zeros(3)

    def wa(xd, xdd):
        return inverse_dynamics(mech, x[None], xd[None], xdd[None]).W_a[0]

    G = wa(z, z)
    M = wa(z, e) - G
    h = wa(e, z) - G
    rate = gc.jet[1][1]
    return Gravity(float(n @ G), float(n @ M), float(-(n @ h) * rate**2 / (n @ M)), rate)


@dataclass(frozen=True)
class PaperPolynomial:
    """The paper's printed 11th-degree polynomial against the one its boundary values give
    (:func:`paper_polynomial`): coefficients in ascending powers of t (``ours``,
    ``printed``), :func:`rrps.paper.printed_polynomial_check`, and in Configuration II the
    largest relative difference of t^4..t^11 for a +/-90 deg path (``rel_90``)."""

    ours: np.ndarray
    printed: np.ndarray
    check: dict
    rel_90: float | None


@shared
def paper_polynomial(pkey: str, mech) -> PaperPolynomial:
    """The paper's polynomial of plan ``pkey`` recomputed from its boundary values.

    Parameters
    ----------
    pkey : str
        A key of :data:`rrps.paper.PAPER_PLANS`.
    @mech_only

    Returns
    -------
    PaperPolynomial
    """
    P = paper.PAPER_PLANS[pkey]
    ours = paper.plan_polynomial(pkey)
    printed = np.array(P["printed"], float)
    rel_90 = None
    if mech.config.name == "II":
        ra = paper.plan_polynomial(pkey, through=(-90.0, 0.0, 90.0))
        rel_90 = float(np.max(np.abs(ra[4:] - printed[4:]) / np.abs(printed[4:])))
    return PaperPolynomial(ours, printed, paper.printed_polynomial_check(pkey), rel_90)


@dataclass(frozen=True)
class CrossingCase:
    """One crossing case of Section 5 (:func:`crossing_case`).

    ``given``: the paper's boundary values planned as stated (forced, not optimised);
    ``plans``: {family: (plan, wall time s)} through the case's knots; ``mujoco``: the
    spline's MuJoCo check; ``families``: the families table's rows; ``config_III`` and
    ``gravity`` for the 'free' case (Configuration III); ``polynomial`` where the case is
    the paper's own plan; ``paper``: the paper's plan (:data:`rrps.paper.PAPER_PLANS`).
    """

    key: str
    pkey: str
    how: str
    mech: Mechanism
    given: Plan
    plans: dict
    mujoco: MujocoCrossing
    families: list
    config_III: ConfigIII | None = None
    gravity: Gravity | None = None
    polynomial: PaperPolynomial | None = None
    paper: dict = field(default_factory=dict)

    @property
    def spline(self) -> Plan:
        """rrps' crossing: the spline plan."""
        return self.plans["spline"][0]


@shared
def paper_values_plan(mech, key: str):
    """Crossing case ``key``'s plan with the paper's own boundary values at t_s, planned as
    stated (the single polynomial, forced: not optimised, whatever the conditions say).

    @@mech_only
    key : str
        A key of CROSSING_CASES.

    Returns
    -------
    rrps.planning.Plan
    """
    from rrps.planning import single_dof_knots

    _, pkey, _ = next(c for c in CROSSING_CASES if c[0] == key)
    case, P = paper_case(key), paper.PAPER_PLANS[pkey]
    rate, accel, jerk = P["boundary"]
    kn = single_dof_knots(
        case["fixed"],
        1,
        [math.radians(v) for v in P["through"]],
        P["times"],
        [rate],
        [accel],
        [jerk],
    )
    return timed_plan(mech, kn, family="polynomial", force=True, optimise=False)[0]


def crossing_case(params: Params, key: str, quick: bool = False) -> CrossingCase:
    """Plan and check one crossing case of CROSSING_CASES.

    Parameters
    ----------
    params : Params
    key : str
    quick : bool
        Fewer MuJoCo inverse samples.

    Returns
    -------
    CrossingCase
    """
    from rrps.planning import FAMILIES

    _, pkey, how = next(c for c in CROSSING_CASES if c[0] == key)
    case, P = paper_case(key), paper.PAPER_PLANS[pkey]
    mech = Mechanism(params, case["config"])
    given = paper_values_plan(mech, key)
    plans = {f: case_plan(mech, key, family=f) for f in FAMILIES}
    families = [family_summary(key, mech, p, w) for p, w in plans.values()]
    mj = mujoco_crossing(mech, plans["spline"][0], quick)
    free = how == "free"
    return CrossingCase(
        key,
        pkey,
        how,
        mech,
        given,
        plans,
        mj,
        families,
        config_III_plans(mech, case, P) if free else None,
        gravity_terms(mech, given.crossings[0]) if free else None,
        paper_polynomial(pkey, mech) if pkey == key else None,
        P,
    )


#: the report's animations: frames per second of motion time, played at ANIMATION_PLAY_FPS
#: (half speed), and ANIMATION_SLOW times as many within ANIMATION_WINDOW s of each t_s
#: (8x slower than real time there: a 2 s crossing plays in about 6 s, the singular
#: instant long enough to follow); 800 x 448 pixels (``rrps animate``: 25 fps in real
#: time at 960 x 544)
ANIMATION_FPS = 20.0
ANIMATION_PLAY_FPS = 10.0
ANIMATION_SLOW = 4.0
ANIMATION_WINDOW = 0.15
ANIMATION_PX = (800, 448)
#: the animations' pace in words, from the constants above (the report's captions)
ANIMATION_PACE = (
    f"{ANIMATION_FPS / ANIMATION_PLAY_FPS:g} times slower than real time, "
    f"{ANIMATION_SLOW * ANIMATION_FPS / ANIMATION_PLAY_FPS:g} times within "
    f"{ANIMATION_WINDOW:g} s of t_s"
)


def crossing_frames(c: CrossingCase, fps: float = ANIMATION_FPS):
    """The frames of a case's animation: rrps' crossing (the spline plan).

    Parameters
    ----------
    c : CrossingCase
    fps : float
        Frames per second of motion time.

    Returns
    -------
    rrps.sim.control.Frames
    """
    from rrps.sim.control import frames, reference_from_plan

    return frames(reference_from_plan(c.spline), fps, slow=ANIMATION_SLOW, window=ANIMATION_WINDOW)


def native_I_residuals(params: Params) -> list[float]:
    """Configuration I, beta = 60 deg, native chart: the residual of sigma_2 = 0 (N s^2) at
    (rate, accel) = (1, 0), (2.46, 3.86), (5, -20) (rad/s, rad/s^2) along theta.

    Parameters
    ----------
    params : Params

    Returns
    -------
    list of float
        Independent of every derivative: no motion of theta alone crosses there with
        bounded forces.
    """
    from rrps import crossing as cr

    mech = Mechanism(params, Configuration.named("I", beta=math.radians(60)))
    res = []
    for rate, acc in ((1.0, 0.0), (2.46, 3.86), (5.0, -20.0)):
        jet = np.zeros((6, 3))
        jet[1, 1], jet[2, 1] = rate, acc
        tay = cr.motion_taylor(mech, cr.jet_motion(1.0, jet), 1.0, order=6, radius=0.1 / rate)
        res.append(cr.conditions(mech, tay, "general", 2.0)[2].residual)
    return res


# --------------------------------------------------------------------------- robustness
#: the robustness section: a case's crossing plan in closed loop on ROBUSTNESS_DRAWS
#: perturbed mechanisms per level (relative error of the masses, inertias and centres of
#: mass; geometry error, m) from seed ROBUSTNESS_SEED, each run stopping at its first
#: failure. The default report keeps one small study, the first controller at the first
#: level; ``rrps reproduce --full`` runs every controller of ROBUSTNESS_LAWS at every
#: level (``rrps simulate --draws 100`` a larger study of one)
ROBUSTNESS_KEY = "III"
ROBUSTNESS_LAWS = ("crossing", "ff", "pd", "computed")
ROBUSTNESS_LEVELS = ((0.05, 5e-4), (0.1, 1e-3))
ROBUSTNESS_DRAWS = 20
ROBUSTNESS_DRAWS_QUICK = 2
ROBUSTNESS_SEED = 1
#: the study's MuJoCo integrator (:data:`rrps.sim.verify.INTEGRATORS`: the same verdicts as
#: RK4 at a quarter of the cost of a step)
ROBUSTNESS_INTEGRATOR = "euler"


@shared
def robustness(params: Params, laws, quick: bool = False, full: bool = False):
    """The robustness study of the controllers ``laws``.

    Parameters
    ----------
    params : Params
    laws : sequence of str
        Controllers (:data:`rrps.sim.control.CONTROLLERS`).
    quick : bool
        ROBUSTNESS_DRAWS_QUICK draws per level instead of ROBUSTNESS_DRAWS.
    full : bool
        Every level of ROBUSTNESS_LEVELS (default: the first).

    Returns
    -------
    @mech_only
    plan : rrps.planning.Plan
        ROBUSTNESS_KEY's crossing plan (planned once).
    studies : dict
        {law: :class:`rrps.sim.verify.Study` at ROBUSTNESS_LEVELS}.
    """
    from rrps.sim import control as ctl
    from rrps.sim.verify import study

    mech = Mechanism(params, paper_case(ROBUSTNESS_KEY)["config"])
    pl, _ = case_plan(mech, ROBUSTNESS_KEY)
    ref = ctl.reference_from_plan(pl)
    draws = ROBUSTNESS_DRAWS_QUICK if quick else ROBUSTNESS_DRAWS
    levels = ROBUSTNESS_LEVELS if full else ROBUSTNESS_LEVELS[:1]
    return (
        mech,
        pl,
        {
            law: study(
                ctl.make(law, ref),
                levels,
                draws,
                ROBUSTNESS_SEED,
                stop_on_failure=True,
                integrator=ROBUSTNESS_INTEGRATOR,
            )
            for law in laws
        },
    )
