"""The report's table: each statement of the paper beside rrps' value, its verdict and
the summary of agreeing and differing statements (rows from the typed results of
:mod:`rrps.report.reproduction`)."""

from __future__ import annotations

import math

import numpy as np

from rrps.report import reproduction as rp
from rrps.rrps3.model import Params

__all__ = ["FINDINGS", "statement_summary", "success_text", "summary_lines"]


def _deg(v: float) -> str:
    return f"{math.degrees(v):.4f} deg"


def _points_text(points) -> str:
    if not points:
        return "none"
    return "; ".join(f"theta = {_deg(p.value)} ({p.kind}, order {p.order})" for p in points)


#: the kinds of difference from the paper, most important first: the run's summary lists
#: the first rows of the first five kinds found
FINDINGS = (
    "boundary values",
    "unmentioned",
    "chart only",
    "bounded before",
    "polynomial path",
    "printed entry",
    "gravity",
    "continuous",
    "effort",
    "simulator",
    "crossing",
)


def _finding(differs: bool, kind: str, headline: str) -> dict:
    """A row's verdict: 'differs' with its kind (FINDINGS) and a one-line headline, or
    'agrees'."""
    return (
        {"verdict": "differs", "finding": kind, "headline": headline}
        if differs
        else {"verdict": "agrees"}
    )


def statement_summary(rows: list[dict]) -> dict:
    """How many of the paper's statements agree and differ, and the most important
    differences.

    Parameters
    ----------
    rows : list of dict
        The report's rows; ``verdict`` 'agrees', 'differs' or 'rrps' (rrps' own result,
        no statement of the paper to compare).

    Returns
    -------
    dict
        agrees, differs, rrps_only (counts) and top: up to five headlines, one per kind
        of difference in FINDINGS order (with how many rows share the kind).
    """
    v = [r.get("verdict", "rrps") for r in rows]
    top: list[str] = []
    for kind in FINDINGS:
        same = [r for r in rows if r.get("finding") == kind]
        if same and len(top) < 5:
            more = f" (and {len(same) - 1} more like it)" if len(same) > 1 else ""
            top.append(same[0]["headline"] + more)
    return {
        "agrees": v.count("agrees"),
        "differs": v.count("differs"),
        "rrps_only": v.count("rrps"),
        "top": top,
    }


#: the report's sections, in the paper's order, then rrps' own studies
SECTIONS = (
    ("5.1", "5.1 Configuration I (alpha = 0)"),
    ("5.2", "5.2 Configuration II (0 < alpha < 90 deg)"),
    ("5.3", "5.3 Configuration III (alpha = 90 deg)"),
    ("beyond", "Beyond the paper: closed loop with model errors"),
)
#: the case keys of paper.paper_paths(), longest first (figure files start with one)
_KEYS = ("I_54.7_native", "I_54.7_paper", "II_30_30", "II_45_45", "I_60", "III")


def _section_of(name: str) -> str:
    """The section of a case key, or of a file named after one ('beyond' otherwise)."""
    key = next((k for k in _KEYS if name.startswith(k)), "")
    return {"I": "5.1", "II": "5.2", "III": "5.3"}.get(key.split("_")[0], "beyond")


def _tag(rows: list[dict], section: str) -> list[dict]:
    """Put rows without a section into ``section``."""
    for r in rows:
        r.setdefault("section", section)
    return rows


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _case_rows(case: dict, pts) -> list[dict]:
    rows = []
    claim_v = case["claim_value"]
    at = [p for p in pts if abs(p.value - claim_v) < 1e-6]
    others = [p for p in pts if abs(p.value - claim_v) >= 1e-6]
    if at:
        p = at[0]
        verdict = (
            "physical Type-2 singularity"
            if p.kind == "physical"
            else "chart singularity only: the mechanism is not singular there"
        )
        rows.append(
            dict(
                item=f"{case['key']}: singularity at theta = {_deg(claim_v)}",
                paper=case["claim"],
                ours=f"{verdict} (order {p.order}, "
                f"rank J {'< 6' if p.kind == 'physical' else '= 6'}, "
                f"chart degenerate: {p.chart_degenerate})",
                diff="agrees" if p.kind == "physical" else "differs",
                note=case["figs"],
                **_finding(
                    p.kind != "physical",
                    "chart only",
                    f"{case['key']}: the paper's singularity at theta = "
                    f"{_deg(claim_v)} is a chart singularity only (rank J = 6)",
                ),
            )
        )
    else:
        rows.append(
            dict(
                item=f"{case['key']}: singularity at theta = {_deg(claim_v)}",
                paper=case["claim"],
                ours="det A != 0 there",
                diff="differs",
                note=case["figs"],
                **_finding(
                    True, "chart only", f"{case['key']}: det A != 0 at the paper's singularity"
                ),
            )
        )
    if others:
        rows.append(
            dict(
                item=f"{case['key']}: other zeros of det A on the paper's path",
                paper="none mentioned",
                ours=_points_text(others),
                diff=_count(
                    sum(p.kind == "physical" for p in others),
                    "physical singularity",
                    "physical singularities",
                )
                + " the paper's path crosses unmentioned",
                note="the conditions of Eqs. 14, 18, 20 are imposed at one point only",
                **_finding(
                    any(p.kind == "physical" for p in others),
                    "unmentioned",
                    f"{case['key']}: the paper's path crosses "
                    f"{sum(p.kind == 'physical' for p in others)} physical "
                    "singularities it does not mention ("
                    + ", ".join(_deg(p.value) for p in others if p.kind == "physical")
                    + ")",
                ),
            )
        )
    return rows


