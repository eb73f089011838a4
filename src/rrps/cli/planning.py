"""The commands of crossings: ``plan``, ``animate`` and ``simulate``."""

from __future__ import annotations

import math
from pathlib import Path

import click

from rrps.cli.app import (
    _cluster_options,
    _coord,
    _coord_index,
    _emit,
    _force_unit,
    _is_length,
    _label,
    _mech_options,
    _mechanism,
    _names,
    _number,
    _parse_fix,
    _plan_file_option,
    _q_unit,
    _require_fixed,
    _to_cli,
    main,
)
from rrps.errors import BadValue, CheckFailed
from rrps.rrps3.model import Mechanism

__all__ = []


# --------------------------------------------------------------------------- plan
def _list(
    text: str | None,
    field: str,
    n: int | None = None,
    allow_free: bool = False,
    limit: float | None = None,
    unit: str = "",
):
    """Comma-separated numbers (``free`` or empty -> None where allowed), each within
    +-``limit``."""
    if text is None:
        return None
    out: list[float | None] = []
    for item in text.split(","):
        item = item.strip()
        if allow_free and item.lower() in ("", "free"):
            out.append(None)
        else:
            out.append(_number(item, field, limit, unit))
    if n is not None and len(out) != n:
        raise BadValue(field, text, f"{n} comma-separated values")
    return out


def _parse_bounds(mech: Mechanism, text: str | None) -> dict | None:
    """--bounds theta=0.5:120,z=0.3:0.34 (CLI units) -> {index: (lo, hi)} in SI."""
    if not text:
        return None
    out = {}
    for item in text.split(","):
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        if not sep or not sep2:
            raise BadValue("bounds", item, "name=lo:hi, e.g. theta=0:120")
        i = _coord_index(mech, name, "bounds")
        if i in out:
            raise BadValue("bounds", text, "each coordinate at most once")
        out[i] = (_coord(mech, i, lo, f"bounds {name}"), _coord(mech, i, hi, f"bounds {name}"))
        if not out[i][0] < out[i][1]:
            raise BadValue("bounds", item, "lo < hi")
    return out


def _knot_times(times: str) -> list[float]:
    """--times: at least three (start, crossing, end); their range is the API's
    (:func:`rrps.planning.path_knots`)."""
    ts = _list(times, "times", unit="s")
    if len(ts) < 3:
        raise BadValue("times", times, "at least three knots (start, crossing, end)")
    return ts


def _plan_knots(mech, vary, fix, through, times, rate, accel, jerk):
    """(varied indices, knots) from the plan command's options (CLI units in, SI out)."""
    from rrps.planning import path_knots

    idx = [_coord_index(mech, v, "vary") for v in vary]
    ts = _knot_times(times)
    pos = [
        [_coord(mech, i, v, "through") for v in _list(t, "through", len(ts))]
        for i, t in zip(idx, through)
    ]
    fixed = _parse_fix(mech, fix)
    for i in idx:
        if i in fixed:
            raise BadValue(
                f"fix {_names(mech)[i]}",
                _to_cli(mech, i, fixed[i]),
                "not a coordinate that --vary moves",
            )
    _require_fixed(mech, set(idx) | set(fixed), " (or --vary it)")
    n_int = len(ts) - 2

    def per(opt, name):
        if not opt:
            return None
        if len(opt) != len(idx):
            raise BadValue(name, len(opt), f"one --{name} per --vary ({len(idx)})")
        return [_list(o, name, n_int, allow_free=True) for o in opt]

    # path_knots refuses values out of range (distinct coordinates, times, knot
    # derivatives) and rrps.planning.plan a knot outside the stroke
    knots = path_knots(
        [fixed.get(j, 0.0) for j in range(len(_names(mech)))],
        idx,
        pos,
        ts,
        per(rate, "rate"),
        per(accel, "accel"),
        per(jerk, "jerk"),
    )
    return idx, knots


