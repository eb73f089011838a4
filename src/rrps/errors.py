"""Everything a user can get wrong, as one family of exceptions (the CLI's exit codes).

Every error a user can cause is an :class:`InputError`: the CLI prints it as one line on
stderr, ``rrps: error: ...``, and exits 2. The message names the field, the value and the
allowed range. A computation that ran and failed its own check is :class:`CheckFailed`
(exit 3). Any other exception is a defect in rrps.

===================== ======================================================
class                 raised for
===================== ======================================================
:class:`BadValue`     a number, name or list outside its allowed range
:class:`Unreachable`  a pose whose legs the actuators cannot reach (leg, stroke)
:class:`SingularPose` a pose on a singularity where the answer is unbounded (kind)
:class:`BadFile`      an input file that cannot be read or parsed (row, column)
:class:`Unwritable`   an output path that cannot be written (path, reason)
===================== ======================================================

:class:`NoCrossing` is a :class:`CheckFailed`: the planner's proof that no motion along a
path crosses its singularity with bounded forces.

This module is plain Python: the numeric core imports it without side effects.
"""

from __future__ import annotations

import math

__all__ = [
    "BadFile",
    "BadValue",
    "CheckFailed",
    "InputError",
    "NoCrossing",
    "SingularPose",
    "Unreachable",
    "Unwritable",
    "one_line",
    "shown",
]

#: longest value (and path) quoted in a message, characters (longer ones are cut)
SHOWN_CHARS = 60
PATH_CHARS = 240


def shown(value, limit: int = SHOWN_CHARS) -> str:
    """A value as an error message quotes it.

    Parameters
    ----------
    value : object
    limit : int
        The longest text shown, characters.

    Returns
    -------
    str
        Floats to 10 significant digits (15 where 10 would round them onto another
        value), text in quotes, anything longer than ``limit`` cut.
    """
    if isinstance(value, float):
        text = f"{value:.10g}" if math.isfinite(value) else str(value)
        if math.isfinite(value) and float(text) != value:
            text = f"{value:.15g}"  # 89.99999999999, not 90
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 4] + "...'"


def one_line(text: str) -> str:
    """Text on one line.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
        Whitespace runs, newlines included, become one space.
    """
    return " ".join(str(text).split())


class InputError(ValueError):
    """A user-supplied value, pose, file or path is not allowed (CLI exit 2).

    The message is one line naming the field and what is allowed; ``field`` is the field's
    name where there is one.
    """

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(one_line(message))
        self.field = field


class BadValue(InputError):
    """``field = value`` is outside ``allowed`` (a range, a list of names, a form)."""

    def __init__(self, field: str, value, allowed: str) -> None:
        super().__init__(f"{field} = {shown(value)} is out of range: {allowed}", field)
        self.value = value
        self.allowed = allowed


class Unreachable(InputError):
    """A pose (``where``) that needs leg ``leg`` (1-n) to be ``length`` long (``unit``: m for
    legs, rad for a revolute ``joint``), outside the stroke [q_min, q_max]."""

    def __init__(
        self,
        where: str,
        leg: int,
        length: float,
        q_min: float,
        q_max: float,
        unit: str = "m",
        joint: str = "leg",
    ) -> None:
        what = "length" if unit == "m" else "angle"
        super().__init__(
            f"{where}: {joint} {leg} {what} {length:.4g} {unit} is outside the "
            f"stroke [{q_min:g}, {q_max:g}] {unit} (params q_min, q_max)",
            "stroke",
        )
        self.leg, self.length = leg, length


class SingularPose(InputError):
    """A pose (``where``) on a singularity of kind ``kind`` ('physical' or 'chart') where
    the quantity asked for is unbounded or undefined."""

    def __init__(self, where: str, kind: str, detail: str) -> None:
        super().__init__(f"{where} is a {kind} singularity: {detail}", "pose")
        self.kind = kind


class BadFile(InputError):
    """An input file ``field = path`` that cannot be used: ``reason`` for the file, or,
    with ``column`` and ``value``, the cell's allowed range; ``row`` is the data row
    (1 = the first line after a header)."""

    _NO_VALUE = object()

    def __init__(
        self,
        field: str,
        path,
        reason: str,
        row: int | None = None,
        column: str | None = None,
        value=_NO_VALUE,
    ) -> None:
        head = f"{field} = {shown(str(path), PATH_CHARS)}" + (f", row {row}" if row else "")
        if column is not None and value is not self._NO_VALUE:
            msg = f"{head}: {column} = {shown(value)} is out of range: {reason}"
        else:
            msg = f"{head}: {reason}"
        super().__init__(msg, field)
        self.row, self.column = row, column


class Unwritable(InputError):
    """An output path that cannot be written, and why."""

    def __init__(self, field: str, path, reason: str) -> None:
        super().__init__(
            f"{field} = {shown(str(path), PATH_CHARS)} cannot be written: {reason}", field
        )
        self.path = path


class CheckFailed(RuntimeError):
    """A computation ran and failed its check (CLI exit 3). One line saying what."""

    def __init__(self, message: str) -> None:
        super().__init__(one_line(message))


class NoCrossing(CheckFailed):
    """A proof that no motion along the path asked for crosses its singularity with bounded
    forces (CLI exit 3): the crossing conditions there admit no motion that moves through
    it. ``certificate`` holds the proof as a plan's certificate would (status
    'infeasible', reason)."""

    def __init__(self, message: str, certificate: dict) -> None:
        super().__init__(message)
        self.certificate = dict(certificate)