def _robustness_row(mech, law: str, d: dict, pl) -> dict:
    per = d["per_draw"]
    rates = ", ".join(
        f"{success_text(lv['successes'], d['draws'], lv['interval95'])} at "
        f"{lv['rel']:.0%} / {lv['geometry'] * 1e3:g} mm"
        for lv in d["levels"]
    )
    fin = [p for p in per if p["max_error"] is not None]
    med = (
        (
            f"; median RMS leg error {np.median([p['rms_error'] for p in fin]):.2g} m, "
            f"median peak |tau| {np.median([p['peak_tau'] for p in fin]):.4g} N "
            f"(planned {float(np.max(pl.tau_max)):.4g} N)"
        )
        if fin
        else ""
    )
    fails = sorted({p["failure"] for p in per if not p["success"]})
    return dict(
        item=f"Robustness, {mech.config.label()} crossing in closed loop: controller {law}",
        paper="- (the paper has no closed-loop or model-error study)",
        ours=f"success {rates} (seed {rp.ROBUSTNESS_SEED}){med}",
        diff=f"{d['success_rate']:.0%} of all draws",
        note=f"MuJoCo's {rp.ROBUSTNESS_INTEGRATOR} integrator at 0.1 ms; each run "
        "stops at its first failure (RMS and peak are up to then); "
        + (("failures: " + "; ".join(fails)) if fails else "no failures")
        + "; every controller at every level: rrps reproduce --full; a larger "
        "study: rrps simulate --draws 100 --integrator " + rp.ROBUSTNESS_INTEGRATOR,
    )


def success_text(k: int, n: int, interval) -> str:
    """A success rate with its count and its 95 % (Wilson) interval.

    Parameters
    ----------
    k, n : int
        Successes and draws.
    interval : (float, float)
        The rate's 95 % interval, fractions (:func:`rrps.sim.verify.wilson_interval`).

    Returns
    -------
    str
        For example '95% (19 of 20; 95% interval 76% to 99%)'.
    """
    lo, hi = interval
    return f"{k / n:.0%} ({k} of {n}; 95% interval {lo:.0%} to {hi:.0%})"


def summary_lines(st: dict) -> list[str]:
    """The statement summary as lines for the terminal and the page.

    Parameters
    ----------
    st : dict
        :func:`statement_summary`.

    Returns
    -------
    list of str
        The counts, then one line per leading difference.
    """
    head = (
        f"{st['agrees'] + st['differs']} of the paper's statements checked: "
        f"{st['agrees']} agree, {st['differs']} differ ({st['rrps_only']} further rows are "
        "rrps' own results)"
    )
    return [head] + [f"  {i + 1}. {t}" for i, t in enumerate(st["top"])]


