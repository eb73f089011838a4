"""``rrps reproduce``: the paper's Section 5 run stage by stage (the maps, Jacobians and
dynamics in this process; the crossings and the robustness study in two worker processes,
BLAS on one thread each), its stages from the results cache where they are kept, and the
report written (:func:`reproduce`)."""

from __future__ import annotations

import json
import math
import os
import time
from contextlib import contextmanager, nullcontext
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from rrps import paper
from rrps.atomic import adopt, make_dirs, write_json, write_text
from rrps.report import reproduction as rp
from rrps.report.html import _EQ_NOTES, _html
from rrps.report.rows import (
    _case_rows,
    _config_III_rows,
    _crossing_row,
    _deg,
    _finding,
    _mujoco_row,
    _native_I_row,
    _paper_values_row,
    _polynomial_row,
    _robustness_row,
    _section_of,
    _tag,
    statement_summary,
)
from rrps.report.writers import (
    _mujoco_figures,
    _plan_marks,
    _plotting,
    _write_path_maps,
    write_plan,
    write_study,
)
from rrps.rrps3.model import ChartKind, Mechanism, Params
from rrps.runtime import one_blas_thread
from rrps.singularity import analyse_pose, path_maps, plane_projection
from rrps.tables import csv_text

__all__ = ["Reproduced", "report_formats", "reproduce"]


def _dynamics_before(out: Path, params: Params, quick: bool) -> list[dict]:
    """Figures and CSV of the inverse dynamics of the paper's paths with no crossing
    condition (:func:`rrps.report.reproduction.dynamics_before`); their summaries."""
    pl = _plotting()
    results = []
    for key, T, figs in rp.DYNAMICS_CASES:
        d = rp.dynamics_before(params, key, T, figs, quick)
        mech, res = d.mech, d.res
        title = (
            f"{mech.config.label()}, chart {mech.config.chart}\nno crossing condition; "
            f"det A = 0 at t = {', '.join(f'{v:.3f}' for v in d.t_s)} s"
        )
        marks = [(ts, p.kind) for ts, p in zip(d.t_s, d.points)]
        pl.save_figure(
            pl.plot_forces(res.t, res.tau, title, clip=4 * d.tau_far, marks=marks),
            out / f"{key}_forces_before",
        )
        pl.save_figure(
            pl.plot_actuators(res.t, res.q, res.qd, res.qdd, title, marks=marks),
            out / f"{key}_actuators_before",
        )
        write_text(out / f"{key}_dynamics_before.csv", res.to_csv())
        results.append(d.summary())
    return results


#: the cases whose singularity surface the report also shows as an interactive 3-D view
#: (one per configuration: each file inlines plotly.js, about 5 MB)
INTERACTIVE = ("I_54.7_paper", "II_30_30", "III")


#: the crossing cases split between the two worker processes (about equal work each)
CROSSING_GROUPS = (("I_54.7_paper", "I_60", "II_30_30"), ("II_45_45", "III"))


def _robustness_groups(full: bool) -> tuple:
    """The robustness study's controllers per worker: the default report's one study, or
    with ``full`` every controller, split between the two workers."""
    laws = rp.ROBUSTNESS_LAWS
    return (laws[:2], laws[2:]) if full else (laws[:1],)


def _robustness(
    out: Path, params: Params, quick: bool, laws, full: bool = False
) -> tuple[list, list, dict]:
    """The robustness study for the controllers ``laws``: (rows, figures, summary)."""
    mech, pl, studies = _stage(
        "robustness",
        params,
        partial(rp.robustness, params, laws, quick, full),
        laws=list(laws),
        quick=quick,
        full=full,
    )
    rows, figs, summ = [], [], {}
    for law, st in studies.items():
        d = write_study(st, out / f"robustness_{law}", success=False)
        summ[law] = {k: d[k] for k in ("levels", "draws", "success_rate")}
        rows.append(_tag([_robustness_row(mech, law, d, pl)], "beyond")[0])
        figs.append(
            (
                f"robustness_{law}/bands.png",
                f"{mech.config.label()}: controller "
                f"{law} on {d['draws']} perturbed mechanisms per level, the leg tracking "
                "error and max |tau| against t (median and range over the draws); the "
                "spread at t_s shows how the model error acts at the crossing.",
            )
        )
    return rows, figs, {"robustness": summ}