def _plan_text(mech, p, d, idx) -> list[str]:
    """The plan as lines for the terminal (names and units on every value)."""
    from rrps.planning.result import certificate_lines, order_name

    names = _names(mech)
    unit = lambda c, j: (
        ("m" if _is_length(mech, c) else "rad") + ("/s" if j == 1 else f"/s^{j}" if j else "")
    )
    sv = d["solver"]
    lines = [
        f"{_label(mech)}: {p.family} (degree {p.motion.degree}), {p.rule} rule, "
        f"{p.duration:.4g} s: {p.status.value}",
        f"  solver {sv['name']}: {sv['starts']} starts from {sv['candidates']} "
        f"candidates, {sv['iterations']} iterations, first-order optimality "
        f"{sv['optimality']:.2g}, active: {', '.join(sv['active']) or 'none'}",
    ]
    for c in p.crossings:
        vals = ", ".join(
            f"{order_name(j)} {names[k]} {c.jet[j, k]:.6g} {unit(k, j)}"
            for j in range(1, len(c.jet))
            for k in idx
        )
        lines.append(
            f"  t_s = {c.t:g} s: {c.kind} singularity, det A zero of order {c.order}; {vals}"
        )
        for cnd in c.conditions:
            lines.append(
                f"    {cnd.name}: residual {cnd.residual:.3g} {cnd.units} "
                f"({'met' if cnd.met else 'NOT met'}"
                f"{', automatic' if cnd.automatic else ''})"
            )
        lines.append(
            "    tau(t_s) = "
            + (
                "unbounded"
                if c.tau_ts is None
                else ", ".join(f"{v:.6g}" for v in c.tau_ts) + f" {_force_unit(mech)}"
            )
        )
    lines.append(
        "  max |tau| = "
        + (
            "unbounded"
            if d["tau_max"] is None
            else ", ".join(f"{v:.6g}" for v in d["tau_max"]) + f" {_force_unit(mech)}"
        )
        + f"; static lower bound {d['static_lower_bound_N']:.4g} {_force_unit(mech)}; "
        f"peak q-ddot {d['peak_qdd_m_s2']:.4g} {_q_unit(mech)}/s^2"
    )
    lines += [f"  {line}" for line in certificate_lines(p)]
    lines += [f"  note: {n}" for n in p.notes]
    return lines


def _limits(mech, limits_file, tau_limit):
    """The planner's limits from --limits and --tau-limit (None: neither given)."""
    from dataclasses import replace

    from rrps.inputs import LIMIT_MAX, load_limits
    from rrps.planning import Limits

    lim = load_limits(limits_file) if limits_file else None
    if tau_limit is None:
        return lim
    if not (math.isfinite(tau_limit) and 0 < tau_limit <= LIMIT_MAX):
        raise BadValue("tau_limit", tau_limit, f"0 < N <= {LIMIT_MAX:g}")
    n = len(mech.coordinate_names)
    return replace(lim or Limits(), tau=(float(tau_limit),) * n)


