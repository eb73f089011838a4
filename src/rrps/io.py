"""File input and output: parameter files (TOML) and atomic writes.

The numeric core (model, kinematics, singularity, symbolic) never imports this module.
Every file is written to a temporary file in the target folder and renamed into place, so
an interrupted or failed run leaves no half-written output.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from rrps.model import InputError, Params

__all__ = ["LIMIT_KEYS", "TRAJECTORY_COLUMNS", "atomic_path", "finite_json", "json_text",
           "load_limits", "load_params", "load_trajectory", "write_json", "write_text"]


def load_params(path: str | os.PathLike) -> Params:
    """Parameters from a TOML file: the :class:`rrps.model.Params` field names as top-level
    keys or in a ``[params]`` table, SI units; missing keys keep Table 1's values.

    Example::

        a = 0.25     # m
        b = 0.125    # m
        m_p = 1.5    # kg
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"params = {str(p)!r} is out of range: cannot read ({exc.strerror})") from exc
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"params = {str(p)!r} is not valid TOML: {exc}") from exc
    if "params" in data and isinstance(data["params"], dict):
        extra = set(data) - {"params"}
        if extra:
            raise InputError(f"params key {sorted(extra)[0]!r} is out of range: put every key in [params]")
        data = data["params"]
    allowed = Params.field_names()
    for k, v in data.items():
        if k not in allowed:
            raise InputError(f"params key {k!r} is out of range: one of {', '.join(allowed)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{k} = {v!r} is out of range: a number")
    return Params(**data)


#: keys of a limits file and their units
LIMIT_KEYS = {"qd_max": "m/s", "qdd_max": "m/s^2", "tau_max": "N"}


def _toml(path: str | os.PathLike, field: str) -> dict:
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{field} = {str(p)!r} is out of range: cannot read "
                         f"({exc.strerror})") from exc
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{field} = {str(p)!r} is not valid TOML: "
                         f"{str(exc).splitlines()[0]}") from exc


def load_limits(path: str | os.PathLike):
    """Per-leg actuator limits from TOML for the planner (:class:`rrps.planning.Limits`).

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
        if len(vals) != 3 or not all(isinstance(a, (int, float)) and not isinstance(a, bool)
                                     and math.isfinite(a) and a > 0 for a in vals):
            raise InputError(f"limits {k} = {v!r} is out of range: a positive number or three "
                             f"({LIMIT_KEYS[k]})")
        out[k] = tuple(float(a) for a in vals)
    if not out:
        raise InputError(f"limits = {str(path)!r} is out of range: at least one of "
                         f"{', '.join(LIMIT_KEYS)}")
    return Limits(qd=out.get("qd_max"), qdd=out.get("qdd_max"), tau=out.get("tau_max"))


@contextmanager
def atomic_path(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success,
    delete it on error."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".tmp",
                               dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text(target: str | os.PathLike, text: str) -> Path:
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def finite_json(obj):
    """``obj`` with every non-finite float (NaN, inf) as None (JSON null), numpy scalars
    and arrays as plain numbers and lists: what RFC 8259 JSON can hold."""
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        return finite_json(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_text(obj) -> str:
    """Valid JSON (no NaN or Infinity: non-finite numbers are written as null)."""
    return json.dumps(finite_json(obj), indent=2, allow_nan=False)


def write_json(target: str | os.PathLike, obj) -> Path:
    return write_text(target, json_text(obj) + "\n")


TRAJECTORY_COLUMNS = ("t", "x1", "x2", "x3", "xd1", "xd2", "xd3", "xdd1", "xdd2", "xdd3")


def load_trajectory(path: str | os.PathLike):
    """A motion from CSV: columns t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3 (s; rad, or m for
    Config III's z; per s; per s^2), any order, extra columns ignored.

    Returns (t (N,), x, xd, xdd (N, 3)). Refuses missing columns, non-numbers, NaN or inf,
    and t not strictly increasing, naming the data row (1 = the first line after the header).
    """
    import csv

    import numpy as np

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"trajectory = {str(p)!r} is out of range: cannot read ({exc})") from exc
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise InputError(f"trajectory = {str(p)!r} is out of range: the file is empty")
    header = [h.strip() for h in rows[0]]
    for c in TRAJECTORY_COLUMNS:
        if c not in header:
            raise InputError(f"trajectory column {c!r} is missing: need "
                             f"{','.join(TRAJECTORY_COLUMNS)}")
    idx = [header.index(c) for c in TRAJECTORY_COLUMNS]
    data = []
    for r, row in enumerate(rows[1:], start=1):
        if not row or all(not v.strip() for v in row):
            continue
        vals = []
        for c, k in zip(TRAJECTORY_COLUMNS, idx):
            raw = row[k].strip() if k < len(row) else ""
            try:
                v = float(raw)
            except ValueError:
                raise InputError(f"trajectory row {r}: {c} = {raw!r} is out of range: a "
                                 "number") from None
            if not math.isfinite(v):
                raise InputError(f"trajectory row {r}: {c} = {raw} is out of range: a finite "
                                 "number")
            vals.append(v)
        if data and not vals[0] > data[-1][0]:
            raise InputError(f"trajectory row {r}: t = {vals[0]:g} is out of range: t must "
                             f"increase (previous {data[-1][0]:g})")
        data.append(vals)
    if len(data) < 2:
        raise InputError(f"trajectory = {str(p)!r} is out of range: at least two samples")
    a = np.array(data)
    return a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10]
