"""The commands of poses and singularities: ``pose``, ``view``, ``singularities``, ``map``
and ``jacobian``."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import click
import numpy as np

from rrps.cli.app import (
    CLI_UNITS,
    SYMBOLIC_MAX_S,
    _coord,
    _coord_index,
    _emit,
    _fix_text,
    _header,
    _is_length,
    _label,
    _mech_options,
    _mechanism,
    _names,
    _parse_vary,
    _parse_x,
    _path,
    _path_options,
    _pose_option,
    _require_fixed,
    _rrps,
    _to_cli,
    main,
)
from rrps.errors import BadValue, InputError

__all__ = []


# --------------------------------------------------------------------------- pose
@main.command(
    short_help="Pose, leg lengths, Jacobians and singularity kind at one x.",
    help=f"Pose, leg lengths, Jacobians and singularity kind at one x. {CLI_UNITS}",
)
@_mech_options
@_pose_option
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def pose(config, alpha, beta, chart, params, mechanism, x_text, as_json):
    from rrps.singularity import analyse_pose

    model = _mechanism(config, alpha, beta, chart, params, mechanism)
    x = _parse_x(model, x_text)
    an = analyse_pose(model, x, what=f"x = {x_text!r} is unreachable")
    out = {
        **_header(model),
        "coordinates": list(_names(model)),
        "x": [_to_cli(model, i, v) for i, v in enumerate(x)],
        **an.to_dict(),
    }
    _emit(out, as_json, "\n".join(_pose_lines(model, an, out)))


def _pose_lines(model, an, out: dict) -> list[str]:
    """The text of ``rrps pose``: the mechanism, x, the output body's pose where the
    mechanism gives it, q, then :func:`_jacobian_lines`."""
    names = _names(model)
    units = ", ".join("m" if _is_length(model, i) else "deg" for i in range(len(names)))
    chart = f", chart {out['chart']}" if "chart" in out else ""
    lines = [f"{out['mechanism']}{chart}", f"x = {out['x']}  ({', '.join(names)}; {units})"]
    if "p" in out:
        lines.append(f"p = {np.array2string(np.asarray(out['p']), precision=6)} m")
    if "R" in out:
        lines.append("R =\n" + np.array2string(np.asarray(out["R"]), precision=6))
    q = zip(out["q_names"], an.q, out["q_units"])
    lines.append("q = " + ", ".join(f"{n} {v:.6g} {u}" for n, v, u in q))
    info = an.point
    return lines + _jacobian_lines(
        an.A, an.B, an.det_A, an.rank_A, an.kind, info.twist_measure, info.null_vector
    )


def _jacobian_lines(A, B, det: float, rank: int, kind: str, measure: float, null) -> list:
    """The lines of ``rrps pose`` from A on: A, B, det A, rank, kind, the chart-free
    measure and (off regular poses) the null vector."""
    return [
        "A = dg/dx =\n" + np.array2string(np.asarray(A), precision=6),
        "B = dg/dq =\n" + np.array2string(np.asarray(B), precision=6),
        f"det A = {det:.6e}, rank A = {rank}, kind = {kind}",
        f"sigma_min/sigma_max of the chart-free J = {measure:.3e} (0 at a physical singularity)",
    ] + (
        [f"null vector n = {np.round(null, 6).tolist()} (SI units of x)"]
        if kind != "regular"
        else []
    )


# --------------------------------------------------------------------------- view
@main.command(
    short_help="Draw the mechanism at one x (PNG and SVG).",
    help="Draw the mechanism at one x, in 3-D (a planar mechanism in its plane): base, "
    "legs, revolute axes t_i, platform and, at a physical singularity, the gained twist "
    f"as arrows (the counterpart of the paper's Fig. 4). {CLI_UNITS}",
)
@_mech_options
@_pose_option
@click.option(
    "--out",
    "out_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="The figure, ending in .png (an .svg is written beside it).",
)
def view(config, alpha, beta, chart, params, mechanism, x_text, out_file):
    from rrps.atomic import check_output
    from rrps.plotting import save_figure
    from rrps.singularity import analyse_pose

    target = check_output(out_file)
    if target.suffix.lower() != ".png":
        raise BadValue("out", out_file, "a file name ending in .png")
    model = _mechanism(config, alpha, beta, chart, params, mechanism)
    x = _parse_x(model, x_text)
    an = analyse_pose(model, x, what=f"x = {x_text!r} is unreachable")
    files = save_figure(an.plot(), target.with_suffix(""))
    click.echo(
        f"{_label(model)} at x = {x_text}: {an.kind}; files: " + ", ".join(str(f) for f in files)
    )


# --------------------------------------------------------------------------- singularities
def _point_json(mech, p, vary):
    return {
        "value": _to_cli(mech, vary, p.value),
        "order": p.order,
        "kind": p.kind,
        "null_vector": list(p.null_vector),
        "nullity": p.nullity,
        "chart_degenerate": p.chart_degenerate,
        "twist_measure": p.twist_measure,
        "null_twist": list(p.null_twist),
    }


@main.command(
    short_help="Every singular point along a one-DOF path.",
    help="Every singular point along a one-DOF path: value, order of the zero of "
    f"det A, null vector of A and kind (physical or chart). {CLI_UNITS}",
)
@_mech_options
@click.option("--vary", required=True, help="name=lo:hi, e.g. theta=-90:90 (deg; z in m).")
@click.option("--fix", default=None, help="The other coordinates, e.g. phi=0,psi=0.")
@click.option(
    "--samples",
    default=4001,
    show_default=True,
    type=click.IntRange(11, 10**6),
    help="Grid points for the sign scan before refinement.",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def singularities(config, alpha, beta, chart, params, mechanism, vary, fix, samples, as_json):
    from rrps.singularity import find_singularities

    model = _mechanism(config, alpha, beta, chart, params, mechanism)
    path = _path(model, vary, fix)
    i = path.index
    pts = find_singularities(model, path, samples=samples)
    name = _names(model)[i]
    unit = "m" if _is_length(model, i) else "deg"
    _reachable_points(model, pts, i, name, unit)
    out = {
        **_header(model),
        "vary": name,
        "unit": unit,
        "points": [_point_json(model, p, i) for p in pts],
    }
    chart = f", chart {out['chart']}" if "chart" in out else ""
    lines = [f"{_label(model)}{chart}: {len(pts)} singular point(s)"]
    for p in out["points"]:
        also = p["chart_degenerate"] and p["kind"] == "physical"
        lines.append(
            f"  {name} = {p['value']:.6f} {unit}: order {p['order']}, {p['kind']}"
            f", null vector {np.round(p['null_vector'], 6).tolist()}"
            + (" (chart also degenerate)" if also else "")
        )
    _emit(out, as_json, "\n".join(lines))


def _reachable_points(model, pts, i, name, unit) -> None:
    """Refuse singular points the actuators cannot reach (as 'rrps pose' refuses them)."""
    for p in pts:
        model.check_stroke(
            np.asarray(p.x, dtype=float),
            f"singular point {name} = {_to_cli(model, i, p.value):g} {unit} "
            "is unreachable (narrow --vary or change --fix)",
        )


# --------------------------------------------------------------------------- map
@main.command(
    short_help="Singularity maps (PNG, SVG, CSV).",
    name="map",
    help="Singularity maps as PNG, SVG and CSV: the orientation slice "
    "around a path (Figs. 6b, 11a-14a); Config I/II's surface in the "
    "tetrahedral workspace (Fig. 5); Config III's surface in "
    f"Cartesian space (Fig. 16a). {CLI_UNITS}",
)
@_path_options(
    dict(default=None, help="name=lo:hi; default theta over the paper's range."),
    "The other coordinates, e.g. phi=0,psi=0.",
)
@click.option("--against", default=None, help="Second axis of the slice (default psi; z in III).")
@click.option("--resolution", default=241, show_default=True, type=click.IntRange(21, 2001))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
def map_cmd(config, alpha, beta, chart, params, mechanism, vary, fix, against, resolution, out_dir):
    from rrps.atomic import check_output
    from rrps.report import write_maps, write_model_map
    from rrps.rrps3.builtin import as_model

    check_output(out_dir, folder=True)
    # the paper's maps of the 3-(rR)PS include its workspace surfaces, which take its
    # Mechanism; another --mechanism gets the slice of det A = 0 in its workspace
    if mechanism == "rrps":
        mech = _rrps(config, alpha, beta, chart, params, mechanism, "map")
        model = as_model(mech)
    else:
        mech, model = None, _mechanism(config, alpha, beta, chart, params, mechanism)
    vary, fix = _map_path(model, vary, fix)
    path = _path(model, vary, fix)
    other = None if against is None else _coord_index(model, against, "against")
    if mech is not None:
        files = write_maps(mech, path, Path(out_dir), other=other, resolution=resolution)
    else:
        files = write_model_map(model, path, Path(out_dir), other, resolution=resolution)
    for f in files:
        click.echo(str(f))


def _map_path(model, vary: str | None, fix: str | None) -> tuple[str, str | None]:
    """--vary and --fix of ``rrps map``: the user's, else the paper's path of the
    mechanism's configuration (:data:`rrps.paper.MAP_PATHS`); a mechanism the paper does
    not map needs --vary."""
    from rrps.paper import MAP_PATHS

    if vary is not None:
        return vary, fix
    name = model.describe().get("configuration", {}).get("name")
    if name not in MAP_PATHS:
        raise BadValue(
            "vary", None, f"name=lo:hi for {_label(model)}, e.g. {_names(model)[0]}=-0.05:0.05"
        )
    vary, paper_fix = MAP_PATHS[name]
    return vary, paper_fix if fix is None else fix


# --------------------------------------------------------------------------- jacobian
class _OutOfTime(Exception):
    pass


def _swallows(frame) -> bool:
    """True inside code whose exceptions Python ignores: a garbage-collector callback (such
    as JAX's), a finaliser (``__del__``) or the standard library's weak-reference
    callbacks (``weakref``, ``_weakrefset``), at any depth of the stack. Raising there
    would be lost, with an "Exception ignored" message, so the alarm waits for its next
    tick."""
    import gc

    callbacks = {getattr(cb, "__code__", None) for cb in gc.callbacks}
    while frame is not None:
        code = frame.f_code
        if (
            code.co_name == "__del__"
            or code in callbacks
            or os.path.basename(code.co_filename) in ("weakref.py", "_weakrefset.py")
        ):
            return True
        frame = frame.f_back
    return False


@contextmanager
def _time_bound(seconds: float, what: str):
    """Refuse (exit 2) work that runs longer than ``seconds`` (SIGALRM; the main thread on
    POSIX only, elsewhere unbounded). The alarm re-fires every 50 ms until its exception
    reaches this block: a tick inside code that would swallow it (:func:`_swallows`) waits,
    and one that is swallowed anyway (an ``except Exception`` in the work) is followed by
    the next. SymPy's closed forms are quick at angles whose sines are surds and can take
    minutes at others (e.g. alpha = 60, beta = 40 deg)."""
    import signal
    import threading

    if (
        not hasattr(signal, "setitimer")
        or threading.current_thread() is not threading.main_thread()
    ):
        yield
        return

    caught: list[bool] = []

    def _alarm(signum, frame):
        if not caught and not _swallows(frame):
            raise _OutOfTime

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds, 0.05)  # re-fires until the work stops
    try:
        yield
    except _OutOfTime:
        caught.append(True)  # first: later ticks must not hit the refusal itself
        signal.setitimer(signal.ITIMER_REAL, 0)
        raise InputError(
            f"symbolic = {what} is out of range: the closed form did not finish "
            f"within {seconds:g} s; angles such as 30, 45 or 60 deg (or "
            "Configuration I at beta = 54.7356 deg) finish in seconds; for "
            "other values use the numeric A of 'rrps pose'",
            "symbolic",
        ) from None
    finally:
        caught.append(True)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@main.command(
    short_help="A and B in closed form along a one-DOF path.",
    help="A = dg/dx and B = dg/dq in closed form along a one-DOF path (SymPy), as "
    "the paper prints them in Eqs. 23 and 34. Fixed values may be exact "
    "expressions, e.g. z=3*sqrt(13)/32 or phi=0; a decimal is taken exactly "
    f"as written. {CLI_UNITS}",
)
@_path_options(
    dict(required=True, help="The free coordinate, e.g. theta."),
    "The other coordinates, e.g. phi=0,z=3*sqrt(13)/32.",
)
@click.option(
    "--symbolic",
    is_flag=True,
    help="Closed form (required: the numeric A is printed by 'rrps pose').",
)
@click.option("--latex", is_flag=True, help="Print LaTeX.")
@click.option(
    "--scale",
    default="1",
    show_default=True,
    help="Multiply g by this (the paper: 128 in Eq. 23, 64 in Eq. 34), or 'paper'.",
)
@click.option(
    "--order",
    type=click.Choice(["rrps", "paper"]),
    default="rrps",
    show_default=True,
    help="Rows and columns: rrps' (legs 1-3, x in order) or the paper's (paper leg "
    "j = our leg j + 1; Config I's columns theta, phi, psi as in Eq. 23), so "
    "Eqs. 23 and 34 compare entry by entry.",
)
def jacobian(
    config, alpha, beta, chart, params, mechanism, vary, fix, symbolic, latex, scale, order
):
    import sympy as sp

    from rrps.rrps3.symbolic import describe_fixed, exact, jacobians_along_path

    mech = _rrps(config, alpha, beta, chart, params, mechanism, "jacobian")
    if not symbolic:
        raise InputError(
            "symbolic = off is out of range: add --symbolic (numeric A at a "
            "pose: rrps pose --x ...)"
        )
    if "=" in vary:
        raise BadValue(
            "vary",
            vary,
            f"a coordinate name, one of {', '.join(mech.config.coordinate_names)} (no range)",
        )
    i, _, _ = _parse_vary(mech, vary, need_range=False)
    raw = _fix_text(mech, fix)
    fixed: dict[int, object] = {}
    names = mech.config.coordinate_names
    for j, v in raw.items():
        e = exact(v, f"fix {names[j]}")
        if j == i:
            raise BadValue(f"fix {names[j]}", v, "not the coordinate that --vary frees")
        _coord(mech, j, repr(float(e)), f"fix {names[j]}")  # the range check
        fixed[j] = e if names[j] == "z" else e * sp.pi / 180
    _require_fixed(mech, set(fixed) | {i})
    for j in range(3):
        if j != i and j not in fixed:
            fixed[j] = sp.Integer(0)
    if scale == "paper":
        from rrps.paper import EQ23_SCALE, EQ34_SCALE

        sc = int(EQ23_SCALE if mech.config.name == "I" else EQ34_SCALE)
    else:
        sc = exact(scale, "scale")
        if sc == 0:
            raise BadValue("scale", scale, "a nonzero number (A would vanish)")
    with _time_bound(SYMBOLIC_MAX_S, f"{mech.config.label()} along {names[i]}"):
        J = jacobians_along_path(mech, i, fixed, scale=sc)
    cols = [0, 1, 2]
    if order == "paper":
        from rrps.paper import PAPER_LEG_ORDER

        cols = [1, 0, 2] if mech.config.name == "I" else cols  # Eq. 23: (theta, phi, psi)
        J = J.in_order(
            PAPER_LEG_ORDER,
            cols,
            "the paper's legs 1, 2, 3 (our legs "
            + ", ".join(str(k + 1) for k in PAPER_LEG_ORDER)
            + ")",
        )
    head = (
        f"% {mech.config.label()}, chart {mech.config.chart}; {describe_fixed(J.fixed)}"
        if latex
        else f"{mech.config.label()}, chart {mech.config.chart}; "
        f"{describe_fixed(J.fixed)}; columns "
        f"{', '.join(names[c] for c in cols)}"
    )
    click.echo(head)
    click.echo(J.to_text(latex=latex))
