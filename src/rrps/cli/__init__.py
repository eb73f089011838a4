"""The ``rrps`` command line.

Units at the CLI: angles in degrees, lengths in metres (Config III's z), rates in rad/s.
The Python API works in radians and metres. Every error in the user's input is one line on
stderr, ``rrps: error: ...``, with exit code 2 and no output file left behind.
"""

from __future__ import annotations

import math
import os
import sys
from contextlib import contextmanager
from pathlib import Path

import click
import numpy as np

from rrps.errors import BadValue, CheckFailed, InputError, one_line
from rrps.rrps3.model import ChartKind, Configuration, Mechanism, Params

__all__ = ["CLI_UNITS", "entry", "main", "run"]

CLI_UNITS = "Angles in degrees, lengths in metres (the Python API uses radians)."


# --------------------------------------------------------------------------- helpers
#: ranges of the values the CLI takes (CLI units; stated in docs/commands.md)
ANGLE_MAX_DEG = 720.0  # |phi|, |theta|, |psi|, deg
Z_MAX_M = 10.0  # |z|, m (Configuration III)
VERIFY_MAX_S = 60.0  # longest motion 'rrps verify' simulates, s
SYMBOLIC_MAX_S = 30  # longest 'rrps jacobian --symbolic' may run, s


#: --mechanism values: the 3-(rR)PS and rrps.described.mechanisms.BUILTIN
MECHANISMS = ("rrps", "five-bar", "3-rpr")


def _mechanism(config: str, alpha, beta, chart: str, params, mechanism: str = "rrps"):
    """The 3-(rR)PS (a Mechanism) or a built-in GenericModel (``--mechanism``)."""
    from rrps.inputs import load_params

    if mechanism != "rrps":
        from rrps.described.mechanisms import BUILTIN
        from rrps.inputs import MECHANISM_FILES, load_mechanism

        is_file = mechanism.lower().endswith(MECHANISM_FILES)
        if mechanism not in MECHANISMS and not is_file:
            raise BadValue(
                "mechanism",
                mechanism,
                ", ".join(MECHANISMS)
                + ", or a "
                + "/".join(MECHANISM_FILES)
                + " file of joints and links",
            )
        given = [
            n
            for n, v, d in (
                ("config", config, "I"),
                ("alpha", alpha, None),
                ("beta", beta, None),
                ("chart", chart, "native"),
                ("params", params, None),
            )
            if v != d
        ]
        if given:
            raise BadValue(
                given[0],
                locals()[given[0]],
                f"the 3-(rR)PS's option: leave it out with --mechanism {mechanism}",
            )
        return load_mechanism(mechanism) if is_file else BUILTIN[mechanism]()
    p, given = load_params(params, with_config=True) if params is not None else (Params(), {})
    alpha = _alphas(alpha) if alpha is not None else given.get("alpha")
    beta = beta if beta is not None else given.get("beta")
    be = None if beta is None else math.radians(beta)
    if alpha is not None and len(alpha) == 3 and len(set(alpha)) > 1:
        if config.strip().upper() not in ("I", "MIXED"):
            raise BadValue("config", config, "mixed (or left out) with one alpha per leg")
        return Mechanism(p, Configuration.per_leg([math.radians(a) for a in alpha], be, chart))
    if config.strip().upper() == "MIXED":
        raise BadValue("alpha", alpha, "three different angles, one per leg, with --config mixed")
    cfg = Configuration.named(
        config, alpha=None if alpha is None else math.radians(alpha[0]), beta=be, chart=chart
    )
    return Mechanism(p, cfg)


def _alphas(text) -> tuple[float, ...]:
    """--alpha: one angle, or one per leg ('0,90,90'), deg."""
    if isinstance(text, (int, float)):
        return (float(text),)
    parts = [v.strip() for v in str(text).split(",")]
    try:
        vals = tuple(float(v) for v in parts)
    except ValueError:
        vals = ()
    if len(vals) not in (1, 3) or not all(math.isfinite(v) for v in vals):
        raise BadValue(
            "alpha",
            vals[0] if len(vals) == 1 else text,
            "one angle or three comma-separated angles (one per leg), deg",
        )
    return vals


def _names(mech) -> tuple[str, ...]:
    """The output coordinates' names (a Mechanism's configuration, or any model's)."""
    from rrps.rrps3.builtin import as_model

    return tuple(as_model(mech).coordinate_names)


def _is_length(mech, idx: int) -> bool:
    """Whether coordinate ``idx`` is a length (m at the CLI), not an angle (deg)."""
    from rrps.rrps3.builtin import as_model

    return as_model(mech).coordinate_units[idx] == "m"


def _force_unit(mech) -> str:
    """tau's unit: N for legs, N m for revolute actuators (rrps.protocol.actuator_units)."""
    from rrps.protocol import actuator_units
    from rrps.rrps3.builtin import as_model

    return actuator_units(as_model(mech))[1]


def _q_unit(mech) -> str:
    """q's unit: m for legs, rad for revolute actuators (rrps.protocol.actuator_units)."""
    from rrps.protocol import actuator_units
    from rrps.rrps3.builtin import as_model

    return actuator_units(as_model(mech))[0]