def _robustness_job(out: str, params: Params, quick: bool, laws, plans: str, full: bool):
    """The robustness study of ``laws`` in a worker process (see :func:`_start_crossings`),
    its plan shared through the folder ``plans`` (:func:`rrps.report.reproduction.share_plans`)."""
    from rrps.atomic import transaction

    rp.share_plans(plans)
    rp.compile_kernels_once(params)
    with transaction(commit=False) as tx:  # the parent renames the files when it succeeds
        rows, figs, summ = _robustness(Path(out), params, quick, laws, full)
        files = (list(tx.pending), list(tx.created))
    return rows, figs, summ, files


def _crossings_job(out: str, params: Params, quick: bool, keys, plans: str, dtypes):
    """Part of the crossing stage in a worker process (see :func:`_start_crossings`), its
    plans shared through the folder ``plans`` (:func:`rrps.report.reproduction.share_plans`),
    the kernel compiled or loaded for ``dtypes`` in that order."""
    from rrps.atomic import transaction

    rp.share_plans(plans)
    t0 = time.perf_counter()
    waited = rp.compile_kernels_once(params, dtypes)
    with transaction(commit=False) as tx:  # the parent renames the files when it succeeds
        rows, figs, summ = _crossings(Path(out), params, quick, lambda: None, keys)
        files = (list(tx.pending), list(tx.created))
    summ["seconds_worker"] = {
        ",".join(keys): time.perf_counter() - t0,
        ",".join(keys) + " (kernel compile or wait)": waited,
    }
    return rows, figs, summ, files


def _start_crossings(out: Path, params: Params, quick: bool, plans: str, full: bool):
    """Start the crossing stage in two more processes (spawned: JAX and numba are not
    fork-safe), one per CROSSING_GROUPS entry, to run beside the maps, sharing their
    plans through the folder ``plans``; (None, None) when $RRPS_WORKERS is 1 or the
    machine has one core. Returns (pool, futures)."""
    import os

    if os.environ.get("RRPS_WORKERS", "") == "1" or (os.cpu_count() or 1) < 2:
        return None, None
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=len(CROSSING_GROUPS), mp_context=mp.get_context("spawn"))
    with _env(**{k: "1" for k in BLAS_THREAD_VARS}):  # read as the workers load BLAS
        # each worker first compiles (or loads) the kernel's dtype the other does not
        return pool, (
            [
                pool.submit(
                    _crossings_job,
                    str(out),
                    params,
                    quick,
                    keys,
                    plans,
                    (complex, float) if i % 2 else (float, complex),
                )
                for i, keys in enumerate(CROSSING_GROUPS)
            ]
            + [
                pool.submit(_robustness_job, str(out), params, quick, laws, plans, full)
                for laws in _robustness_groups(full)
            ]
        )


#: the environment variables that set the BLAS libraries' thread counts
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _env(**values):
    """os.environ with ``values`` set, restored on exit (what spawned processes inherit)."""
    import os

    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _stage(name: str, params: Params, compute, **inputs):
    """A computed stage of the reproduction, from the results cache where it holds the
    stage for ``params`` and ``inputs`` (:func:`rrps.report.cache.stage`)."""
    from rrps.report import cache as report_cache

    return report_cache.stage(name, {"params": params.__dict__, **inputs}, compute)


def _merge_crossings(parts, params: Params, out: Path):
    """Rows, figures and summary of the crossing stage from its parts, in case order,
    with the rows that compare cases."""
    rows, figs = [], []
    summ: dict[str, Any] = {"families": [], "seconds_worker": {}}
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
        rows.append(
            dict(
                section="5.1",
                item="Config I: effort at beta = 60 deg against 54.7 deg (Fig. 12)",
                paper="more effort is required by the motors when beta = 60 deg",
                ours=f"max |tau| {b:.4g} N (60 deg) against {a:.4g} N (54.7 deg), "
                "same knots, times and rate",
                diff="agrees" if b > a else "differs",
                note="",
                **_finding(
                    b <= a, "effort", "Config I: less effort at beta = 60 deg than at 54.7 deg"
                ),
            )
        )
    rows.append(_tag([_native_I_row(params)], "5.1")[0])
    levels = {law: v["levels"] for law, v in summ["robustness"].items()}
    if any(len(lv) > 1 for lv in levels.values()):  # a line needs two levels to join
        pl = _plotting()
        pl.save_figure(pl.plot_success(levels), out / "robustness_success")
        figs.append(
            (
                "robustness_success.png",
                "Robustness: each controller's success rate "
                f"against the model error ({rp.ROBUSTNESS_KEY} crossing plan, closed "
                "loop), with 95 % Wilson intervals; a line at 1 crossed on every "
                "perturbed mechanism drawn.",
            )
        )
    return rows, figs, summ


