"""The commands of studies: ``sweep`` and ``reproduce``."""

from __future__ import annotations

import os
from pathlib import Path

import click

from rrps.cli.app import _cluster_options, _emit, main
from rrps.cli.planning import _with_progress
from rrps.rrps3.model import Params

__all__ = []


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
@_cluster_options(
    None,
    "Worker processes of the LocalCluster [default: the machine's cores]; 1 runs in this process.",
    "Run on the Dask scheduler at this address (tcp://host:port) instead.",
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
        + f"\n  files: {', '.join(str(f) for f in files)}"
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
        f"report: {done.page}"
        + (
            " (from the results cache: nothing that makes it "
            "changed; --no-cache computes it afresh)"
            if done.from_cache
            else ""
        )
    )
