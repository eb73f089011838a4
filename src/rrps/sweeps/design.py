"""Design studies: metrics of one 3-(rR)PS design and sweeps over many on Dask.

A *design* is one alpha per leg, beta and the parameters that a sweep varies (a, b, the
masses, ...; the rest keep Table 1). A *grid* (:class:`Grid`, from a TOML file with
:func:`grid_from_dict`) is the cartesian product of the values given for each variable,
plus what to measure. The metrics of a design (:func:`design_metrics`), each a documented
function of it:

* ``workspace``: on the stated grid of output coordinates (ZXZ (phi, theta, psi) for
  Configurations I, II and mixed ones; (phi, theta, z) for Configuration III), the
  fraction of points that are reachable (every leg within [q_min, q_max]) and the fraction
  that are reachable and free of physical singularities with a clearance margin: the
  chart-free measure sigma_min / sigma_max of J (:func:`rrps.protocol.physical_measure`)
  above ``clearance`` (default 0.02: on Table 1's geometry it leaves out the 5-25 % of
  the grid nearest a physical singularity). The measure does not depend on the chart, so
  chart singularities (theta = 0 in ZXZ) do not count against a design;
* ``singular_points``: the physical singular points on the stated reference path (one per
  chart kind), their number and the first one's position;
* ``crossing``: the reference crossing through the path's physical singular point nearest
  its middle (one where the chart is regular if there is one) at the stated timing
  (knots s* - span, s*, s* + span at 0, T/2, T; span at most 0.8 of the distance to the
  next zero of det A on the path), planned with the default
  spline family (the convex planner; :data:`SWEEP_PLANNER` where it falls back to the
  NLP); its status (``proved_infeasible`` where the certificate proves that no monotone
  motion along the path crosses with bounded forces, or where the crossing conditions
  admit no motion through the point at all, :class:`rrps.errors.NoCrossing`; the proof
  in ``crossing_reason``), peak |tau|, the static lower bound, the certified lower bound
  and the gap;
* ``mass``: the mass of the moving parts, m_p + 3 (m_1 + m_2), kg.

:func:`sweep` runs the designs in chunks, on a Dask ``distributed.Client`` when given one
(a LocalCluster or a remote scheduler: the same code), and returns a pandas DataFrame,
one row per design, in grid order. Units: deg for the angles of designs and paths, m,
kg, N, s.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from rrps.errors import BadValue, InputError, NoCrossing
from rrps.protocol import MechanismModel
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, Mechanism, Params, moving_mass

__all__ = [
    "DESIGN_VARIABLES",
    "Design",
    "Grid",
    "METRICS",
    "SWEEP_PLANNER",
    "chunks",
    "design_metrics",
    "grid_from_dict",
    "sweep",
]

#: the metrics a grid may ask for
METRICS = ("workspace", "singular_points", "crossing", "mass")
#: the design variables besides alpha and beta: the Params fields a sweep may vary
DESIGN_VARIABLES = ("a", "b", "m_p", "m_1", "m_2", "t_p", "e_1", "e_2", "d_1", "d_2")
#: the planner's settings in a sweep: fewer starts than `rrps plan` (a design study
#: compares designs; `rrps plan` refines the chosen one)
SWEEP_PLANNER: dict[str, Any] = dict(
    candidates=24, starts=2, finals=1, maxiter=60, smooth_slack=0.0
)


@dataclass(frozen=True)
class Design:
    """One design: alpha per leg and beta (deg), and Params overrides (SI units)."""

    alphas_deg: tuple[float, float, float]
    beta_deg: float
    params: tuple[tuple[str, float], ...] = ()

    def mechanism(self) -> Mechanism:
        """The design as a :class:`rrps.rrps3.model.Mechanism` (InputError if it is not one)."""
        cfg = Configuration.per_leg(
            [math.radians(a) for a in self.alphas_deg], math.radians(self.beta_deg)
        )
        return Mechanism(Params(**dict(self.params)), cfg)

    def row(self) -> dict:
        """The design's columns: design_id, alpha_1..3, beta (deg), then each parameter."""
        d: dict[str, str | float] = {"design_id": self.design_id}
        d.update({f"alpha_{i + 1}": float(a) for i, a in enumerate(self.alphas_deg)})
        d["beta"] = float(self.beta_deg)
        d.update({k: float(v) for k, v in self.params})
        return d

    @property
    def design_id(self) -> str:
        """A stable name of the design (its values to 1e-9): the key of ``--resume``."""
        vals = [*self.alphas_deg, self.beta_deg] + [v for _, v in self.params]
        names = ["alpha_1", "alpha_2", "alpha_3", "beta"] + [k for k, _ in self.params]
        return ";".join(f"{n}={v:.9g}" for n, v in zip(names, vals))


