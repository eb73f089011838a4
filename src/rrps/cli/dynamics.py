"""The commands of forces and MuJoCo: ``dynamics``, ``verify`` and ``export-mjcf``."""

from __future__ import annotations

import math
from pathlib import Path

import click
import numpy as np

from rrps.cli.app import (
    VERIFY_MAX_S,
    _emit,
    _force_unit,
    _label,
    _mech_options,
    _mechanism,
    _parse_x,
    _q_unit,
    main,
)
from rrps.errors import BadValue, CheckFailed

__all__ = []


# --------------------------------------------------------------------------- dynamics
def _trajectory(model, path: str):
    """(t, x, xd, xdd) of a trajectory file, refused outside the stroke or at a physical
    singularity (``model``: the command line's MechanismModel)."""
    from rrps.errors import SingularPose
    from rrps.inputs import load_trajectory
    from rrps.protocol import physical_measure
    from rrps.singularity import RANK_TOL

    t, x, xd, xdd = load_trajectory(path, len(model.coordinate_names))
    model.check_stroke(x, "trajectory row {row}: the sample is outside the workspace")
    phys = np.nonzero(~(physical_measure(model, x) > RANK_TOL))[0]
    if len(phys):
        raise SingularPose(
            f"trajectory row {int(phys[0]) + 1} (t = {t[phys[0]]:g} s)",
            "physical",
            "the force there is a limit that samples of x, x-dot "
            "and x-ddot cannot give; sample around it, or plan the crossing "
            "with 'rrps plan'",
        )
    return t, x, xd, xdd


_trajectory_option = click.option(
    "--trajectory",
    "traj_file",
    required=True,
    type=click.Path(dir_okay=False),
    help="CSV: t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3 (s; rad or m; per s; per s^2).",
)


@main.command(
    short_help="Actuator forces along a motion (inverse dynamics).",
    help="Actuator forces (Lagrangian inverse dynamics, paper Eqs. 10-13) along a "
    "motion. IN.csv columns t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3 in SI units "
    "and radians (the Python API's units); OUT.csv columns "
    "t,q1,q2,q3,qd1,qd2,qd3,qdd1,qdd2,qdd3,tau1,tau2,tau3 (m, m/s, m/s^2, N).",
)
@_mech_options
@_trajectory_option
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False))
def dynamics(config, alpha, beta, chart, params, mechanism, traj_file, out_file):
    from rrps.atomic import check_output, write_text

    check_output(out_file)
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    t, x, xd, xdd = _trajectory(mech, traj_file)
    res = mech.inverse_dynamics(x, xd, xdd, t=t)
    bad = np.nonzero(~np.all(np.isfinite(res.tau), axis=1))[0]
    if len(bad):  # not reached: _trajectory refuses physical singularities (kept as a guard)
        raise CheckFailed(f"trajectory row {int(bad[0]) + 1}: tau is not finite")
    write_text(out_file, res.to_csv())
    click.echo(
        f"{out_file}: {len(t)} samples, max |tau| = "
        f"{np.round(np.max(np.abs(res.tau), axis=0), 4).tolist()} {_force_unit(mech)}"
    )