def _label(mech) -> str:
    """The mechanism and configuration, for output (its ``describe()``)."""
    return mech.describe()["mechanism"]


def _unit_factor(mech, idx: int) -> float:
    """SI value = CLI value * factor."""
    return 1.0 if _is_length(mech, idx) else math.pi / 180.0


def _coord_index(mech, name: str, field: str) -> int:
    names = _names(mech)
    key = name.strip().lower()
    if key not in names:
        raise BadValue(field, name, f"one of {', '.join(names)} in {_label(mech)}")
    return names.index(key)


def _number(text: str, field: str, limit: float | None = None, unit: str = "") -> float:
    """A finite number from ``text``, with |value| <= ``limit`` when one is given."""
    try:
        v = float(text)
    except ValueError:
        raise BadValue(field, text, "a number") from None
    if not math.isfinite(v):
        raise BadValue(field, text, "a finite number")
    if limit is not None and abs(v) > limit:
        raise BadValue(field, text, f"-{limit:g} to {limit:g} {unit}".rstrip())
    return v


def _coord(mech, idx: int, text: str, field: str) -> float:
    """A coordinate value in CLI units (deg; m for lengths) -> SI, within its range."""
    if _is_length(mech, idx):
        return _number(text, field, Z_MAX_M, "m")
    return _number(text, field, ANGLE_MAX_DEG, "deg") * math.pi / 180.0


def _parse_x(mech, text: str) -> np.ndarray:
    parts = [t for t in text.split(",")]
    names = _names(mech)
    units = ", ".join(f"{n} ({'m' if _is_length(mech, i) else 'deg'})" for i, n in enumerate(names))
    if len(parts) != len(names) or any(not t.strip() for t in parts):
        count = {1: "one", 2: "two", 3: "three"}.get(len(names), str(len(names)))
        raise BadValue("x", text, f"{count} comma-separated numbers, {units}")
    return np.array([_coord(mech, i, t, "x") for i, t in enumerate(parts)])


def _parse_fix(mech: Mechanism, text: str | None, raw: bool = False) -> dict[int, object]:
    out: dict[int, object] = {}
    if not text:
        return out
    for item in text.split(","):
        if "=" not in item:
            raise BadValue("fix", item, "name=value, e.g. phi=0")
        k, v = item.split("=", 1)
        i = _coord_index(mech, k, "fix")
        if i in out:
            raise BadValue("fix", text, "each coordinate at most once")
        out[i] = v.strip() if raw else _coord(mech, i, v, f"fix {k.strip()}")
    return out


def _parse_vary(mech: Mechanism, text: str, need_range: bool = True):
    name, _, rng = text.partition("=")
    i = _coord_index(mech, name, "vary")
    if not need_range:
        return i, None, None
    if ":" not in rng:
        raise BadValue("vary", text, "name=lo:hi, e.g. theta=-90:90")
    lo, hi = rng.split(":", 1)
    lo_v, hi_v = _coord(mech, i, lo, "vary lo"), _coord(mech, i, hi, "vary hi")
    if not lo_v < hi_v:
        raise BadValue("vary", text, "lo < hi")
    return i, lo_v, hi_v


def _fixed_tuple(mech, fixed: dict[int, float], vary: int) -> tuple:
    names = _names(mech)
    if vary in fixed:
        raise BadValue(
            f"fix {names[vary]}",
            _to_cli(mech, vary, fixed[vary]),
            "not the coordinate that --vary moves",
        )
    vals = []
    for j in range(len(names)):
        if j in fixed:
            vals.append(float(fixed[j]))
        elif j == vary:
            vals.append(0.0)
        elif isinstance(mech, Mechanism) and names[j] == "z":
            raise InputError(
                "fix z is out of range: Configuration III needs z=<metres>, "
                "e.g. --fix phi=0,z=0.33802"
            )
        else:
            vals.append(0.0)
    return tuple(vals)


def _path(mech: Mechanism, vary: str, fix: str | None):
    """A LinePath from --vary name=lo:hi and --fix name=value,... (CLI units)."""
    from rrps.singularity import LinePath

    i, lo, hi = _parse_vary(mech, vary)
    return LinePath(i, lo, hi, _fixed_tuple(mech, _parse_fix(mech, fix), i))


def _to_cli(mech: Mechanism, idx: int, v: float) -> float:
    """SI -> CLI units, rounded to 12 significant digits (60.0, not 59.99999999999999)."""
    return float(f"{v / _unit_factor(mech, idx):.12g}")


def _emit(obj, as_json: bool, text: str) -> None:
    from rrps.atomic import json_text

    click.echo(json_text(obj) if as_json else text)