# --------------------------------------------------------------------------- crossings
def _fmt3(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _residual_text(conds) -> str:
    return "; ".join(
        f"{c.name}: {c.residual:.3g} {c.units}" + ("" if c.met else " (NOT met)") for c in conds
    )


def _paper_values_row(key, mech, P, given) -> dict:
    """Row: the paper's own boundary values planned as stated."""
    gc = given.crossings[0]
    bc = P["boundary"]
    phys = [o for o in given.other if o.kind != "chart"]
    return dict(
        item=f"{key}: boundary values at t_s ({P['bc_eq']})",
        paper=f"rate, accel, jerk = {_fmt3(bc)} at theta = {P['through'][1]:g} deg, "
        f"t_s = {P['times'][1]:g} s",
        ours=f"the paper's values leave {_residual_text(gc.conditions)} (order-{gc.order} "
        f"zero of det A, {gc.kind}); "
        + ("forces bounded there" if gc.bounded else "forces unbounded at t_s")
        + (
            "; the path also crosses det A = 0 at t = "
            + ", ".join(f"{o.t:.4f}" for o in phys)
            + " s where no condition holds"
            if phys
            else ""
        ),
        diff="consistent"
        if given.bounded
        else "inconsistent: the stated values violate "
        "the crossing conditions (or leave other crossings)",
        note="paper's rule on the same values: " + _residual_text(gc.other_rule),
        **_finding(
            not given.bounded,
            "boundary values",
            f"{key}: the paper's boundary values ({P['bc_eq']}) give unbounded forces: "
            + (
                "they violate the crossing conditions at t_s"
                if not gc.bounded
                else "the path crosses other physical singularities with no condition"
            ),
        ),
    )


def _polynomial_row(key, P, pp: rp.PaperPolynomial | None) -> dict | None:
    """Row: the paper's printed polynomial against the one its boundary values give."""
    if pp is None:
        return None
    ours_poly, printed, chk = pp.ours, pp.printed, pp.check
    rel = np.abs(ours_poly[4:] - printed[4:]) / np.abs(printed[4:])
    note = (
        f"the printed polynomial, evaluated, gives theta = "
        f"{_fmt3(chk['theta_at_knots_deg'])} deg at the knots (stated "
        f"{_fmt3(chk['stated_knots_deg'])}): its 3-figure coefficients cannot hold "
        f"the conditions. Boundary values closest to the printed coefficients: "
        f"{_fmt3(chk['fitted_boundary'])} (fit within {chk['fit_max_rel']:.2%})"
    )
    if pp.rel_90 is not None:
        note = (
            f"the constant -1.57 is -90 deg, not the stated -60 deg: with theta from "
            f"-90 to 90 deg and the stated boundary values the coefficients agree "
            f"within {pp.rel_90:.2%}, so {P['poly_eq']} is for a +/-90 deg path. " + note
        )
    return dict(
        item=f"{key}: {P['poly_eq']} (11th-degree polynomial from {P['bc_eq']})",
        paper=", ".join(f"{v:.4g}" for v in printed[[0] + list(range(4, 12))]),
        ours=", ".join(f"{v:.4g}" for v in ours_poly[[0] + list(range(4, 12))]),
        diff=f"constant {ours_poly[0] - printed[0]:+.4g} rad; t^4..t^11 within {rel.max():.2%}",
        note=note,
        **_finding(
            pp.rel_90 is not None,
            "polynomial path",
            f"{key}: {P['poly_eq']} is the polynomial of a +/-90 deg path, not "
            f"the stated one (its constant is off by "
            f"{ours_poly[0] - printed[0]:+.3g} rad)",
        ),
    )


def _crossing_row(key, how, P, mine, d_plan) -> dict:
    """Row: rrps' planned crossing of a case (the spline at the paper's duration)."""
    bnd = d_plan["boundary"] if isinstance(d_plan["boundary"], list) else [d_plan["boundary"]]
    return dict(
        item=f"{key}: rrps' crossing ({how}, {mine.family}, {mine.duration:g} s)",
        paper=f"{P['figs']}: finite, continuous forces through t_s",
        ours="; ".join(
            f"t_s = {b['t_s']:.4g} s ({b['kind']}, order {b['order']}): rate, accel, jerk "
            f"= {_fmt3((b['rate'], b['accel'], b['jerk']))}, tau(t_s) = "
            + (_fmt3(c.tau_ts) + " N" if c.tau_ts else "unbounded")
            for b, c in zip(bnd, mine.crossings)
        )
        + "; max |tau| = "
        + (_fmt3(mine.tau_max) + " N" if mine.bounded else "unbounded")
        + f" (static lower bound {mine.lower_bound:.4g} N) on {len(mine.samples.t)} samples "
        f"incl. t_s +/- 1e-6 s; status {mine.status.value}",
        diff=mine.status.value,
        note=" ".join(mine.notes),
        **_finding(
            not mine.bounded,
            "crossing",
            f"{key}: rrps finds no bounded crossing at the paper's timing",
        ),
    )


def _mujoco_row(key, pkey, P, mj) -> dict:
    mae, cl = np.array(mj["mae_N"]), mj["closed_loop"]
    at = "; ".join(
        f"at t_s = {t:.4g} s legs {q:.2g} m, platform {r:.2g} deg"
        for t, q, r in zip(cl["t_s"], cl["leg_error_at_ts_m"], cl["rotation_error_at_ts_deg"])
    )
    return dict(
        item=f"{key}: simulator check of the crossing",
        paper=f"ADAMS MAE per leg {_fmt3(P['adams_mae'])} N" if pkey == key else "-",
        ours=f"MuJoCo inverse dynamics, MAE per leg {_fmt3(mae)} N, max "
        f"{_fmt3(mj['max_N'])} N on {mj['samples']} samples (the singular instants "
        f"{_fmt3(mj['excluded_s'])} s excluded); closed loop in MuJoCo (law "
        f"{cl['law']}, {cl['control_dt_s'] * 1e3:g} ms, measured q, q-dot and pose): "
        f"{cl['reason']}; {at}; RMS leg error {cl['rms_error_m']:.2g} m, peak |tau| "
        f"{cl['peak_tau_N']:.4g} N"
        + (f" ({cl['peak_over_plan']:.2f} x the plan's)" if cl.get("peak_over_plan") else ""),
        diff=("MAE below 0.01 N" if np.all(mae < 0.01) else "MAE ABOVE 0.01 N")
        + "; "
        + (
            "crosses in closed loop"
            if cl["tracked"]
            else f"closed loop MISSES {rp.AT_TS_TOL_Q * 1e3:g} mm / {rp.AT_TS_TOL_DEG:g} deg at t_s"
        ),
        note="the paper's MAE is against ADAMS on its model (ADAMS stops before the "
        "singularity in Fig. 17a); ours against MuJoCo on the spec's bodies",
        **(
            _finding(
                not (np.all(mae < 0.01) and cl["tracked"]),
                "simulator",
                f"{key}: MuJoCo does not confirm the crossing (MAE or closed loop)",
            )
            if pkey == key
            else {"verdict": "rrps"}
        ),
    )


def _config_III_rows(c: rp.CrossingCase) -> list[dict]:
    """Config III at the paper's rate and times: the polynomial, the spline, and the
    polynomial at times 0, 0.634, 1 s with theta in [0.5, 120] deg."""
    P, r = c.paper, c.config_III
    assert r is not None and c.gravity is not None  # the free case carries both
    poly, spl, fast = r.poly, r.spline, r.fast
    ac = poly.crossings[0]
    bc = P["boundary"]
    return [
        dict(
            item=f"III: the conditions with the paper's rate and times ({bc[0]:g} rad/s, t_s = "
            f"{P['times'][1]:g} s)",
            paper=f"rate {bc[0]:g} rad/s, accel {bc[1]:g} rad/s^2",
            ours=f"sigma_0 = 0 needs accel = {ac.jet[2][1]:.4g} rad/s^2 at rate {bc[0]:g} rad/s. "
            f"Single polynomial: {poly.status.value} "
            f"({sum(o.kind != 'chart' for o in poly.other)} other physical crossings). "
            + (
                "Spline with theta in [0.5, 120] deg (the default bounds, 30-90 deg, leave no "
                "bounded plan): "
                if r.widened
                else "Spline: "
            )
            + f"{spl.status.value}, peak {spl.peak:.4g} N (static lower bound "
            f"{spl.lower_bound:.4g} N), crossing det A = 0 only at t_s: "
            f"{not [o for o in spl.other if o.kind != 'chart']}",
            diff="differs",
            note=_gravity_note(c.gravity),
            **_finding(
                True,
                "gravity",
                f"III: at the paper's rate the conditions need accel "
                f"{ac.jet[2][1]:.4g} rad/s^2, not the paper's {bc[1]:g}: its values look as "
                "if gravity were left out",
            ),
        ),
        dict(
            item="III: single polynomial at times 0, 0.634, 1 s, theta in [0.5, 120] deg",
            paper="-",
            ours=f"{fast.status.value}: peak {fast.peak:.4g} N, theta from "
            f"{math.degrees(fast.samples.x[:, 1].min()):.2f} to "
            f"{math.degrees(fast.samples.x[:, 1].max()):.2f} deg, rate "
            f"{fast.crossings[0].jet[1][1]:.4g} rad/s at t_s",
            diff="-",
            note="a bounded single-polynomial crossing exists at this timing",
        ),
    ]


def _gravity_note(g: rp.Gravity) -> str:
    """Why the accelerations at t_s are large: the gained motion n lifts the platform."""
    return (
        f"n^T W_a = 0 is linear in the acceleration: n^T G = {g.nG:.4g} N m (gravity along "
        f"the gained motion n, which lifts the platform), n^T M e_theta = {g.nM:.4g} kg m^2; "
        f"with g = 0 it would need accel = {g.accel_without_g:.3g} rad/s^2 at rate "
        f"{g.rate:g} rad/s, close in size to the paper's value: the paper's values look as "
        "if gravity were left out of the condition"
    )


def _native_I_row(params: Params) -> dict:
    """Config I in the native chart (theta about the base x axis through the home pose)."""
    res = rp.native_I_residuals(params)
    return dict(
        item="Config I, beta = 60 deg, native chart: theta about the base x axis "
        "through the home pose",
        paper="-",
        ours=f"det A has an order-4 zero; sigma_2 = 0 fails with residual "
        f"{_fmt3(res)} N s^2 at (rate, accel) = (1, 0), (2.46, 3.86), (5, -20): "
        "independent of every derivative, so no motion of theta alone crosses "
        "there with bounded forces (tau ~ r / (t - t_s)^2)",
        diff="-",
        note="the paper's path (about leg 2's revolute axis) crosses; this one cannot",
    )