@main.command(
    short_help="Check rrps' forces against MuJoCo.",
    help="Check rrps' forces against MuJoCo: the inverse check (per-leg mean "
    "absolute and maximum error) and a forward simulation driven open loop by "
    "rrps' forces, which passes when it stays within --tol-q and --tol-r of the "
    "planned motion (exit 3 when it does not, with the open-loop growth rate "
    "that explains it); writes the force overlay and the tracking figure. "
    "Trajectory columns as for 'rrps dynamics'.",
)
@_mech_options
@_trajectory_option
@click.option(
    "--out",
    "out_dir",
    default="rrps-verify",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Folder for the figure and CSV.",
)
@click.option(
    "--tol-q",
    type=click.FloatRange(min=0, min_open=True, max=1.0),
    default=1e-3,
    show_default=True,
    help="Forward check: largest leg drift, m (rad for revolute actuators).",
)
@click.option(
    "--tol-r",
    "tol_r",
    type=click.FloatRange(min=0, min_open=True, max=math.pi),
    default=0.01,
    show_default=True,
    help="Forward check: largest rotation error, rad.",
)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def verify(
    config, alpha, beta, chart, params, mechanism, traj_file, out_dir, tol_q, tol_r, as_json
):
    from rrps.atomic import check_output
    from rrps.report import verify_report

    check_output(out_dir, folder=True)
    for name, v, hi in (("tol-q", tol_q, "1 m"), ("tol-r", tol_r, "pi rad")):
        if not math.isfinite(v):
            raise BadValue(name, v, f"a number in (0, {hi}]")
    mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    t, x, xd, xdd = _trajectory(mech, traj_file)
    if t[-1] - t[0] > VERIFY_MAX_S:
        raise BadValue(
            "trajectory duration",
            float(t[-1] - t[0]),
            f"at most {VERIFY_MAX_S:g} s for 'rrps verify' (the forward run takes steps of 1e-4 s)",
        )
    out = verify_report(mech, t, x, xd, xdd, Path(out_dir), tol_q=tol_q, tol_R=tol_r)
    from rrps.atomic import finite_json

    if finite_json(out) != out:
        raise CheckFailed(
            "MuJoCo's run gave non-finite forces or drift (it diverged): "
            "the motion cannot be checked as given"
        )
    fw = out["forward"]
    rate = fw["open_loop_growth_rate_1_s"]
    rate = float("nan") if rate is None else rate  # None: every sample checked is singular
    text = "\n".join(
        [
            f"{_label(mech)}: {len(t)} samples",
            f"inverse: mean |tau_rrps - tau_mujoco| per actuator = "
            f"{[f'{v:.3e}' for v in out['inverse']['mae_N']]} {_force_unit(mech)}, max = "
            f"{[f'{v:.3e}' for v in out['inverse']['max_N']]} {_force_unit(mech)}",
            f"forward ({out['forward']['integrator']}, dt = {out['forward']['timestep_s']:g} s, "
            f"{out['forward']['duration_s']:g} s): drift q {out['forward']['drift_q_m']:.3e} "
            f"{_q_unit(mech)}, p {out['forward']['drift_p_m']:.3e} m, R "
            f"{out['forward']['drift_R_rad']:.3e} rad: {'pass' if fw['passed'] else 'FAIL'} "
            f"(tolerances {tol_q:g} {_q_unit(mech)}, {tol_r:g} rad); "
            f"open-loop growth rate up to {rate:.3g} 1/s",
            # a failed check writes nothing (exit 3): list files only when they stay
            f"figures: {out['files'][0]}, {out['files'][2]}"
            if fw["passed"]
            else "files: none (the check failed, exit 3)",
        ]
    )
    _emit(out, as_json, text)
    if not fw["passed"]:
        raise CheckFailed(
            f"forward check failed: drift q {fw['drift_q_m']:.3g} {_q_unit(mech)} (tolerance "
            f"{tol_q:g} {_q_unit(mech)}), "
            f"R {fw['drift_R_rad']:.3g} rad (tolerance {tol_r:g} rad)"
            + (
                f"; the open-loop dynamics along this motion are unstable (errors grow like "
                f"exp({rate:.3g} t), physics, see docs/commands.md): "
                "open-loop forces cannot hold it"
                if rate > 1
                else ""
            )
        )


@main.command(
    short_help="Write the MuJoCo model (MJCF).",
    name="export-mjcf",
    help="Write the MuJoCo model (MJCF) of the mechanism, "
    "assembled at a reference pose, for MuJoCo's viewer.",
)
@_mech_options
@click.option(
    "--x",
    "x_text",
    default=None,
    help="Reference pose (CLI units); default theta = 17.19 deg (III: z = 0.3 m).",
)
@click.option("--out", "out_file", required=True, type=click.Path(dir_okay=False))
def export_mjcf(config, alpha, beta, chart, params, mechanism, x_text, out_file):
    from rrps.atomic import check_output, write_text
    from rrps.protocol import simulated

    check_output(out_file)
    model = mech = _mechanism(config, alpha, beta, chart, params, mechanism)
    b = simulated(model).mujoco()
    x = b.default_reference() if x_text is None else _parse_x(mech, x_text)
    model.check_stroke(
        x[None],
        f"x = {x_text!r} is unreachable"
        if x_text
        else "the default reference pose is unreachable (give --x)",
    )
    write_text(out_file, b.mjcf(x))
    click.echo(out_file)