class Reproduced(NamedTuple):
    """What :func:`reproduce` wrote: the report's page (``page``, its index.html),
    ``summary.json``'s content, and whether it came whole from the results cache
    (:mod:`rrps.report.cache`)."""

    page: Path
    summary: dict
    from_cache: bool = False


def reproduce(
    out: Path,
    params: Params | None = None,
    quick: bool = False,
    full: bool = False,
    cache: bool = True,
    formats: tuple[str, ...] | None = None,
) -> Reproduced:
    """Run the paper's Section 5 cases and write the report.

    Parameters
    ----------
    out : Path
        The report's folder.
    params : Params, optional
        Default: Table 1.
    quick : bool
        Coarser maps and fewer samples and draws (for tests).
    full : bool
        Also what a reader of the report rarely looks at (:data:`FULL_ADDS`): the
        robustness study of every controller at every level, the SVG and PDF copies of
        the figures, and the multi-start NLP (the planner the convex core replaced) beside
        every row of the planner table.
    cache : bool
        Reuse the report from the results cache where nothing that makes it changed, else
        each computed stage (crossing cases, robustness study, planner table) it holds,
        and keep them there (:mod:`rrps.report.cache`; False: compute every stage afresh,
        and keep).
    formats : tuple of str, optional
        The figures' formats (:data:`rrps.defaults.FIGURE_FORMATS`, PNG always). Default:
        $RRPS_FIGURE_FORMATS where set, else PNG (with ``full``: PNG, SVG and PDF).

    Returns
    -------
    Reproduced
        ``out``/index.html and the summary (its ``statements``: :func:`statement_summary`).

    Notes
    -----
    The folder receives per case: ``<key>_orientation.{png,csv}``,
    ``<key>_det_along_path.{png,csv}`` (and the figures' other ``formats``), the workspace
    (Configs I, II) or
    Cartesian (III) surface; the crossings' plans, MuJoCo checks and closed-loop runs;
    the robustness study; ``summary.json`` and ``index.html``. Stages:
    :func:`_paths_stage`, :func:`_jacobians_stage`, :func:`_dynamics_stage` in this
    process while the crossing stage (:func:`_crossings`, :func:`_robustness`) runs in
    two more.
    """
    import tempfile

    from rrps.atomic import transaction
    from rrps.report import cache as report_cache

    params = params or Params()
    out = Path(out)
    formats = report_formats(formats, full)
    make_dirs(out, "out")
    where = report_cache.cache_dir()
    entry = (
        None
        if where is None
        else where
        / report_cache.cache_key(
            {"params": params.__dict__, "quick": quick, "full": full, "formats": list(formats)}
        )
    )
    with (
        transaction() as tx,
        _env(RRPS_FIGURE_FORMATS=",".join(formats), RRPS_CACHE_REFRESH="0" if cache else "1"),
    ):
        if cache and entry is not None and report_cache.load(entry, out):
            summary = json.loads((entry / "summary.json").read_text())
            return Reproduced(out / "index.html", summary, True)
        with tempfile.TemporaryDirectory(prefix="rrps-plans-") as tmp:
            before = rp.share_plans(None)
            plans = before or tmp  # a caller's shared folder (share_plans), if any
            rp.share_plans(plans)
            try:
                done = _reproduce(out, params, quick, plans, full)
            finally:
                rp.share_plans(before)
        if entry is not None:  # the run's files, their targets relative or absolute
            root = os.path.realpath(out)
            rels = [(Path(t), os.path.relpath(os.path.realpath(g), root)) for t, g in tx.pending]
            report_cache.store(entry, [(t, r) for t, r in rels if not r.startswith("..")])
        return done


