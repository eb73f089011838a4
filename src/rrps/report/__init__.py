"""The reproduction report (``rrps reproduce``) and map files (``rrps map``).

Runs the paper's Section 5 cases (:func:`rrps.paper.paper_paths`) through the pipeline,
writes figures (PNG, SVG), the data behind them (CSV), ``summary.json`` and an HTML report
``index.html`` with every number the paper states beside the toolkit's value.
"""

from __future__ import annotations

import html
import json
import math
import os
import time
from contextlib import contextmanager, nullcontext
from functools import partial
from pathlib import Path
from typing import NamedTuple

import numpy as np

from rrps import paper
from rrps._doc import shared
from rrps.atomic import adopt, make_dirs, write_json, write_text
from rrps.config import one_blas_thread
from rrps.protocol import actuator_units
from rrps.report import reproduction as rp
from rrps.report import sections
from rrps.rrps3.model import ChartKind, Mechanism, Params
from rrps.singularity import LinePath, analyse_pose, path_maps, plane_projection
from rrps.tables import csv_text

__all__ = [
    "FINDINGS",
    "mujoco_check",
    "report_formats",
    "reproduce",
    "Reproduced",
    "statement_summary",
    "success_text",
    "summary_lines",
    "verify_report",
    "write_maps",
    "write_model_map",
    "write_plan",
    "write_study",
]


def _plotting():
    from rrps import plotting

    return plotting


def write_model_map(
    model,
    path: LinePath,
    out: Path,
    other: int | None = None,
    other_range=None,
    resolution: int = 241,
) -> list[Path]:
    """``rrps map`` for a described mechanism: det A = 0 in the workspace on a 2-D slice
    (:func:`rrps.singularity.model_map`), as PNG, SVG and CSV.

    Parameters
    ----------
    model : rrps.protocol.MechanismModel
    path : LinePath
    out : Path
    other : int, optional
        The second axis (default the next coordinate).
    other_range : (float, float), optional
        Its range (default: about its fixed value, as wide as the path for a length,
        +-pi/2 for an angle).
    resolution : int

    Returns
    -------
    list of Path
    """
    from rrps.singularity import model_map

    pl = _plotting()
    out = Path(out)
    other = (path.index + 1) % len(path.fixed) if other is None else other
    if other_range is None:
        c, units = path.fixed[other], model.coordinate_units
        half = 0.5 * (path.hi - path.lo) if units[other] == "m" else np.pi / 2
        other_range = (c - half, c + half)
    m = model_map(model, path, other, other_range, resolution)
    files: list[Path] = [write_text(out / "workspace_slice.csv", m.to_csv())]
    files += pl.save_figure(pl.plot_map(m), out / "workspace_slice")
    return files


@shared
def write_maps(
    mech: Mechanism,
    path: LinePath,
    out: Path,
    other: int | None = None,
    resolution: int = 241,
    prefix: str = "",
    quick: bool = False,
    interactive: bool = True,
) -> list[Path]:
    """The figures of ``rrps map``, each as PNG, SVG and CSV.

    @@mech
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
    interactive : bool
        Also the surface as an interactive 3-D view, ``<prefix><kind>.html`` (plotly, the
        library inlined: about 5 MB, opens offline).

    Returns
    -------
    list of Path
        The orientation slice (always), the workspace surface (Configs I, II) or the
        Cartesian surface (III), and det A along the path.
    """
    m = path_maps(mech, path, other, resolution, quick)
    return _write_path_maps(m, mech, path, Path(out), prefix, interactive)


def _write_path_maps(
    m, mech: Mechanism, path: LinePath, out: Path, prefix: str, interactive: bool
) -> list[Path]:
    """The files of :func:`write_maps` from its maps (:func:`rrps.singularity.path_maps`)."""
    pl = _plotting()
    files: list[Path] = [write_text(out / f"{prefix}orientation.csv", m.orientation.to_csv())]
    files += pl.save_figure(pl.plot_map(m.orientation), out / f"{prefix}orientation")
    name = mech.config.coordinate_names[path.index]
    files += pl.save_figure(
        pl.plot_det_along_path(
            m.s,
            m.det,
            m.measure,
            name,
            m.orientation.meta["points"],
            mech.config.label() + f", chart {mech.config.chart}",
        ),
        out / f"{prefix}det_along_path",
    )
    files.append(
        write_text(
            out / f"{prefix}det_along_path.csv",
            csv_text(("s", "detA", "twist_measure"), zip(m.s, m.det, m.measure)),
        )
    )
    kind = "workspace" if mech.config.chart_kind is ChartKind.ZXZ else "cartesian"
    files.append(write_text(out / f"{prefix}{kind}.csv", m.surface.to_csv()))
    files += pl.save_figure(pl.plot_map(m.surface), out / f"{prefix}{kind}")
    if interactive:
        files.append(pl.write_surface_html(m.surface, out / f"{prefix}{kind}.html"))
    return files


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


def _deg(v: float) -> str:
    return f"{math.degrees(v):.4f} deg"


def _points_text(points) -> str:
    if not points:
        return "none"
    return "; ".join(f"theta = {_deg(p.value)} ({p.kind}, order {p.order})" for p in points)


#: the kinds of difference from the paper, most important first: the run's summary lists
#: the first rows of the first five kinds found
FINDINGS = (
    "boundary values",
    "unmentioned",
    "chart only",
    "bounded before",
    "polynomial path",
    "printed entry",
    "gravity",
    "continuous",
    "effort",
    "simulator",
    "crossing",
)


def _finding(differs: bool, kind: str, headline: str) -> dict:
    """A row's verdict: 'differs' with its kind (FINDINGS) and a one-line headline, or
    'agrees'."""
    return (
        {"verdict": "differs", "finding": kind, "headline": headline}
        if differs
        else {"verdict": "agrees"}
    )


