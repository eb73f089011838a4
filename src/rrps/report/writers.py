"""The output writers of the commands: ``rrps map`` (:func:`write_maps`,
:func:`write_model_map`), ``rrps verify`` (:func:`verify_report`), ``rrps plan``
(:func:`write_plan`, :func:`mujoco_check`) and ``rrps simulate`` (:func:`write_study`):
figures, CSV and JSON from typed results, written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rrps._doc import shared
from rrps.atomic import make_dirs, write_json, write_text
from rrps.protocol import actuator_units
from rrps.report import reproduction as rp
from rrps.rrps3.model import ChartKind, Mechanism
from rrps.singularity import LinePath, path_maps
from rrps.tables import csv_text

__all__ = [
    "mujoco_check",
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
        :meth:`rrps.sim.verify.MotionCheck.to_dict` with ``files``.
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
    out = Path(out)
    files = [str(f) for f in pl.save_figure(c.plot("forces"), out / "forces_rrps_mujoco")]
    files += [str(f) for f in pl.save_figure(c.plot("tracking"), out / "tracking")]
    files.append(str(write_text(out / "forces_rrps_mujoco.csv", c.to_csv())))
    return {**c.to_dict(), "files": files}


def write_plan(
    plan,
    varied,
    out: Path,
    title: str | None = None,
    actuators: bool = True,
    extra: dict | None = None,
) -> dict:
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
    extra : dict, optional
        More of plan.json (``rrps plan --verify``: ``mujoco``, from :func:`mujoco_check`),
        with ``files``: the files it wrote, listed after the plan's.

    Returns
    -------
    dict
        :meth:`rrps.planning.Plan.to_dict` with ``files`` and ``extra``: what plan.json
        holds, written once.
    """
    plotting = _plotting()
    out = Path(out)
    make_dirs(out, "out")
    d = plan.to_dict(varied)
    s = plan.samples
    title = title or f"{d['mechanism']}: planned crossing ({plan.rule} rule)"
    files = [out / "plan.csv"]
    write_text(files[0], plan.to_csv())
    units = tuple(d["actuator_units"])
    failed = plan.status.value == "no_bounded_plan"
    files += plotting.save_figure(plotting.plot_plan(plan, title), out / "crossing")
    if actuators and not failed:
        files += plotting.save_figure(
            plotting.plot_actuators(s.t, s.q, s.qd, s.qdd, title, units=units), out / "actuators"
        )
    extra = dict(extra or {})
    more = [str(f) for f in extra.pop("files", [])]
    d.update(extra)
    d["files"] = [str(f) for f in files] + [str(out / "plan.json")] + more
    write_json(out / "plan.json", d)
    return d


def _plan_marks(pl) -> list[tuple[float, str]]:
    """Every zero of det A on a plan's motion: its crossings and the others, (t, kind)."""
    return [(c.t, c.kind) for c in pl.crossings] + [(o.t, o.kind) for o in pl.other]


def _name(mech) -> str:
    """A mechanism's name for titles (its ``describe()``: the 3-(rR)PS's configuration
    label, a described mechanism's name)."""
    return mech.describe()["mechanism"]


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
    write_text(
        out / f"{key}_forces_after_mujoco.csv",
        ver.forces_csv(s.t[idx], s.tau[idx], chk.tau_mujoco),
    )
    pl_.save_figure(
        r.plot(f"{lab}: closed loop in MuJoCo, law {cl['law']}: {r.reason}"),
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


def write_study(study, out: Path, success: bool = True) -> dict:
    """Write a closed-loop study (:class:`rrps.sim.verify.Study`).

    Parameters
    ----------
    study : rrps.sim.verify.Study
    out : Path
        The folder: study.json and study.csv (a row per draw, :meth:`~rrps.sim.verify.
        Study.to_csv`); first_draw.png and first_draw.csv, the first level's first run
        (:meth:`rrps.sim.verify.ClosedLoopResult.plot`, ``to_csv``); bands.png (with two
        or more draws per level), success.png (with two or more levels); each figure also
        in the other formats asked.
    success : bool
        Write success.png (the report draws every law's success on one figure).

    Returns
    -------
    dict
        :meth:`rrps.sim.verify.Study.to_dict` (m, N) with ``files``.
    """
    pl = _plotting()
    out = Path(out)
    lv, first = study.levels[0], study.levels[0].runs[0]
    title = (
        f"{study.name}, controller {study.controller}: the first draw at {lv.rel:g} "
        f"relative and {lv.geometry * 1e3:g} mm geometry error: {first.reason}"
    )
    files = [str(f) for f in pl.save_figure(first.plot(title), out / "first_draw")]
    files.append(str(write_text(out / "first_draw.csv", first.to_csv())))
    # a band needs two draws, a success line two levels
    if study.draws > 1:
        files += [str(f) for f in pl.save_figure(study.plot("bands"), out / "bands")]
    if success and len(study.levels) > 1:
        files += [str(f) for f in pl.save_figure(study.plot("success"), out / "success")]
    files.append(str(write_text(out / "study.csv", study.to_csv())))
    d = {**study.to_dict(), "files": files + [str(out / "study.json")]}
    write_json(out / "study.json", d)
    return d