def report_formats(formats: tuple[str, ...] | None, full: bool) -> tuple[str, ...]:
    """The report's figure formats.

    Parameters
    ----------
    formats : tuple of str or None
        Asked for (``rrps reproduce --formats``), already checked.
    full : bool
        ``rrps reproduce --full``.

    Returns
    -------
    tuple of str
        ``formats`` where given, else $RRPS_FIGURE_FORMATS where set, else PNG (with
        ``full``: every one of :data:`rrps.defaults.FIGURE_FORMATS`).
    """
    from rrps.defaults import FIGURE_FORMATS, figure_formats

    if formats is not None:
        return tuple(formats)
    if os.environ.get("RRPS_FIGURE_FORMATS"):
        return figure_formats()
    return FIGURE_FORMATS if full else ("png",)


def _reproduce(
    out: Path, params: Params, quick: bool, plans: str, full: bool = False
) -> Reproduced:
    """:func:`reproduce` in ``out``, its processes sharing their plans through ``plans``."""
    from rich.progress import Progress

    from rrps.defaults import figure_formats

    t0 = time.perf_counter()
    cases = paper.paper_paths()
    rows: list[dict] = []
    summary: dict = {
        "params": params.__dict__,
        "cases": {},
        "full": full,
        "formats": list(figure_formats()),
    }
    figures: list[tuple[str, str]] = []
    pool, futs = _start_crossings(out, params, quick, plans, full)
    if futs is not None:  # the paths' singular points need both kernels (the Taylor
        # machinery evaluates at complex times): compiled here or by a worker, not twice
        summary["seconds_main_kernel"] = rp.compile_kernels_once(params, (float, complex))
    # BLAS on one thread here too while the two workers run, each on one: with three
    # processes on two cores, BLAS threads that wait by spinning cost CPU time (measured
    # on the full run: 184 s of CPU fell to 159 s)
    with (
        Progress(transient=False) as progress,
        one_blas_thread() if futs is not None else nullcontext(),
    ):
        task = progress.add_task(
            "reproducing Section 5", total=len(cases) + 2 + len(rp.CROSSING_CASES)
        )

        def advance(what: str | None = None, n: int = 1):
            progress.advance(task, n)
            if what:
                progress.update(task, description=what)

        _paths_stage(out, params, quick, cases, rows, figures, summary, advance)
        advance("paper's printed Jacobians", 0)
        _jacobians_stage(rows, summary)
        advance("inverse dynamics before the conditions")
        rp.compile_kernels_once(params)  # or load it, once a worker has compiled it
        _dynamics_stage(out, params, quick, rows, figures, summary)
        advance("the planner on further cases", 0)
        extra, nlp = _stage("planner", params, partial(_planner_stage, params, full), full=full)
        advance("crossings: conditions, plans, MuJoCo")
        summary["seconds_main_stages"] = time.perf_counter() - t0
        if futs is None:
            parts = [
                _crossings(out, params, quick, advance, keys) + (((), ()),)
                for keys in CROSSING_GROUPS
            ] + [
                _robustness(out, params, quick, laws, full) + (((), ()),)
                for laws in _robustness_groups(full)
            ]
        else:
            try:
                parts = [f.result() for f in futs]
            finally:
                pool.shutdown()
            advance(n=len(rp.CROSSING_CASES))
        c_rows, c_figs, c_sum = _merge_crossings(parts, params, out)
        rows += c_rows
        figures += c_figs
        summary["crossings"] = c_sum
        summary["planner"] = _planner_rows(c_sum["families"], extra, nlp)
    summary["seconds"] = time.perf_counter() - t0
    for r in rows:  # rows that compare with no statement of the paper: rrps' own results
        r.setdefault("verdict", "rrps")
    summary["statements"] = statement_summary(rows)
    summary["table"] = rows
    write_json(out / "summary.json", summary)
    return Reproduced(write_text(out / "index.html", _html(rows, figures, summary)), summary)


