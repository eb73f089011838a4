"""rrps' defaults in one place: the numerical tolerances (:class:`Tolerances`, one
documented record that every check reads), the figure formats and the XLA options of the
built-in kernels."""

from __future__ import annotations

import os
from dataclasses import dataclass

from rrps.errors import InputError

__all__ = ["FIGURE_FORMATS", "TOLERANCES", "Tolerances", "XLA_OPTIONS", "figure_formats"]

#: XLA's options for the built-in kernels (jax.jit's ``compiler_options``, so the user's
#: own JAX code is left as it is): the CPU back end's classic LLVM fusion emitters instead
#: of its newer MLIR ones: shorter compiles and faster kernels, the values the same to
#: rounding (``python benchmarks/bench_compile.py`` measures both against XLA's defaults).
#: Described mechanisms (:mod:`rrps.described.generic`) keep XLA's defaults: the option
#: changes their rounding, and an NLP plan's local optimum with it.
XLA_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


@dataclass(frozen=True)
class Tolerances:
    """Every numerical tolerance rrps judges by (dimensionless unless a unit is given).

    The modules read their defaults from :data:`TOLERANCES` (``rrps.singularity.RANK_TOL``
    is ``TOLERANCES.rank``, and so on); functions that take ``tol=`` accept a
    ``dataclasses.replace(TOLERANCES, ...)`` to override them for one call.

    Singularities (:mod:`rrps.singularity`, :mod:`rrps.planning`, :mod:`rrps.rrps3.dynamics`):

    * rank: sigma_min / sigma_max below which J (or A, or E) is rank-deficient; a zero of
      det A is physical when J's is below it (:func:`rrps.protocol.is_physical`, the one
      test, used for the paths, the planner's knots and the zeros found on its motions).
    * cluster: zeros of det A closer than this fraction of the path's half-length are one
      (:func:`rrps.singularity.scan_zeros`, the one zero scanner).
    * chart_free_below: sigma ratio of A below which tau comes from the chart-free form.
    * snap: a knot within this distance (rad or m, times the model's ``taylor_scale``,
      :func:`rrps.crossing.taylor_scale`) of a zero of det A is put on it.

    Crossing conditions (:mod:`rrps.crossing`):

    * zero_rel: Taylor coefficients below this fraction of the largest are zero.
    * met_rel: a condition is met below this fraction of the weight times T^(k - j).

    Closed-loop verdicts (:mod:`rrps.sim.verify`, :mod:`rrps.report`), SI units:

    * track_q (m): leg tracking; branch_p (m), branch_r (rad): the platform on its planned
      branch; gap (m): a connect constraint open; at_ts_q (m), at_ts_deg (deg): the errors
      at t_s the report calls a tracked crossing.
    * force_ratio: the applied forces' peak may be at most this multiple of the plan's
      (a run that tracks with actuator forces many times those planned is not one a
      robot can follow: its drives saturate first). Measured with the crossing law: a
      single 1 ms command of 3.2 x the plan's peak at t_s on the paper's Config I
      crossing (26 N against 8.3 N, no model error), 52 x (2.5 kN) on the docs' tripod
      with 0.5 mm of geometry error; 10 flags the second and not the first. A lab sets
      it from its drives' margin (``rrps simulate --force-ratio``).
    """

    rank: float = 1e-7
    cluster: float = 0.05
    chart_free_below: float = 1e-6
    snap: float = 0.005
    zero_rel: float = 1e-9
    met_rel: float = 1e-7
    track_q: float = 1e-3
    branch_p: float = 5e-3
    branch_r: float = 0.05
    gap: float = 1e-3
    at_ts_q: float = 1e-4
    at_ts_deg: float = 0.1
    force_ratio: float = 10.0

    def __post_init__(self):
        for name, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and 0 < v < float("inf")):
                from rrps.errors import BadValue

                raise BadValue(name, v, "a finite tolerance > 0")


#: the defaults every module reads
TOLERANCES = Tolerances()

#: the formats a figure may be saved in ($RRPS_FIGURE_FORMATS, comma-separated; PNG always:
#: the report shows it)
FIGURE_FORMATS = ("png", "svg", "pdf")


def figure_formats(raw: str | None = None, field: str = "RRPS_FIGURE_FORMATS") -> tuple[str, ...]:
    """The formats every figure is saved in: ``raw``, or $RRPS_FIGURE_FORMATS (default
    ``png,svg``).

    Parameters
    ----------
    raw : str, optional
        Comma-separated formats (a command's option).
    field : str
        The option or variable named in an error.

    Returns
    -------
    tuple of str
        In the order of :data:`FIGURE_FORMATS`.

    Raises
    ------
    InputError
        A value that is not a comma-separated list of FIGURE_FORMATS with png in it.
    """
    if raw is None:
        raw = os.environ.get("RRPS_FIGURE_FORMATS", "png,svg")
    asked = {v.strip().lower() for v in raw.split(",") if v.strip()}
    if "png" not in asked or not asked <= set(FIGURE_FORMATS):
        raise InputError(
            f"{field} = {raw!r} is out of range: png, optionally "
            f"with {', '.join(FIGURE_FORMATS[1:])} (comma-separated)",
            field,
        )
    return tuple(f for f in FIGURE_FORMATS if f in asked)
