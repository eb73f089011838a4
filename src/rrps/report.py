"""The reproduction report (``rrps reproduce``) and map files (``rrps map``).

Runs the paper's Section 5 cases (:func:`rrps.paper.paper_paths`) through the pipeline,
writes figures (PNG, SVG), the data behind them (CSV), ``summary.json`` and an HTML report
``index.html`` with every number the paper states beside the toolkit's value.
"""

from __future__ import annotations

import html
import math
import time
from pathlib import Path

import numpy as np

from rrps import kinematics as kin
from rrps import paper
from rrps.io import adopt, make_dirs, write_json, write_text
from rrps.tables import csv_text
from rrps.model import ChartKind, Configuration, Mechanism, Params
from rrps.singularity import (
    LinePath,
    cartesian_map,
    find_singularities,
    orientation_map,
    physical_measure,
    tetra_coordinates,
    workspace_map,
)
from rrps.config import TOLERANCES

__all__ = ["case_plan", "closed_loop_check", "mujoco_crossing", "mujoco_inverse_plan",
           "reproduce", "verify_report", "write_maps", "write_plan", "write_study"]


def _plotting():
    from rrps import plotting

    return plotting


def write_maps(mech: Mechanism, path: LinePath, out: Path, other: int | None = None,
               resolution: int = 241, prefix: str = "", quick: bool = False) -> list[Path]:
    """The figures of ``rrps map``, each as PNG, SVG and CSV.

    Parameters
    ----------
    mech : Mechanism
        Parameters and configuration.
    path : LinePath
    out : Path
    other : int, optional
        The slice's second coordinate.
    resolution : int
        Grid points per axis of the slice.
    prefix : str
        Of the file names.
    quick : bool
        Coarser surfaces.

    Returns
    -------
    list of Path
        The orientation slice (always), the workspace surface (Configs I, II) or the
        Cartesian surface (III), and det A along the path.
    """
    pl = _plotting()
    out = Path(out)
    files: list[Path] = []
    om = orientation_map(mech, path, other=other, n=resolution)
    files.append(write_text(out / f"{prefix}orientation.csv", om.to_csv()))
    files += pl.save_figure(pl.plot_map(om), out / f"{prefix}orientation")
    s = np.linspace(path.lo, path.hi, 1201)
    xs = path.x(s)
    d = kin.det_A(mech, xs)
    meas = physical_measure(mech, xs)
    name = mech.config.coordinate_names[path.index]
    files += pl.save_figure(
        pl.plot_det_along_path(s, d, meas, name, om.meta["points"],
                               mech.config.label() + f", chart {mech.config.chart}"),
        out / f"{prefix}det_along_path")
    files.append(write_text(out / f"{prefix}det_along_path.csv",
                            csv_text(("s", "detA", "twist_measure"), zip(s, d, meas))))
    n3 = 24 if quick else 32
    if mech.config.chart_kind is ChartKind.ZXZ:
        wm = workspace_map(mech, n=n3)
        wm.meta["path_xyz"] = tetra_coordinates(mech, xs[::10]).tolist()
        files.append(write_text(out / f"{prefix}workspace.csv", wm.to_csv()))
        files += pl.save_figure(pl.plot_map(wm), out / f"{prefix}workspace")
    else:
        cm = cartesian_map(mech, n=40 if quick else 48)
        cm.meta["path_xyz"] = kin.pose(mech, xs[::10]).p.tolist()
        files.append(write_text(out / f"{prefix}cartesian.csv", cm.to_csv()))
        files += pl.save_figure(pl.plot_map(cm), out / f"{prefix}cartesian")
    return files


#: the paper's three test motions before any crossing condition (Sections 5.1-5.3):
#: key of the path in paper.paper_paths(), duration (s); quintic rest-to-rest time law
DYNAMICS_CASES = (("I_54.7_paper", 2.0, "Figs. 7, 8a, 9a, 10a"),
                  ("I_60", 2.0, "Fig. 12b"),
                  ("II_30_30", 1.0, "Figs. 13b (before the conditions)"),
                  ("II_45_45", 1.0, "Fig. 14b (before the conditions)"),
                  ("III", 2.0, "Fig. 17a"))