def _paths_stage(out, params, quick, cases, rows, figures, summary, advance) -> None:
    """Per case: the singular points on its path, its maps, rows and figures."""
    for case in cases:
        advance(f"case {case['key']}", 0)
        mech, path, pts = rp.path_points(params, case)
        key = case["key"]
        maps = path_maps(mech, path, None, 121 if quick else 201, quick)
        _write_path_maps(maps, mech, path, out, f"{key}_", key in INTERACTIVE)
        summary["cases"][key] = {
            "label": mech.config.label(),
            "chart": mech.config.chart,
            "path": {
                "vary": "theta",
                "lo_deg": math.degrees(case["lo"]),
                "hi_deg": math.degrees(case["hi"]),
                "fixed": list(case["fixed"]),
            },
            "points": [p.to_dict() for p in pts],
            "singular_xyz": maps.surface.meta["singular_xyz"],
        }
        if key in MECHANISM_VIEWS and _mechanism_view(mech, pts, out / f"{key}_mechanism"):
            figures.append(
                (
                    f"{key}_mechanism.png",
                    f"{mech.config.label()}: the mechanism "
                    "at its singular pose, with the twist it gains there.",
                )
            )
        if key in PROJECTIONS:
            summary["cases"][key]["projection"] = _projection(
                mech, maps.surface, *PROJECTIONS[key], out / f"{key}_projection"
            )
            figures.append(
                (
                    f"{key}_projection.png",
                    f"{mech.config.label()}: the "
                    f"singularity surface cut by the plane {PROJECTIONS[key][0]}, "
                    "with the path.",
                )
            )
        rows += _tag(_case_rows(case, pts), _section_of(case["key"]))
        for kind in (
            "orientation",
            "det_along_path",
            "workspace" if mech.config.chart_kind is ChartKind.ZXZ else "cartesian",
        ):
            figures.append(
                (
                    f"{case['key']}_{kind}.png",
                    f"{mech.config.label()}, {mech.config.chart} chart: {MAP_CAPTIONS[kind]}",
                )
            )
        if case["key"] in INTERACTIVE:
            figures.append(
                (
                    f"{case['key']}_{kind}.html",
                    f"{mech.config.label()}: the "
                    "singularity surface and the path in an interactive 3-D view "
                    "(plotly, opens offline).",
                )
            )
        advance()


#: what each map figure of a case shows, its caption after the configuration
MAP_CAPTIONS = {
    "orientation": "the orientation slice around the path, det A = 0 (black) and the "
    "chart-free det J = 0 (red); where only det A vanishes, the chart is "
    "singular and the mechanism is not.",
    "det_along_path": "det A and the chart-free measure along the path; their common zeros "
    "are the physical singular points a crossing must pass.",
    "workspace": "the singularity surface in the orientation workspace, with the path and "
    "its singular points.",
    "cartesian": "the singularity surface of platform centres, with the path and its "
    "singular point.",
}
#: the figures of the motion before any crossing condition, their captions
BEFORE_CAPTIONS = {
    "forces_before": "the forces along the paper's motion before the crossing conditions; "
    "they diverge at the singular instant.",
    "actuators_before": "the actuators' q, q-dot and q-ddot along the same motion; they stay "
    "continuous (only the forces depend on A^-1).",
}

#: the cases drawn at a physical singular pose (the counterpart of the paper's Fig. 4)
MECHANISM_VIEWS = ("I_54.7_paper", "II_30_30", "III")
#: the cases whose singularity surface is also seen on a plane: {key: (plane, normal)}
#: (Fig. 6a: the plane y - z = 0 of the paper's axes, which holds the path)
PROJECTIONS = {"I_54.7_paper": ("y - z = 0", (0.0, 1.0, -1.0))}


def _mechanism_view(mech: Mechanism, pts, base: Path) -> bool:
    """The mechanism at the path's first physical singular point (PNG, SVG); False when
    the path has none."""
    pl = _plotting()
    ph = [p for p in pts if p.kind == "physical"]
    if ph:
        an = analyse_pose(mech, ph[0].x)
        pl.save_figure(
            pl.plot_mechanism(
                mech, an, f"{mech.config.label()}: singular pose theta = {_deg(ph[0].value)}"
            ),
            base,
        )
    return bool(ph)