def _mech_options(f):
    opts = [
        click.option(
            "--config",
            "config",
            type=str,
            default="I",
            show_default=True,
            help="Configuration I (alpha = 0), II (0 < alpha < 90), III (alpha = 90) or "
            "mixed (--alpha per leg).",
        ),
        click.option(
            "--alpha",
            default=None,
            help="alpha, deg (Config II; default 30), or one per leg, e.g. "
            "0,90,90 (a mixed configuration).",
        ),
        click.option(
            "--beta",
            type=float,
            default=None,
            help="beta, deg (Config I default 54.7356, Config II default 30).",
        ),
        click.option(
            "--chart",
            type=click.Choice(["native", "paper"]),
            default="native",
            show_default=True,
            help="Output chart: the spec's (native) or the paper's own (Config I at "
            "beta = 54.7356 deg; Config III, where they coincide).",
        ),
        click.option(
            "--params",
            type=click.Path(dir_okay=False),
            default=None,
            help="TOML file of mechanism parameters (SI units); Table 1 by default.",
        ),
        click.option(
            "--mechanism",
            default="rrps",
            show_default=True,
            help="The 3-(rR)PS (rrps; the options above apply to it), the planar "
            "five-bar (x, y in m; motors theta_1, theta_2), the planar 3-RPR "
            "(x, y in m, phi in deg; legs q_1..q_3), or a .toml/.yaml file of "
            "joints and links (docs/tutorial.md, section 7; read as data).",
        ),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def _path_options(vary: dict, fix_help: str):
    """The mechanism's options, then --vary (click keywords ``vary``) and --fix."""

    def wrap(f):
        f = click.option("--fix", default=None, help=fix_help)(f)
        return _mech_options(click.option("--vary", **vary)(f))

    return wrap


@click.group(
    help="rrps: kinematics, singularities and dynamics of the 3-(rR)PS "
    f"metamorphic parallel mechanism. {CLI_UNITS}"
)
@click.version_option(package_name="rrps")
def main() -> None:
    from rrps.defaults import figure_formats

    figure_formats()  # a bad $RRPS_FIGURE_FORMATS is refused before any work


# --------------------------------------------------------------------------- pose
@main.command(
    short_help="Pose, leg lengths, Jacobians and singularity kind at one x.",
    help=f"Pose, leg lengths, Jacobians and singularity kind at one x. {CLI_UNITS}",
)
@_mech_options
@click.option(
    "--x",
    "x_text",
    required=True,
    help="phi,theta,psi in deg (Configs I, II) or phi,theta,z in deg,deg,m (III).",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def pose(config, alpha, beta, chart, params, mechanism, x_text, as_json):
    from rrps.singularity import analyse_pose

    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    x = _parse_x(mech, x_text)
    if not isinstance(mech, Mechanism):
        return _pose_model(mech, x, x_text, as_json)
    an = analyse_pose(mech, x, what=f"x = {x_text!r} is unreachable")
    P, q, A, B, rank, kind, info = an.pose, an.q, an.A, an.B, an.rank_A, an.kind, an.point
    out = {
        "configuration": mech.config.name,
        "alpha_deg": math.degrees(mech.config.alpha),
        "alphas_deg": [math.degrees(a) for a in mech.config.leg_alphas],
        "beta_deg": math.degrees(mech.config.beta),
        "chart": mech.config.chart,
        "coordinates": list(mech.config.coordinate_names),
        "x": [_to_cli(mech, i, v) for i, v in enumerate(x)],
        "p": P.p.tolist(),
        "R": P.R.tolist(),
        "q": q.tolist(),
        "A": A.tolist(),
        "B": B.tolist(),
        "det_A": an.det_A,
        "rank_A": rank,
        "kind": kind,
        "twist_measure": info.twist_measure,
        "leg_plane_residual": an.leg_plane_residual,
    }
    if kind != "regular":
        out["null_vector"] = list(info.null_vector)
    text = "\n".join(
        [
            f"{mech.config.label()}, chart {mech.config.chart}",
            f"x = {out['x']}  ({', '.join(mech.config.coordinate_names)}; deg, m)",
            f"p = {np.array2string(P.p, precision=6)} m",
            "R =\n" + np.array2string(P.R, precision=6),
            f"q = {np.array2string(q, precision=6)} m",
        ]
        + _jacobian_lines(A, B, out["det_A"], rank, kind, info.twist_measure, info.null_vector)
    )
    _emit(out, as_json, text)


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


def _model_kind(model, x) -> tuple:
    """(A, det A, rank A, kind) of a described mechanism at one x: 'regular', or
    'physical' / 'chart' by the chart-free test."""
    from rrps.protocol import is_physical

    A = model.jacobian_A(x[None])[0]
    rank = int(np.linalg.matrix_rank(A, tol=1e-7 * np.max(np.abs(A))))
    kind = (
        "regular"
        if rank == len(x)
        else ("physical" if bool(is_physical(model, x[None])[0]) else "chart")
    )
    return A, float(model.det_A(x[None])[0]), rank, kind


def _pose_model(model, x, x_text, as_json) -> None:
    """``rrps pose`` for a described mechanism: q, A, B, det A and the kind."""
    from rrps.crossing import null_vector
    from rrps.protocol import physical_measure

    q = model.check_stroke(x[None], f"x = {x_text!r} is unreachable")[0]
    A, det, rank, kind = _model_kind(model, x)
    B = -np.diag(model.force_factor(x[None], q[None])[0])
    names, qn = _names(model), model.desc.q_names
    out = {
        "mechanism": _label(model),
        "coordinates": list(names),
        "x": [_to_cli(model, i, v) for i, v in enumerate(x)],
        "q": q.tolist(),
        "q_names": list(qn),
        "q_units": list(model.desc.q_units),
        "A": A.tolist(),
        "B": B.tolist(),
        "det_A": det,
        "rank_A": rank,
        "kind": kind,
        "twist_measure": float(physical_measure(model, x[None])[0]),
    }
    if kind != "regular":
        out["null_vector"] = null_vector(model, x).tolist()
    units = ", ".join("m" if _is_length(model, i) else "deg" for i in range(len(x)))
    text = "\n".join(
        [
            f"{_label(model)}",
            f"x = {out['x']}  ({', '.join(names)}; {units})",
            "q = " + ", ".join(f"{n} {v:.6g} {u}" for n, v, u in zip(qn, q, model.desc.q_units)),
        ]
        + _jacobian_lines(A, B, det, rank, kind, out["twist_measure"], out.get("null_vector"))
    )
    _emit(out, as_json, text)


def _only_rrps(mech, command: str) -> None:
    """Refuse a command that is the 3-(rR)PS's alone for another mechanism."""
    if not isinstance(mech, Mechanism):
        raise BadValue(
            "mechanism", _label(mech), f"rrps: '{command}' draws or derives the 3-(rR)PS only"
        )


# --------------------------------------------------------------------------- view
@main.command(
    short_help="Draw the mechanism at one x in 3-D (PNG and SVG).",
    help="Draw the mechanism at one x in 3-D: base, legs, revolute axes t_i, "
    "platform and, at a physical singularity, the gained twist as arrows (the "
    f"counterpart of the paper's Fig. 4). {CLI_UNITS}",
)
@_mech_options
@click.option(
    "--x",
    "x_text",
    required=True,
    help="phi,theta,psi in deg (Configs I, II) or phi,theta,z in deg,deg,m (III).",
)
@click.option(
    "--out",
    "out_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="The figure, ending in .png (an .svg is written beside it).",
)
def view(config, alpha, beta, chart, params, mechanism, x_text, out_file):
    from rrps.atomic import check_output
    from rrps.plotting import plot_mechanism, save_figure
    from rrps.singularity import analyse_pose

    target = check_output(out_file)
    if target.suffix.lower() != ".png":
        raise BadValue("out", out_file, "a file name ending in .png")
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    x = _parse_x(mech, x_text)
    if not isinstance(mech, Mechanism):
        return _view_model(mech, x, x_text, target)
    an = analyse_pose(mech, x, what=f"x = {x_text!r} is unreachable")
    files = save_figure(plot_mechanism(mech, an), target.with_suffix(""))
    click.echo(
        f"{mech.config.label()} at x = {x_text}: {an.kind}; files: "
        + ", ".join(str(f) for f in files)
    )


def _view_model(model, x, x_text: str, target: Path) -> None:
    """``rrps view`` for a described mechanism: its skeleton at x, with the pose's kind."""
    from rrps.plotting import plot_skeleton, save_figure

    model.check_stroke(x[None], f"x = {x_text!r} is unreachable")
    _, det, _, kind = _model_kind(model, x)
    files = save_figure(
        plot_skeleton(model, x, f"{_label(model)}: {kind} pose, det A = {det:.3g}"),
        target.with_suffix(""),
    )
    click.echo(
        f"{_label(model)} at x = {x_text}: {kind}; files: " + ", ".join(str(f) for f in files)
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

    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    path = _path(mech, vary, fix)
    i = path.index
    if not isinstance(mech, Mechanism):
        return _singularities_model(mech, path, samples, as_json)
    pts = find_singularities(mech, path, samples=samples)
    name = mech.config.coordinate_names[i]
    unit = "m" if name == "z" else "deg"
    _reachable_points(mech, pts, i, name, unit)
    out = {
        "configuration": mech.config.name,
        "chart": mech.config.chart,
        "vary": name,
        "unit": unit,
        "points": [_point_json(mech, p, i) for p in pts],
    }
    lines = [f"{mech.config.label()}, chart {mech.config.chart}: {len(pts)} singular point(s)"]
    for p in out["points"]:
        lines.append(
            f"  {name} = {p['value']:.6f} {unit}: order {p['order']}, {p['kind']}"
            f", null vector {np.round(p['null_vector'], 6).tolist()}"
            + (
                " (chart also degenerate)"
                if p["chart_degenerate"] and p["kind"] == "physical"
                else ""
            )
        )
    _emit(out, as_json, "\n".join(lines))


def _singularities_model(model, path, samples: int, as_json: bool) -> None:
    """``rrps singularities`` for a described mechanism: the one scanner, the kind from the
    chart-free Jacobian, the null vector of A."""
    from rrps.crossing import null_vector
    from rrps.protocol import is_physical, physical_measure
    from rrps.singularity import line_along, scan_zeros

    i = path.index
    name, unit = _names(model)[i], "m" if _is_length(model, i) else "deg"
    pts = []
    for v, k in scan_zeros(line_along(model, path), samples):
        x = path.x(np.array([v]))[0]
        model.check_stroke(
            x[None],
            f"singular point {name} = {_to_cli(model, i, v):g} {unit} "
            "is unreachable (narrow --vary or change --fix)",
        )
        pts.append(
            {
                "value": _to_cli(model, i, v),
                "order": int(k),
                "kind": "physical" if bool(is_physical(model, x[None])[0]) else "chart",
                "null_vector": null_vector(model, x).tolist(),
                "twist_measure": float(physical_measure(model, x[None])[0]),
            }
        )
    out = {"mechanism": _label(model), "vary": name, "unit": unit, "points": pts}
    lines = [f"{_label(model)}: {len(pts)} singular point(s)"] + [
        f"  {name} = {p['value']:.6f} {unit}: order {p['order']}, {p['kind']}, null vector "
        f"{np.round(p['null_vector'], 6).tolist()}"
        for p in pts
    ]
    _emit(out, as_json, "\n".join(lines))


def _reachable_points(mech, pts, i, name, unit) -> None:
    """Refuse singular points the actuators cannot reach (as 'rrps pose' refuses them)."""
    from rrps.rrps3 import kinematics as kin

    for p in pts:
        kin.check_stroke(
            mech,
            np.asarray(p.x, dtype=float),
            f"singular point {name} = {_to_cli(mech, i, p.value):g} {unit} "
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
    from rrps.report import write_maps

    check_output(out_dir, folder=True)
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    if not isinstance(mech, Mechanism):
        from rrps.report import write_model_map

        if vary is None:
            raise BadValue(
                "vary", None, f"name=lo:hi for {_label(mech)}, e.g. {_names(mech)[0]}=-0.05:0.05"
            )
        path = _path(mech, vary, fix)
        other = None if against is None else _coord_index(mech, against, "against")
        for f in write_model_map(mech, path, Path(out_dir), other, resolution=resolution):
            click.echo(str(f))
        return
    if vary is None:
        vary = "theta=30:90" if mech.config.name == "III" else "theta=-90:90"
        if fix is None and mech.config.name == "III":
            from rrps.paper import EQ34_Z

            fix = f"phi=0,z={EQ34_Z!r}"  # the paper's Config III path
    path = _path(mech, vary, fix)
    other = None if against is None else _coord_index(mech, against, "against")
    files = write_maps(mech, path, Path(out_dir), other=other, resolution=resolution)
    for f in files:
        click.echo(str(f))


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

    caught = []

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

    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    _only_rrps(mech, "jacobian")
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
    raw = _parse_fix(mech, fix, raw=True)
    fixed: dict[int, object] = {}
    names = mech.config.coordinate_names
    for j, v in raw.items():
        e = exact(v, f"fix {names[j]}")
        if j == i:
            raise BadValue(f"fix {names[j]}", v, "not the coordinate that --vary frees")
        _coord(mech, j, repr(float(e)), f"fix {names[j]}")  # the range check
        fixed[j] = e if names[j] == "z" else e * sp.pi / 180
    for j in range(3):
        if j != i and j not in fixed:
            if names[j] == "z":
                raise InputError("fix z is out of range: Configuration III needs z=<metres>")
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


# --------------------------------------------------------------------------- dynamics
def _trajectory(mech, path: str):
    from rrps.errors import SingularPose
    from rrps.inputs import load_trajectory
    from rrps.protocol import physical_measure
    from rrps.rrps3.builtin import as_model
    from rrps.singularity import RANK_TOL

    model = as_model(mech)
    t, x, xd, xdd = load_trajectory(path, len(model.coordinate_names))
    model.check_stroke(x, "trajectory row {row}: the sample is outside the workspace")
    phys = np.nonzero(~(physical_measure(model, x) > RANK_TOL))[0]
    if len(phys):
        raise SingularPose(
            f"trajectory row {int(phys[0]) + 1} (t = {t[phys[0]]:g} s)",
            "physical",
            "the force there is a limit that samples of x, x-dot "
            "and x-ddot cannot give; sample around it, or plan the crossing "
            "with 'rrps plan'",
        )
    return t, x, xd, xdd


_trajectory_option = click.option(
    "--trajectory",
    "traj_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="CSV: t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3 (s; rad or m; per s; per s^2).",
)


@main.command(
    short_help="Actuator forces along a motion (inverse dynamics).",
    help="Actuator forces (Lagrangian inverse dynamics, paper Eqs. 10-13) along a "
    "motion. IN.csv columns t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3 in SI units "
    "and radians (the Python API's units); OUT.csv columns "
    "t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3,tau1,tau2,tau3 (m, m/s, m/s^2, N).",
)
@_mech_options
@_trajectory_option
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False))
def dynamics(config, alpha, beta, chart, params, mechanism, traj_file, out_file):
    from rrps.atomic import check_output, write_text
    from rrps.rrps3.dynamics import inverse_dynamics

    check_output(out_file)
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    t, x, xd, xdd = _trajectory(mech, traj_file)
    res = (
        inverse_dynamics(mech, x, xd, xdd, t=t)
        if isinstance(mech, Mechanism)
        else mech.inverse_dynamics(x, xd, xdd, t=t)
    )
    bad = np.nonzero(~np.all(np.isfinite(res.tau), axis=1))[0]
    if len(bad):  # not reached: _trajectory refuses physical singularities (kept as a guard)
        raise CheckFailed(f"trajectory row {int(bad[0]) + 1}: tau is not finite")
    write_text(out_file, res.to_csv())
    click.echo(
        f"{out_file}: {len(t)} samples, max |tau| = "
        f"{np.round(np.max(np.abs(res.tau), axis=0), 4).tolist()} {_force_unit(mech)}"
    )


@main.command(
    short_help="Check rrps' forces against MuJoCo.",
    help="Check rrps' forces against MuJoCo: the inverse check (per-leg mean "
    "absolute and maximum error) and a forward simulation driven open loop by "
    "rrps' forces, which passes when it stays within --tol-q and --tol-r of the "
    "planned motion (exit 3 when it does not, with the open-loop growth rate "
    "that explains it); writes the force overlay and the tracking figure. "
    "Trajectory columns as for 'rrps dynamics'.",
)
@_mech_options
@_trajectory_option
@click.option(
    "--out",
    "out_dir",
    default="rrps-verify",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Folder for the figure and CSV.",
)
@click.option(
    "--tol-q",
    type=click.FloatRange(min=0, min_open=True, max=1.0),
    default=1e-3,
    show_default=True,
    help="Forward check: largest leg drift, m (rad for revolute actuators).",
)
@click.option(
    "--tol-r",
    "tol_r",
    type=click.FloatRange(min=0, min_open=True, max=math.pi),
    default=0.01,
    show_default=True,
    help="Forward check: largest rotation error, rad.",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def verify(
    config, alpha, beta, chart, params, mechanism, traj_file, out_dir, tol_q, tol_r, as_json
):
    from rrps.atomic import check_output
    from rrps.report import verify_report

    check_output(out_dir, folder=True)
    for name, v, hi in (("tol-q", tol_q, "1 m"), ("tol-r", tol_r, "pi rad")):
        if not math.isfinite(v):
            raise BadValue(name, v, f"a number in (0, {hi}]")
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    t, x, xd, xdd = _trajectory(mech, traj_file)
    if t[-1] - t[0] > VERIFY_MAX_S:
        raise BadValue(
            "trajectory duration",
            float(t[-1] - t[0]),
            f"at most {VERIFY_MAX_S:g} s for 'rrps verify' (the forward run takes steps of 1e-4 s)",
        )
    out = verify_report(mech, t, x, xd, xdd, Path(out_dir), tol_q=tol_q, tol_R=tol_r)
    from rrps.atomic import finite_json

    if finite_json(out) != out:
        raise CheckFailed(
            "MuJoCo's run gave non-finite forces or drift (it diverged): "
            "the motion cannot be checked as given"
        )
    fw = out["forward"]
    rate = fw["open_loop_growth_rate_1_s"]
    rate = float("nan") if rate is None else rate  # None: every sample checked is singular
    text = "\n".join(
        [
            f"{_label(mech)}: {len(t)} samples",
            f"inverse: mean |tau_rrps - tau_mujoco| per actuator = "
            f"{[f'{v:.3e}' for v in out['inverse']['mae_N']]} {_force_unit(mech)}, max = "
            f"{[f'{v:.3e}' for v in out['inverse']['max_N']]} {_force_unit(mech)}",
            f"forward ({out['forward']['integrator']}, dt = {out['forward']['timestep_s']:g} s, "
            f"{out['forward']['duration_s']:g} s): drift q {out['forward']['drift_q_m']:.3e} "
            f"{_q_unit(mech)}, p {out['forward']['drift_p_m']:.3e} m, R "
            f"{out['forward']['drift_R_rad']:.3e} rad: {'pass' if fw['passed'] else 'FAIL'} "
            f"(tolerances {tol_q:g} {_q_unit(mech)}, {tol_r:g} rad); "
            f"open-loop growth rate up to {rate:.3g} 1/s",
            # a failed check writes nothing (exit 3): list files only when they stay
            f"figures: {out['files'][0]}, {out['files'][2]}"
            if fw["passed"]
            else "files: none (the check failed, exit 3)",
        ]
    )
    _emit(out, as_json, text)
    if not fw["passed"]:
        raise CheckFailed(
            f"forward check failed: drift q {fw['drift_q_m']:.3g} {_q_unit(mech)} (tolerance "
            f"{tol_q:g} {_q_unit(mech)}), "
            f"R {fw['drift_R_rad']:.3g} rad (tolerance {tol_r:g} rad)"
            + (
                f"; the open-loop dynamics along this motion are unstable (errors grow like "
                f"exp({rate:.3g} t), physics, see docs/commands.md): "
                "open-loop forces cannot hold it"
                if rate > 1
                else ""
            )
        )


@main.command(
    short_help="Write the MuJoCo model (MJCF).",
    name="export-mjcf",
    help="Write the MuJoCo model (MJCF) of the mechanism, "
    "assembled at a reference pose, for MuJoCo's viewer.",
)
@_mech_options
@click.option(
    "--x",
    "x_text",
    default=None,
    help="Reference pose (CLI units); default theta = 17.19 deg (III: z = 0.3 m).",
)
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False))
def export_mjcf(config, alpha, beta, chart, params, mechanism, x_text, out_file):
    from rrps.atomic import check_output, write_text
    from rrps.rrps3 import kinematics as kin
    from rrps.sim.verify import build_mjcf, default_reference

    check_output(out_file)
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    if not isinstance(mech, Mechanism):
        b = mech.mujoco()
        x = b.default_reference() if x_text is None else _parse_x(mech, x_text)
        mech.check_stroke(
            x[None],
            f"x = {x_text!r} is unreachable"
            if x_text
            else "the default reference pose is unreachable (give --x)",
        )
        write_text(out_file, b.mjcf(x))
        click.echo(out_file)
        return
    x = default_reference(mech) if x_text is None else _parse_x(mech, x_text)
    kin.check_stroke(
        mech,
        x,
        f"x = {x_text!r} is unreachable"
        if x_text
        else "the default reference pose is unreachable (give --x)",
    )
    write_text(out_file, build_mjcf(mech, x))
    click.echo(out_file)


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
    out = []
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
    if (
        isinstance(mech, Mechanism)
        and mech.config.chart_kind is ChartKind.TILT
        and 2 not in idx
        and 2 not in fixed
    ):
        raise InputError(
            "fix z is out of range: Configuration III needs z=<metres> (or "
            "--vary z), e.g. --fix phi=0,z=0.33802",
            "fix",
        )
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
    from rrps.rrps3.builtin import as_model

    lim = load_limits(limits_file) if limits_file else None
    if tau_limit is None:
        return lim
    if not (math.isfinite(tau_limit) and 0 < tau_limit <= LIMIT_MAX):
        raise BadValue("tau_limit", tau_limit, f"0 < N <= {LIMIT_MAX:g}")
    n = len(as_model(mech).coordinate_names)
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
@click.option(
    "--plan",
    "plan_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="DIR/plan.json written by 'rrps plan'.",
)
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
@click.option(
    "--plan",
    "plan_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="plan.json written by 'rrps plan'.",
)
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
@click.option(
    "--workers",
    type=click.IntRange(1, 64),
    default=1,
    show_default=True,
    help="Run the draws on a Dask LocalCluster of this many worker processes.",
)
@click.option(
    "--scheduler",
    default=None,
    help="Run the draws on the Dask scheduler at this address (tcp://host:port).",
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
    d = write_study(res, controller, Path(out_dir), mech)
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


# --------------------------------------------------------------------------- sweep
@main.command(
    short_help="Sweep designs (alpha per leg, beta, a, b, masses) on Dask.",
    help="Evaluate a grid of designs (the TOML file's [design] table: alpha per "
    "leg or shared, beta, a, b, the masses) for the metrics it asks for: "
    "the singularity-free fraction of a workspace grid, the physical "
    "singular points on a reference path, a reference crossing's peak force, "
    "the moving mass (rrps.sweeps.design). Runs on a Dask LocalCluster of --workers "
    "processes, or on the scheduler at --scheduler; each finished chunk is "
    "written at once (DIR/parts), so --resume continues an interrupted sweep "
    "without computing a design twice. Writes DIR/results.parquet, "
    "DIR/results.csv, the design maps and DIR/index.html.",
)
@click.option(
    "--grid",
    "grid_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="The sweep's TOML file (see examples/sweep_small.toml).",
)
@click.option(
    "--out", "out_dir", default="rrps-sweep", show_default=True, type=click.Path(file_okay=False)
)
@click.option(
    "--workers",
    type=click.IntRange(1, 64),
    default=None,
    help="Worker processes of the LocalCluster [default: the machine's cores]; "
    "1 runs in this process.",
)
@click.option(
    "--scheduler",
    default=None,
    help="Run on the Dask scheduler at this address (tcp://host:port) instead.",
)
@click.option("--resume", is_flag=True, help="Continue the sweep already in DIR.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def sweep(grid_file, out_dir, workers, scheduler, resume, as_json):
    import time

    from rrps.atomic import check_output
    from rrps.inputs import load_toml
    from rrps.report.sweep import collect, open_sweep, write_part, write_results
    from rrps.sweeps import design
    from rrps.sweeps.cluster import dask_client

    tables = load_toml(grid_file, "grid")
    grid = design.grid_from_dict(tables)
    check_output(out_dir, folder=True)
    out = Path(out_dir)
    done = open_sweep(out, tables, resume)
    todo = sum(d.design_id not in done for d in grid.designs)
    workers = workers or max(os.cpu_count() or 1, 1)
    t0 = time.perf_counter()
    with dask_client(workers if todo else 1, scheduler if todo else None) as client:
        _with_progress(
            todo,
            lambda adv: design.sweep(
                grid,
                client,
                skip=done,
                on_chunk=lambda k, rows: write_part(out, rows),
                progress=adv,
            ),
            "designs",
        )
    wall = time.perf_counter() - t0
    df = collect(out, [d.design_id for d in grid.designs])
    files = write_results(out, df)
    d = {
        "designs": len(grid.designs),
        "computed": todo,
        "resumed": len(done),
        "seconds": wall,
        "designs_per_s": todo / wall if todo and wall > 0 else None,
        "workers": workers if scheduler is None else "scheduler",
        "files": [str(f) for f in files],
    }
    text = (
        f"{len(grid.designs)} designs ({todo} computed, {len(done)} from the earlier "
        f"run) in {wall:.1f} s"
        + (f", {todo / wall:.3g} designs/s" if todo else "")
        + f"\n  files: {', '.join(d['files'])}"
    )
    _emit(d, as_json, text)


# --------------------------------------------------------------------------- reproduce
@main.command(
    short_help="Reproduce the paper's Section 5 into an HTML report.",
    help="Reproduce the paper's Section 5 on its Table 1 parameters: singularity "
    "maps of the three configurations, the forces before any crossing "
    "condition, the paper's boundary values checked against the conditions, "
    "rrps' planned crossings (forces, q, MuJoCo overlay) and a report, "
    "DIR/index.html, with every number the paper states beside rrps' value.",
)
@click.option(
    "--out",
    "out_dir",
    default="rrps-reproduction",
    show_default=True,
    type=click.Path(file_okay=False),
)
@click.option(
    "--params",
    type=click.Path(dir_okay=False),
    default=None,
    help="TOML file of mechanism parameters; Table 1 by default.",
)
@click.option("--quick", is_flag=True, help="Coarser maps (for tests).")
@click.option(
    "--full",
    is_flag=True,
    help="Also what a reader rarely looks at: the robustness study of every "
    "controller at every model-error level (the default: one study, 20 "
    "draws at 5 % error), SVG and PDF copies of the figures, and the "
    "multi-start NLP beside every row of the planner table.",
)
@click.option(
    "--formats",
    default=None,
    metavar="LIST",
    help="Figure formats, comma-separated: png, optionally with svg and pdf "
    "(default png; with --full png,svg,pdf; $RRPS_FIGURE_FORMATS where set).",
)
@click.option(
    "--no-cache",
    "no_cache",
    is_flag=True,
    help="Compute every stage afresh instead of taking the report, or its "
    "computed stages (plans, MuJoCo checks, closed-loop runs, the "
    "robustness study), from the results cache (kept in $RRPS_REPORT_CACHE, "
    "default ~/.cache/rrps/reports, 'off' for none; an entry is reused only "
    "when nothing that makes it changed, its hash checked).",
)
def reproduce(out_dir, params, quick, full, no_cache, formats):
    from rrps.atomic import check_output
    from rrps.defaults import figure_formats
    from rrps.inputs import load_params
    from rrps.report import reproduce as run

    fmts = None if formats is None else figure_formats(formats, "--formats")
    check_output(out_dir, folder=True)
    p = load_params(params) if params is not None else Params()
    from rrps.report import summary_lines

    done = run(Path(out_dir), params=p, quick=quick, full=full, cache=not no_cache, formats=fmts)
    click.echo("\n".join(summary_lines(done.summary["statements"])))
    click.echo(
        f"report: {done.index}"
        + (
            " (from the results cache: nothing that makes it "
            "changed; --no-cache computes it afresh)"
            if done.from_cache
            else ""
        )
    )


def _dispatch(argv: list[str] | None) -> int:
    """Run one command; its exit code (0, 1, 2 or 3) by the module docstring's rules."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:
        with click.Context(main, info_name="rrps") as ctx:
            click.echo(main.get_help(ctx))
        return 0
    try:
        main.main(args=args, prog_name="rrps", standalone_mode=False)
    except InputError as exc:
        click.echo(f"rrps: error: {exc}", err=True)
        return 2
    except CheckFailed as exc:
        click.echo(f"rrps: check failed: {exc}", err=True)
        return 3
    except click.exceptions.Abort:
        click.echo("rrps: aborted", err=True)
        return 1
    except click.ClickException as exc:
        click.echo(f"rrps: error: {one_line(exc.format_message())}", err=True)
        return 2
    except click.exceptions.Exit as exc:
        return exc.exit_code
    return 0


def run(argv: list[str] | None = None) -> int:
    """Run one rrps command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``rrps`` (default: sys.argv[1:]).

    Returns
    -------
    int
        The exit code: 0 success, 2 bad input (one line on stderr), 3 a computation that
        ran and failed its check.

    Notes
    -----
    The files of a run are renamed into place only when it exits 0: a run that fails
    leaves the file system as it was (:func:`rrps.atomic.transaction`).
    """
    from rrps.atomic import transaction
    from rrps.runtime import configure

    args = sys.argv[1:] if argv is None else list(argv)
    if not _help_only(args):  # --help and --version compute nothing: no JAX to load
        configure()
    with transaction(commit=False) as tx:
        code = _dispatch(argv)
        tx.commit() if code == 0 else tx.rollback()
    return code


def _help_only(args: list[str]) -> bool:
    """Whether a command line only asks for help or the version (or gives no command)."""
    return not args or any(a in ("--help", "--version") for a in args)


def entry() -> None:
    """The ``rrps`` console script: :func:`run` on sys.argv, then exit with its code.

    Returns
    -------
    None
        It exits the process.
    """
    sys.exit(run())