@dataclass(frozen=True)
class Grid:
    """A sweep: the designs and what to measure on each.

    designs: the cartesian product, in order; metrics: a subset of :data:`METRICS`;
    workspace: {chart kind: ((lo, hi, n) per coordinate)} in deg, deg, deg (zxz) or deg,
    deg, m (tilt); clearance: the margin on the chart-free measure; paths: {chart kind:
    (index of the varied coordinate, lo, hi, fixed (3,))} in the CLI's units (deg, m);
    crossing: {'duration': s, 'span': in the path coordinate's unit, deg (m for z)};
    chunk: designs per task.
    """

    designs: tuple[Design, ...]
    metrics: tuple[str, ...] = METRICS
    workspace: dict = field(default_factory=lambda: dict(DEFAULT_WORKSPACE))
    clearance: float = 0.02
    paths: dict = field(default_factory=lambda: dict(DEFAULT_PATHS))
    crossing: dict = field(default_factory=lambda: {"duration": 2.0, "span": 20.0})
    chunk: int = 5


#: the default workspace grids (deg, and m for z)
DEFAULT_WORKSPACE: dict[str, tuple] = {
    "zxz": ((-180.0, 180.0, 9), (5.0, 60.0, 6), (-180.0, 180.0, 9)),
    "tilt": ((-180.0, 180.0, 9), (5.0, 60.0, 6), (0.15, 0.45, 7)),
}
#: the default reference paths: theta about the horizontal axis at phi = 60 deg (zxz;
#: psi = -60 makes it a pure tilt), theta at z = 0.338 m (tilt, the paper's Fig. 16)
DEFAULT_PATHS: dict[str, tuple] = {
    "zxz": (1, -80.0, 80.0, (60.0, 0.0, -60.0)),
    "tilt": (1, 5.0, 89.0, (0.0, 0.0, 0.33802)),
}


def _scale(kind: str) -> np.ndarray:
    """rad (or m) per CLI unit of each chart coordinate: deg, and m for the tilt chart's z."""
    return np.array([math.pi / 180, math.pi / 180, 1.0 if kind == "tilt" else math.pi / 180])


def _to_chart(kind: str, values) -> np.ndarray:
    """CLI units (deg; m for z of the tilt chart) to rad / m, shape (..., 3)."""
    return np.array(values, float) * _scale(kind)


def _workspace(mech: Mechanism, model: MechanismModel, spec, clearance: float) -> dict:
    """Reachable and singularity-free fractions of the workspace grid (module docstring);
    ``model`` is ``mech`` seen through the protocol."""
    from rrps.protocol import physical_measure
    from rrps.rrps3 import kinematics as kin

    kind = mech.config.chart_kind.value
    axes = [np.linspace(lo, hi, int(n)) for lo, hi, n in spec[kind]]
    X = _to_chart(kind, np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3))
    reach = np.all(kin.in_stroke(mech, kin.inverse_kinematics(mech, X)), axis=1)
    free = np.zeros(len(X), bool)
    if reach.any():
        free[reach] = physical_measure(model, X[reach]) > clearance
    return {
        "workspace_points": int(len(X)),
        "reachable_fraction": float(reach.mean()),
        "free_fraction": float(free.mean()),
    }


def _path_unit(mech: Mechanism, idx: int) -> float:
    """rad (or m) per CLI unit of the reference path's coordinate (:func:`_scale`)."""
    return float(_scale(mech.config.chart_kind.value)[idx])


def _reference_path(mech: Mechanism, paths: dict):
    """The design's reference path (rrps.singularity.LinePath) for its chart kind."""
    from rrps.singularity import LinePath

    kind = mech.config.chart_kind.value
    idx, lo, hi, fixed = paths[kind]
    unit = _path_unit(mech, idx)
    return LinePath(int(idx), lo * unit, hi * unit, tuple(_to_chart(kind, fixed)))


def _singular_points(mech: Mechanism, path) -> tuple[dict, list, list]:
    """The reachable physical singular points on the reference path: (columns, those
    points, the path coordinate of every zero of det A on it)."""
    from rrps.errors import SingularPose
    from rrps.rrps3 import kinematics as kin
    from rrps.singularity import find_singularities

    try:
        pts = find_singularities(mech, path)
    except SingularPose:
        return {"path_status": "singular_path", "n_physical": None, "first_physical": None}, [], []
    ok = [
        pt
        for pt in pts
        if pt.kind == "physical"
        and np.all(kin.in_stroke(mech, kin.inverse_kinematics(mech, np.array(pt.x))))
    ]
    first = float(ok[0].value / _path_unit(mech, path.index)) if ok else None
    return (
        {"path_status": "ok", "n_physical": len(ok), "first_physical": first},
        ok,
        [pt.value for pt in pts],
    )