def _projection(mech: Mechanism, surface, plane: str, normal, base: Path) -> dict:
    """Fig. 6a: the surface's section by ``plane`` and the path on it (PNG, SVG, CSV of
    the section's segments); returns the path's distance from the plane."""
    pl = _plotting()
    pr = plane_projection(surface, normal)
    write_text(
        base.parent / f"{base.name}.csv",
        csv_text(("u0_m", "v0_m", "u1_m", "v1_m"), pr["section"].reshape(-1, 4)),
    )
    pl.save_figure(pl.plot_projection(pr, mech.config.label(), plane), base)
    return {
        "plane": plane,
        "path_off_plane_m": pr["path_off_plane_m"],
        "segments": len(pr["section"]),
    }


def _jacobians_stage(rows, summary) -> None:
    """Rows: the null vector of Eq. 24 and the printed Jacobians of Eqs. 23 and 34."""
    # Eq. 24: the null vector in the paper's chart, columns (theta, phi, psi)
    pI = summary["cases"]["I_54.7_paper"]["points"]
    p0 = [p for p in pI if abs(p["value"]) < 1e-9]
    if p0:
        n = np.array(p0[0]["null_vector"])[[1, 0, 2]]
        ref = np.array([0.0, -1.0, 1.0]) / math.sqrt(2)
        n = n if float(n @ ref) >= 0 else -n  # a null vector's sign is LAPACK's choice
        ang = math.degrees(math.atan2(float(np.linalg.norm(np.cross(n, ref))), abs(float(n @ ref))))
        twist = p0[0]["null_twist"]
        rows.append(
            dict(
                section="5.1",
                item="Eq. 24: null vector of A at theta = 0 (paper's chart)",
                paper="n = [0, -1, 1] (theta, phi, psi)",
                ours=f"n = {np.round(n, 6).tolist()}; physical null twist (omega b; v) = "
                f"{np.round(twist, 6).tolist()}",
                diff=f"same line (angle {ang:.2e} deg)",
                note="n is the chart's own degenerate direction (phi-dot = -psi-dot moves "
                "nothing at theta = 0); the mechanism's uncontrollable motion is the "
                "rotation about the vertical axis, which the chart cannot express there",
                verdict="agrees",
            )
        )
    printed = rp.printed_jacobians()
    for name, diffs, eq, sec in (
        ("Eq. 23", printed["23"], "23", "5.1"),
        ("Eq. 34", printed["34"], "34", "5.3"),
    ):
        if not diffs:
            rows.append(
                dict(
                    section=sec,
                    item=f"{name}: A along the paper's path",
                    paper="printed",
                    ours="every entry agrees",
                    diff="< 1e-9 relative",
                    note="",
                    verdict="agrees",
                )
            )
        for d in diffs:
            rows.append(
                dict(
                    section=sec,
                    item=f"{name}: entry ({d.row}, {d.col}) (paper's rows and columns)",
                    paper="printed expression",
                    ours="rrps (automatic differentiation, "
                    "checked against SymPy and finite differences)",
                    diff=f"max |difference| {d.max_abs_diff:.4f} at theta = {_deg(d.at_theta)}"
                    f" ({d.rel_to_entry_scale:.1%} of the largest entry)",
                    note=_EQ_NOTES.get((eq, d.row, d.col), ""),
                    **_finding(
                        True,
                        "printed entry",
                        f"{name}: entry ({d.row}, {d.col}) is "
                        f"misprinted, off by up to {d.max_abs_diff:.3g} "
                        f"({d.rel_to_entry_scale:.0%} of the largest entry)",
                    ),
                )
            )
        summary[f"eq{eq}_differences"] = [d.__dict__ for d in diffs]


