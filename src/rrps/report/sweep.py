"""A design sweep's folder (``rrps sweep``): results written as they arrive, resumed where
an interrupted sweep stopped, and the design maps page.

Layout of ``DIR``: ``grid.json`` (the sweep file's tables, to check a resume against),
``parts/part-*.parquet`` (one per finished chunk, each written to a temporary name and
renamed, so a part is whole or absent), and at the end ``results.parquet`` and
``results.csv`` (every design once, in grid order; empty cells where a value does not
exist), the design maps (PNG, SVG) and ``index.html``.
"""

from __future__ import annotations

import html
import json
import os
import time
from pathlib import Path

from rrps.atomic import immediate_path
from rrps.errors import BadFile, BadValue

__all__ = ["collect", "done_ids", "open_sweep", "pareto_front", "write_part", "write_results"]


def open_sweep(out: Path, tables: dict, resume: bool) -> set[str]:
    """Prepare ``out`` for a sweep; the design_ids already finished there.

    Parameters
    ----------
    out : Path
    tables : dict
        The sweep file's tables (kept as ``grid.json``).
    resume : bool
        Continue the sweep in ``out``. Without it a folder that holds parts is refused.

    Returns
    -------
    set of str

    Raises
    ------
    rrps.errors.BadValue
        ``out`` holds a sweep and resume is off, or holds another grid's sweep.
    """
    out = Path(out)
    parts = out / "parts"
    have = sorted(parts.glob("part-*.parquet")) if parts.is_dir() else []
    spec = json.dumps(tables, sort_keys=True)
    if have and not resume:
        raise BadValue("out", str(out), "a new folder, or --resume to continue its sweep")
    if resume and (out / "grid.json").exists() and (out / "grid.json").read_text() != spec:
        raise BadValue("resume", str(out), "the same sweep file as the run it resumes")
    parts.mkdir(parents=True, exist_ok=True)
    with immediate_path(out / "grid.json") as tmp:
        tmp.write_text(spec)
    return done_ids(out)


def done_ids(out: Path) -> set[str]:
    """The design_ids of every finished part in ``out``.

    Parameters
    ----------
    out : Path
        A sweep's folder.

    Returns
    -------
    set of str
    """
    import pyarrow.parquet as pq

    ids: set[str] = set()
    for f in sorted((Path(out) / "parts").glob("part-*.parquet")):
        ids.update(pq.read_table(f, columns=["design_id"]).column(0).to_pylist())
    return ids


def write_part(out: Path, rows: list[dict]) -> Path:
    """One finished chunk as ``parts/part-<time>-<pid>.parquet``, atomically.

    Parameters
    ----------
    out : Path
    rows : list of dict
        :func:`rrps.sweeps.design.design_metrics` rows.

    Returns
    -------
    Path
    """
    import pandas as pd

    path = Path(out) / "parts" / f"part-{time.time_ns()}-{os.getpid()}.parquet"
    with immediate_path(path) as tmp:
        pd.DataFrame(rows).to_parquet(tmp, index=False)
    return path


def collect(out: Path, order: list[str]):
    """Every part of ``out`` as one DataFrame in grid order, each design once.

    Parameters
    ----------
    out : Path
    order : list of str
        The grid's design_ids.

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    rrps.errors.BadFile
        A design in two parts, or one the grid does not hold.
    """
    import pandas as pd

    files = sorted((Path(out) / "parts").glob("part-*.parquet"))
    df = (
        pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
        if files
        else pd.DataFrame({"design_id": []})
    )
    pos = {d: i for i, d in enumerate(order)}
    if df["design_id"].duplicated().any() or not df["design_id"].isin(list(pos)).all():
        raise BadFile("out", str(out), "parts from one sweep, each design once")
    return df.sort_values("design_id", key=lambda c: c.map(pos)).reset_index(drop=True)


def pareto_front(df, x: str = "free_fraction", y: str = "peak_N"):
    """The designs no other beats on both: a larger ``x`` and a smaller ``y``.

    Parameters
    ----------
    df : pandas.DataFrame
    x, y : str
        Columns: maximised, minimised.

    Returns
    -------
    pandas.DataFrame
        The front, by increasing ``x``; rows with either value missing are left out.
    """
    d = df.dropna(subset=[x, y]).sort_values([x, y], ascending=[False, True])
    best, keep = float("inf"), []
    for i, v in zip(d.index, d[y]):
        if v < best:
            keep.append(i)
            best = v
    return d.loc[keep].sort_values(x)


#: units of the design variables on the maps
UNITS = {
    "alpha": "deg, per leg",
    "alpha_1": "deg",
    "alpha_2": "deg",
    "alpha_3": "deg",
    "beta": "deg",
    "a": "m",
    "b": "m",
    "m_p": "kg",
    "m_1": "kg",
    "m_2": "kg",
    "t_p": "m",
    "e_1": "m",
    "e_2": "m",
    "d_1": "m",
    "d_2": "m",
}
#: the metrics drawn as maps, where the sweep computed them
MAP_METRICS = ("free_fraction", "peak_N", "moving_mass_kg")


