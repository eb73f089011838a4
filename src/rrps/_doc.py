"""Shared numpydoc entries: the parameters many functions take, defined once.

A docstring line ``@name`` (or ``@a,b``) is replaced by the entries of :data:`ENTRIES`
(``@@a,b``: the Parameters header and the entries), indented like it (scipy's ``doccer``
does the same with ``%(name)s``). :func:`shared` does it at import; ``help()``, Sphinx and
the docstring test see the filled text.
"""

from __future__ import annotations

__all__ = ["ENTRIES", "shared"]

#: name -> (the parameter line, its description lines)
ENTRIES = {
    "mech": ("mech : Mechanism", "Parameters and configuration."),
    "model": (
        "mech : Mechanism or MechanismModel",
        "The mechanism (:func:`rrps.rrps3.builtin.as_model`).",
    ),
    "x": (
        "x : array_like, shape (..., 3)",
        "Output coordinates: (phi, theta, psi) rad in Configurations I and II,",
        "(phi, theta, z) rad, rad, m in III.",
    ),
    "x1": ("x : array_like, shape (3,)", "One pose (rad; m for Config III's z)."),
    "xN": ("x : array_like, shape (N, 3)", "Poses (rad; m for Config III's z)."),
    "motion": (
        "x, xd, xdd : array_like, shape (N, 3)",
        "A motion's samples (rad, m; per s; per s^2).",
    ),
    "xdd": (
        "x, xd, xdd : array_like, shape (N, 3)",
        "Output coordinates and their first and second time derivatives (rad, m; per",
        "s; per s^2).",
    ),
    "plan": ("pl : rrps.planning.Plan", "A planned crossing."),
    "theta": ("theta : array_like", "rad."),
    "site": ("site : Site", "A knot on det A = 0."),
    "jet": ("jet : ndarray, shape (m + 1, 3)", "x and its derivatives at the site (nan = free)."),
    "rule": ("rule : {'general', 'paper'}", "The crossing rule."),
    "duration": ("duration : float", "The motion's duration T, s (scales the residuals)."),
    "tol_rank": (
        "tol : Tolerances, optional",
        "``tol.rank``: :func:`physical_measure` below it is physical; default",
        ":data:`rrps.defaults.TOLERANCES`.",
    ),
    "mech_only": ("mech : Mechanism",),
    "field": ("field : str", "The option the path came from, named in errors."),
    "n_theta": ("n : int", "Sample points over theta in [-pi, pi]."),
    "tol_entry": ("tol : float", "Relative difference below which an entry agrees."),
}


def shared(fn):
    """Fill a function's ``@name`` lines from :data:`ENTRIES`.

    Parameters
    ----------
    fn : callable
        A function (or class) whose docstring has ``@name`` lines.

    Returns
    -------
    callable
        ``fn``, its ``__doc__`` filled.

    Raises
    ------
    KeyError
        An ``@name`` that :data:`ENTRIES` does not define.
    """
    out = []
    for line in (fn.__doc__ or "").split("\n"):
        key = line.strip()
        if not key.startswith("@"):
            out.append(line)
            continue
        ind = line[: len(line) - len(line.lstrip())]
        if key.startswith("@@"):  # the section header too
            out += [ind + "Parameters", ind + "----------"]
        for name in key.lstrip("@").split(","):
            head, *body = ENTRIES[name]
            out.append(ind + head)
            out += [ind + "    " + text for text in body]
    fn.__doc__ = "\n".join(out)
    return fn