def _dynamics_stage(out, params, quick, rows, figures, summary) -> None:
    """Rows and figures: the inverse dynamics before the crossing conditions."""
    dyn_rows = _dynamics_before(out, params, quick)
    summary["dynamics_before"] = dyn_rows
    for d in dyn_rows:
        far = d["tau_max_away_N"]
        grow = "; ".join(
            f"t = {k} s: max|tau| {v[0]:.3g} N at 1e-3 s before, {v[1]:.3g} N at 1e-5 s before"
            for k, v in d["tau_near_singularity_N"].items()
        )
        verdict = "; ".join(
            f"t = {ts:.4f} s ({kind}): {'unbounded' if u else 'bounded'}"
            for ts, kind, u in zip(d["singular_times_s"], d["singular_kinds"], d["unbounded"])
        )
        rows.append(
            dict(
                section=_section_of(d["key"]),
                item=f"{d['key']}: forces with no crossing condition ({d['figs']})",
                paper="unbounded at the singularity",
                ours=f"{verdict}. max |tau| {far:.3g} N away from the singular instants; {grow}",
                diff="agrees"
                if all(d["unbounded"])
                else "differs: "
                + ", ".join(
                    f"bounded at t = {ts:.4f} s"
                    for ts, u in zip(d["singular_times_s"], d["unbounded"])
                    if not u
                ),
                note=f"quintic rest-to-rest over {d['duration_s']:g} s; MuJoCo inverse check "
                f"away from the singular instants: per-leg MAE "
                f"{np.array2string(np.array(d['mujoco_mae_N']), precision=2)} N "
                f"({d['mujoco_samples']} samples)",
                **_finding(
                    not all(d["unbounded"]),
                    "bounded before",
                    f"{d['key']}: with no crossing condition the forces stay bounded at "
                    "t = "
                    + ", ".join(
                        f"{ts:.4g} s ({kind})"
                        for ts, kind, u in zip(
                            d["singular_times_s"], d["singular_kinds"], d["unbounded"]
                        )
                        if not u
                    )
                    + ", where the paper calls them unbounded",
                ),
            )
        )
        if d["key"] == "I_54.7_paper":
            rows.append(
                dict(
                    section="5.1",
                    item="Figs. 8a-10a: actuator q, q-dot, q-ddot before the conditions",
                    paper="discontinuous as the mechanism reaches the singularity",
                    ours="continuous: q(t) = |B_i(x(t)) - A_i| is a smooth function of a smooth "
                    f"motion; largest sample-to-sample step of q-ddot "
                    f"{d['qdd_max_step']:.3g} m/s^2 (of {d['qdd_range']:.3g} m/s^2)",
                    diff="differs",
                    note="only the forces depend on A^-1",
                    **_finding(
                        True,
                        "continuous",
                        "Figs. 8a-10a: q, q-dot and q-ddot are "
                        "continuous before the conditions, not discontinuous",
                    ),
                )
            )
        for kind in ("forces_before", "actuators_before"):
            figures.append((f"{d['key']}_{kind}.png", f"{d['label']}: {BEFORE_CAPTIONS[kind]}"))


def _planner_stage(params: Params, full: bool) -> tuple[list[dict], dict]:
    """The planner table's further cases (:data:`rrps.report.reproduction.PLANNER_CASES`), and
    with ``full`` the multi-start NLP of each crossing (case: its columns), in this
    process while the crossing stage runs in the others."""
    extra = [rp.planner_row(*c, compare=full) for c in rp.planner_cases(params)]
    nlp = {}
    for key, _, _ in rp.CROSSING_CASES if full else ():
        mech, kn = rp.case_question(params, key)
        nlp[key] = rp.multistart(mech, kn, (1,), {}, **rp.CASE_SETTINGS.get(key, {}))
    return extra, nlp


def _planner_rows(families: list[dict], extra: list[dict], nlp: dict) -> list[dict]:
    """The planner table: the five crossings' spline rows (from the families), with the
    multi-start NLP's columns where ``nlp`` has them, then the further cases."""
    rows = []
    for f in families:
        if f["family"] != "spline":
            continue
        row = {
            k: f.get(k)
            for k in (
                "case",
                "label",
                "peak_N",
                "certified_bound_N",
                "gap_rel",
                "static_lower_bound_N",
                "ripple",
                "planning_s",
            )
        }
        row.update(nlp.get(f["case"], {"multistart_peak_N": None, "multistart_s": None}))
        rows.append(row)
    return rows + extra