def _with_alpha(df):
    """The results with an ``alpha`` column: the per-leg triple as one label ('0,90,90')."""
    d = df.copy()
    d["alpha"] = [
        ",".join(f"{v:g}" for v in r) for r in zip(d["alpha_1"], d["alpha_2"], d["alpha_3"])
    ]
    return d


#: at most this many alpha triples are one categorical variable on the maps; more (a
#: product of per-leg lists) are shown leg by leg, alpha_1, alpha_2, alpha_3
MAX_ALPHA_LABELS = 12
#: at most this many pairs of variables are mapped per metric
MAX_PAIRS = 10


def _varied(df) -> list[str]:
    """The design variables that take more than one value in the sweep (alpha as one
    label, or leg by leg when it takes more than MAX_ALPHA_LABELS triples)."""
    legs = "alpha" in df and df["alpha"].nunique() > MAX_ALPHA_LABELS
    skip = {"alpha"} if legs else {"alpha_1", "alpha_2", "alpha_3"}
    return [v for v in UNITS if v in df and v not in skip and df[v].nunique() > 1]


def write_results(out: Path, df) -> list[Path]:
    """results.parquet and results.csv, the design maps and the Pareto front (PNG, SVG),
    and ``index.html``.

    Parameters
    ----------
    out : Path
    df : pandas.DataFrame
        :func:`collect`.

    Returns
    -------
    list of Path
    """
    import itertools

    from rrps import plotting as pl
    from rrps.atomic import atomic_path, write_text

    out = Path(out)
    files = [out / "results.parquet", out / "results.csv"]
    with atomic_path(files[0]) as tmp:  # like the figures: renamed when the command ends
        df.to_parquet(tmp, index=False)
    write_text(files[1], df.to_csv(index=False, na_rep=""))
    d = _with_alpha(df[df["status"] == "ok"])
    figs = []
    for metric in (m for m in MAP_METRICS if m in d and d[m].nunique() > 1):
        for xv, yv in itertools.islice(itertools.combinations(_varied(d), 2), MAX_PAIRS):
            base = out / f"map_{metric}_{xv}_{yv}"
            files += pl.save_figure(pl.plot_design_map(d, metric, xv, yv, UNITS), base)
            figs.append((base.name + ".png", f"{metric} over {xv} and {yv}"))
    if {"free_fraction", "peak_N"} <= set(d) and d["peak_N"].notna().any():
        files += pl.save_figure(pl.plot_pareto(d, pareto_front(d)), out / "pareto")
        figs.append(("pareto.png", "peak |tau| against the singularity-free fraction"))
    files.append(write_text(out / "index.html", _page(df, d, figs)))
    return files


def _best_table(d) -> str:
    """The ten best designs among those that meet the goal, a bounded crossing of their
    reference path: the largest singularity-free fraction, then the lowest peak."""
    e = html.escape
    if "crossing_status" in d:
        d = d[d["crossing_status"] == "bounded"]
    if not len(d):
        return "<p>No design crosses its reference path with bounded forces.</p>"
    keys = [k for k in ("free_fraction", "peak_N") if k in d]
    top = d.sort_values(keys, ascending=[False, True][: len(keys)]).head(10) if keys else d.head(10)
    cols = [
        c
        for c in (
            "alpha",
            "beta",
            "a",
            "b",
            "m_p",
            "configuration",
            "free_fraction",
            "reachable_fraction",
            "n_physical",
            "crossing_status",
            "peak_N",
            "static_lower_bound_N",
            "moving_mass_kg",
        )
        if c in top
    ]
    fmt = lambda v: (
        "-"
        if v is None or (isinstance(v, float) and v != v)
        else f"{v:.4g}"
        if isinstance(v, float)
        else str(v)
    )
    rows = "".join(
        "<tr>" + "".join(f"<td>{e(fmt(r[c]))}</td>" for c in cols) + "</tr>"
        for _, r in top.iterrows()
    )
    return "<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in cols) + f"</tr>{rows}</table>"


def _page(df, d, figs) -> str:
    e = html.escape
    bad = int((df["status"] != "ok").sum())
    imgs = "".join(
        f'<figure><img src="{e(f)}" alt="{e(c)}"><figcaption>{e(c)}</figcaption></figure>'
        for f, c in figs
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>rrps design sweep</title>
<style>body{{font-family:sans-serif;max-width:1400px;margin:auto;padding:1em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #aaa;padding:3px 6px;font-size:90%}}
.figs{{display:grid;gap:12px;grid-template-columns:repeat(auto-fill,minmax(min(420px,100%),1fr))}}
figure{{margin:0}}img{{width:100%}}</style></head><body>
<h1>rrps design sweep</h1>
<p>{len(df)} designs ({bad} not a mechanism: dependent axes or out of range), varied:
{e(", ".join(_varied(d)) or "none")}. Data: <a href="results.csv">results.csv</a>,
<a href="results.parquet">results.parquet</a>. Each map cell is the best design with those
two values (largest fraction, lowest force or mass) over the variables it does not show.</p>
<h2>Best designs (of those with a bounded crossing)</h2>{_best_table(d)}
<h2>Design maps</h2><div class="figs">{imgs}</div>
</body></html>
"""