#: the crossing's span is at most this fraction of the distance to the next zero of
#: det A on the path, so that its end knots stay clear of every other singularity
SPAN_GAP = 0.8
_NO_PLAN = {
    "peak_N": None,
    "static_lower_bound_N": None,
    "peak_over_lower_bound": None,
    "certified_bound_N": None,
    "gap_rel": None,
    "planning_s": None,
    "crossing_reason": None,
}


def _crossing(mech: Mechanism, path, points: list, zeros: list, spec: dict) -> dict:
    """The reference crossing through the path's middle physical singular point (module
    docstring): status, peak |tau|, its static lower bound and their ratio."""
    from rrps.planning import PlannerSettings, plan, single_dof_knots

    if not points:
        return {"crossing_status": "no_crossing", **_NO_PLAN}
    mid = 0.5 * (path.lo + path.hi)
    pt = min(points, key=lambda p: (p.chart_degenerate, abs(p.value - mid)))
    others = [abs(v - pt.value) for v in zeros if v != pt.value]
    span = min([spec["span"] * _path_unit(mech, path.index)] + [SPAN_GAP * g for g in others])
    T = float(spec["duration"])
    pos = [pt.value - span, pt.value, pt.value + span]
    kn = single_dof_knots(path.fixed, path.index, pos, [0.0, T / 2, T])
    t0 = time.perf_counter()
    try:
        pl = plan(mech, kn, [path.index], settings=PlannerSettings(**SWEEP_PLANNER))
    except NoCrossing as exc:  # the conditions admit no motion through the point
        return {
            **_NO_PLAN,
            "crossing_status": "proved_infeasible",
            "crossing_reason": str(exc),
            "planning_s": time.perf_counter() - t0,
        }
    except InputError as exc:  # the whole message, never cut: in crossing_reason
        return {**_NO_PLAN, "crossing_status": "refused", "crossing_reason": str(exc)}
    d = pl.to_dict()
    cert = d["certificate"] or {}
    status, reason = pl.status.value, None
    if status != "bounded" and cert.get("status") == "infeasible":
        status = "proved_infeasible"  # no monotone motion along the path crosses
        reason = cert.get("reason")
    return {
        "crossing_status": status,
        "peak_N": d["peak_N"],
        "static_lower_bound_N": d["static_lower_bound_N"],
        "peak_over_lower_bound": d["peak_over_lower_bound"],
        "certified_bound_N": cert.get("lower_bound_N"),
        "gap_rel": cert.get("gap_rel"),
        "planning_s": time.perf_counter() - t0,
        "crossing_reason": reason,
    }


def design_metrics(design: Design, grid: Grid) -> dict:
    """The metrics of one design (the module docstring defines each).

    Parameters
    ----------
    design : Design
    grid : Grid
        What to measure, and how (workspace grids, clearance, reference paths, timing).

    Returns
    -------
    dict
        One row: the design's columns (:meth:`Design.row`), ``status`` ('ok' or why the
        design is not a mechanism), and each metric's columns; None where a value does
        not exist (no crossing, an unbounded plan). Never NaN or inf.
    """
    row = design.row()
    try:
        mech = design.mechanism()
    except InputError as exc:
        return {**row, "status": f"invalid: {exc}"}
    row["status"] = "ok"
    row["configuration"] = mech.config.name
    if "mass" in grid.metrics:
        row["moving_mass_kg"] = moving_mass(mech.params)
    if "workspace" in grid.metrics:
        row.update(_workspace(mech, as_model(mech), grid.workspace, grid.clearance))
    if "singular_points" in grid.metrics or "crossing" in grid.metrics:
        path = _reference_path(mech, grid.paths)
        cols, pts, zeros = _singular_points(mech, path)
        row.update(cols)
        if "crossing" in grid.metrics:
            row.update(_crossing(mech, path, pts, zeros, grid.crossing))
    return {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()
    }


def _evaluate_chunk(designs: tuple[Design, ...], grid: Grid) -> list[dict]:
    """The rows of one chunk (a Dask task): with the process's kernels configured."""
    from rrps.runtime import configure

    configure()
    return [design_metrics(d, grid) for d in designs]


