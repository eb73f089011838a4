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
from rrps.tables import csv_text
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
    files.append(write_text(out / f"{prefix}det_along_path.csv",
                            csv_text(("s", "detA", "twist_measure"), zip(s, d, meas))))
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


#: the paper's three test motions before any crossing condition (Sections 5.1-5.3):
#: key of the path in paper.paper_paths(), duration (s); quintic rest-to-rest time law
DYNAMICS_CASES = (("I_54.7_paper", 2.0, "Figs. 7, 8a, 9a, 10a"),
                  ("II_30_30", 1.0, "Section 5.2 (before the conditions)"),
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
        task = progress.add_task("reproducing Section 5", total=len(cases) + 2)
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
        progress.update(task, description="inverse dynamics before the conditions")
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


def verify_report(mech: Mechanism, t, x, xd, xdd, out: Path) -> dict:
    """MuJoCo inverse and forward checks of one motion, with the overlay figure and CSV."""
    from rrps import verify as ver
    from rrps.dynamics import inverse_dynamics
    from rrps.trajectory import hermite_motion

    pl = _plotting()
    res = inverse_dynamics(mech, x, xd, xdd, t=t)
    chk = ver.mujoco_inverse(mech, x, xd, xdd, tau_rrps=res.tau)
    t0 = float(t[0])
    motion = hermite_motion(np.asarray(t) - t0, x, xd, xdd)
    fw = ver.mujoco_forward(mech, motion, float(t[-1] - t0))
    out = Path(out)
    fig = pl.plot_forces(t, res.tau, f"{mech.config.label()}: rrps (solid) and MuJoCo (dashed); "
                         f"MAE {np.array2string(chk.mae, precision=2)} N", reference=chk.tau_mujoco)
    files = [str(f) for f in pl.save_figure(fig, out / "forces_rrps_mujoco")]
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
                    "drive": "open loop: motors set to rrps' tau at each step's midpoint"},
        "files": files,
    }


def write_plan(plan, varied, out: Path, title: str | None = None) -> dict:
    """Write a plan's files into ``out``: plan.csv (t, x, q, tau), crossing.png/svg (x,
    det A and tau against t), actuators.png/svg (q, q-dot, q-ddot), plan.json. Returns the
    plan's dict (:meth:`rrps.planning.Plan.to_dict`) with ``files``."""
    plotting = _plotting()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    d = plan.to_dict(varied)
    s = plan.samples
    names = [(c, plan.mech.config.coordinate_names[c]) for c in varied]
    title = title or f"{plan.mech.config.label()}: planned crossing ({plan.rule} rule)"
    files = [out / "plan.csv"]
    write_text(files[0], plan.to_csv())
    fin = np.abs(s.tau[np.isfinite(s.tau)])
    clip = None if plan.bounded or not len(fin) else 10 * float(np.percentile(fin, 90))
    files += plotting.save_figure(plotting.plot_crossing(
        s.t, s.x, names, s.delta, s.tau, d["boundary"] if isinstance(d["boundary"], list)
        else [d["boundary"]], title, clip=clip), out / "crossing")
    files += plotting.save_figure(plotting.plot_actuators(s.t, s.q, s.qd, s.qdd, title),
                                  out / "actuators")
    d["files"] = [str(f) for f in files] + [str(out / "plan.json")]
    write_json(out / "plan.json", d)
    return d