def _dynamics_before(out: Path, params: Params, quick: bool) -> list[dict]:
    """Inverse dynamics of the paper's paths with no crossing condition: the forces grow
    without bound at the singular instants. Figures of tau and of q, q-dot, q-ddot."""
    from rrps import verify as ver
    from rrps.dynamics import inverse_dynamics
    from rrps.trajectory import rest_to_rest

    pl = _plotting()
    paths = {c["key"]: c for c in paper.paper_paths()}
    results = []
    n = 800 if quick else 2000  # even: no midpoint falls on the middle instant
    for key, T, figs in DYNAMICS_CASES:
        case = paths[key]
        mech = Mechanism(params, case["config"])
        x0 = np.array(case["fixed"], float)
        x1 = x0.copy()
        x0[1], x1[1] = case["lo"], case["hi"]
        motion = rest_to_rest(x0, x1, T)
        t = (np.arange(n) + 0.5) * T / n  # midpoints: no sample exactly at a singular instant
        x, xd, xdd = motion(t)
        res = inverse_dynamics(mech, x, xd, xdd, t=t)
        pts = find_singularities(mech, LinePath(1, case["lo"], case["hi"], case["fixed"]))
        phys = [p for p in pts if p.kind == "physical"]
        s = (np.array([p.value for p in pts]) - case["lo"]) / (case["hi"] - case["lo"])
        # the instants where theta(t) passes each zero of det A (quintic time law)
        tgrid = np.linspace(0, T, 20001)
        th = motion(tgrid)[0][:, 1]
        t_s = [float(tgrid[np.argmin(np.abs(th - p.value))]) for p in pts]
        far = np.ones(n, bool)
        for ts in t_s:
            far &= np.abs(t - ts) > 0.05 * T
        tau_far = float(np.max(np.abs(res.tau[far])))
        near = {}
        growth = []
        for ts in t_s:
            xs, xds, xdds = motion(np.array([ts - 1e-3, ts - 1e-5]))
            r2 = inverse_dynamics(mech, xs, xds, xdds)
            peak = np.max(np.abs(r2.tau), axis=1)
            near[f"{ts:.4f}"] = peak.tolist()
            growth.append(bool(peak[1] > 10 * peak[0]))  # ~1/distance: 100x over 1e-3 -> 1e-5
        idx = np.nonzero(far)[0][:: max(1, n // 400)]
        chk = ver.mujoco_inverse(mech, x[idx], xd[idx], xdd[idx], tau_rrps=res.tau[idx])
        title = (f"{mech.config.label()}, chart {mech.config.chart}\nno crossing condition; "
                 f"det A = 0 at t = {', '.join(f'{v:.3f}' for v in t_s)} s")
        pl.save_figure(pl.plot_forces(t, res.tau, title, clip=4 * tau_far),
                       out / f"{key}_forces_before")
        pl.save_figure(pl.plot_actuators(t, res.q, res.qd, res.qdd, title),
                       out / f"{key}_actuators_before")
        write_text(out / f"{key}_dynamics_before.csv", res.to_csv())
        results.append({
            "key": key, "label": mech.config.label(), "duration_s": T, "figs": figs,
            "singular_times_s": t_s, "singular_kinds": [p.kind for p in pts],
            "unbounded": growth,
            "physical_count": len(phys), "path_fraction": s.tolist(),
            "tau_max_away_N": tau_far, "tau_near_singularity_N": near,
            "mujoco_mae_N": chk.mae.tolist(), "mujoco_samples": int(len(idx)),
            "qdd_max_step": float(np.max(np.abs(np.diff(res.qdd, axis=0)))),
            "qdd_range": float(np.ptp(res.qdd)),
        })
    return results


def _deg(v: float) -> str:
    return f"{math.degrees(v):.4f} deg"


def _points_text(points) -> str:
    if not points:
        return "none"
    return "; ".join(f"theta = {_deg(p.value)} ({p.kind}, order {p.order})" for p in points)


def _case_rows(case: dict, pts) -> list[dict]:
    rows = []
    claim_v = case["claim_value"]
    at = [p for p in pts if abs(p.value - claim_v) < 1e-6]
    others = [p for p in pts if abs(p.value - claim_v) >= 1e-6]
    if at:
        p = at[0]
        verdict = ("physical Type-2 singularity" if p.kind == "physical"
                   else "chart singularity only: the mechanism is not singular there")
        rows.append(dict(item=f"{case['key']}: singularity at theta = {_deg(claim_v)}",
                         paper=case["claim"], ours=f"{verdict} (order {p.order}, "
                         f"rank J {'< 6' if p.kind == 'physical' else '= 6'}, "
                         f"chart degenerate: {p.chart_degenerate})",
                         diff="agrees" if p.kind == "physical" else "differs",
                         note=case["figs"]))
    else:
        rows.append(dict(item=f"{case['key']}: singularity at theta = {_deg(claim_v)}",
                         paper=case["claim"], ours="det A != 0 there", diff="differs",
                         note=case["figs"]))
    if others:
        rows.append(dict(item=f"{case['key']}: other zeros of det A on the paper's path",
                         paper="none mentioned", ours=_points_text(others),
                         diff=f"{sum(p.kind == 'physical' for p in others)} physical "
                              "singularit(ies) the paper's path crosses unmentioned",
                         note="the conditions of Eqs. 14, 18, 20 are imposed at one point only"))
    return rows


#: the crossing cases split between the two worker processes (about equal work each)
CROSSING_GROUPS = (("I_54.7_paper", "I_60", "II_30_30"), ("II_45_45", "III"))
#: the robustness section (issue 10): a case's crossing plan in closed loop with every
#: controller, on ROBUSTNESS_DRAWS perturbed mechanisms per level (relative error of the
#: masses, inertias and centres of mass; geometry error, m) from seed ROBUSTNESS_SEED;
#: ``rrps simulate --draws 100`` runs the full study; the controllers are split between
#: the workers as ROBUSTNESS_GROUPS; each run stops at its first failure
ROBUSTNESS_KEY = "III"
ROBUSTNESS_LEVELS = ((0.05, 5e-4), (0.1, 1e-3))
ROBUSTNESS_DRAWS = 10
ROBUSTNESS_DRAWS_QUICK = 2
ROBUSTNESS_SEED = 1
ROBUSTNESS_GROUPS = (("crossing", "ff"), ("pd", "computed"))


def _robustness(out: Path, params: Params, quick: bool, laws) -> tuple[list, list, dict]:
    """The robustness study for the controllers ``laws``: (rows, figures, summary)."""
    from rrps import control as ctl
    from rrps.verify import study

    case = next(c for c in paper.paper_paths() if c["key"] == ROBUSTNESS_KEY)
    mech = Mechanism(params, case["config"])
    pl, _ = case_plan(mech, ROBUSTNESS_KEY)
    ref = ctl.reference_from_plan(pl)
    draws = ROBUSTNESS_DRAWS_QUICK if quick else ROBUSTNESS_DRAWS
    rows, figs, summ = [], [], {}
    for law in laws:
        levels = study(ctl.make(law, ref), ROBUSTNESS_LEVELS, draws, ROBUSTNESS_SEED,
                       stop_on_failure=True)
        d = write_study(levels, law, out / f"robustness_{law}", mech)
        summ[law] = {k: d[k] for k in ("levels", "draws", "success_rate")}
        rows.append(_robustness_row(mech, law, d, pl))
        figs.append((f"robustness_{law}/bands.png", f"{mech.config.label()}: controller "
                     f"{law} on {draws} perturbed mechanisms per level: leg tracking error "
                     "and max |tau|, median and range over the draws"))
    return rows, figs, {"robustness": summ}


def _robustness_row(mech, law: str, d: dict, pl) -> dict:
    per = d["per_draw"]
    rates = ", ".join(f"{lv['success_rate']:.0%} at {lv['rel']:.0%} / {lv['geometry'] * 1e3:g}"
                      " mm" for lv in d["levels"])
    fin = [p for p in per if p["max_error"] is not None]
    med = (f"; median RMS leg error {np.median([p['rms_error'] for p in fin]):.2g} m, "
           f"median peak |tau| {np.median([p['peak_tau'] for p in fin]):.4g} N "
           f"(planned {float(np.max(pl.tau_max)):.4g} N)") if fin else ""
    fails = sorted({p["failure"] for p in per if not p["success"]})
    return dict(item=f"Robustness, {mech.config.label()} crossing in closed loop: "
                     f"controller {law}",
                paper="- (the paper has no closed-loop or model-error study)",
                ours=f"success {rates} ({d['draws']} draws per level, seed "
                     f"{ROBUSTNESS_SEED}){med}",
                diff=f"{d['success_rate']:.0%} of all draws",
                note="each run stops at its first failure (RMS and peak are up to then); "
                     + (("failures: " + "; ".join(fails)) if fails else "no failures")
                     + "; the full study: rrps simulate --draws 100")


def _robustness_job(out: str, params: Params, quick: bool, laws):
    """The robustness study of ``laws`` in a worker process (see :func:`_start_crossings`)."""
    from rrps.io import transaction

    with transaction(commit=False) as tx:  # the parent renames the files when it succeeds
        rows, figs, summ = _robustness(Path(out), params, quick, laws)
        files = (list(tx.pending), list(tx.created))
    return rows, figs, summ, files


def _crossings_job(out: str, params: Params, quick: bool, keys):
    """Part of the crossing stage in a worker process (see :func:`_start_crossings`)."""
    from rrps.io import transaction

    t0 = time.perf_counter()
    with transaction(commit=False) as tx:  # the parent renames the files when it succeeds
        rows, figs, summ = _crossings(Path(out), params, quick, lambda: None, keys)
        files = (list(tx.pending), list(tx.created))
    summ["seconds_worker"] = {",".join(keys): time.perf_counter() - t0}
    return rows, figs, summ, files


def _start_crossings(out: Path, params: Params, quick: bool):
    """Start the crossing stage in two more processes (spawned: JAX and numba are not
    fork-safe), one per CROSSING_GROUPS entry, to run beside the maps; (None, None) when
    $RRPS_WORKERS is 1 or the machine has one core. Returns (pool, futures)."""
    import os

    if os.environ.get("RRPS_WORKERS", "") == "1" or (os.cpu_count() or 1) < 2:
        return None, None
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=len(CROSSING_GROUPS),
                               mp_context=mp.get_context("spawn"))
    return pool, ([pool.submit(_crossings_job, str(out), params, quick, keys)
                   for keys in CROSSING_GROUPS]
                  + [pool.submit(_robustness_job, str(out), params, quick, laws)
                     for laws in ROBUSTNESS_GROUPS])


def _merge_crossings(parts, params: Params, out: Path):
    """Rows, figures and summary of the crossing stage from its parts, in case order,
    with the rows that compare cases."""
    rows, figs, summ = [], [], {"families": [], "seconds_worker": {}}
    for r, f, sm, files in parts:
        adopt(*files)
        rows += r
        figs += f
        summ["families"] += sm.pop("families", [])
        summ["seconds_worker"].update(sm.pop("seconds_worker", {}))
        summ.setdefault("robustness", {}).update(sm.pop("robustness", {}))
        summ.update(sm)
    peaks = {k: summ[k]["rrps"]["peak_N"] for k in ("I_54.7_paper", "I_60") if k in summ}
    if len(peaks) == 2:
        a, b = peaks["I_54.7_paper"], peaks["I_60"]
        rows.append(dict(item="Config I: effort at beta = 60 deg against 54.7 deg (Fig. 12)",
                         paper="more effort is required by the motors when beta = 60 deg",
                         ours=f"max |tau| {b:.4g} N (60 deg) against {a:.4g} N (54.7 deg), "
                              "same knots, times and rate",
                         diff="agrees" if b > a else "differs", note=""))
    rows.append(_native_I_row(params))
    if summ["robustness"]:
        pl = _plotting()
        pl.save_figure(pl.plot_success({k: v["levels"] for k, v in summ["robustness"].items()}),
                       out / "robustness_success")
        figs.append(("robustness_success.png", "Robustness: success rate against the model "
                     f"error for each controller ({ROBUSTNESS_KEY} crossing plan, closed loop)"))
    return rows, figs, summ


def reproduce(out: Path, params: Params | None = None, quick: bool = False) -> Path:
    """Run the paper's Section 5 cases and write the report.

    Parameters
    ----------
    out : Path
        The report's folder.
    params : Params, optional
        Default: Table 1.
    quick : bool
        Coarser maps and fewer samples and draws (for tests).

    Returns
    -------
    Path
        ``out``/index.html.

    Notes
    -----
    The folder receives per case: ``<key>_orientation.{png,svg,csv}``,
    ``<key>_det_along_path.{png,svg,csv}``, and the workspace (Configs I, II) or
    Cartesian (III) surface; the crossings' plans, MuJoCo checks and closed-loop runs;
    the robustness study; ``summary.json`` and ``index.html``. Stages:
    :func:`_paths_stage`, :func:`_jacobians_stage`, :func:`_dynamics_stage` in this
    process while the crossing stage (:func:`_crossings`, :func:`_robustness`) runs in
    two more.
    """
    from rich.progress import Progress

    params = params or Params()
    out = Path(out)
    make_dirs(out, "out")
    t0 = time.perf_counter()
    cases = paper.paper_paths()
    rows: list[dict] = []
    summary: dict = {"params": params.__dict__, "cases": {}}
    figures: list[tuple[str, str]] = []
    pool, futs = _start_crossings(out, params, quick)
    with Progress(transient=False) as progress:
        task = progress.add_task("reproducing Section 5",
                                 total=len(cases) + 2 + len(CROSSING_CASES))

        def advance(what: str | None = None, n: int = 1):
            progress.advance(task, n)
            if what:
                progress.update(task, description=what)

        _paths_stage(out, params, quick, cases, rows, figures, summary, advance)
        advance("paper's printed Jacobians", 0)
        _jacobians_stage(rows, summary)
        advance("inverse dynamics before the conditions")
        _dynamics_stage(out, params, quick, rows, figures, summary)
        advance("crossings: conditions, plans, MuJoCo")
        summary["seconds_main_stages"] = time.perf_counter() - t0
        if futs is None:
            parts = ([_crossings(out, params, quick, advance, keys) + (((), ()),)
                      for keys in CROSSING_GROUPS]
                     + [_robustness(out, params, quick, laws) + (((), ()),)
                        for laws in ROBUSTNESS_GROUPS])
        else:
            try:
                parts = [f.result() for f in futs]
            finally:
                pool.shutdown()
            advance(n=len(CROSSING_CASES))
        c_rows, c_figs, c_sum = _merge_crossings(parts, params, out)
        rows += c_rows
        figures += c_figs
        summary["crossings"] = c_sum
    summary["seconds"] = time.perf_counter() - t0
    summary["table"] = rows
    write_json(out / "summary.json", summary)
    return write_text(out / "index.html", _html(rows, figures, summary))


def _paths_stage(out, params, quick, cases, rows, figures, summary, advance) -> None:
    """Per case: the singular points on its path, its maps, rows and figures."""
    for case in cases:
        advance(f"case {case['key']}", 0)
        mech = Mechanism(params, case["config"])
        path = LinePath(1, case["lo"], case["hi"], case["fixed"])
        pts = find_singularities(mech, path)
        write_maps(mech, path, out, prefix=f"{case['key']}_",
                   resolution=121 if quick else 201, quick=quick)
        summary["cases"][case["key"]] = {
            "label": mech.config.label(), "chart": mech.config.chart,
            "path": {"vary": "theta", "lo_deg": math.degrees(case["lo"]),
                     "hi_deg": math.degrees(case["hi"]), "fixed": list(case["fixed"])},
            "points": [p.to_dict() for p in pts],
        }
        rows += _case_rows(case, pts)
        for kind in ("orientation", "det_along_path",
                     "workspace" if mech.config.chart_kind is ChartKind.ZXZ else "cartesian"):
            figures.append((f"{case['key']}_{kind}.png",
                            f"{mech.config.label()}, chart {mech.config.chart}: {kind}"))
        advance()


def _jacobians_stage(rows, summary) -> None:
    """Rows: the null vector of Eq. 24 and the printed Jacobians of Eqs. 23 and 34."""
    # Eq. 24: the null vector in the paper's chart, columns (theta, phi, psi)
    pI = summary["cases"]["I_54.7_paper"]["points"]
    p0 = [p for p in pI if abs(p["value"]) < 1e-9]
    if p0:
        n = np.array(p0[0]["null_vector"])[[1, 0, 2]]
        ref = np.array([0.0, -1.0, 1.0]) / math.sqrt(2)
        ang = math.degrees(math.atan2(float(np.linalg.norm(np.cross(n, ref))),
                                      abs(float(n @ ref))))
        twist = p0[0]["null_twist"]
        rows.append(dict(
            item="Eq. 24: null vector of A at theta = 0 (paper's chart)",
            paper="n = [0, -1, 1] (theta, phi, psi)",
            ours=f"n = {np.round(n, 6).tolist()}; physical null twist (omega b; v) = "
                 f"{np.round(twist, 6).tolist()}",
            diff=f"same line (angle {ang:.2e} deg)",
            note="n is the chart's own degenerate direction (phi-dot = -psi-dot moves "
                 "nothing at theta = 0); the mechanism's uncontrollable motion is the "
                 "rotation about the vertical axis, which the chart cannot express there"))
    for label, diffs, eq in (("Eq. 23", paper.compare_eq23(), "23"),
                             ("Eq. 34", paper.compare_eq34(), "34")):
        if not diffs:
            rows.append(dict(item=f"{label}: A along the paper's path", paper="printed",
                             ours="every entry agrees", diff="< 1e-9 relative", note=""))
        for d in diffs:
            rows.append(dict(
                item=f"{label}: entry ({d.row}, {d.col}) (paper's rows and columns)",
                paper="printed expression", ours="rrps (automatic differentiation, "
                "checked against SymPy and finite differences)",
                diff=f"max |difference| {d.max_abs_diff:.4f} at theta = {_deg(d.at_theta)}"
                     f" ({d.rel_to_entry_scale:.1%} of the largest entry)",
                note=_EQ_NOTES.get((eq, d.row, d.col), "")))
        summary[f"eq{eq}_differences"] = [d.__dict__ for d in diffs]


def _dynamics_stage(out, params, quick, rows, figures, summary) -> None:
    """Rows and figures: the inverse dynamics before the crossing conditions."""
    dyn_rows = _dynamics_before(out, params, quick)
    summary["dynamics_before"] = dyn_rows
    for d in dyn_rows:
        far = d["tau_max_away_N"]
        grow = "; ".join(f"t = {k} s: max|tau| {v[0]:.3g} N at 1e-3 s before, "
                         f"{v[1]:.3g} N at 1e-5 s before" for k, v in
                         d["tau_near_singularity_N"].items())
        verdict = "; ".join(
            f"t = {ts:.4f} s ({kind}): {'unbounded' if u else 'bounded'}"
            for ts, kind, u in zip(d["singular_times_s"], d["singular_kinds"], d["unbounded"]))
        rows.append(dict(
            item=f"{d['key']}: forces with no crossing condition ({d['figs']})",
            paper="unbounded at the singularity",
            ours=f"{verdict}. max |tau| {far:.3g} N away from the singular instants; {grow}",
            diff="agrees" if all(d["unbounded"]) else "differs: "
                 + ", ".join(f"bounded at t = {ts:.4f} s" for ts, u in
                             zip(d["singular_times_s"], d["unbounded"]) if not u),
            note=f"quintic rest-to-rest over {d['duration_s']:g} s; MuJoCo inverse check "
                 f"away from the singular instants: per-leg MAE "
                 f"{np.array2string(np.array(d['mujoco_mae_N']), precision=2)} N "
                 f"({d['mujoco_samples']} samples)"))
        if d["key"] == "I_54.7_paper":
            rows.append(dict(
                item="Figs. 8a-10a: actuator q, q-dot, q-ddot before the conditions",
                paper="discontinuous as the mechanism reaches the singularity",
                ours="continuous: q(t) = |B_i(x(t)) - A_i| is a smooth function of a smooth "
                     f"motion; largest sample-to-sample step of q-ddot "
                     f"{d['qdd_max_step']:.3g} m/s^2 (of {d['qdd_range']:.3g} m/s^2)",
                diff="differs", note="only the forces depend on A^-1"))
        for kind in ("forces_before", "actuators_before"):
            figures.append((f"{d['key']}_{kind}.png", f"{d['label']}: {kind}"))


_EQ_NOTES = {
    ("23", 2, 1): "the paper repeats its (1, 3) entry here; the correct entry is "
                  "3 (4 s_theta + 4 c_theta - 2 c_2theta). Equal at theta = 0, so the "
                  "singularity there is unaffected",
    ("34", 2, 1): "the paper has + 21 sqrt(3)/4 where the correct entry has - 21 sqrt(3)/4 "
                  "(a constant 21 sqrt(3)/2 = 18.19 apart)",
}


def _families_html(fam: list[dict]) -> str:
    """The table of crossing plans per trajectory family (peak beside its lower bound)."""
    e = html.escape

    def num(v, f="{:.4g}"):
        return "-" if v is None else f.format(v)

    head = ("case", "family", "status", "peak |tau| (N)", "static lower bound (N)", "ratio",
            "peak q-ddot (m/s^2)", "duration (s)", "planning (s)", "MuJoCo MAE per leg (N)")
    def status(r):
        if r["status"] == "bounded":
            return r["status"]
        return (f"{r['status']} (smallest violation {num(r['violation'], '{:.3g}')} on "
                f"{r['violated'] or 'the fine check'})")

    trs = "\n".join("<tr>" + "".join(f"<td>{e(str(v))}</td>" for v in (
        r["label"], r["family"], status(r),
        num(r["peak_N"]), num(r["static_lower_bound_N"]), num(r["ratio"], "{:.3g}"),
        num(r["peak_qdd_m_s2"]), num(r["duration_s"], "{:.3g}"), num(r["planning_s"], "{:.2f}"),
        _fmt3(r["mujoco_mae_N"]) if r.get("mujoco_mae_N") else "-")) + "</tr>" for r in fam)
    return ("<h2>Crossing plans per trajectory family, at the paper's duration (2 s)</h2>"
            "<p>Same knots per case; the spline (C^m, free shape) is rrps' default, the single "
            "polynomial is the paper's method. No plan that starts and ends at rest can peak "
            "below the static force at its end poses.</p><table><tr>"
            + "".join(f"<th>{e(h)}</th>" for h in head) + f"</tr>\n{trs}\n</table>")


def _html(rows: list[dict], figures: list[tuple[str, str]], summary: dict) -> str:
    e = html.escape
    fam = _families_html(summary.get("crossings", {}).get("families", []))
    trs = "\n".join(
        "<tr>" + "".join(f"<td>{e(str(r[k]))}</td>" for k in ("item", "paper", "ours", "diff",
                                                             "note")) + "</tr>"
        for r in rows)
    figs = "\n".join(
        f'<figure><img src="{e(f)}" alt="{e(c)}" width="560"><figcaption>{e(c)}'
        f"</figcaption></figure>" for f, c in figures)
    p = summary["params"]
    ptab = ", ".join(f"{k} = {v:g}" for k, v in p.items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>rrps reproduction: unified singularity crossing of the 3-(rR)PS</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #aaa;padding:4px;vertical-align:top;
font-size:90%}}figure{{display:inline-block;margin:6px}}</style></head><body>
<h1>rrps reproduction of Machines 2023, 11(3), 361, Section 5</h1>
<p>Parameters (SI): {e(ptab)}. Computed in {summary['seconds']:.1f} s.</p>
<p>Kinds: <b>physical</b>, the chart-free Jacobian J of the platform twist loses rank (a
true Type-2 singularity); <b>chart</b>, only the Euler (ZXZ) or tilt chart degenerates and the
mechanism is regular.</p>
<h2>The paper's statements beside rrps</h2>
<table><tr><th>item</th><th>paper</th><th>rrps</th><th>difference</th><th>note</th></tr>
{trs}
</table>
{fam}
<h2>Figures</h2>
{figs}
<p>Data behind every figure: the CSV files beside it; all numbers: summary.json.</p>
</body></html>
"""


#: default tolerances of the forward check (rrps verify): leg drift, m; rotation, rad
VERIFY_TOL_Q = 1e-3
VERIFY_TOL_R = 0.01


def verify_report(mech: Mechanism, t, x, xd, xdd, out: Path, tol_q: float = VERIFY_TOL_Q,
                  tol_R: float = VERIFY_TOL_R) -> dict:
    """MuJoCo inverse and forward checks of one motion, with figures and the CSV.

    Parameters
    ----------
    mech : Mechanism
        Parameters and configuration.
    t : array_like, shape (N,)
        s.
    x, xd, xdd : array_like, shape (N, 3)
    out : Path
        The folder.
    tol_q, tol_R : float
        The forward check passes when the open-loop run stays within tol_q (m) of the
        planned leg lengths and tol_R (rad) of the planned rotation.

    Returns
    -------
    dict
        The inverse check and ``forward``: the drifts, the tolerances, ``passed`` and
        ``open_loop_growth_rate_1_s``, the largest growth rate of the open-loop dynamics
        along the motion (:func:`rrps.dynamics.open_loop_rates`), which says whether a
        miss is physics.
    """
    from rrps import verify as ver
    from rrps.dynamics import inverse_dynamics, open_loop_rates
    from rrps.trajectory import hermite_motion

    pl = _plotting()
    res = inverse_dynamics(mech, x, xd, xdd, t=t)
    chk = ver.mujoco_inverse(mech, x, xd, xdd, tau_rrps=res.tau)
    t0 = float(t[0])
    motion = hermite_motion(np.asarray(t) - t0, x, xd, xdd)
    fw = ver.mujoco_forward(mech, motion, float(t[-1] - t0))
    idx = np.unique(np.linspace(0, len(t) - 1, 7).round().astype(int))
    rates = open_loop_rates(mech, x[idx], xd[idx], xdd[idx]).real
    rate = float(np.max(rates[np.isfinite(rates)])) if np.isfinite(rates).any() else None
    passed = bool(fw.drift_q <= tol_q and fw.drift_R <= tol_R)
    out = Path(out)
    fig = pl.plot_forces(t, res.tau, f"{mech.config.label()}: rrps (solid) and MuJoCo (dashed); "
                         f"MAE {np.array2string(chk.mae, precision=2)} N", reference=chk.tau_mujoco)
    files = [str(f) for f in pl.save_figure(fig, out / "forces_rrps_mujoco")]
    fig = pl.plot_tracking(fw.t + t0, fw.q_plan, fw.q_sim, fw.angle,
                           f"{mech.config.label()}\nopen-loop MuJoCo run against the plan: "
                           f"{'pass' if passed else 'FAIL'} (growth rate "
                           f"{'undefined' if rate is None else f'{rate:.3g} 1/s'})",
                           tol_q, tol_R)
    files += [str(f) for f in pl.save_figure(fig, out / "tracking")]
    table = np.column_stack([t, res.tau, chk.tau_mujoco])
    cols = ("t", "tau1", "tau2", "tau3", "tau1_mujoco", "tau2_mujoco", "tau3_mujoco")
    files.append(str(write_text(out / "forces_rrps_mujoco.csv", csv_text(cols, table, 15))))
    return {
        "configuration": mech.config.name,
        "samples": int(len(t)),
        "inverse": {"mae_N": chk.mae.tolist(), "max_N": chk.max_err.tolist(),
                    "closure_residual_m": chk.residual},
        "forward": {"integrator": fw.integrator, "timestep_s": fw.timestep,
                    "duration_s": float(t[-1] - t0), "drift_q_m": fw.drift_q,
                    "drift_p_m": fw.drift_p, "drift_R_rad": fw.drift_R,
                    "drive": "open loop: motors set to rrps' tau at each step's midpoint",
                    "tolerance_q_m": tol_q, "tolerance_R_rad": tol_R, "passed": passed,
                    "open_loop_growth_rate_1_s": rate},
        "files": files,
    }


def _force_clip(plan) -> float | None:
    """y-limit for an unbounded plan's forces: 10 x the 90th percentile of the finite |tau|
    (None, no limit, when bounded)."""
    fin = np.abs(plan.samples.tau[np.isfinite(plan.samples.tau)])
    return None if plan.bounded or not len(fin) else 10 * float(np.percentile(fin, 90))


def write_plan(plan, varied, out: Path, title: str | None = None) -> dict:
    """Write a plan's files.

    Parameters
    ----------
    plan : rrps.planning.Plan
    varied : sequence of int
        The moving coordinates.
    out : Path
        The folder: plan.csv (t, x, q, tau), crossing.png/svg (x, det A and tau against
        t), actuators.png/svg (q, q-dot, q-ddot), plan.json.
    title : str, optional

    Returns
    -------
    dict
        :meth:`rrps.planning.Plan.to_dict` with ``files``.
    """
    plotting = _plotting()
    out = Path(out)
    make_dirs(out, "out")
    d = plan.to_dict(varied)
    s = plan.samples
    names = [(c, plan.mech.config.coordinate_names[c]) for c in varied]
    title = title or f"{plan.mech.config.label()}: planned crossing ({plan.rule} rule)"
    files = [out / "plan.csv"]
    write_text(files[0], plan.to_csv())
    files += plotting.save_figure(plotting.plot_crossing(
        s.t, s.x, names, s.delta, s.tau, d["boundary"] if isinstance(d["boundary"], list)
        else [d["boundary"]], title, clip=_force_clip(plan)), out / "crossing")
    files += plotting.save_figure(plotting.plot_actuators(s.t, s.q, s.qd, s.qdd, title),
                                  out / "actuators")
    d["files"] = [str(f) for f in files] + [str(out / "plan.json")]
    write_json(out / "plan.json", d)
    return d


# --------------------------------------------------------------------------- crossings
#: the crossing cases of Section 5: key of the path in paper.paper_paths(), the paper's plan
#: it follows (paper.PAPER_PLANS; Config I at 60 deg reuses the 54.7 deg plan, the paper
#: giving none), and the knots rrps plans through, all over the paper's 2 s:
#: 'paper-rate' keeps the paper's knots, times and rate and lets the planner choose the
#: rest; 'physical-knots' puts one knot on every physical singularity of the path (times in
#: proportion to the distance along it); 'free' keeps the paper's knots and times and lets
#: the planner choose every value.
CROSSING_CASES = (("I_54.7_paper", "I_54.7_paper", "paper-rate"),
                  ("I_60", "I_54.7_paper", "paper-rate"),
                  ("II_30_30", "II_30_30", "physical-knots"),
                  ("II_45_45", "II_45_45", "physical-knots"),
                  ("III", "III", "free"))
#: the duration every crossing of the report is planned over (the paper's Configs I, III)
CROSSING_DURATION = 2.0
#: planner settings per case where the defaults give a plan a user would not run: at
#: II_45_45 the default 2 % tie-break (smooth_slack) keeps the legs at up to 448 m/s^2
#: (peak 236.7 N); 10 % finds 221 m/s^2 at a lower peak, 217.4 N (the static floor is
#: 217.3 N), which the crossing law tracks at 1 ms (the first does not: 1.2 mm)
CASE_SETTINGS = {"II_45_45": {"smooth_slack": 0.1}}


def case_plan(mech, key: str, family: str = "spline", **kw):
    """Plan one crossing case of the reproduction.

    Parameters
    ----------
    mech : Mechanism
        Parameters and configuration.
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
    from rrps.planning import PlannerSettings

    case = next(c for c in paper.paper_paths() if c["key"] == key)
    _, pkey, how = next(c for c in CROSSING_CASES if c[0] == key)
    knots = _case_knots(mech, case, paper.PAPER_PLANS[pkey], how)
    return _timed_plan(mech, knots, family=family,
                       settings=PlannerSettings(**CASE_SETTINGS.get(key, {})), **kw)


