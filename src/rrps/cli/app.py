"""The command line's group, its shared options and the helpers every command uses:
parsing the mechanism, coordinates and paths in CLI units, and printing results."""

from __future__ import annotations

import math

import click
import numpy as np

from rrps.errors import BadValue, InputError
from rrps.protocol import MechanismModel, coordinate_defaults
from rrps.rrps3.model import Configuration, Mechanism, Params

__all__ = ["ANGLE_MAX_DEG", "CLI_UNITS", "MECHANISMS", "SYMBOLIC_MAX_S", "VERIFY_MAX_S", "Z_MAX_M"]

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
    """The mechanism the options name, as the one :class:`rrps.protocol.MechanismModel`
    every command works on: the 3-(rR)PS (:func:`_rrps`, wrapped by
    :func:`rrps.rrps3.builtin.as_model`), a built-in mechanism or a mechanism file
    (``--mechanism``). This is where the command line meets the pipeline: no command
    looks at the mechanism's type after it."""
    from rrps.rrps3.builtin import as_model

    if mechanism == "rrps":
        return as_model(_rrps(config, alpha, beta, chart, params, mechanism, ""))
    return _described(config, alpha, beta, chart, params, mechanism)


def _described(config: str, alpha, beta, chart: str, params, mechanism: str):
    """A built-in GenericModel or one from a mechanism file, refusing the 3-(rR)PS's
    options."""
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


def _rrps(config: str, alpha, beta, chart: str, params, mechanism: str, command: str):
    """The 3-(rR)PS's :class:`~rrps.rrps3.model.Mechanism` from its options, for the
    commands that are its alone (``command``; they refuse another ``--mechanism``)."""
    from rrps.inputs import load_params

    if mechanism != "rrps":
        label = _described(config, alpha, beta, chart, params, mechanism).describe()["mechanism"]
        raise BadValue("mechanism", label, f"rrps: '{command}' derives the 3-(rR)PS only")
    p, given = Params(), {}
    if params is not None:
        p, given = load_params(params, with_config=True)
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


def _header(model) -> dict:
    """The head of a command's JSON: the mechanism's name and, where ``describe()`` has
    one (the 3-(rR)PS), its configuration: ``configuration`` (its name), ``alpha_deg``,
    ``alphas_deg``, ``beta_deg``, ``chart``."""
    d = model.describe()
    cfg = dict(d.get("configuration", {}))
    named = {"configuration": cfg.pop("name")} if "name" in cfg else {}
    return {"mechanism": d["mechanism"], **named, **cfg}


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


def _fix_text(mech: Mechanism | MechanismModel, text: str | None) -> dict[int, str]:
    """--fix name=value,... as {coordinate index: the value's text}."""
    out: dict[int, str] = {}
    for item in text.split(",") if text else ():
        if "=" not in item:
            raise BadValue("fix", item, "name=value, e.g. phi=0")
        k, v = item.split("=", 1)
        i = _coord_index(mech, k, "fix")
        if i in out:
            raise BadValue("fix", text, "each coordinate at most once")
        out[i] = v.strip()
    return out


def _parse_fix(mech: Mechanism | MechanismModel, text: str | None) -> dict[int, float]:
    """--fix name=value,... as {coordinate index: value, SI}."""
    names = _names(mech)
    return {i: _coord(mech, i, v, f"fix {names[i]}") for i, v in _fix_text(mech, text).items()}


def _parse_vary(mech: Mechanism | MechanismModel, text: str, need_range: bool = True):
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
    _require_fixed(mech, set(fixed) | {vary})
    defaults = coordinate_defaults(mech)
    return tuple(
        float(fixed[j]) if j in fixed else 0.0 if j == vary else float(defaults[j])
        for j in range(len(names))
    )


def _require_fixed(mech, given: set, moved: str = "") -> None:
    """Refuse a path that leaves out a coordinate with no default (the 3-(rR)PS's z in
    Configuration III: :func:`rrps.protocol.coordinate_defaults`); ``given``: the indices
    the path moves or fixes, ``moved``: what else the message offers."""
    from rrps.rrps3.builtin import as_model

    model = as_model(mech)
    names = _names(model)
    for j, d in enumerate(coordinate_defaults(model)):
        if d is None and j not in given:
            unit = "metres" if _is_length(model, j) else "degrees"
            raise InputError(
                f"fix {names[j]} is out of range: {_label(model)} needs "
                f"--fix {names[j]}=<{unit}>{moved}",
                "fix",
            )


def _path(mech: Mechanism | MechanismModel, vary: str, fix: str | None):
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


#: --x of the commands that take one pose
_pose_option = click.option(
    "--x",
    "x_text",
    required=True,
    help="phi,theta,psi in deg (Configs I, II) or phi,theta,z in deg,deg,m (III).",
)

#: --plan of the commands that read a plan
_plan_file_option = click.option(
    "--plan",
    "plan_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="DIR/plan.json written by 'rrps plan'.",
)


def _cluster_options(workers_default: int | None, workers_help: str, scheduler_help: str):
    """--workers (a Dask LocalCluster's processes) and --scheduler (a scheduler's address)."""

    def wrap(f):
        f = click.option("--scheduler", default=None, help=scheduler_help)(f)
        return click.option(
            "--workers",
            type=click.IntRange(1, 64),
            default=workers_default,
            show_default=workers_default is not None,
            help=workers_help,
        )(f)

    return wrap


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