@main.command(
    short_help="Plan a crossing of Type-2 singularities with bounded forces.",
    help="Plan a motion that crosses Type-2 singularities with bounded forces "
    "(paper Section 4.2, generalised): the crossing conditions at each "
    "interior knot on det A = 0 are equality constraints, the strokes, the "
    "clearance from other singularities, the coordinates' bounds and optional "
    "actuator limits are inequalities. For the C^m spline (default) a convex "
    "program (Clarabel) finds the time law of least peak |tau| (or least "
    "duration) along the knots' path, with a certified lower bound that no "
    "monotone motion beats; for the effort it gives the bound and one plan, "
    "and multi-start SLSQP another, the better kept; several moving "
    "coordinates follow the C^3 curve through the knots; the paper's single "
    "polynomial uses multi-start SLSQP. Positions in deg (m for z); rates in "
    "rad/s, rad/s^2, rad/s^3. Writes DIR/plan.csv, plan.json and figures; exits 3 "
    "when no bounded plan within the limits exists.",
)
@_mech_options
@click.option(
    "--vary",
    "vary",
    multiple=True,
    required=True,
    help="Coordinate that moves (repeat for a multi-DOF path).",
)
@click.option("--fix", default=None, help="Values of the other coordinates, e.g. phi=0,z=0.33802.")
@click.option(
    "--through",
    "through",
    multiple=True,
    required=True,
    help="Knot positions of the moving coordinate, comma-separated (one --through per --vary).",
)
@click.option("--times", "times", required=True, help="Knot times, s, comma-separated.")
@click.option(
    "--rate",
    "rate",
    multiple=True,
    help="Velocity at each interior knot, rad/s "
    "(comma-separated; 'free' = chosen by the planner; default all free).",
)
@click.option(
    "--accel", "accel", multiple=True, help="Acceleration at each interior knot, rad/s^2."
)
@click.option("--jerk", "jerk", multiple=True, help="Jerk at each interior knot, rad/s^3.")
@click.option(
    "--family",
    type=click.Choice(["spline", "polynomial"]),
    default="spline",
    show_default=True,
    help="C^m spline with free shape, or the paper's single polynomial.",
)
@click.option(
    "--objective",
    type=click.Choice(["peak", "effort", "time"]),
    default="peak",
    show_default=True,
    help="Minimise max |tau|, the integral of tau^2, or the "
    "duration (needs --limits or --tau-limit).",
)
@click.option(
    "--limits",
    "limits_file",
    type=click.Path(dir_okay=False),
    default=None,
    help="TOML file of per-leg limits: qd_max (m/s), qdd_max (m/s^2), tau_max (N).",
)
@click.option(
    "--tau-limit",
    type=float,
    default=None,
    help="Force limit on every actuator, N (N m for a motor); overrides tau_max of --limits.",
)
@click.option(
    "--bounds",
    default=None,
    help="Ranges of the moving coordinates (deg, m for z), "
    "e.g. theta=0.5:120; default the range the knots span.",
)
@click.option(
    "--free-ts", is_flag=True, help="Let each singular knot's time move between its neighbours."
)
@click.option(
    "--max-duration",
    type=float,
    default=None,
    help="Let the planner choose the duration, up to this many seconds.",
)
@click.option(
    "--rule",
    type=click.Choice(["general", "paper"]),
    default="general",
    show_default=True,
    help="Crossing conditions: the order-k rule or the paper's Eqs. 14, 18, 20.",
)
@click.option(
    "--peak-slack",
    type=click.FloatRange(0.0, 0.5),
    default=0.01,
    show_default=True,
    help="The convex plan's second stage keeps the peak within "
    "this fraction of the least peak while it smooths the forces (0: the least "
    "peak as it is; through two crossings within 1e-6).",
)
@click.option(
    "--force",
    is_flag=True,
    help="Plan values that violate a condition anyway and report the unbounded forces (exit 3).",
)
@click.option(
    "--verify",
    "verify_",
    is_flag=True,
    help="Check the planned crossing in MuJoCo: "
    "inverse dynamics (per-leg MAE, the singular instants excluded) and a "
    "closed-loop run (the crossing controller, 1 ms, measured state) through the "
    "crossing; exit 3 when the closed loop fails.",
)
@click.option(
    "--out", "out_dir", default="rrps-plan", show_default=True, type=click.Path(file_okay=False)
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def plan(
    config,
    alpha,
    beta,
    chart,
    params,
    mechanism,
    vary,
    fix,
    through,
    times,
    rate,
    accel,
    jerk,
    family,
    objective,
    limits_file,
    tau_limit,
    bounds,
    free_ts,
    max_duration,
    rule,
    peak_slack,
    force,
    verify_,
    out_dir,
    as_json,
):
    from rrps.atomic import check_output
    from rrps.planning import PlannerSettings, PlanStatus
    from rrps.planning import plan as make_plan
    from rrps.report import write_plan

    check_output(out_dir, folder=True)
    from rrps.planning import TIME_MAX_S

    if max_duration is not None and not 0 < max_duration <= TIME_MAX_S:
        raise BadValue("max_duration", max_duration, f"0 < s <= {TIME_MAX_S:g} s")
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    idx, knots = _plan_knots(mech, vary, fix, through, times, rate, accel, jerk)
    p = make_plan(
        mech,
        knots,
        idx,
        rule=rule,
        family=family,
        objective=objective,
        limits=_limits(mech, limits_file, tau_limit),
        bounds=_parse_bounds(mech, bounds),
        force=force,
        free_ts=free_ts,
        max_duration=max_duration,
        settings=PlannerSettings(peak_slack=peak_slack),
    )
    out = Path(out_dir)
    extra = None
    if verify_:
        from rrps.report import mujoco_check

        extra = {
            "mujoco": mujoco_check(mech, p, out, "plan"),
            "files": [
                out / f"plan_{f}"
                for f in ("forces_after_mujoco.png", "forces_after_mujoco.csv", "closed_loop.png")
            ],
        }
    d = write_plan(p, idx, out, extra=extra)
    lines = _plan_text(mech, p, d, idx)
    if verify_:
        mj, cl = d["mujoco"], d["mujoco"]["closed_loop"]
        unit = _force_unit(mech)
        lines.append(
            "  MuJoCo inverse: per-leg MAE "
            + ", ".join(f"{v:.3g}" for v in mj["mae_N"])
            + f" {unit} ({mj['samples']} samples, the singular instants excluded"
            + (
                f", {mj['undetermined']} beside them that MuJoCo's split leaves undetermined"
                if mj["undetermined"]
                else ""
            )
            + "); "
            f"closed loop ({cl['law']} law): {cl['reason']}, RMS actuator error "
            f"{cl['rms_error_m']:.3g} {_q_unit(mech)}, peak |tau| "
            f"{cl['peak_tau_N']:.4g} {unit}"
            + (f" ({cl['peak_over_plan']:.2f} x the plan's)" if cl.get("peak_over_plan") else "")
        )
    lines.append("  files: " + ", ".join(d["files"]))
    _emit(d, as_json, "\n".join(lines))
    if verify_ and p.status is PlanStatus.BOUNDED and not d["mujoco"]["closed_loop"]["success"]:
        raise CheckFailed(
            "the plan fails in closed loop in MuJoCo: " + d["mujoco"]["closed_loop"]["reason"]
        )
    if p.status is not PlanStatus.BOUNDED:
        violated = d["solver"]["violated"] or "the fine check"
        raise CheckFailed(
            f"plan is {p.status.value}: "
            + (
                "values the user fixed break the crossing conditions (forced)"
                if p.status is PlanStatus.FORCED
                else f"no bounded plan within the constraints (smallest violation "
                f"{d['solver']['violation']:.3g} on '{violated}')"
            )
        )


# --------------------------------------------------------------------------- simulate
def _levels(perturb: str, geometry: str):
    """(rel, geometry m) pairs from --perturb and --geometry (lists of one or many)."""
    rel = _list(perturb, "perturb", limit=0.5, unit="(relative)")
    geo = _list(geometry, "geometry", limit=0.01, unit="m")
    if any(v < 0 for v in rel + geo):
        raise BadValue("perturb", f"{perturb} / {geometry}", ">= 0")
    if len(geo) == 1:
        geo = geo * len(rel)
    if len(geo) != len(rel):
        raise BadValue("geometry", geometry, f"one value, or one per --perturb ({len(rel)})")
    return list(zip(rel, geo))


@main.command(
    short_help="Animate a planned crossing (MP4).",
    help="Animate a planned crossing: the mechanism moving through t_s, each leg "
    "in its colour of every figure (leg 1 blue, 2 orange, 3 green), the "
    "planned forces with a time cursor and the forces as bars. H.264 MP4 "
    "from imageio-ffmpeg's own encoder, 960 x 544 pixels, and beside it "
    "NAME_poster.png, the frame at the first crossing.",
)
@_plan_file_option
@click.option(
    "--out",
    "out_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="The video, ending in .mp4.",
)
@click.option(
    "--fps",
    type=click.FloatRange(1, 60),
    default=25.0,
    show_default=True,
    help="Frames per second of motion time (the video plays in real time).",
)
def animate(plan_file, out_file, fps):
    from rrps.atomic import check_output
    from rrps.inputs import load_plan
    from rrps.plotting import poster_path, write_animation
    from rrps.sim.control import frames

    target = check_output(out_file)
    if target.suffix.lower() != ".mp4":
        raise BadValue("out", out_file, "a file name ending in .mp4")
    mech, ref = load_plan(plan_file)
    fr = frames(ref, fps)
    write_animation(mech, fr, target, f"{_label(mech)}: planned crossing", fps)
    click.echo(
        f"{len(fr.t)} frames, {ref.duration:g} s at {fps:g} fps: {target} "
        f"(poster frame {poster_path(target)})"
    )


@main.command(
    short_help="Run a plan in closed loop in MuJoCo, with model errors.",
    help="Run a planned crossing (DIR/plan.json from 'rrps plan') in closed loop in "
    "MuJoCo: the controller (ff, pd, computed or crossing; see rrps.sim.control) "
    "sees measured q, q-dot and the platform pose, with optional noise, delay "
    "and force limits; the simulated mechanism can differ from the model "
    "(--perturb: relative error of masses, inertias and centres of mass; "
    "--geometry: error of a and b, m, or of the base and platform points of a "
    "mechanism from a file). One run exits 3 when it fails (forces above "
    "--force-ratio times the plan's included); a study (--draws > 1) exits 0 "
    "and reports the success rate.",
)
@_plan_file_option
@click.option(
    "--controller",
    type=click.Choice(["ff", "pd", "computed", "crossing"]),
    default="crossing",
    show_default=True,
)
@click.option(
    "--perturb",
    default="0",
    show_default=True,
    help="Relative model error, or a comma-separated list (a study per level).",
)
@click.option(
    "--geometry",
    default="0",
    show_default=True,
    help="Geometry error of a and b, m (one value, or one per --perturb level).",
)
@click.option("--draws", type=click.IntRange(1, 10000), default=1, show_default=True)
@click.option("--seed", type=click.IntRange(0, 2**31 - 1), default=1, show_default=True)
@click.option(
    "--omega",
    type=click.FloatRange(1.0, 1e4),
    default=60.0,
    show_default=True,
    help="Natural frequency of the error dynamics, rad/s.",
)
@click.option("--zeta", type=click.FloatRange(0.05, 10.0), default=1.0, show_default=True)
@click.option(
    "--damping",
    type=click.FloatRange(1e-4, 0.5),
    default=0.01,
    show_default=True,
    help="The crossing law's damping, a fraction of sigma_max (rrps.sim.control).",
)
@click.option(
    "--noise", default="0,0", show_default=True, help="Sensor noise std: q (m), q-dot (m/s)."
)
@click.option(
    "--delay",
    type=click.IntRange(0, 100),
    default=0,
    show_default=True,
    help="Control periods of delay.",
)
@click.option(
    "--tau-limit",
    type=click.FloatRange(0, 1e6, min_open=True),
    default=None,
    help="Actuator force limit, N.",
)
@_cluster_options(
    1,
    "Run the draws on a Dask LocalCluster of this many worker processes.",
    "Run the draws on the Dask scheduler at this address (tcp://host:port).",
)
@click.option(
    "--tol-q",
    type=click.FloatRange(0, 1.0, min_open=True),
    default=1e-3,
    show_default=True,
    help="Leg tracking tolerance, m.",
)
@click.option(
    "--force-ratio",
    type=click.FloatRange(1.0, 1e6),
    default=None,
    help="A run fails when its forces peak above this multiple of the plan's "
    "(default rrps.defaults.TOLERANCES.force_ratio, 10).",
)
@click.option(
    "--integrator",
    type=click.Choice(["rk4", "euler"]),
    default="rk4",
    show_default=True,
    help="MuJoCo's integrator (euler: about 4x faster a step, "
    "the same verdicts on the paper's plans; see rrps.sim.verify.INTEGRATORS).",
)
@click.option(
    "--out", "out_dir", default="rrps-simulate", show_default=True, type=click.Path(file_okay=False)
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def simulate(
    plan_file,
    controller,
    perturb,
    geometry,
    draws,
    seed,
    omega,
    zeta,
    damping,
    noise,
    delay,
    tau_limit,
    workers,
    scheduler,
    tol_q,
    force_ratio,
    integrator,
    out_dir,
    as_json,
):
    import dataclasses

    from rrps.atomic import check_output
    from rrps.defaults import TOLERANCES
    from rrps.inputs import load_plan
    from rrps.report import success_text, write_study
    from rrps.sim import control as ctl
    from rrps.sim.verify import study
    from rrps.sweeps.cluster import dask_client

    check_output(out_dir, folder=True)
    levels = _levels(perturb, geometry)
    nz = _list(noise, "noise", 2, limit=1.0, unit="m, m/s")
    if any(v < 0 for v in nz):
        raise BadValue("noise", noise, "two values >= 0 (m, m/s)")
    for name, v in (
        ("omega", omega),
        ("zeta", zeta),
        ("damping", damping),
        ("tau-limit", tau_limit),
        ("tol-q", tol_q),
    ):
        if v is not None and not math.isfinite(v):
            raise BadValue(name, v, "a finite number (see --help)")
    mech, ref = load_plan(plan_file)
    law = ctl.make(controller, ref, omega, zeta, damping)
    tol = None if force_ratio is None else dataclasses.replace(TOLERANCES, force_ratio=force_ratio)
    with dask_client(workers, scheduler) as client:
        res = _with_progress(
            len(levels) * draws,
            lambda adv: study(
                law,
                levels,
                draws,
                seed,
                adv,
                client=client,
                noise=tuple(nz),
                delay=delay,
                tau_limit=tau_limit,
                tol_q=tol_q,
                integrator=integrator,
                tol=tol,
            ),
        )
    d = write_study(res, Path(out_dir))
    rates = ", ".join(
        f"{success_text(lv['successes'], draws, lv['interval95'])} at "
        f"{lv['rel']:g} / {lv['geometry']:g} m"
        for lv in d["levels"]
    )
    one = d["per_draw"][0]
    text = (
        f"{_label(mech)}: controller {controller}, {draws} draw(s) per level; "
        f"success {rates}; first draw: {one['reason']}, RMS error {one['rms_error']:.3g} m"
        f", peak |tau| {one['peak_tau']:.4g} {_force_unit(mech)}\n"
        f"  files: {', '.join(d['files'])}"
    )
    _emit(d, as_json, text)
    if draws == 1 and len(levels) == 1 and not one["success"]:
        raise CheckFailed(f"the closed-loop run failed: {one['reason']}")


def _with_progress(total: int, work, what: str = "closed-loop runs"):
    """``work(advance)`` under a progress bar on stderr (shown on a terminal only);
    ``advance(n=1)``."""
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True)
    with Progress(console=console, disable=not console.is_terminal) as bar:
        task = bar.add_task(what, total=total)
        return work(lambda n=1: bar.advance(task, n))