def _fmt3(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _residual_text(conds) -> str:
    return "; ".join(f"{c.name}: {c.residual:.3g} {c.units}" + ("" if c.met else " (NOT met)")
                     for c in conds)


def mujoco_inverse_plan(mech, pl, quick: bool = False):
    """MuJoCo inverse dynamics on a plan's samples, the singular instants excluded.

    Parameters
    ----------
    mech : Mechanism
    pl : rrps.planning.Plan
        A planned crossing.
    quick : bool
        Every 8th sample instead of every 4th (always with t_s +/- 1e-6 s).

    Returns
    -------
    idx : ndarray of int
        The sample indices.
    check : rrps.verify.InverseCheck

    Notes
    -----
    At the singular instants MuJoCo's split of its constraint forces is singular.
    """
    from rrps import verify as ver

    s = pl.samples
    keep = np.ones(len(s.t), bool)
    for c in pl.crossings:
        keep &= s.t != c.t
    idx = np.nonzero(keep)[0][:: 8 if quick else 4]
    beside = [c.t + d for c in pl.crossings for d in (-1e-6, 1e-6)]
    near = np.nonzero(keep & np.isin(s.t, beside))[0]
    idx = np.union1d(idx, near)
    return idx, ver.mujoco_inverse(mech, s.x[idx], s.xd[idx], s.xdd[idx], tau_rrps=s.tau[idx])


#: the closed-loop check of every planned crossing: the best law, and what counts as
#: tracking the crossing at t_s (issue 10: 0.1 mm on the legs, 0.1 deg on the platform)
CLOSED_LOOP_LAW = "crossing"
AT_TS_TOL_Q = TOLERANCES.at_ts_q
AT_TS_TOL_DEG = TOLERANCES.at_ts_deg


def closed_loop_check(pl, law: str = CLOSED_LOOP_LAW) -> tuple:
    """A planned crossing run in closed loop in MuJoCo (nominal model, 1 ms).

    Parameters
    ----------
    pl : rrps.planning.Plan
    law : str
        The controller (:data:`rrps.control.CONTROLLERS`).

    Returns
    -------
    result : rrps.verify.ClosedLoopResult
    summary : dict
        success, reason, the errors at each t_s (legs m, platform m and deg), RMS, peak
        |tau| N, and ``tracked``: success with the errors at t_s within AT_TS_TOL_Q and
        AT_TS_TOL_DEG.
    """
    from rrps import control as ctl
    from rrps import verify as ver

    ref = ctl.reference_from_plan(pl)
    r = ver.closed_loop(ctl.make(law, ref))
    ks = [int(np.argmin(np.abs(r.t - ts))) for ts in ref.t_s]
    legs = [float(np.max(np.abs(r.q_sim[k] - r.q_ref[k]))) for k in ks]
    rot = [math.degrees(float(r.R_err[k])) for k in ks]
    d = {"law": law, "success": r.success, "reason": r.reason, "t_s": list(ref.t_s),
         "leg_error_at_ts_m": legs, "platform_error_at_ts_m": [float(r.p_err[k]) for k in ks],
         "rotation_error_at_ts_deg": rot, "rms_error_m": r.rms_error, "peak_tau_N": r.peak_tau,
         "control_dt_s": ver.CONTROL_DT}
    d["tracked"] = bool(r.success and all(v <= AT_TS_TOL_Q for v in legs)
                        and all(v <= AT_TS_TOL_DEG for v in rot))
    return r, d


def mujoco_crossing(mech, pl, out: Path, key: str, quick: bool) -> dict:
    """MuJoCo's inverse check of a planned crossing and its closed-loop run, with figures.

    Parameters
    ----------
    mech : Mechanism
    pl : rrps.planning.Plan
        A planned crossing.
    out : Path
        The folder of the figures and the CSV.
    key : str
        The files' prefix.
    quick : bool
        Fewer inverse samples (:func:`mujoco_inverse_plan`).

    Returns
    -------
    dict
        mae_N, max_N, samples, excluded_s and closed_loop (:func:`closed_loop_check`).
    """
    from rrps import verify as ver

    s = pl.samples
    idx, chk = mujoco_inverse_plan(mech, pl, quick)
    pl_ = _plotting()
    title = (f"{mech.config.label()}: planned crossing, rrps (solid) and MuJoCo inverse "
             f"dynamics (dashed); MAE {np.array2string(chk.mae, precision=2)} N")
    pl_.save_figure(pl_.plot_forces(s.t[idx], s.tau[idx], title, reference=chk.tau_mujoco),
                    out / f"{key}_forces_after_mujoco")
    write_text(out / f"{key}_forces_after_mujoco.csv", csv_text(
        ("t", "tau1", "tau2", "tau3", "tau1_mujoco", "tau2_mujoco", "tau3_mujoco"),
        np.column_stack([s.t[idx], s.tau[idx], chk.tau_mujoco]), 15))
    r, cl = closed_loop_check(pl)
    pl_.save_figure(pl_.plot_tracking(
        r.t, r.q_ref, r.q_sim, r.R_err, f"{mech.config.label()}: closed loop in MuJoCo, "
        f"law {cl['law']}: {r.reason}", tol_q=ver.TRACK_TOL_Q, tol_R=ver.BRANCH_TOL_R,
        t_s=cl["t_s"]),
        out / f"{key}_closed_loop")
    return {"mae_N": chk.mae.tolist(), "max_N": chk.max_err.tolist(), "samples": int(len(idx)),
            "excluded_s": [c.t for c in pl.crossings], "closed_loop": cl}


def _case_knots(mech, case, P, how: str, T: float = CROSSING_DURATION):
    """The knots rrps plans a case's crossing through (see CROSSING_CASES), over T s."""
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


def _timed_plan(mech, knots, **kw):
    """(plan, wall time in s)."""
    from rrps.planning import plan

    t0 = time.perf_counter()
    p = plan(mech, knots, (1,), **kw)
    return p, time.perf_counter() - t0


def _family_row(key, mech, pl, wall: float, quick: bool) -> dict:
    """One row of the families table: status, peak beside its lower bound, q-ddot, time,
    and the MuJoCo inverse check of every bounded plan."""
    row = {"case": key, "label": mech.config.label(), "family": pl.family,
           "status": pl.status.value, "duration_s": pl.duration,
           "peak_N": pl.peak if pl.bounded else None, "static_lower_bound_N": pl.lower_bound,
           "peak_qdd_m_s2": float(np.max(np.abs(pl.samples.qdd))) if pl.bounded else None,
           "planning_s": wall,
           "violation": pl.solver.get("violation"), "violated": pl.solver.get("violated")}
    row["ratio"] = row["peak_N"] / pl.lower_bound if row["peak_N"] else None
    if pl.bounded:
        _, chk = mujoco_inverse_plan(mech, pl, quick=True)
        row["mujoco_mae_N"] = chk.mae.tolist()
    return row


def _paper_values_row(key, mech, P, given) -> dict:
    """Row: the paper's own boundary values planned as stated."""
    gc = given.crossings[0]
    bc = P["boundary"]
    phys = [o for o in given.other if o.kind != "chart"]
    return dict(
        item=f"{key}: boundary values at t_s ({P['bc_eq']})",
        paper=f"rate, accel, jerk = {_fmt3(bc)} at theta = {P['through'][1]:g} deg, "
              f"t_s = {P['times'][1]:g} s",
        ours=f"the paper's values leave {_residual_text(gc.conditions)} (order-{gc.order} "
             f"zero of det A, {gc.kind}); "
             + ("forces bounded there" if gc.bounded else "forces unbounded at t_s")
             + ("; the path also crosses det A = 0 at t = " + ", ".join(f"{o.t:.4f}" for o in phys)
                + " s where no condition holds" if phys else ""),
        diff="consistent" if given.bounded else "inconsistent: the stated values violate "
             "the crossing conditions (or leave other crossings)",
        note="paper's rule on the same values: " + _residual_text(gc.other_rule))


def _polynomial_row(key, pkey, P, mech) -> dict | None:
    """Row: the paper's printed polynomial against the one its boundary values give."""
    if pkey != key:
        return None
    ours_poly = paper.plan_polynomial(pkey)
    printed = np.array(P["printed"], float)
    rel = np.abs(ours_poly[4:] - printed[4:]) / np.abs(printed[4:])
    chk = paper.printed_polynomial_check(pkey)
    note = (f"the printed polynomial, evaluated, gives theta = "
            f"{_fmt3(chk['theta_at_knots_deg'])} deg at the knots (stated "
            f"{_fmt3(chk['stated_knots_deg'])}): its 3-figure coefficients cannot hold "
            f"the conditions. Boundary values closest to the printed coefficients: "
            f"{_fmt3(chk['fitted_boundary'])} (fit within {chk['fit_max_rel']:.2%})")
    if mech.config.name == "II":
        ra = paper.plan_polynomial(pkey, through=(-90.0, 0.0, 90.0))
        rel_alt = float(np.max(np.abs(ra[4:] - printed[4:]) / np.abs(printed[4:])))
        note = (f"the constant -1.57 is -90 deg, not the stated -60 deg: with theta from "
                f"-90 to 90 deg and the stated boundary values the coefficients agree "
                f"within {rel_alt:.2%}, so {P['poly_eq']} is for a +/-90 deg path. " + note)
    return dict(item=f"{key}: {P['poly_eq']} (11th-degree polynomial from {P['bc_eq']})",
                paper=", ".join(f"{v:.4g}" for v in printed[[0] + list(range(4, 12))]),
                ours=", ".join(f"{v:.4g}" for v in ours_poly[[0] + list(range(4, 12))]),
                diff=f"constant {ours_poly[0] - printed[0]:+.4g} rad; t^4..t^11 within "
                     f"{rel.max():.2%}", note=note)


def _crossing_row(key, how, P, mine, d_plan) -> dict:
    """Row: rrps' planned crossing of a case (the spline at the paper's duration)."""
    bnd = d_plan["boundary"] if isinstance(d_plan["boundary"], list) else [d_plan["boundary"]]
    return dict(
        item=f"{key}: rrps' crossing ({how}, {mine.family}, {mine.duration:g} s)",
        paper=f"{P['figs']}: finite, continuous forces through t_s",
        ours="; ".join(
            f"t_s = {b['t_s']:.4g} s ({b['kind']}, order {b['order']}): rate, accel, jerk "
            f"= {_fmt3((b['rate'], b['accel'], b['jerk']))}, tau(t_s) = "
            + (_fmt3(c.tau_ts) + " N" if c.tau_ts else "unbounded")
            for b, c in zip(bnd, mine.crossings))
        + "; max |tau| = " + (_fmt3(mine.tau_max) + " N" if mine.bounded else "unbounded")
        + f" (static lower bound {mine.lower_bound:.4g} N) on {len(mine.samples.t)} samples "
          f"incl. t_s +/- 1e-6 s; status {mine.status.value}",
        diff=mine.status.value, note=" ".join(mine.notes))


def _mujoco_row(key, pkey, P, mj) -> dict:
    mae, cl = np.array(mj["mae_N"]), mj["closed_loop"]
    at = "; ".join(f"at t_s = {t:.4g} s legs {q:.2g} m, platform {r:.2g} deg"
                   for t, q, r in zip(cl["t_s"], cl["leg_error_at_ts_m"],
                                      cl["rotation_error_at_ts_deg"]))
    return dict(
        item=f"{key}: simulator check of the crossing",
        paper=f"ADAMS MAE per leg {_fmt3(P['adams_mae'])} N" if pkey == key else "-",
        ours=f"MuJoCo inverse dynamics, MAE per leg {_fmt3(mae)} N, max "
             f"{_fmt3(mj['max_N'])} N on {mj['samples']} samples (the singular instants "
             f"{_fmt3(mj['excluded_s'])} s excluded); closed loop in MuJoCo (law "
             f"{cl['law']}, {cl['control_dt_s'] * 1e3:g} ms, measured q, q-dot and pose): "
             f"{cl['reason']}; {at}; RMS leg error {cl['rms_error_m']:.2g} m, peak |tau| "
             f"{cl['peak_tau_N']:.4g} N",
        diff=("MAE below 0.01 N" if np.all(mae < 0.01) else "MAE ABOVE 0.01 N") + "; "
             + ("crosses in closed loop" if cl["tracked"] else "closed loop MISSES "
                f"{AT_TS_TOL_Q * 1e3:g} mm / {AT_TS_TOL_DEG:g} deg at t_s"),
        note="the paper's MAE is against ADAMS on its model (ADAMS stops before the "
             "singularity in Fig. 17a); ours against MuJoCo on the spec's bodies")


def _config_III_rows(mech, case, P, gc) -> list[dict]:
    """Config III at the paper's rate and times: the polynomial, the spline, and the
    polynomial at times 0, 0.634, 1 s with theta in [0.5, 120] deg."""
    from rrps.planning import single_dof_knots

    d = math.radians
    thr = [d(v) for v in P["through"]]
    rate = [P["boundary"][0]]
    kn = single_dof_knots(case["fixed"], 1, thr, P["times"], rate, [None], [None])
    poly, _ = _timed_plan(mech, kn, family="polynomial")
    wide = {1: (d(0.5), d(120.0))}
    spl, _ = _timed_plan(mech, kn, family="spline")
    widened = not spl.bounded
    if widened:
        spl, _ = _timed_plan(mech, kn, family="spline", bounds=wide)
    kn2 = single_dof_knots(case["fixed"], 1, thr, (0.0, 0.634, 1.0), [None], [None], [None])
    fast, _ = _timed_plan(mech, kn2, family="polynomial", bounds=wide)
    ac = poly.crossings[0]
    bc = P["boundary"]
    return [dict(
        item=f"III: the conditions with the paper's rate and times ({bc[0]:g} rad/s, t_s = "
             f"{P['times'][1]:g} s)",
        paper=f"rate {bc[0]:g} rad/s, accel {bc[1]:g} rad/s^2",
        ours=f"sigma_0 = 0 needs accel = {ac.jet[2][1]:.4g} rad/s^2 at rate {bc[0]:g} rad/s. "
             f"Single polynomial: {poly.status.value} "
             f"({sum(o.kind != 'chart' for o in poly.other)} other physical crossings). "
             + ("Spline with theta in [0.5, 120] deg (the default bounds, 30-90 deg, leave no "
                "bounded plan): " if widened else "Spline: ")
             + f"{spl.status.value}, peak {spl.peak:.4g} N (static lower bound "
             f"{spl.lower_bound:.4g} N), crossing det A = 0 only at t_s: "
             f"{not [o for o in spl.other if o.kind != 'chart']}",
        diff="differs", note=_gravity_note(mech, gc)),
        dict(item="III: single polynomial at times 0, 0.634, 1 s, theta in [0.5, 120] deg",
             paper="-",
             ours=f"{fast.status.value}: peak {fast.peak:.4g} N, theta from "
                  f"{math.degrees(fast.samples.x[:, 1].min()):.2f} to "
                  f"{math.degrees(fast.samples.x[:, 1].max()):.2f} deg, rate "
                  f"{fast.crossings[0].jet[1][1]:.4g} rad/s at t_s",
             diff="-", note="a bounded single-polynomial crossing exists at this timing")]


def _crossings(out: Path, params: Params, quick: bool, advance, keys) -> tuple[list, list, dict]:
    """Section 5's crossings: the paper's boundary values, and rrps' planned crossings per
    trajectory family at the paper's duration (forces, q, MuJoCo) for the cases of
    CROSSING_CASES named in ``keys``."""
    from rrps.planning import FAMILIES, single_dof_knots

    pl_ = _plotting()
    paths = {c["key"]: c for c in paper.paper_paths()}
    rows, figures, summary = [], [], {"families": []}
    for key, pkey, how in (c for c in CROSSING_CASES if c[0] in keys):
        case, P = paths[key], paper.PAPER_PLANS[pkey]
        mech = Mechanism(params, case["config"])
        thr = [math.radians(v) for v in P["through"]]
        kn = single_dof_knots(case["fixed"], 1, thr, P["times"], [P["boundary"][0]],
                              [P["boundary"][1]], [P["boundary"][2]])
        given, _ = _timed_plan(mech, kn, family="polynomial", force=True, optimise=False)
        s = given.samples
        pl_.save_figure(pl_.plot_forces(
            s.t, s.tau, f"{mech.config.label()}: the paper's boundary values ({P['bc_eq']})",
            clip=_force_clip(given)), out / f"{key}_forces_paper_values")
        figures.append((f"{key}_forces_paper_values.png",
                        f"{mech.config.label()}: forces with the paper's {P['bc_eq']} values"))
        plans = {f: case_plan(mech, key, family=f) for f in FAMILIES}
        mine = plans["spline"][0]
        summary["families"] += [_family_row(key, mech, p, w, quick) for p, w in plans.values()]
        d_plan = write_plan(mine, (1,), out / f"{key}_after",
                            title=f"{mech.config.label()}: rrps' crossing (spline)")
        for f in ("crossing", "actuators"):
            figures.append((f"{key}_after/{f}.png",
                            f"{mech.config.label()}: rrps' planned crossing, {f} "
                            + ("(Figs. 8b-10b)" if f == "actuators" and key.startswith("I_54")
                               else "")))
        poly = plans["polynomial"][0]
        write_plan(poly, (1,), out / f"{key}_polynomial",
                   title=f"{mech.config.label()}: single polynomial ({poly.status.value})")
        figures.append((f"{key}_polynomial/crossing.png",
                        f"{mech.config.label()}: the paper's single polynomial at the same "
                        f"knots and times ({poly.status.value})"))
        mj = mujoco_crossing(mech, mine, out, key, quick)
        figures.append((f"{key}_forces_after_mujoco.png",
                        f"{mech.config.label()}: rrps and MuJoCo through the crossing"))
        summary[key] = {"paper_values": given.to_dict((1,)), "rrps": d_plan, "mujoco": mj,
                        "polynomial": poly.to_dict((1,))}
        advance()
        rows.append(_paper_values_row(key, mech, P, given))
        rows += [r for r in [_polynomial_row(key, pkey, P, mech)] if r]
        rows.append(_crossing_row(key, how, P, mine, d_plan))
        rows.append(_mujoco_row(key, pkey, P, mj))
        if how == "free":
            rows += _config_III_rows(mech, case, P, given.crossings[0])
    return rows, figures, summary


def _gravity_note(mech, gc) -> str:
    """Why the accelerations at t_s are large: the gained motion n lifts the platform."""
    from rrps import crossing as cr
    from rrps.dynamics import inverse_dynamics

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
    a0 = float(-(n @ h) * rate ** 2 / (n @ M))
    return (f"n^T W_a = 0 is linear in the acceleration: n^T G = {n @ G:.4g} N m (gravity along "
            f"the gained motion n, which lifts the platform), n^T M e_theta = {n @ M:.4g} kg m^2; "
            f"with g = 0 it would need accel = {a0:.3g} rad/s^2 at rate {rate:g} rad/s, close "
            "in size to the paper's value: the paper's values look as if gravity were left out "
            "of the condition")


def _native_I_row(params: Params) -> dict:
    """Config I in the native chart (theta about the base x axis through the home pose)."""
    from rrps import crossing as cr

    mech = Mechanism(params, Configuration.named("I", beta=math.radians(60)))
    res = []
    for rate, acc in ((1.0, 0.0), (2.46, 3.86), (5.0, -20.0)):
        jet = np.zeros((6, 3))
        jet[1, 1], jet[2, 1] = rate, acc
        tay = cr.motion_taylor(mech, cr.jet_motion(1.0, jet), 1.0, order=6, radius=0.1 / rate)
        res.append(cr.conditions(mech, tay, "general", 2.0)[2].residual)
    return dict(item="Config I, beta = 60 deg, native chart: theta about the base x axis "
                     "through the home pose",
                paper="-",
                ours=f"det A has an order-4 zero; sigma_2 = 0 fails with residual "
                     f"{_fmt3(res)} N s^2 at (rate, accel) = (1, 0), (2.46, 3.86), (5, -20): "
                     "independent of every derivative, so no motion of theta alone crosses "
                     "there with bounded forces (tau ~ r / (t - t_s)^2)",
                diff="-", note="the paper's path (about leg 2's revolute axis) crosses; this "
                               "one cannot")


def write_study(levels: list, controller: str, out: Path, mech: Mechanism) -> dict:
    """Write a closed-loop study (:func:`rrps.verify.study`).

    Parameters
    ----------
    levels : list of dict
    controller : str
    out : Path
        The folder: study.json, bands.png/svg, success.png/svg.
    mech : Mechanism

    Returns
    -------
    dict
        controller, perturb, geometry_m, draws, success_rate (all draws), levels
        [{rel, geometry, success_rate}], per_draw [{success, reason, rms_error,
        error_at_ts, peak_tau, max_error, rel, geometry}] (m, N), files.
    """
    pl = _plotting()
    out = Path(out)
    per = [dict(r.to_dict(), rel=lv["rel"], geometry=lv["geometry"])
           for lv in levels for r in lv["runs"]]
    files = [str(f) for f in pl.save_figure(pl.plot_study_bands(levels, mech.config.label()),
                                            out / "bands")]
    files += [str(f) for f in pl.save_figure(pl.plot_success({controller: levels}), out / "success")]
    d = {"controller": controller, "configuration": mech.config.name,
         "perturb": [lv["rel"] for lv in levels], "geometry_m": [lv["geometry"] for lv in levels],
         "draws": len(levels[0]["runs"]),
         "success_rate": float(np.mean([p["success"] for p in per])),
         "levels": [{"rel": lv["rel"], "geometry": lv["geometry"],
                     "success_rate": lv["success_rate"]} for lv in levels],
         "per_draw": per, "files": files + [str(out / "study.json")]}
    write_json(out / "study.json", d)
    return d