def statement_summary(rows: list[dict]) -> dict:
    """How many of the paper's statements agree and differ, and the most important
    differences.

    Parameters
    ----------
    rows : list of dict
        The report's rows; ``verdict`` 'agrees', 'differs' or 'rrps' (rrps' own result,
        no statement of the paper to compare).

    Returns
    -------
    dict
        agrees, differs, rrps_only (counts) and top: up to five headlines, one per kind
        of difference in FINDINGS order (with how many rows share the kind).
    """
    v = [r.get("verdict", "rrps") for r in rows]
    top = []
    for kind in FINDINGS:
        same = [r for r in rows if r.get("finding") == kind]
        if same and len(top) < 5:
            more = f" (and {len(same) - 1} more like it)" if len(same) > 1 else ""
            top.append(same[0]["headline"] + more)
    return {
        "agrees": v.count("agrees"),
        "differs": v.count("differs"),
        "rrps_only": v.count("rrps"),
        "top": top,
    }


#: the report's sections, in the paper's order, then rrps' own studies
SECTIONS = (
    ("5.1", "5.1 Configuration I (alpha = 0)"),
    ("5.2", "5.2 Configuration II (0 < alpha < 90 deg)"),
    ("5.3", "5.3 Configuration III (alpha = 90 deg)"),
    ("beyond", "Beyond the paper: closed loop with model errors"),
)
#: the case keys of paper.paper_paths(), longest first (figure files start with one)
_KEYS = ("I_54.7_native", "I_54.7_paper", "II_30_30", "II_45_45", "I_60", "III")


#: the cases whose singularity surface the report also shows as an interactive 3-D view
#: (one per configuration: each file inlines plotly.js, about 5 MB)
INTERACTIVE = ("I_54.7_paper", "II_30_30", "III")


def _section_of(name: str) -> str:
    """The section of a case key, or of a file named after one ('beyond' otherwise)."""
    key = next((k for k in _KEYS if name.startswith(k)), "")
    return {"I": "5.1", "II": "5.2", "III": "5.3"}.get(key.split("_")[0], "beyond")


def _tag(rows: list[dict], section: str) -> list[dict]:
    """Put rows without a section into ``section``."""
    for r in rows:
        r.setdefault("section", section)
    return rows


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _case_rows(case: dict, pts) -> list[dict]:
    rows = []
    claim_v = case["claim_value"]
    at = [p for p in pts if abs(p.value - claim_v) < 1e-6]
    others = [p for p in pts if abs(p.value - claim_v) >= 1e-6]
    if at:
        p = at[0]
        verdict = (
            "physical Type-2 singularity"
            if p.kind == "physical"
            else "chart singularity only: the mechanism is not singular there"
        )
        rows.append(
            dict(
                item=f"{case['key']}: singularity at theta = {_deg(claim_v)}",
                paper=case["claim"],
                ours=f"{verdict} (order {p.order}, "
                f"rank J {'< 6' if p.kind == 'physical' else '= 6'}, "
                f"chart degenerate: {p.chart_degenerate})",
                diff="agrees" if p.kind == "physical" else "differs",
                note=case["figs"],
                **_finding(
                    p.kind != "physical",
                    "chart only",
                    f"{case['key']}: the paper's singularity at theta = "
                    f"{_deg(claim_v)} is a chart singularity only (rank J = 6)",
                ),
            )
        )
    else:
        rows.append(
            dict(
                item=f"{case['key']}: singularity at theta = {_deg(claim_v)}",
                paper=case["claim"],
                ours="det A != 0 there",
                diff="differs",
                note=case["figs"],
                **_finding(
                    True, "chart only", f"{case['key']}: det A != 0 at the paper's singularity"
                ),
            )
        )
    if others:
        rows.append(
            dict(
                item=f"{case['key']}: other zeros of det A on the paper's path",
                paper="none mentioned",
                ours=_points_text(others),
                diff=_count(
                    sum(p.kind == "physical" for p in others),
                    "physical singularity",
                    "physical singularities",
                )
                + " the paper's path crosses unmentioned",
                note="the conditions of Eqs. 14, 18, 20 are imposed at one point only",
                **_finding(
                    any(p.kind == "physical" for p in others),
                    "unmentioned",
                    f"{case['key']}: the paper's path crosses "
                    f"{sum(p.kind == 'physical' for p in others)} physical "
                    "singularities it does not mention ("
                    + ", ".join(_deg(p.value) for p in others if p.kind == "physical")
                    + ")",
                ),
            )
        )
    return rows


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
    for law, levels in studies.items():
        d = write_study(levels, law, out / f"robustness_{law}", mech, success=False)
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


def _robustness_row(mech, law: str, d: dict, pl) -> dict:
    per = d["per_draw"]
    rates = ", ".join(
        f"{success_text(lv['successes'], d['draws'], lv['interval95'])} at "
        f"{lv['rel']:.0%} / {lv['geometry'] * 1e3:g} mm"
        for lv in d["levels"]
    )
    fin = [p for p in per if p["max_error"] is not None]
    med = (
        (
            f"; median RMS leg error {np.median([p['rms_error'] for p in fin]):.2g} m, "
            f"median peak |tau| {np.median([p['peak_tau'] for p in fin]):.4g} N "
            f"(planned {float(np.max(pl.tau_max)):.4g} N)"
        )
        if fin
        else ""
    )
    fails = sorted({p["failure"] for p in per if not p["success"]})
    return dict(
        item=f"Robustness, {mech.config.label()} crossing in closed loop: controller {law}",
        paper="- (the paper has no closed-loop or model-error study)",
        ours=f"success {rates} (seed {rp.ROBUSTNESS_SEED}){med}",
        diff=f"{d['success_rate']:.0%} of all draws",
        note=f"MuJoCo's {rp.ROBUSTNESS_INTEGRATOR} integrator at 0.1 ms; each run "
        "stops at its first failure (RMS and peak are up to then); "
        + (("failures: " + "; ".join(fails)) if fails else "no failures")
        + "; every controller at every level: rrps reproduce --full; a larger "
        "study: rrps simulate --draws 100 --integrator " + rp.ROBUSTNESS_INTEGRATOR,
    )


