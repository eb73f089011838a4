"""CSV text of a numeric table: the one writer behind every ``to_csv`` and data file."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence

__all__ = ["csv_text", "plotting"]


def csv_text(columns: Sequence[str], rows: Iterable[Iterable[float]], digits: int = 12) -> str:
    """CSV text: a header, then one line per row.

    Parameters
    ----------
    columns : sequence of str
    rows : iterable of iterables of float
    digits : int
        Significant digits ('%.{digits}g').

    Returns
    -------
    str
        A non-finite value (an unbounded force at a singular instant) is an empty cell:
        no file rrps writes holds 'nan' or 'inf'.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([f"{float(v):.{digits}g}" if math.isfinite(float(v)) else "" for v in row])
    return buf.getvalue()


def plotting():
    """The plotting back end, :mod:`rrps.plotting`, imported when a result record's
    ``plot()`` is first called.

    The records (a plan, an inverse-dynamics run, a map) sit in the numeric core, which
    does not import plotting: their ``plot()`` asks for the back end here, by name, at
    call time (as pandas' ``DataFrame.plot`` asks for its plotting back end), so that
    importing the core never loads matplotlib.

    Returns
    -------
    module
    """
    import importlib

    return importlib.import_module("rrps.plotting")
