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
from rrps.io import write_json, write_text
from rrps.model import Mechanism, Params
from rrps.singularity import (
    LinePath,
    cartesian_map,
    find_singularities,
    orientation_map,
    physical_measure,
    tetra_coordinates,
    workspace_map,
)

__all__ = ["reproduce", "write_maps"]


def _plotting():
    from rrps import plotting

    return plotting


def write_maps(mech: Mechanism, path: LinePath, out: Path, other: int | None = None,
               resolution: int = 241, prefix: str = "", quick: bool = False) -> list[Path]:
    """The figures of ``rrps map``: orientation slice (always), workspace surface (Configs
    I, II) or Cartesian surface (III), det A along the path; each as PNG, SVG and CSV."""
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
    rows = "s,detA,twist_measure\n" + "".join(
        f"{a:.12g},{b:.12g},{c:.12g}\n" for a, b, c in zip(s, d, meas))
    files.append(write_text(out / f"{prefix}det_along_path.csv", rows))
    n3 = 24 if quick else 48
    if mech.config.chart_kind == "zxz":
        wm = workspace_map(mech, n=n3)
        wm.meta["path_xyz"] = tetra_coordinates(mech, xs[::10]).tolist()
        files.append(write_text(out / f"{prefix}workspace.csv", wm.to_csv()))
        files += pl.save_figure(pl.plot_map(wm), out / f"{prefix}workspace")
    else:
        cm = cartesian_map(mech, n=40 if quick else 72)
        cm.meta["path_xyz"] = kin.pose(mech, xs[::10]).p.tolist()
        files.append(write_text(out / f"{prefix}cartesian.csv", cm.to_csv()))
        files += pl.save_figure(pl.plot_map(cm), out / f"{prefix}cartesian")
    return files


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


def reproduce(out: Path, params: Params | None = None, quick: bool = False) -> Path:
    """Run the paper's Section 5 cases and write ``out``/index.html; returns its path.

    The folder receives per case: ``<key>_orientation.{png,svg,csv}``,
    ``<key>_det_along_path.{png,svg,csv}``, and the workspace (Configs I, II) or Cartesian
    (III) surface; plus ``summary.json`` and ``index.html``.
    """
    from rich.progress import Progress

    params = params or Params()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cases = paper.paper_paths()
    rows: list[dict] = []
    summary: dict = {"params": params.__dict__, "cases": {}}
    figures: list[tuple[str, str]] = []
    with Progress(transient=False) as progress:
        task = progress.add_task("reproducing Section 5", total=len(cases) + 1)
        for case in cases:
            mech = Mechanism(params, case["config"])
            path = LinePath(1, case["lo"], case["hi"], case["fixed"])
            progress.update(task, description=f"case {case['key']}")
            pts = find_singularities(mech, path)
            write_maps(mech, path, out, prefix=f"{case['key']}_",
                       resolution=121 if quick else 241, quick=quick)
            summary["cases"][case["key"]] = {
                "label": mech.config.label(), "chart": mech.config.chart,
                "path": {"vary": "theta", "lo_deg": math.degrees(case["lo"]),
                         "hi_deg": math.degrees(case["hi"]), "fixed": list(case["fixed"])},
                "points": [p.to_dict() for p in pts],
            }
            rows += _case_rows(case, pts)
            for kind in ("orientation", "det_along_path",
                         "workspace" if mech.config.chart_kind == "zxz" else "cartesian"):
                figures.append((f"{case['key']}_{kind}.png",
                                f"{mech.config.label()}, chart {mech.config.chart}: {kind}"))
            progress.advance(task)
        progress.update(task, description="paper's printed Jacobians")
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
        progress.advance(task)
    summary["seconds"] = time.perf_counter() - t0
    summary["table"] = rows
    write_json(out / "summary.json", summary)
    index = write_text(out / "index.html", _html(rows, figures, summary))
    return index


_EQ_NOTES = {
    ("23", 2, 1): "the paper repeats its (1, 3) entry here; the correct entry is "
                  "3 (4 s_theta + 4 c_theta - 2 c_2theta). Equal at theta = 0, so the "
                  "singularity there is unaffected",
    ("34", 2, 1): "the paper has + 21 sqrt(3)/4 where the correct entry has - 21 sqrt(3)/4 "
                  "(a constant 21 sqrt(3)/2 = 18.19 apart)",
}


def _html(rows: list[dict], figures: list[tuple[str, str]], summary: dict) -> str:
    e = html.escape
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
<h2>Figures</h2>
{figs}
<p>Data behind every figure: the CSV files beside it; all numbers: summary.json.</p>
</body></html>
"""