def success_text(k: int, n: int, interval) -> str:
    """A success rate with its count and its 95 % (Wilson) interval.

    Parameters
    ----------
    k, n : int
        Successes and draws.
    interval : (float, float)
        The rate's 95 % interval, fractions (:func:`rrps.sim.verify.wilson_interval`).

    Returns
    -------
    str
        For example '95% (19 of 20; 95% interval 76% to 99%)'.
    """
    lo, hi = interval
    return f"{k / n:.0%} ({k} of {n}; 95% interval {lo:.0%} to {hi:.0%})"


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
    """What :func:`reproduce` wrote: the report's page, ``summary.json``'s content, and
    whether it came whole from the results cache (:mod:`rrps.report.cache`)."""

    index: Path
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
        The figures' formats (:data:`rrps.config.FIGURE_FORMATS`, PNG always). Default:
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
        ``full``: every one of :data:`rrps.config.FIGURE_FORMATS`).
    """
    from rrps.config import FIGURE_FORMATS, figure_formats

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

    from rrps.config import figure_formats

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

    head = (
        "case",
        "family",
        "status",
        "peak |tau| (N)",
        "certified lower bound (N)",
        "gap",
        "static lower bound (N)",
        "ratio",
        "force ripple per leg",
        "peak q-ddot (m/s^2)",
        "duration (s)",
        "planning (s)",
        "MuJoCo MAE per leg (N)",
    )
    spline = {r["case"]: r for r in fam if r["family"] == "spline" and r["status"] == "bounded"}

    def status(r):
        if r["status"] == "bounded":
            return r["status"]
        out = (
            f"{r['status']} (smallest violation {num(r['violation'], '{:.3g}')} on "
            f"{r['violated'] or 'the fine check'})"
        )
        ok = spline.get(r["case"])
        if ok is not None and r["family"] != "spline":
            out += (
                f": the family is the reason, a bounded crossing of these knots at this "
                f"timing exists (the spline's, {num(ok['peak_N'])} N)"
            )
        return out

    trs = "\n".join(
        "<tr>"
        + "".join(
            f"<td>{e(str(v))}</td>"
            for v in (
                r["label"],
                r["family"],
                status(r),
                num(r["peak_N"]),
                num(r.get("certified_bound_N")),
                "-" if r.get("gap_rel") is None else f"{100 * r['gap_rel']:.2g} %",
                num(r["static_lower_bound_N"]),
                num(r["ratio"], "{:.3g}"),
                ", ".join(num(v, "{:.2f}") for v in r.get("ripple") or []) or "-",
                num(r["peak_qdd_m_s2"]),
                num(r["duration_s"], "{:.3g}"),
                num(r["planning_s"], "{:.2f}"),
                _fmt3(r["mujoco_mae_N"]) if r.get("mujoco_mae_N") else "-",
            )
        )
        + "</tr>"
        for r in fam
    )
    return (
        "<h2>Crossing plans per trajectory family, at the paper's duration (2 s)</h2>"
        "<p>Same knots per case; the spline (C^m, planned by the convex core) is rrps' "
        "default, the single polynomial is the paper's method. The certified lower bound: "
        "no monotone motion along the knots' path at this timing peaks below it (the "
        "gap is the plan's peak above it). No plan that starts and ends at rest can "
        "peak below the static force at its end poses. Ripple: each leg's total "
        "variation of tau over twice its range (1: one rise and fall).</p>"
        "<div class='tw'><table><tr>"
        + "".join(f"<th>{e(h)}</th>" for h in head)
        + f"</tr>\n{trs}\n</table></div>"
    )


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


def _planner_html(rows: list[dict]) -> str:
    """The planner table: per case the convex planner's peak, its certified lower bound,
    the gap, the static floor, the ripple and the time, beside the multi-start NLP."""
    if not rows:
        return ""
    e = html.escape

    def num(v, f="{:.4g}"):
        return "-" if v is None else f.format(v)

    head = (
        "case",
        "peak |tau| (N; N m for the five-bar)",
        "certified lower bound",
        "gap",
        "static floor",
        "force ripple per actuator",
        "planning (s)",
        "multi-start NLP peak",
        "multi-start NLP (s)",
    )
    trs = "\n".join(
        "<tr>"
        + "".join(
            f"<td>{e(str(v))}</td>"
            for v in (
                r["case"],
                num(r["peak_N"]),
                num(r["certified_bound_N"]),
                "-" if r["gap_rel"] is None else f"{100 * r['gap_rel']:.2g} %",
                num(r["static_lower_bound_N"]),
                ", ".join(num(v, "{:.2f}") for v in r["ripple"] or []) or "-",
                num(r["planning_s"], "{:.2f}"),
                num(r["multistart_peak_N"]),
                num(r["multistart_s"], "{:.2f}"),
            )
        )
        + "</tr>"
        for r in rows
    )
    compared = any(r["multistart_s"] is not None for r in rows)
    return (
        "<h2>The planner: certified optimum per case</h2><p>The convex planner (rrps' "
        "default for the spline family): its peak, the certified lower bound no "
        "monotone time law along the knots' path at that timing beats, their gap, the "
        "static floor (the largest static force at the end poses), each actuator's "
        "force ripple and the time to plan (the first call of a mechanism includes "
        "compiling its kernel). III_wide: theta may overshoot to 120 deg (the turning "
        "point found by a one-dimensional search); III_rate_1.42: the paper's rate at "
        "t_s fixed; five_bar: through its singular locus. "
        + (
            "Beside each, the multi-start NLP the convex core replaced."
            if compared
            else "<code>rrps reproduce --full</code> adds the multi-start NLP the convex core "
            "replaced beside each row."
        )
        + "</p><div class='tw'><table><tr>"
        + "".join(f"<th>{e(h)}</th>" for h in head)
        + f"</tr>\n{trs}\n</table></div>"
    )


def summary_lines(st: dict) -> list[str]:
    """The statement summary as lines for the terminal and the page.

    Parameters
    ----------
    st : dict
        :func:`statement_summary`.

    Returns
    -------
    list of str
        The counts, then one line per leading difference.
    """
    head = (
        f"{st['agrees'] + st['differs']} of the paper's statements checked: "
        f"{st['agrees']} agree, {st['differs']} differ ({st['rrps_only']} further rows are "
        "rrps' own results)"
    )
    return [head] + [f"  {i + 1}. {t}" for i, t in enumerate(st["top"])]


def _summary_html(st: dict) -> str:
    e = html.escape
    head, *top = summary_lines(st)
    items = "".join(f"<li>{e(t.split('. ', 1)[1])}</li>" for t in top)
    return f"<p>{e(head)}. The most important differences:</p><ol>{items}</ol>"


_CSS = """body{font-family:sans-serif;font-size:16px;max-width:1400px;margin:auto;padding:1em;
line-height:1.4}table{border-collapse:collapse;width:100%}td,th{border:1px solid #aaa;
padding:4px;vertical-align:top;font-size:90%;overflow-wrap:normal;word-break:normal;
hyphens:none}.tw{overflow-x:auto}.tw table{min-width:760px}th{background:#eee}
.v-differs{background:#fde8e8}.v-agrees{background:#e8f6e8}.figs{display:grid;gap:12px;
grid-template-columns:repeat(2,minmax(0,1fr))}figure{margin:0}
figure img,figure video{width:100%;height:auto;display:block}figcaption{font-size:90%}
.fn{font-size:85%}.cmp td:last-child,.cmp th:last-child{white-space:nowrap}
article.pf{border-top:1px solid #ccc;margin:1.2em 0;padding-top:.4em}h3{margin:.4em 0}
.ids td:first-child{white-space:nowrap;font-family:monospace}
@media (max-width:760px){.figs{grid-template-columns:1fr}}
@media print{.figs{grid-template-columns:1fr 1fr}figure,tr{break-inside:avoid}video{display:none}
body{max-width:none}}"""


def _footnotes(rows: list[dict]) -> dict:
    """{note: number} for every note that more than one row shares."""
    seen: dict = {}
    for r in rows:
        if r["note"]:
            seen[r["note"]] = seen.get(r["note"], 0) + 1
    return {n: i + 1 for i, n in enumerate(k for k, c in seen.items() if c > 1)}


def _panel_html(f: str, c: str) -> str:
    """One panel of a figure block: an image, a video or a link to an interactive view."""
    e = html.escape
    if f.endswith(".mp4"):  # the poster: write_animation's frame at the crossing
        poster = f[: -len(".mp4")] + "_poster.png"
        body = (
            f'<video controls muted preload="metadata" src="{e(f)}" '
            f'poster="{e(poster)}" aria-label="{e(c)}"><a href="{e(f)}">{e(c)}</a></video>'
        )
    elif f.endswith(".html"):
        return f'<figure><p class="iv"><a href="{e(f)}">Open {e(c)}</a></p></figure>'
    else:  # the full-size file one click away
        body = f'<a href="{e(f)}"><img src="{e(f)}" alt="{e(c)}" loading="lazy"></a>'
    return f"<figure>{body}<figcaption>{e(c)}</figcaption></figure>"


def _compare_html(fig, rows) -> str:
    """The statements a paper figure carries: the paper and rrps side by side."""
    e = html.escape
    mine = [r for r in rows if fig.rows and r["item"].startswith(fig.rows)]
    if not mine:
        return ""
    trs = "".join(
        f'<tr class="v-{e(r.get("verdict", "rrps"))}"><td>{e(r["item"])}</td>'
        f"<td>{e(str(r['paper']))}</td><td>{e(str(r['ours']))}</td>"
        f"<td>{e(r.get('verdict', 'rrps'))}</td></tr>"
        for r in mine
    )
    return (
        '<div class="tw"><table class="cmp"><tr><th>statement</th><th>paper</th>'
        f"<th>rrps</th><th>verdict</th></tr>{trs}</table></div>"
    )


def _paper_figure_html(fig, rows, files: set, summary: dict) -> str:
    """One paper figure: its number and caption, rrps' panels, the sentences, the
    statements it carries."""
    e = html.escape
    anchor = fig.number.replace(". ", "").replace(" ", "").lower()
    panels = "".join(_panel_html(f, c) for f, c in fig.panels if f in files)
    missing = [f for f, _ in fig.panels if f not in files]
    miss = f'<p class="fn">Not produced in this run: {e(", ".join(missing))}</p>' if missing else ""
    return (
        f'<article class="pf" id="{e(anchor)}"><h3>{e(fig.number)}: {e(fig.shows)}</h3>'
        f'<p>{e(sections.figure_text(fig, summary))}</p><div class="figs">{panels}</div>'
        f"{miss}{_compare_html(fig, rows)}</article>"
    )


def _section_html(sec: str, title: str, rows, figures, notes: dict, summary: dict) -> str:
    """One section: the paper's figures in order (:data:`rrps.report.sections.FIGURES`), its
    statements (repeated notes as footnotes), then rrps' further figures."""
    e = html.escape
    mine = [r for r in rows if r.get("section") == sec]
    cell = lambda r: f"see [{notes[r['note']]}]" if r["note"] in notes else e(r["note"])
    trs = "\n".join(
        f'<tr class="v-{e(r.get("verdict", "rrps"))}">'
        + "".join(f"<td>{e(str(r[k]))}</td>" for k in ("item", "paper", "ours", "diff"))
        + f"<td>{cell(r)}</td></tr>"
        for r in mine
    )
    used = sorted({notes[r["note"]] for r in mine if r["note"] in notes})
    fns = "".join(f'<p class="fn">[{i}] {e(n)}</p>' for n, i in notes.items() if i in used)
    files = {f for f, _ in figures}
    paper_figs = [f for f in sections.FIGURES if f.section == sec]
    shown = {f for pf in sections.FIGURES for f, _ in pf.panels}
    blocks = "".join(_paper_figure_html(f, rows, files, summary) for f in paper_figs)
    further = "\n".join(
        _panel_html(f, c)
        for f, c in figures
        if _section_of(f) == sec and f not in shown and f.endswith((".png", ".html", ".mp4"))
    )
    table = (
        '<h3>Every statement of this section</h3><div class="tw"><table><tr>'
        "<th>item</th><th>paper</th><th>rrps</th><th>difference</th><th>note</th></tr>"
        f"\n{trs}\n</table></div>{fns}"
        if mine
        else ""
    )
    extra = f'<h3>Further figures</h3><div class="figs">{further}</div>' if further else ""
    return f'<section id="s{e(sec)}"><h2>{e(title)}</h2>{blocks}{table}{extra}</section>'


def _case_ids_html() -> str:
    """The legend of the case ids the report uses: each paper path's configuration, its
    moving coordinate's range and the paper's figures of it."""
    e = html.escape
    rows = []
    for c in paper.paper_paths():
        chart = {"_paper": "; in the paper's ZXZ chart", "_native": "; in rrps' own chart"}
        how = next((v for k, v in chart.items() if c["key"].endswith(k)), "")
        rows.append(
            f"<tr><td>{e(c['key'])}</td><td>{e(c['config'].label())}: theta from "
            f"{math.degrees(c['lo']):g} to {math.degrees(c['hi']):g} deg, the other "
            f"coordinates fixed{e(how)} (the paper's {e(c['figs'])})</td></tr>"
        )
    return (
        '<details open><summary>Case ids</summary><div class="tw"><table class="ids">'
        + "".join(rows)
        + "</table></div></details>"
    )


#: what ``rrps reproduce --full`` adds to the default report
FULL_ADDS = (
    f"the robustness study of every controller ({', '.join(rp.ROBUSTNESS_LAWS)}) at "
    "every model-error level (the default: the first controller at the first "
    "level)",
    "SVG and PDF copies of every figure (the default: PNG; --formats chooses)",
    "the multi-start NLP, the planner the convex core replaced, beside every row "
    "of the planner table",
)


def _full_html(summary: dict) -> str:
    """The paragraph that says what the report holds beside ``rrps reproduce --full``."""
    items = "".join(f"<li>{html.escape(a)}</li>" for a in FULL_ADDS)
    fmts = ", ".join(summary.get("formats", ["png"])).upper()
    if summary.get("full"):
        return (
            f"<p>The full report (<code>rrps reproduce --full</code>; figures as {fmts}),"
            f" with</p><ul>{items}</ul>"
        )
    return (
        f"<p>The default report (figures as {fmts}); <code>rrps reproduce --full</code>"
        f" adds</p><ul>{items}</ul>"
    )


def _html(rows: list[dict], figures: list[tuple[str, str]], summary: dict) -> str:
    """The report page: the summary, then one section per configuration in the paper's
    order (statements, footnotes, figures), the trajectory families and rrps' own study."""
    e = html.escape
    fam = _families_html(summary.get("crossings", {}).get("families", [])) + _planner_html(
        summary.get("planner", [])
    )
    notes = _footnotes(rows)
    parts = [_section_html(sec, title, rows, figures, notes, summary) for sec, title in SECTIONS]
    body = "\n".join(parts[:3] + [fam] + parts[3:])  # the families after Section 5.3
    toc = " · ".join(f'<a href="#s{e(sec)}">{e(title)}</a>' for sec, title in SECTIONS)
    p = summary["params"]
    ptab = ", ".join(f"{k} = {v:g}" for k, v in p.items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>rrps reproduction: unified singularity crossing of the 3-(rR)PS</title>
<style>{_CSS}</style></head><body>
<h1>rrps reproduction of Machines 2023, 11(3), 361, Section 5</h1>
<p>Parameters (SI): {e(ptab)}. Computed in {summary["seconds"]:.1f} s.</p>
{_full_html(summary)}
<p>Kinds: <b>physical</b>, the chart-free Jacobian J of the platform twist loses rank (a
true Type-2 singularity); <b>chart</b>, only the Euler (ZXZ) or tilt chart degenerates and the
mechanism is regular. Rows: green, rrps agrees with the paper; red, it differs; white,
rrps' own result (the paper states none).</p>
{_case_ids_html()}
<h2>Summary</h2>
{_summary_html(summary["statements"])}
<nav>{toc}</nav>
{body}
<p>Data behind every figure: the CSV files beside it; all numbers: summary.json.</p>
</body></html>
"""


@shared
def verify_report(
    mech: Mechanism,
    t,
    x,
    xd,
    xdd,
    out: Path,
    tol_q: float | None = None,
    tol_R: float | None = None,
) -> dict:
    """MuJoCo inverse and forward checks of one motion (:func:`rrps.sim.verify.check_motion`),
    with figures and the CSV.

    @@mech
    t : array_like, shape (N,)
        s.
    x, xd, xdd : array_like, shape (N, 3)
    out : Path
        The folder.
    tol_q, tol_R : float, optional
        m and rad; default :data:`rrps.sim.verify.VERIFY_TOL_Q`, ``VERIFY_TOL_R``.

    Returns
    -------
    dict
        :meth:`rrps.sim.verify.MotionCheck.summary` with ``files``.
    """
    from rrps.sim import verify as ver

    pl = _plotting()
    c = ver.check_motion(
        mech,
        t,
        x,
        xd,
        xdd,
        ver.VERIFY_TOL_Q if tol_q is None else tol_q,
        ver.VERIFY_TOL_R if tol_R is None else tol_R,
    )
    t, res, chk, fw, rate = c.t, c.res, c.inverse, c.forward, c.growth_rate
    t0 = float(t[0])
    out = Path(out)
    lab = _name(mech)
    units = actuator_units(mech)
    fig = pl.plot_forces(
        t,
        res.tau,
        f"{lab}: rrps (solid) and MuJoCo (dashed); MAE "
        f"{np.array2string(chk.mae, precision=2)} {units[1]}",
        reference=chk.tau_mujoco,
        units=units,
    )
    files = [str(f) for f in pl.save_figure(fig, out / "forces_rrps_mujoco")]
    fig = pl.plot_tracking(
        fw.t + t0,
        fw.q_plan,
        fw.q_sim,
        fw.angle,
        f"{lab}\nopen-loop MuJoCo run against the plan: "
        f"{'pass' if c.passed else 'FAIL'} (growth rate "
        f"{'undefined' if rate is None else f'{rate:.3g} 1/s'})",
        c.tol_q,
        c.tol_R,
        units=units,
    )
    files += [str(f) for f in pl.save_figure(fig, out / "tracking")]
    table = np.column_stack([t, res.tau, chk.tau_mujoco])
    n = res.tau.shape[1]
    cols = (
        ("t",)
        + tuple(f"tau{i + 1}" for i in range(n))
        + tuple(f"tau{i + 1}_mujoco" for i in range(n))
    )
    files.append(str(write_text(out / "forces_rrps_mujoco.csv", csv_text(cols, table, 15))))
    return {**c.summary(mech), "files": files}


def _force_clip(plan) -> float | None:
    """y-limit for an unbounded plan's forces: 10 x the 90th percentile of the finite |tau|
    (None, no limit, when bounded)."""
    fin = np.abs(plan.samples.tau[np.isfinite(plan.samples.tau)])
    return None if plan.bounded or not len(fin) else 10 * float(np.percentile(fin, 90))


def write_plan(plan, varied, out: Path, title: str | None = None, actuators: bool = True) -> dict:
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
    actuators : bool
        Write actuators.png/svg (the report leaves it out where it does not show it).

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
    names = list(zip(varied, d["piecewise"]["coordinates"]))  # any mechanism's plan
    title = title or f"{d['mechanism']}: planned crossing ({plan.rule} rule)"
    files = [out / "plan.csv"]
    write_text(files[0], plan.to_csv())
    lengths = [
        n for n, u in zip(d["piecewise"]["coordinates"], d["piecewise"]["units"]) if u == "m"
    ]
    units = tuple(d["actuator_units"])
    failed = plan.status.value == "no_bounded_plan"
    if failed:  # drawn as a failure, not as a motion
        files += plotting.save_figure(
            plotting.plot_failed_plan(
                s.t,
                s.x,
                names,
                plan.bounds,
                [(k.t, np.asarray(k.x)) for k in plan.knots],
                [(o.t, o.kind) for o in plan.other],
                _failure_reason(d),
                title,
                lengths=lengths,
            ),
            out / "crossing",
        )
    else:
        files += _crossing_figure(plotting, plan, d, names, title, lengths, units, out)
    if actuators and not failed:
        files += plotting.save_figure(
            plotting.plot_actuators(s.t, s.q, s.qd, s.qdd, title, units=units), out / "actuators"
        )
    d["files"] = [str(f) for f in files] + [str(out / "plan.json")]
    write_json(out / "plan.json", d)
    return d


def _failure_reason(d: dict) -> str:
    """One clause: the failed plan's smallest violation and where, and its extra zeros."""
    sol = d.get("solver") or {}
    where = sol.get("violated") or "the fine check"
    v = sol.get("violation")
    extra = len(d.get("other_singular_crossings") or [])
    return (
        f"smallest violation {v:.3g} on {where}" if v is not None else f"violated on {where}"
    ) + (f"; {extra} more zeros of det A" if extra else "")


def _crossing_figure(plotting, plan, d, names, title, lengths, units, out) -> list:
    """The crossing figure of a plan that is a motion (bounded, or forced)."""
    s = plan.samples
    return plotting.save_figure(
        plotting.plot_crossing(
            s.t,
            s.x,
            names,
            s.delta,
            s.tau,
            d["boundary"] if isinstance(d["boundary"], list) else [d["boundary"]],
            title,
            clip=_force_clip(plan),
            others=[(o.t, o.kind) for o in plan.other],
            lengths=lengths,
            units=units,
        ),
        out / "crossing",
    )


# --------------------------------------------------------------------------- crossings
def _fmt3(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _residual_text(conds) -> str:
    return "; ".join(
        f"{c.name}: {c.residual:.3g} {c.units}" + ("" if c.met else " (NOT met)") for c in conds
    )


def _plan_marks(pl) -> list[tuple[float, str]]:
    """Every zero of det A on a plan's motion: its crossings and the others, (t, kind)."""
    return [(c.t, c.kind) for c in pl.crossings] + [(o.t, o.kind) for o in pl.other]


def _name(mech) -> str:
    """A mechanism's name for titles: the 3-(rR)PS's configuration label, or a described
    mechanism's name (:func:`rrps.rrps3.builtin.label`, without importing the numeric core)."""
    return mech.config.label() if hasattr(mech, "config") else mech.describe()["mechanism"]


def _mujoco_figures(mech, pl, mj: rp.MujocoCrossing, out: Path, key: str) -> None:
    """The figures and CSV of a crossing's MuJoCo check: rrps and MuJoCo's forces, and the
    closed-loop run."""
    from rrps.sim import verify as ver

    s, idx, chk, r, cl = pl.samples, mj.idx, mj.inverse, mj.closed, mj.closed_summary
    pl_ = _plotting()
    lab, units = _name(mech), actuator_units(mech)
    title = (
        f"{lab}: planned crossing, rrps (solid) and MuJoCo inverse "
        f"dynamics (dashed); MAE {np.array2string(chk.mae, precision=2)} {units[1]}"
    )
    pl_.save_figure(
        pl_.plot_forces(
            s.t[idx],
            s.tau[idx],
            title,
            reference=chk.tau_mujoco,
            marks=_plan_marks(pl),
            units=units,
        ),
        out / f"{key}_forces_after_mujoco",
    )
    n = s.tau.shape[1]
    write_text(
        out / f"{key}_forces_after_mujoco.csv",
        csv_text(
            ("t",)
            + tuple(f"tau{i + 1}" for i in range(n))
            + tuple(f"tau{i + 1}_mujoco" for i in range(n)),
            np.column_stack([s.t[idx], s.tau[idx], chk.tau_mujoco]),
            15,
        ),
    )
    pl_.save_figure(
        pl_.plot_tracking(
            r.t,
            r.q_ref,
            r.q_sim,
            r.R_err,
            f"{lab}: closed loop in MuJoCo, law {cl['law']}: {r.reason}",
            tol_q=ver.TRACK_TOL_Q,
            tol_R=ver.BRANCH_TOL_R,
            t_s=cl["t_s"],
        ),
        out / f"{key}_closed_loop",
    )


@shared
def mujoco_check(mech, pl, out: Path, key: str, quick: bool = False) -> dict:
    """MuJoCo's inverse check of a planned crossing and its closed-loop run
    (:func:`rrps.report.reproduction.mujoco_crossing`), with its figures and CSV.

    @@mech_only
    pl : rrps.planning.Plan
    out : Path
        The folder of ``<key>_forces_after_mujoco.{png,svg,csv}`` and
        ``<key>_closed_loop.{png,svg}``.
    key : str
        The files' prefix.
    quick : bool
        Fewer inverse samples.

    Returns
    -------
    dict
        :meth:`rrps.report.reproduction.MujocoCrossing.summary`.
    """
    mj = rp.mujoco_crossing(mech, pl, quick)
    _mujoco_figures(mech, pl, mj, Path(out), key)
    return mj.summary(pl)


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
        + (
            "; the path also crosses det A = 0 at t = "
            + ", ".join(f"{o.t:.4f}" for o in phys)
            + " s where no condition holds"
            if phys
            else ""
        ),
        diff="consistent"
        if given.bounded
        else "inconsistent: the stated values violate "
        "the crossing conditions (or leave other crossings)",
        note="paper's rule on the same values: " + _residual_text(gc.other_rule),
        **_finding(
            not given.bounded,
            "boundary values",
            f"{key}: the paper's boundary values ({P['bc_eq']}) give unbounded forces: "
            + (
                "they violate the crossing conditions at t_s"
                if not gc.bounded
                else "the path crosses other physical singularities with no condition"
            ),
        ),
    )


def _polynomial_row(key, P, pp: rp.PaperPolynomial | None) -> dict | None:
    """Row: the paper's printed polynomial against the one its boundary values give."""
    if pp is None:
        return None
    ours_poly, printed, chk = pp.ours, pp.printed, pp.check
    rel = np.abs(ours_poly[4:] - printed[4:]) / np.abs(printed[4:])
    note = (
        f"the printed polynomial, evaluated, gives theta = "
        f"{_fmt3(chk['theta_at_knots_deg'])} deg at the knots (stated "
        f"{_fmt3(chk['stated_knots_deg'])}): its 3-figure coefficients cannot hold "
        f"the conditions. Boundary values closest to the printed coefficients: "
        f"{_fmt3(chk['fitted_boundary'])} (fit within {chk['fit_max_rel']:.2%})"
    )
    if pp.rel_90 is not None:
        note = (
            f"the constant -1.57 is -90 deg, not the stated -60 deg: with theta from "
            f"-90 to 90 deg and the stated boundary values the coefficients agree "
            f"within {pp.rel_90:.2%}, so {P['poly_eq']} is for a +/-90 deg path. " + note
        )
    return dict(
        item=f"{key}: {P['poly_eq']} (11th-degree polynomial from {P['bc_eq']})",
        paper=", ".join(f"{v:.4g}" for v in printed[[0] + list(range(4, 12))]),
        ours=", ".join(f"{v:.4g}" for v in ours_poly[[0] + list(range(4, 12))]),
        diff=f"constant {ours_poly[0] - printed[0]:+.4g} rad; t^4..t^11 within {rel.max():.2%}",
        note=note,
        **_finding(
            pp.rel_90 is not None,
            "polynomial path",
            f"{key}: {P['poly_eq']} is the polynomial of a +/-90 deg path, not "
            f"the stated one (its constant is off by "
            f"{ours_poly[0] - printed[0]:+.3g} rad)",
        ),
    )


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
            for b, c in zip(bnd, mine.crossings)
        )
        + "; max |tau| = "
        + (_fmt3(mine.tau_max) + " N" if mine.bounded else "unbounded")
        + f" (static lower bound {mine.lower_bound:.4g} N) on {len(mine.samples.t)} samples "
        f"incl. t_s +/- 1e-6 s; status {mine.status.value}",
        diff=mine.status.value,
        note=" ".join(mine.notes),
        **_finding(
            not mine.bounded,
            "crossing",
            f"{key}: rrps finds no bounded crossing at the paper's timing",
        ),
    )


def _mujoco_row(key, pkey, P, mj) -> dict:
    mae, cl = np.array(mj["mae_N"]), mj["closed_loop"]
    at = "; ".join(
        f"at t_s = {t:.4g} s legs {q:.2g} m, platform {r:.2g} deg"
        for t, q, r in zip(cl["t_s"], cl["leg_error_at_ts_m"], cl["rotation_error_at_ts_deg"])
    )
    return dict(
        item=f"{key}: simulator check of the crossing",
        paper=f"ADAMS MAE per leg {_fmt3(P['adams_mae'])} N" if pkey == key else "-",
        ours=f"MuJoCo inverse dynamics, MAE per leg {_fmt3(mae)} N, max "
        f"{_fmt3(mj['max_N'])} N on {mj['samples']} samples (the singular instants "
        f"{_fmt3(mj['excluded_s'])} s excluded); closed loop in MuJoCo (law "
        f"{cl['law']}, {cl['control_dt_s'] * 1e3:g} ms, measured q, q-dot and pose): "
        f"{cl['reason']}; {at}; RMS leg error {cl['rms_error_m']:.2g} m, peak |tau| "
        f"{cl['peak_tau_N']:.4g} N"
        + (f" ({cl['peak_over_plan']:.2f} x the plan's)" if cl.get("peak_over_plan") else ""),
        diff=("MAE below 0.01 N" if np.all(mae < 0.01) else "MAE ABOVE 0.01 N")
        + "; "
        + (
            "crosses in closed loop"
            if cl["tracked"]
            else f"closed loop MISSES {rp.AT_TS_TOL_Q * 1e3:g} mm / {rp.AT_TS_TOL_DEG:g} deg at t_s"
        ),
        note="the paper's MAE is against ADAMS on its model (ADAMS stops before the "
        "singularity in Fig. 17a); ours against MuJoCo on the spec's bodies",
        **(
            _finding(
                not (np.all(mae < 0.01) and cl["tracked"]),
                "simulator",
                f"{key}: MuJoCo does not confirm the crossing (MAE or closed loop)",
            )
            if pkey == key
            else {"verdict": "rrps"}
        ),
    )


def _config_III_rows(c: rp.CrossingCase) -> list[dict]:
    """Config III at the paper's rate and times: the polynomial, the spline, and the
    polynomial at times 0, 0.634, 1 s with theta in [0.5, 120] deg."""
    P, r = c.paper, c.config_III
    poly, spl, fast = r.poly, r.spline, r.fast
    ac = poly.crossings[0]
    bc = P["boundary"]
    return [
        dict(
            item=f"III: the conditions with the paper's rate and times ({bc[0]:g} rad/s, t_s = "
            f"{P['times'][1]:g} s)",
            paper=f"rate {bc[0]:g} rad/s, accel {bc[1]:g} rad/s^2",
            ours=f"sigma_0 = 0 needs accel = {ac.jet[2][1]:.4g} rad/s^2 at rate {bc[0]:g} rad/s. "
            f"Single polynomial: {poly.status.value} "
            f"({sum(o.kind != 'chart' for o in poly.other)} other physical crossings). "
            + (
                "Spline with theta in [0.5, 120] deg (the default bounds, 30-90 deg, leave no "
                "bounded plan): "
                if r.widened
                else "Spline: "
            )
            + f"{spl.status.value}, peak {spl.peak:.4g} N (static lower bound "
            f"{spl.lower_bound:.4g} N), crossing det A = 0 only at t_s: "
            f"{not [o for o in spl.other if o.kind != 'chart']}",
            diff="differs",
            note=_gravity_note(c.gravity),
            **_finding(
                True,
                "gravity",
                f"III: at the paper's rate the conditions need accel "
                f"{ac.jet[2][1]:.4g} rad/s^2, not the paper's {bc[1]:g}: its values look as "
                "if gravity were left out",
            ),
        ),
        dict(
            item="III: single polynomial at times 0, 0.634, 1 s, theta in [0.5, 120] deg",
            paper="-",
            ours=f"{fast.status.value}: peak {fast.peak:.4g} N, theta from "
            f"{math.degrees(fast.samples.x[:, 1].min()):.2f} to "
            f"{math.degrees(fast.samples.x[:, 1].max()):.2f} deg, rate "
            f"{fast.crossings[0].jet[1][1]:.4g} rad/s at t_s",
            diff="-",
            note="a bounded single-polynomial crossing exists at this timing",
        ),
    ]


def _crossings(out: Path, params: Params, quick: bool, advance, keys) -> tuple[list, list, dict]:
    """Figures, rows and summary of Section 5's crossings (:func:`rrps.report.reproduction.
    crossing_case`) for the cases of rp.CROSSING_CASES named in ``keys``."""
    rows, figures, summary = [], [], {"families": []}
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
            "paper_values": c.given.to_dict((1,)),
            "rrps": d_plan,
            "mujoco": c.mujoco.summary(c.spline),
            "polynomial": c.plans["polynomial"][0].to_dict((1,)),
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
            clip=_force_clip(given),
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


def _gravity_note(g: rp.Gravity) -> str:
    """Why the accelerations at t_s are large: the gained motion n lifts the platform."""
    return (
        f"n^T W_a = 0 is linear in the acceleration: n^T G = {g.nG:.4g} N m (gravity along "
        f"the gained motion n, which lifts the platform), n^T M e_theta = {g.nM:.4g} kg m^2; "
        f"with g = 0 it would need accel = {g.accel_without_g:.3g} rad/s^2 at rate "
        f"{g.rate:g} rad/s, close in size to the paper's value: the paper's values look as "
        "if gravity were left out of the condition"
    )


def _native_I_row(params: Params) -> dict:
    """Config I in the native chart (theta about the base x axis through the home pose)."""
    res = rp.native_I_residuals(params)
    return dict(
        item="Config I, beta = 60 deg, native chart: theta about the base x axis "
        "through the home pose",
        paper="-",
        ours=f"det A has an order-4 zero; sigma_2 = 0 fails with residual "
        f"{_fmt3(res)} N s^2 at (rate, accel) = (1, 0), (2.46, 3.86), (5, -20): "
        "independent of every derivative, so no motion of theta alone crosses "
        "there with bounded forces (tau ~ r / (t - t_s)^2)",
        diff="-",
        note="the paper's path (about leg 2's revolute axis) crosses; this one cannot",
    )


@shared
def write_study(
    levels: list, controller: str, out: Path, mech: Mechanism, success: bool = True
) -> dict:
    """Write a closed-loop study (:func:`rrps.sim.verify.study`).

    Parameters
    ----------
    levels : list of dict
    controller : str
    out : Path
        The folder: study.json, bands.png (with two or more draws per level), success.png
        (with two or more levels), each figure also in the other formats asked.
    @mech_only
    success : bool
        Write success.png (the report draws every law's success on one figure).

    Returns
    -------
    dict
        controller, perturb, geometry_m, draws, success_rate (all draws), levels
        [{rel, geometry, success_rate, successes, interval95 (Wilson, fractions)}],
        per_draw [{success, reason, rms_error, error_at_ts, peak_tau, max_error, rel,
        geometry}] (m, N), files.
    """
    pl = _plotting()
    out = Path(out)
    per = [
        dict(r.to_dict(), rel=lv["rel"], geometry=lv["geometry"])
        for lv in levels
        for r in lv["runs"]
    ]
    files = []  # a band needs two draws, a success line two levels
    if len(levels[0]["runs"]) > 1:
        files += [
            str(f) for f in pl.save_figure(pl.plot_study_bands(levels, _name(mech)), out / "bands")
        ]
    if success and len(levels) > 1:
        files += [
            str(f) for f in pl.save_figure(pl.plot_success({controller: levels}), out / "success")
        ]
    d = {
        "controller": controller,
        "configuration": mech.config.name if hasattr(mech, "config") else _name(mech),
        "perturb": [lv["rel"] for lv in levels],
        "geometry_m": [lv["geometry"] for lv in levels],
        "draws": len(levels[0]["runs"]),
        "success_rate": float(np.mean([p["success"] for p in per])),
        "levels": [
            {k: lv[k] for k in ("rel", "geometry", "success_rate", "successes", "interval95")}
            for lv in levels
        ],
        "per_draw": per,
        "files": files + [str(out / "study.json")],
    }
    write_json(out / "study.json", d)
    return d