def _crossings(out: Path, params: Params, quick: bool, advance, keys) -> tuple[list, list, dict]:
    """Figures, rows and summary of Section 5's crossings (:func:`rrps.report.reproduction.
    crossing_case`) for the cases of rp.CROSSING_CASES named in ``keys``."""
    rows, figures = [], []
    summary: dict[str, Any] = {"families": []}
    for key, _, _ in (c for c in rp.CROSSING_CASES if c[0] in keys):
        c = _stage(
            "crossing_case",
            params,
            partial(rp.crossing_case, params, key, quick),
            key=key,
            quick=quick,
        )
        figs, d_plan = _crossing_files(c, out)
        figures += figs
        summary["families"] += c.families
        summary[key] = {
            "paper_values": c.given.to_dict(),
            "rrps": d_plan,
            "mujoco": c.mujoco.summary(c.spline),
            "polynomial": c.plans["polynomial"][0].to_dict(),
        }
        advance()
        mine = [_paper_values_row(key, c.mech, c.paper, c.given)]
        mine += [r for r in [_polynomial_row(key, c.paper, c.polynomial)] if r]
        mine.append(_crossing_row(key, c.how, c.paper, c.spline, d_plan))
        mine.append(_mujoco_row(key, c.pkey, c.paper, summary[key]["mujoco"]))
        if c.config_III is not None:
            mine += _config_III_rows(c)
        rows += _tag(mine, _section_of(key))
    return rows, figures, summary


def _crossing_files(c: rp.CrossingCase, out: Path) -> tuple[list[tuple[str, str]], dict]:
    """A crossing case's files: the paper's values' forces, rrps' spline and the single
    polynomial (:func:`write_plan`), and the MuJoCo check; (file, caption) per figure, and
    the spline's plan dict."""
    pl_, key, mech, P, given = _plotting(), c.key, c.mech, c.paper, c.given
    lab = mech.config.label()
    pl_.save_figure(
        pl_.plot_forces(
            given.samples.t,
            given.samples.tau,
            f"{lab}: the paper's boundary values ({P['bc_eq']})",
            clip=pl_.force_clip(given),
            marks=_plan_marks(given),
        ),
        out / f"{key}_forces_paper_values",
    )
    figures = [
        (
            f"{key}_forces_paper_values.png",
            f"{lab}: the forces with the paper's {P['bc_eq']} values at t_s; where they "
            "leave the plot, those values break a crossing condition.",
        )
    ]
    d_plan = write_plan(
        c.spline, (1,), out / f"{key}_after", title=f"{lab}: rrps' crossing (spline)"
    )
    for f in ("crossing", "actuators"):
        figures.append(
            (
                f"{key}_after/{f}.png",
                f"{lab}: rrps' planned crossing, "
                + {
                    "crossing": "the motion, det A and the forces against t; the "
                    "forces stay bounded through each det A = 0 line.",
                    "actuators": "the actuators' q, q-dot and q-ddot, smooth through t_s.",
                }[f],
            )
        )
    poly = c.plans["polynomial"][0]
    write_plan(
        poly,
        (1,),
        out / f"{key}_polynomial",
        actuators=False,
        title=f"{lab}: single polynomial ({poly.status.value})",
    )
    figures.append(
        (
            f"{key}_polynomial/crossing.png",
            f"{lab}: the paper's single polynomial "
            "at the same knots and times, "
            + (
                "bounded; compare its peak with the spline's."
                if poly.status.value == "bounded"
                else f"{poly.status.value}: the panel says why, inside the coordinate's "
                "range, instead of drawing a motion."
            ),
        )
    )
    _mujoco_figures(mech, c.spline, c.mujoco, out, key)
    pl_.write_animation(
        mech,
        rp.crossing_frames(c),
        out / f"{key}_crossing.mp4",
        f"{lab}: rrps' crossing",
        rp.ANIMATION_PLAY_FPS,
        rp.ANIMATION_PX,
    )
    figures.append(
        (
            f"{key}_crossing.mp4",
            f"{lab}: rrps' crossing animated "
            f"({rp.ANIMATION_PACE}), each leg in its colour, the forces as bars; "
            "the poster is the singular instant.",
        )
    )
    figures.append(
        (
            f"{key}_forces_after_mujoco.png",
            f"{lab}: rrps' forces (solid) and "
            "MuJoCo's inverse dynamics of the same motion (dashed), through the "
            "crossing.",
        )
    )
    figures.append(
        (
            f"{key}_closed_loop.png",
            f"{lab}: rrps' crossing in closed loop in "
            f"MuJoCo (law {c.mujoco.closed_summary['law']}): the leg lengths, "
            "planned and simulated, and the leg and platform-rotation errors against "
            "their limits; it crosses when every error stays below its limit.",
        )
    )
    return figures, d_plan