def chunks(designs, size: int) -> list[tuple[Design, ...]]:
    """``designs`` in consecutive chunks of ``size`` (the last may be shorter).

    Parameters
    ----------
    designs : sequence of Design
    size : int

    Returns
    -------
    list of tuple of Design
    """
    designs = tuple(designs)
    return [designs[i : i + size] for i in range(0, len(designs), size)]


def sweep(
    grid: Grid,
    client=None,
    skip=(),
    on_chunk: Callable | None = None,
    progress: Callable | None = None,
):
    """Evaluate every design of ``grid`` (:func:`design_metrics`), in chunks of ``grid.chunk``.

    Parameters
    ----------
    grid : Grid
    client : distributed.Client, optional
        Run the chunks on its workers (a LocalCluster or a remote scheduler); None: here.
        A worker that dies loses its running chunks, which the scheduler runs again
        elsewhere (Dask's own retry), so every design is computed.
    skip : collection of str
        design_ids already done (``--resume``): not computed again.
    on_chunk : callable, optional
        ``on_chunk(index, rows)`` as each chunk finishes (in completion order), e.g. to
        write it at once.
    progress : callable, optional
        ``progress(n)`` with the number of designs finished.

    Returns
    -------
    pandas.DataFrame
        One row per computed design, in grid order.
    """
    import pandas as pd

    order = {d.design_id: i for i, d in enumerate(grid.designs)}
    todo = [d for d in grid.designs if d.design_id not in set(skip)]
    parts = chunks(todo, grid.chunk)
    rows: list[dict] = []

    def done(k: int, part: list[dict]) -> None:
        rows.extend(part)
        if on_chunk is not None:
            on_chunk(k, part)
        if progress is not None:
            progress(len(part))

    if client is None:
        for k, c in enumerate(parts):
            done(k, _evaluate_chunk(c, grid))
    else:
        from distributed import as_completed

        futs = {client.submit(_evaluate_chunk, c, grid, pure=False): k for k, c in enumerate(parts)}
        for fut in as_completed(futs):
            done(futs[fut], fut.result())
    rows.sort(key=lambda r: order[r["design_id"]])
    return pd.DataFrame(rows)


def _values(name: str, v) -> list:
    """A design variable's values: a number, a list, or {start, stop, num} (linspace)."""
    if isinstance(v, dict):
        try:
            lo, hi, n = float(v["start"]), float(v["stop"]), int(v["num"])
        except (KeyError, TypeError, ValueError):
            raise BadValue(name, v, "a list of values or {start, stop, num}") from None
        if not (1 <= n <= 10000) or not (math.isfinite(lo) and math.isfinite(hi)):
            raise BadValue(name, v, "finite start and stop, num 1 to 10000")
        return list(np.linspace(lo, hi, n))
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise BadValue(name, v, "at least one value")
    return vals


def _alpha_triples(d: dict) -> list[tuple[float, float, float]]:
    """alpha = [shared values] or [[a1, a2, a3], ...], or alpha_1, alpha_2, alpha_3 each a
    list (their product); deg."""
    if "alpha" in d and any(f"alpha_{i}" in d for i in (1, 2, 3)):
        raise BadValue("alpha", d["alpha"], "either alpha or alpha_1..alpha_3, not both")
    if "alpha" in d:
        out = []
        for v in _values("alpha", d["alpha"]):
            t = tuple(v) if isinstance(v, list) else (v, v, v)
            if len(t) != 3 or not all(isinstance(a, (int, float)) and math.isfinite(a) for a in t):
                raise BadValue("alpha", v, "an angle or three (one per leg), deg")
            out.append((float(t[0]), float(t[1]), float(t[2])))
        return out
    per = [[float(a) for a in _values(f"alpha_{i}", d.get(f"alpha_{i}", [0.0]))] for i in (1, 2, 3)]
    return [(a, b, c) for a, b, c in itertools.product(*per)]


#: the most designs one grid may hold
MAX_DESIGNS = 100_000


