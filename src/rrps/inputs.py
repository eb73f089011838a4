"""The files a user gives: parameters, limits, mechanisms, trajectories and plans.

Input files are refused as :class:`rrps.errors.BadFile` (with the row and column) when
they cannot be read, parsed or hold values out of range. The numeric core never imports
this module: it reads files into the records the pipeline takes, at the boundary.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path

from rrps._doc import shared
from rrps.errors import BadFile, BadValue, InputError
from rrps.rrps3.model import Params, finite_number

__all__ = [
    "LIMIT_KEYS",
    "MAX_SAMPLES",
    "MECHANISM_FILES",
    "TRAJECTORY_COLUMNS",
    "load_limits",
    "load_mechanism",
    "load_params",
    "load_plan",
    "load_toml",
    "load_trajectory",
    "trajectory_columns",
]


#: largest input file read, bytes (a parameter, limits or trajectory file)
MAX_FILE_BYTES = 64 * 2**20


def _read(path: str | os.PathLike, field: str) -> str:
    """The text of an input file (UTF-8, a byte-order mark dropped), refused as
    :class:`BadFile` when missing, not a regular file, too large or not UTF-8."""
    p = Path(path)
    if not str(path).strip():
        raise BadFile(field, path, "an empty path")
    try:
        if not p.is_file():
            raise BadFile(
                field, p, "not a readable file" if not p.exists() else "not a regular file"
            )
        if p.stat().st_size > MAX_FILE_BYTES:
            raise BadFile(field, p, f"larger than {MAX_FILE_BYTES // 2**20} MiB")
        raw = p.read_bytes()
    except OSError as exc:
        raise BadFile(field, p, f"cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise BadFile(field, p, f"not UTF-8 text (byte {exc.start})") from None
    if "\x00" in text:
        raise BadFile(field, p, "holds a NUL byte: not a text file")
    return text


def _toml(path: str | os.PathLike, field: str) -> dict:
    text = _read(path, field)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise BadFile(field, path, f"not valid TOML ({str(exc).splitlines()[0]})") from None


def load_toml(path: str | os.PathLike, field: str) -> dict:
    """A TOML file's tables (never evaluated as code).

    Parameters
    ----------
    path : str or os.PathLike
    field : str
        The option that named the file, for the error.

    Returns
    -------
    dict

    Raises
    ------
    rrps.errors.BadFile
        Missing, unreadable or not TOML.
    """
    return _toml(path, field)


#: file name endings :func:`load_mechanism` reads
MECHANISM_FILES = (".toml", ".yaml", ".yml")


def load_mechanism(path: str | os.PathLike, field: str = "mechanism"):
    """A mechanism from a TOML or YAML file of joints and links (:mod:`rrps.described.linkage`; the
    file is data, never run as code).

    Parameters
    ----------
    path : str or os.PathLike
        Ending in .toml, .yaml or .yml.
    field : str
        The option that named the file, for the error.

    Returns
    -------
    rrps.described.generic.GenericModel
        Its description's ``params['table']`` holds the file's table (what a plan.json
        keeps, to rebuild it).

    Raises
    ------
    rrps.errors.BadFile
        Missing, unreadable, not TOML or YAML, or not a table.
    rrps.errors.BadValue
        A field out of its range, named (e.g. ``tripod.toml:legs[2].type``).
    """
    from rrps.described.linkage import from_table

    suffix = Path(path).suffix.lower()
    if suffix not in MECHANISM_FILES:
        raise BadFile(field, path, "not a .toml, .yaml or .yml file of joints and links")
    if suffix == ".toml":
        table = _toml(path, field)
    else:
        import yaml

        try:
            table = yaml.safe_load(_read(path, field))
        except yaml.YAMLError as exc:
            raise BadFile(field, path, f"not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(table, dict):
        raise BadFile(field, path, "not a table of name, platform, actuators and legs")
    return from_table(table, f"{Path(path).name}:")


def load_params(path: str | os.PathLike, with_config: bool = False):
    """Parameters from a TOML file.

    Parameters
    ----------
    path : str or os.PathLike
        The :class:`rrps.rrps3.model.Params` field names as top-level keys or in a
        ``[params]`` table, SI units; missing keys keep Table 1's values. Optional keys
        ``alpha`` (deg: one angle, or a list of three, one per leg) and ``beta`` (deg) set
        the configuration where the command line leaves it out.
    with_config : bool
        Also return the configuration keys.

    Returns
    -------
    Params
        Or (Params, {'alpha': tuple of 1 or 3 float, 'beta': float}, the keys given) when
        ``with_config``.

    Raises
    ------
    rrps.errors.BadFile, rrps.errors.BadValue
        Not TOML, an unknown key, or a value outside :data:`rrps.rrps3.model.PARAM_RANGES`.

    Notes
    -----
    Example::

        a = 0.25            # m
        b = 0.125           # m
        m_p = 1.5           # kg
        alpha = [0, 90, 90] # deg, one per leg (a mixed configuration)
    """
    data = _toml(path, "params")
    if "params" in data and isinstance(data["params"], dict):
        extra = set(data) - {"params"}
        if extra:
            raise InputError(
                f"params key {sorted(extra)[0]!r} is out of range: put every key in [params]",
                "params",
            )
        data = data["params"]
    config = _config_keys(data)
    allowed = Params.field_names()
    for k, v in data.items():
        if k not in allowed:
            raise BadValue("params key", k, f"one of {', '.join(allowed + ('alpha', 'beta'))}")
        if not finite_number(v):
            raise BadValue(k, v, "a finite number (see PARAM_RANGES in docs/commands.md)")
    params = Params(**{k: float(v) for k, v in data.items()})
    return (params, config) if with_config else params


def _config_keys(data: dict) -> dict:
    """Pop ``alpha`` (deg, one or three) and ``beta`` (deg) from a params table."""
    out: dict[str, float | tuple[float, ...]] = {}
    if "alpha" in data:
        a = data.pop("alpha")
        vals = tuple(a) if isinstance(a, list) else (a,)
        if len(vals) not in (1, 3) or not all(finite_number(v) for v in vals):
            raise BadValue("alpha", a, "one angle or a list of three (one per leg), deg")
        out["alpha"] = tuple(float(v) for v in vals)
    if "beta" in data:
        b = data.pop("beta")
        if not finite_number(b):
            raise BadValue("beta", b, "a finite angle, deg")
        out["beta"] = float(b)
    return out


#: keys of a limits file and their units
LIMIT_KEYS = {"qd_max": "m/s", "qdd_max": "m/s^2", "tau_max": "N"}
#: largest value a limit may take (in its unit)
LIMIT_MAX = 1e9


def load_limits(path: str | os.PathLike):
    """Per-leg actuator limits from a TOML file, for the planner.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    rrps.planning.Limits

    Raises
    ------
    rrps.errors.BadFile
        Not TOML, an unknown key, or a limit outside (0, LIMIT_MAX].

    Notes
    -----
    Keys (each optional, a positive number or a list of three, one per leg)::

        qd_max = 0.5            # m/s
        qdd_max = [20, 20, 20]  # m/s^2
        tau_max = 40            # N
    """
    from rrps.planning import Limits

    data = _toml(path, "limits")
    out = {}
    for k, v in data.items():
        if k not in LIMIT_KEYS:
            raise InputError(f"limits key {k!r} is out of range: one of {', '.join(LIMIT_KEYS)}")
        vals = v if isinstance(v, list) else [v] * 3
        if len(vals) != 3 or not all(finite_number(a) and 0 < a <= LIMIT_MAX for a in vals):
            raise BadValue(
                f"limits {k}",
                v,
                f"a number in (0, {LIMIT_MAX:g}] or a list of three ({LIMIT_KEYS[k]})",
            )
        out[k] = tuple(float(a) for a in vals)
    if not out:
        raise InputError(
            f"limits = {str(path)!r} is out of range: at least one of {', '.join(LIMIT_KEYS)}"
        )
    return Limits(qd=out.get("qd_max"), qdd=out.get("qdd_max"), tau=out.get("tau_max"))


TRAJECTORY_COLUMNS = ("t", "x1", "x2", "x3", "xd1", "xd2", "xd3", "xdd1", "xdd2", "xdd3")


#: most samples a trajectory file may hold, and the largest |t| in it, s
MAX_SAMPLES = 200_000
MAX_TIME_S = 1e6


def _trajectory_rows(text: str, p: Path) -> list[list[str]]:
    import csv

    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]  # a plan's header
    try:
        rows = list(csv.reader(lines))
    except csv.Error as exc:
        raise BadFile("trajectory", p, f"not valid CSV ({exc})") from None
    if not rows:
        raise BadFile("trajectory", p, "the file is empty")
    if len(rows) - 1 > MAX_SAMPLES:
        raise BadFile("trajectory", p, f"{len(rows) - 1} rows: at most {MAX_SAMPLES} samples")
    return rows


def _trajectory_value(raw: str, p: Path, r: int, c: str) -> float:
    try:
        v = float(raw)
    except ValueError:
        raise BadFile("trajectory", p, "a number", r, c, raw) from None
    if not math.isfinite(v):
        raise BadFile("trajectory", p, "a finite number", r, c, v)
    if c == "t" and abs(v) > MAX_TIME_S:
        raise BadFile("trajectory", p, f"|t| <= {MAX_TIME_S:g} s", r, c, v)
    return v


def trajectory_columns(n: int = 3) -> tuple[str, ...]:
    """The columns of a trajectory CSV for n coordinates.

    Parameters
    ----------
    n : int

    Returns
    -------
    tuple of str
        t, x1..xn, xd1..xdn, xdd1..xddn (:data:`TRAJECTORY_COLUMNS` when n = 3).
    """
    return ("t",) + tuple(f"{k}{i + 1}" for k in ("x", "xd", "xdd") for i in range(n))


def load_trajectory(path: str | os.PathLike, n: int = 3):
    """A motion from CSV.

    Parameters
    ----------
    path : str or os.PathLike
        Columns t,x1..xn,xd1..xdn,xdd1..xddn (s; rad or m; per s; per s^2), any order,
        extra columns ignored; lines starting with '#' (the certificate a plan.csv opens
        with) skipped; UTF-8 with or without a byte-order mark.
    n : int
        The number of coordinates (3 for the 3-(rR)PS).

    Returns
    -------
    t : ndarray, shape (N,)
    x, xd, xdd : ndarray, shape (N, n)

    Raises
    ------
    rrps.errors.BadFile
        Missing columns, non-numbers, NaN or inf, t not strictly increasing, more than
        MAX_SAMPLES rows or |t| > MAX_TIME_S, naming the data row (1 = the first line
        after the header).
    """
    import numpy as np

    p = Path(path)
    rows = _trajectory_rows(_read(p, "trajectory"), p)
    header = [h.strip() for h in rows[0]]
    columns = trajectory_columns(n)
    for c in columns:
        if c not in header:
            raise BadFile("trajectory", p, f"column {c!r} is missing: need {','.join(columns)}")
    idx = [header.index(c) for c in columns]
    data: list[list[float]] = []
    for r, row in enumerate(rows[1:], start=1):
        if not row or all(not v.strip() for v in row):
            continue
        vals = [
            _trajectory_value(row[k].strip() if k < len(row) else "", p, r, c)
            for c, k in zip(columns, idx)
        ]
        if data and not vals[0] > data[-1][0]:
            raise BadFile(
                "trajectory", p, f"t must increase (previous {data[-1][0]:g} s)", r, "t", vals[0]
            )
        data.append(vals)
    if len(data) < 2:
        raise BadFile("trajectory", p, "fewer than two samples")
    a = np.array(data)
    return a[:, 0], a[:, 1 : 1 + n], a[:, 1 + n : 1 + 2 * n], a[:, 1 + 2 * n : 1 + 3 * n]


@shared
def _plan_mechanism(d: dict, path):
    """The mechanism a plan.json was planned for: the 3-(rR)PS from its configuration and
    parameters, a built-in one from its arguments, or a file's from its table (kept in the
    plan). A mechanism described in Python cannot be rebuilt from data: BadFile."""
    from rrps.rrps3.model import Configuration, Mechanism

    if "configuration" in d:
        c = d["configuration"]
        cfg = (
            Configuration.per_leg(
                [math.radians(a) for a in c["alphas_deg"]], math.radians(c["beta_deg"]), c["chart"]
            )
            if c["name"] == "mixed"
            else Configuration.named(
                c["name"], math.radians(c["alpha_deg"]), math.radians(c["beta_deg"]), c["chart"]
            )
        )
        return Mechanism(Params(**d["params"]), cfg)
    p = d["params"]
    if "table" in p:
        from rrps.described.linkage import from_table

        return from_table(p["table"], "plan.json:params.table:")
    if "builtin" in p:
        from rrps.described.mechanisms import BUILTIN

        return BUILTIN[p["builtin"]["name"]](
            **{k: tuple(v) if isinstance(v, list) else v for k, v in p["builtin"]["args"].items()}
        )
    raise BadFile(
        "plan",
        path,
        "a plan of a mechanism described in Python, which a file "
        "cannot rebuild: build it and use rrps.sim.control.reference_from_plan",
    )


def load_plan(path: str | os.PathLike):
    """A plan written by ``rrps plan`` (DIR/plan.json), as a controller needs it.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    @mech_only
    reference : rrps.sim.control.Reference
        The piecewise motion, the forces (exact near each t_s: the Taylor series of
        each piece, as the planner computes them) and the crossing times.

    Raises
    ------
    rrps.errors.BadFile
        A file that is not such a plan.
    """
    import numpy as np

    from rrps import crossing as cr
    from rrps.planning.result import forces
    from rrps.planning.settings import SERIES_ORDER
    from rrps.rrps3.builtin import as_model
    from rrps.sim.control import Reference
    from rrps.trajectory import PiecewiseMotion

    try:
        d = json.loads(_read(path, "plan"))
        pw, names = d["piecewise"], d["piecewise"]["coordinates"]
        mech = _plan_mechanism(d, path)
        idx = [as_model(mech).coordinate_names.index(n) for n in names]
        n = len(d["knots"][0]["x"])
        coef = np.zeros((len(pw["coefficients"]), len(pw["coefficients"][0][0]), n))
        coef[:, 0, :] = np.asarray(d["knots"][0]["x"], float)
        for k, j in enumerate(idx):
            coef[:, :, j] = np.asarray([seg[k] for seg in pw["coefficients"]], float)
        motion = PiecewiseMotion(np.asarray(pw["breakpoints"], float), coef)
        bnd = d["boundary"] if isinstance(d["boundary"], list) else [d["boundary"]]
        t_s = tuple(float(b["t_s"]) for b in bnd)
    except (KeyError, TypeError, ValueError, IndexError, json.JSONDecodeError) as exc:
        raise BadFile(
            "plan", path, f"not a plan.json written by 'rrps plan' ({exc!s:.80})"
        ) from None
    series = {
        ts: tuple(
            cr.motion_taylor(mech, motion.segment(ts, side), ts, order=SERIES_ORDER)
            for side in (-1, 1)
        )
        + (bool(d["bounded"]),)
        for ts in t_s
    }

    def tau(t):
        return forces(mech, motion, np.asarray(t, float), series).tau

    return mech, Reference(mech, motion, tau, t_s, float(motion.t_end - motion.t_start))