def grid_from_dict(data: dict) -> Grid:
    """A :class:`Grid` from a sweep file's tables (``rrps sweep --grid``; see
    ``examples/sweep_small.toml``).

    Parameters
    ----------
    data : dict
        ``[design]``: alpha (deg; shared values, or [a1, a2, a3] triples; or alpha_1,
        alpha_2, alpha_3), beta (deg) and any of :data:`DESIGN_VARIABLES` (SI), each a
        number, a list or {start, stop, num}; ``[metrics]``: compute (a subset of
        :data:`METRICS`), clearance; ``[workspace.zxz]``, ``[workspace.tilt]``: each
        coordinate's [lo, hi, n]; ``[paths.zxz]``, ``[paths.tilt]``: vary, range [lo, hi],
        fixed [3 values]; ``[crossing]``: duration (s), span (deg); ``[sweep]``: chunk.

    Returns
    -------
    Grid

    Raises
    ------
    rrps.errors.BadValue
        An unknown key or a value out of range, naming it.
    """
    known = {"design", "metrics", "workspace", "paths", "crossing", "sweep"}
    for k in data:
        if k not in known:
            raise BadValue("sweep table", k, f"one of {', '.join(sorted(known))}")
    d = dict(data.get("design", {}))
    allowed = {"alpha", "alpha_1", "alpha_2", "alpha_3", "beta", *DESIGN_VARIABLES}
    for k in d:
        if k not in allowed:
            raise BadValue("design key", k, f"one of {', '.join(sorted(allowed))}")
    alphas = _alpha_triples(d)
    betas = [
        float(b) for b in _values("beta", d.get("beta", [math.degrees(math.atan(math.sqrt(2)))]))
    ]
    names = [k for k in DESIGN_VARIABLES if k in d]
    values = [[float(v) for v in _values(k, d[k])] for k in names]
    n = len(alphas) * len(betas) * math.prod(len(v) for v in values)
    if n > MAX_DESIGNS:
        raise BadValue("design", f"{n} designs", f"at most {MAX_DESIGNS}")
    designs = tuple(
        Design(a, b, tuple(zip(names, combo)))
        for a, b, combo in itertools.product(alphas, betas, itertools.product(*values))
    )
    return _grid_options(Grid(designs), data)


def _grid_options(grid: Grid, data: dict) -> Grid:
    """The metrics, workspace grids, paths, timing and chunk of a sweep file."""
    m = data.get("metrics", {})
    metrics = tuple(m.get("compute", METRICS))
    bad = [x for x in metrics if x not in METRICS]
    if bad or not metrics:
        raise BadValue("metrics.compute", bad or metrics, f"a list of {', '.join(METRICS)}")
    clearance = float(m.get("clearance", grid.clearance))
    if not (0.0 < clearance < 1.0):
        raise BadValue("metrics.clearance", clearance, "between 0 and 1 (a ratio)")
    ws = dict(grid.workspace)
    for kind, tab in data.get("workspace", {}).items():
        names = ("phi", "theta", "psi") if kind == "zxz" else ("phi", "theta", "z")
        if kind not in ("zxz", "tilt") or set(tab) != set(names):
            raise BadValue(
                f"workspace.{kind}",
                sorted(tab),
                "zxz: phi, theta, psi; tilt: phi, theta, z, each [lo, hi, n]",
            )
        ws[kind] = tuple(_axis(f"workspace.{kind}.{c}", tab[c]) for c in names)
    paths = dict(grid.paths)
    for kind, tab in data.get("paths", {}).items():
        paths[kind] = _path(kind, tab)
    cross = {**grid.crossing, **data.get("crossing", {})}
    if not (0.1 <= float(cross["duration"]) <= 60 and 0 < float(cross["span"]) <= 90):
        raise BadValue("crossing", cross, "duration 0.1 to 60 s, span 0 to 90 deg")
    chunk = data.get("sweep", {}).get("chunk", grid.chunk)
    if not (isinstance(chunk, int) and 1 <= chunk <= 1000):
        raise BadValue("sweep.chunk", chunk, "an integer 1 to 1000")
    return replace(
        grid,
        metrics=metrics,
        workspace=ws,
        clearance=clearance,
        paths=paths,
        crossing={k: float(v) for k, v in cross.items()},
        chunk=chunk,
    )


def _axis(name: str, v) -> tuple[float, float, int]:
    if not (
        isinstance(v, list)
        and len(v) == 3
        and all(isinstance(x, (int, float)) for x in v)
        and 1 <= v[2] <= 1000
    ):
        raise BadValue(name, v, "[lo, hi, n] with n 1 to 1000")
    return float(v[0]), float(v[1]), int(v[2])


def _path(kind: str, tab: dict) -> tuple:
    names = ("phi", "theta", "psi") if kind == "zxz" else ("phi", "theta", "z")
    try:
        idx = names.index(tab["vary"])
        lo, hi = (float(v) for v in tab["range"])
        fixed = tuple(float(v) for v in tab["fixed"])
    except (KeyError, ValueError, TypeError):
        raise BadValue(
            f"paths.{kind}",
            tab,
            f"vary (one of {', '.join(names)}), range [lo, hi], fixed [3 values]",
        ) from None
    if kind not in ("zxz", "tilt") or len(fixed) != 3 or not lo < hi:
        raise BadValue(f"paths.{kind}", tab, "zxz or tilt, lo < hi, three fixed values")
    return idx, lo, hi, fixed
