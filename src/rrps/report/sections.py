"""The paper's Section 5 figure by figure (Figs. 4-17): for each of its figures, the rrps
files that answer it, what they show, the statements it carries, and two or three
sentences on what agrees and what differs, with numbers.

Formatting only: the text is read from the reproduction's summary (``summary.json``,
:func:`rrps.report.reproduce`) and the files are those the reproduction writes. Nothing
here computes mechanics. Units: N, m, s, deg.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["FIGURES", "PaperFigure", "figure_text"]


@dataclass(frozen=True)
class PaperFigure:
    """One figure of the paper and rrps' counterpart.

    number: 'Fig. 5'; section: '5.1', '5.2' or '5.3'; shows: the paper's caption;
    panels: (file, what rrps' panel shows) in the report's folder (.png figures, .mp4
    animations, .html interactive views); rows: prefixes of the statement items the figure
    carries (shown side by side); text: the sentences, from the summary.
    """

    number: str
    section: str
    shows: str
    panels: tuple[tuple[str, str], ...]
    rows: tuple[str, ...]
    text: Callable[[dict], str]


def _g(v, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def _vec(v, digits: int = 3) -> str:
    return "(" + ", ".join(_g(x, digits) for x in v) + ")"


def _points(s: dict, key: str) -> list[dict]:
    return s["cases"][key]["points"]


def _physical(s: dict, key: str) -> list[dict]:
    return [p for p in _points(s, key) if p["kind"] == "physical"]


def _dyn(s: dict, key: str) -> dict:
    return next(d for d in s["dynamics_before"] if d["key"] == key)


def _cross(s: dict, key: str) -> dict:
    return s["crossings"][key]


def _points_phrase(pts: list[dict]) -> str:
    if not pts:
        return "none"
    return ", ".join(
        f"theta = {math.degrees(p['value']):.2f} deg ({p['kind']}, order {p['order']})" for p in pts
    )


def _twist_phrase(p: dict) -> str:
    tw = p.get("null_twist") or ()
    if len(tw) != 6:
        return "no gained twist (a chart singularity only)"
    w, v = tw[:3], tw[3:]
    return f"gained twist omega b = {_vec(w, 2)}, v = {_vec(v, 2)}"


def _text_fig4(s: dict) -> str:
    parts = []
    for key, name in (("I_54.7_paper", "I"), ("II_30_30", "II"), ("III", "III")):
        ph = _physical(s, key)
        if ph:
            parts.append(
                f"Config {name} at theta = {math.degrees(ph[0]['value']):.2f} deg: "
                + _twist_phrase(ph[0])
            )
    return (
        "The paper shows its ADAMS model, built from a Fusion360 CAD model. rrps draws "
        "the same Table 1 geometry (a = {a:g} m, b = {b:g} m) at a physical singular pose "
        "of each configuration's path: base, legs, revolute axes t_i, platform and the "
        "twist the platform gains with the actuators locked. ".format(**s["params"])
        + "; ".join(parts)
        + "."
    )


def _text_fig5(s: dict) -> str:
    p = s["params"]
    beta = math.atan(math.sqrt(2.0))
    near, far = (p["a"] - p["b"]) / math.sin(beta), (p["a"] + p["b"]) / math.sin(beta)
    ph = _physical(s, "I_54.7_paper")
    xyz = s["cases"]["I_54.7_paper"]["singular_xyz"]
    corner = bool(xyz) and max(abs(c - near) for c in xyz[0]) < 1e-9
    where = (
        f"the vertex ({near:.3f}, {near:.3f}, {near:.3f}) m: the paper's crossing is at a "
        "corner of the workspace, the home pose R = I"
        if corner
        else "(" + "; ".join(_vec(p, 3) for p in xyz) + ") m"
    )
    return (
        "Both show the singularity surface inside the tetrahedral workspace at beta = "
        "54.7 deg. rrps draws det J = 0 (the chart-free Jacobian) by marching cubes over "
        "SO(3) in the paper's axes; the workspace is exactly the tetrahedron with vertex "
        f"coordinates {near:.3f} and {far:.3f} m (Horn's theorem). The path meets the "
        f"surface at {_points_phrase(ph)}, at {where}."
    )


def _text_fig6(s: dict) -> str:
    off = s["cases"]["I_54.7_paper"]["projection"]["path_off_plane_m"]
    row = (
        f" In the paper's axes the path lies in the plane y - z = 0 (largest distance "
        f"{off:.1e} m), so the projection is its true shape: it runs from the vertex "
        "into the tetrahedron and back, as theta and -theta give the same point."
    )
    return (
        "(a) The projection on the plane y - z = 0: rrps draws the surface's section by "
        f"that plane with the path and its singular point.{row} (b) The (theta, psi) slice "
        "at phi = 0: det A = 0 (black), det J = 0 (red dashed), the path crossing at "
        f"{_points_phrase(_points(s, 'I_54.7_paper'))}. In the native chart the same path "
        f"has {_points_phrase(_points(s, 'I_54.7_native'))}: the same crossing; the "
        "order of a zero of det A depends on the chart, the kind does not."
    )


def _before_phrase(d: dict) -> str:
    at = "; ".join(
        f"t = {t:.4g} s ({k}): {'unbounded' if u else 'bounded'}"
        for t, k, u in zip(d["singular_times_s"], d["singular_kinds"], d["unbounded"])
    )
    near = "; ".join(
        f"{v[0]:.3g} N at 1e-3 s and {v[1]:.3g} N at 1e-5 s before t = {t} s"
        for t, v in d["tau_near_singularity_N"].items()
    )
    return (
        f"rrps, with the same quintic rest-to-rest motion in {d['duration_s']:g} s: {at}; "
        f"max |tau| {near}, {d['tau_max_away_N']:.3g} N away from it. MuJoCo's inverse "
        f"dynamics agrees to {_vec(d['mujoco_mae_N'], 2)} N (MAE per leg)."
    )


def _text_fig7(s: dict) -> str:
    return (
        "The paper: leg 1's force stays finite, legs 2 and 3's are infinite at t = 1 s. "
        + _before_phrase(_dyn(s, "I_54.7_paper"))
    )


def _text_fig8_10(s: dict) -> str:
    d = _dyn(s, "I_54.7_paper")
    fam = _family(s, "I_54.7_paper", "spline")
    step = (
        f" rrps finds them continuous: the largest sample-to-sample step of q-ddot is "
        f"{d['qdd_max_step']:.3g} m/s^2 of a range of {d['qdd_range']:.3g} m/s^2, since "
        "q = |B_i - A_i| is smooth along a smooth motion; only the forces involve A^-1."
    )
    return (
        "(a) The paper calls q, q-dot and q-ddot discontinuous at the singularity."
        + step
        + f" (b) After the conditions, rrps' spline: peak q-ddot "
        f"{_g(fam['peak_qdd_m_s2'])} m/s^2."
    )


def _family(s: dict, key: str, family: str) -> dict:
    return next(f for f in s["crossings"]["families"] if f["case"] == key and f["family"] == family)


def _tau_ts(tau) -> str:
    """tau at t_s, (3,) or one (3,) per crossing, N."""
    rows = tau if tau and isinstance(tau[0], (list, tuple)) else [tau]
    return " and ".join(_vec(r) for r in rows) + " N"


def _given_phrase(given: dict) -> str:
    """What the paper's boundary values give: bounded or not, and why (the general rule's
    residuals at t_s, the physical crossings where no condition holds, the paper's own
    Eqs. 14, 18, 20)."""
    unmet = [
        f"{r['name']} off by {r['residual']:.3g} {r['units']}"
        for r in given["residuals"]
        if not r["met"]
    ]
    other = [
        f"{o['t']:.4g} s" for o in given["other_singular_crossings"] if o["kind"] == "physical"
    ]
    why = "; ".join(
        ([f"at t_s {', '.join(unmet)}"] if unmet else [])
        + (
            [
                f"the path also crosses physical singularities at t = "
                f"{', '.join(other)}, where no condition holds"
            ]
            if other
            else []
        )
    )
    own = [
        f"{r['name']} off by {r['residual']:.3g} {r['units']}"
        for r in given["paper_rule"]
        if not r["met"]
    ]
    return (
        (
            f"With the paper's boundary values the forces are unbounded ({why})"
            if not given["bounded"]
            else "With the paper's boundary values the forces stay bounded"
        )
        + (
            f"; the paper's own conditions are not met: {'; '.join(own)}"
            if own
            else "; the paper's own conditions are met"
        )
        + ". "
    )


def _crossing_phrase(s: dict, key: str, adams: str | None) -> str:
    c = _cross(s, key)
    mine, mj = c["rrps"], c["mujoco"]
    cl = mj.get("closed_loop", {})
    track = (
        f"; in closed loop (law {cl['law']}) it crosses, the legs within "
        f"{max(cl['leg_error_at_ts_m']):.2g} m at t_s"
        if cl.get("success")
        else f"; in closed loop it fails ({cl.get('reason', '-')})"
        if cl
        else ""
    )
    state = "meets the conditions" if mine["bounded"] else "does NOT meet the conditions"
    return (
        _given_phrase(c["paper_values"])
        + f"rrps' plan {state}: peak |tau| {_g(mine['peak_N'], 4)} N "
        f"against the static lower bound {_g(mine['static_lower_bound_N'], 4)} N "
        f"(ratio {_g(mine['peak_over_lower_bound'])}), tau(t_s) = {_tau_ts(mine['tau_ts'])}. "
        f"MuJoCo's inverse dynamics agrees to {_vec(mj['mae_N'], 2)} N (MAE per leg"
        + (f"; the paper's ADAMS MAE: {adams} N" if adams else "")
        + ")"
        + track
        + "."
    )


def _text_fig11(s: dict) -> str:
    return (
        "Both: the 11th-degree crossing at theta = 0, t_s = 1 s, and its forces. "
        + _crossing_phrase(s, "I_54.7_paper", "0.211, 0.518, 0.891")
    )


def _text_fig12(s: dict) -> str:
    a, b = _cross(s, "I_54.7_paper"), _cross(s, "I_60")
    ra, rb = a["rrps"], b["rrps"]
    more = rb["peak_N"] > ra["peak_N"]
    static = max(ra["peak_over_lower_bound"], rb["peak_over_lower_bound"]) < 1.1
    effort = (
        f"The paper: more effort at beta = 60 deg. rrps "
        f"{'agrees' if more else 'differs'}: peak {rb['peak_N']:.4g} N against "
        f"{ra['peak_N']:.4g} N at 54.7 deg; the static lower bounds are "
        f"{rb['static_lower_bound_N']:.4g} and {ra['static_lower_bound_N']:.4g} N"
        + (", so the extra effort is gravity's static load, not the crossing. " if static else ". ")
    )
    return (
        effort
        + f"Singular points on the path: {_points_phrase(_points(s, 'I_60'))}. "
        + _crossing_phrase(s, "I_60", None)
    )


def _text_fig13_14(key: str, alpha: str):
    def text(s: dict) -> str:
        pts = _points(s, key)
        chart = [p for p in pts if p["kind"] == "chart"]
        return (
            f"(a) The paper marks the crossing at theta = 0 (alpha = beta = {alpha} deg). "
            f"rrps finds on the path: {_points_phrase(pts)}"
            + (
                ": theta = 0 is a chart singularity only (rank J = 6), and the path "
                "crosses physical singularities the paper does not mention"
                if chart
                else ""
            )
            + ". (b) The paper: forces unbounded at the singularity. "
            + _before_phrase(_dyn(s, key))
        )

    return text


def _text_fig15(s: dict) -> str:
    return (
        "Both: the forces once the conditions hold, for alpha = beta = 30 and 45 deg. "
        "rrps places its knots at the physical singularities, not at the paper's "
        "theta = 0. 30 deg: "
        + _crossing_phrase(s, "II_30_30", "0.546, 1.073, 1.657")
        + " 45 deg: "
        + _crossing_phrase(s, "II_45_45", None)
    )


def _text_fig16(s: dict) -> str:
    at = [p for p in _physical(s, "III") if abs(math.degrees(p["value"]) - 60.0) < 1e-6]
    n34 = len(s["eq34_differences"])
    return (
        "(a) Config III's singularity surface, drawn by rrps as det J = 0 over "
        "(phi, theta, z) by marching cubes, in platform-centre coordinates. (b) The path "
        f"crosses it at {_points_phrase(_points(s, 'III'))} (z = 0.338 m, the paper's "
        "3 sqrt(13)/32). "
        + (
            "rrps agrees with the paper's crossing at theta = 60 deg"
            if at
            else "rrps finds no physical singularity at the paper's theta = 60 deg"
        )
        + f"; the paper's Eq. 34 has {n34} misprinted "
        f"{'entry' if n34 == 1 else 'entries'} (see the table)."
    )


def _text_fig17(s: dict) -> str:
    return (
        "(a) The paper: forces unbounded near and at the singularity. "
        + _before_phrase(_dyn(s, "III"))
        + " (b) "
        + _crossing_phrase(s, "III", "0.106, 0.381, 0.373")
    )


def _crossing_panels(key: str, what: str) -> tuple[tuple[str, str], ...]:
    return (
        (
            f"{key}_forces_paper_values.png",
            f"{what}: the forces with the paper's "
            "boundary values at t_s; where they leave the plot at t_s, those values break "
            "a crossing condition.",
        ),
        (
            f"{key}_after/crossing.png",
            f"{what}: rrps' planned crossing (spline), the "
            "motion, det A and the forces against t; the forces stay bounded through each "
            "det A = 0 line.",
        ),
        (
            f"{key}_crossing.mp4",
            f"{what}: the crossing animated in slow motion, slowest "
            "near t_s (each frame's title gives its pace), each leg in its colour and its "
            "force as a bar; the poster is the singular instant.",
        ),
        (
            f"{key}_forces_after_mujoco.png",
            f"{what}: rrps' forces (solid) and MuJoCo's "
            "inverse dynamics of the same motion (dashed); the two lie on each other.",
        ),
        (
            f"{key}_closed_loop.png",
            f"{what}: the crossing in closed loop in MuJoCo, the "
            "legs planned and simulated and the tracking errors against their limits; it "
            "crosses when every error stays below its limit.",
        ),
        (
            f"{key}_polynomial/crossing.png",
            f"{what}: the paper's method, one "
            "11th-degree polynomial, at the same knots and times; where it finds no "
            "bounded plan the panel says why instead of drawing a motion.",
        ),
    )


FIGURES: tuple[PaperFigure, ...] = (
    PaperFigure(
        "Fig. 4",
        "5.1",
        "ADAMS multibody model of the 3-(rR)PS mechanism",
        (
            (
                "I_54.7_paper_mechanism.png",
                "Configuration I at its singular pose, with the "
                "twist it gains there while the actuators are locked.",
            ),
            (
                "II_30_30_mechanism.png",
                "Configuration II (30 deg) at a physical singular pose, with its gained twist.",
            ),
            ("III_mechanism.png", "Configuration III at its singular pose, with its gained twist."),
        ),
        (),
        _text_fig4,
    ),
    PaperFigure(
        "Fig. 5",
        "5.1",
        "Configuration I (beta = 54.7 deg): singularity surface inside the tetrahedron workspace",
        (
            (
                "I_54.7_paper_workspace.png",
                "The physical singularity surface inside the "
                "tetrahedron workspace, with the path and the singular point where it "
                "meets the surface.",
            ),
            (
                "I_54.7_paper_workspace.html",
                "The surface and the path in an interactive "
                "3-D view (plotly, offline): turn it to see the path pierce the surface.",
            ),
        ),
        ("I_54.7_paper: singularity",),
        _text_fig5,
    ),
    PaperFigure(
        "Fig. 6",
        "5.1",
        "Configuration I (beta = 54.7 deg): (a) projection along "
        "the motion path, (b) trajectory passing through the singularity",
        (
            (
                "I_54.7_paper_projection.png",
                "(a) The section of the surface by the plane y - z = 0, with the path lying in it.",
            ),
            (
                "I_54.7_paper_orientation.png",
                "(b) The (theta, psi) slice in the paper's "
                "chart: det A = 0 (black), det J = 0 (red); the path crosses both at "
                "theta = 0.",
            ),
            (
                "I_54.7_native_orientation.png",
                "(b) The same slice in rrps' own chart, with the same singular point at theta = 0.",
            ),
            (
                "I_54.7_paper_det_along_path.png",
                "det A and the chart-free measure along "
                "the path; both vanish where the singularity is physical.",
            ),
        ),
        ("I_54.7_native: singularity", "Eq. 24", "Eq. 23"),
        _text_fig6,
    ),
    PaperFigure(
        "Fig. 7",
        "5.1",
        "Configuration I: motor forces passing through the singularity (no crossing condition)",
        (
            (
                "I_54.7_paper_forces_before.png",
                "The forces along a quintic rest-to-rest "
                "motion with no condition imposed: they diverge at the singular instant.",
            ),
        ),
        ("I_54.7_paper: forces with no",),
        _text_fig7,
    ),
    PaperFigure(
        "Figs. 8-10",
        "5.1",
        "Actuator displacement, velocity and acceleration at "
        "beta = 54.7 deg, (a) before and (b) after the three conditions",
        (
            (
                "I_54.7_paper_actuators_before.png",
                "(a) The actuators' q, q-dot and q-ddot "
                "before the conditions: continuous through the singular instant.",
            ),
            (
                "I_54.7_paper_after/actuators.png",
                "(b) The same after, along rrps' spline crossing: smooth, with no jump at t_s.",
            ),
        ),
        ("Figs. 8a-10a",),
        _text_fig8_10,
    ),
    PaperFigure(
        "Fig. 11",
        "5.1",
        "Configuration I (beta = 54.7 deg): (a) singularity curve "
        "and (b) forces with the three conditions",
        _crossing_panels("I_54.7_paper", "At beta = 54.7 deg"),
        (
            "I_54.7_paper: boundary",
            "I_54.7_paper: Eq. 26",
            "I_54.7_paper: rrps'",
            "I_54.7_paper: simulator",
        ),
        _text_fig11,
    ),
    PaperFigure(
        "Fig. 12",
        "5.1",
        "Configuration I (beta = 60 deg): (a) singularity curve and "
        "(b) forces with the three conditions",
        (
            (
                "I_60_orientation.png",
                "(a) The (theta, psi) slice at beta = 60 deg, det A = "
                "0 and det J = 0 with the path.",
            ),
            (
                "I_60_forces_before.png",
                "The forces with no condition imposed: they diverge at the singular instant.",
            ),
        )
        + _crossing_panels("I_60", "At beta = 60 deg"),
        ("I_60:", "Config I: effort", "Config I, beta = 60 deg, native"),
        _text_fig12,
    ),
    PaperFigure(
        "Fig. 13",
        "5.2",
        "Configuration II (alpha = beta = 30 deg): (a) singularity "
        "curve and trajectory, (b) forces during the singularity",
        (
            (
                "II_30_30_orientation.png",
                "(a) The (theta, psi) slice and the path: it "
                "meets det J = 0 twice; the paper's one singularity at theta = 0 is the "
                "chart's.",
            ),
            (
                "II_30_30_workspace.png",
                "The surface in the workspace, the path and its physical singular points.",
            ),
            (
                "II_30_30_workspace.html",
                "The surface and the path in an interactive 3-D view (plotly, offline).",
            ),
            (
                "II_30_30_forces_before.png",
                "(b) The forces with no condition imposed, "
                "diverging at each physical singular instant.",
            ),
        ),
        ("II_30_30: singularity", "II_30_30: other", "II_30_30: forces with no"),
        _text_fig13_14("II_30_30", "30"),
    ),
    PaperFigure(
        "Fig. 14",
        "5.2",
        "Configuration II (alpha = beta = 45 deg): (a) singularity "
        "curve and trajectory, (b) forces during the singularity",
        (
            (
                "II_45_45_orientation.png",
                "(a) The (theta, psi) slice and the path, with its physical singular point.",
            ),
            ("II_45_45_workspace.png", "The surface in the workspace, with the path."),
            (
                "II_45_45_forces_before.png",
                "(b) The forces with no condition imposed, diverging at the singular instant.",
            ),
        ),
        ("II_45_45: singularity", "II_45_45: other", "II_45_45: forces with no"),
        _text_fig13_14("II_45_45", "45"),
    ),
    PaperFigure(
        "Fig. 15",
        "5.2",
        "Configuration II: forces with the three conditions, "
        "(a) alpha = beta = 30 deg, (b) 45 deg (ADAMS dashed)",
        _crossing_panels("II_30_30", "(a) 30 deg") + _crossing_panels("II_45_45", "(b) 45 deg"),
        (
            "II_30_30: boundary",
            "II_30_30: Eq.",
            "II_30_30: rrps'",
            "II_30_30: simulator",
            "II_45_45: boundary",
            "II_45_45: Eq.",
            "II_45_45: rrps'",
            "II_45_45: simulator",
        ),
        _text_fig15,
    ),
    PaperFigure(
        "Fig. 16",
        "5.3",
        "Configuration III: (a) singularity surface, (b) trajectory "
        "passing through the singularity",
        (
            (
                "III_cartesian.png",
                "(a) The surface of singular platform centres, the path "
                "and its singular point at theta = 60 deg.",
            ),
            (
                "III_cartesian.html",
                "The surface and the path in an interactive 3-D view (plotly, offline).",
            ),
            (
                "III_orientation.png",
                "(b) The (theta, z) slice and the path, crossing det A = 0 once.",
            ),
            (
                "III_det_along_path.png",
                "det A and the chart-free measure along the path, both zero at theta = 60 deg.",
            ),
        ),
        ("III: singularity", "Eq. 34"),
        _text_fig16,
    ),
    PaperFigure(
        "Fig. 17",
        "5.3",
        "Configuration III: (a) forces near and at the "
        "singularity, (b) forces with the three conditions",
        (
            (
                "III_forces_before.png",
                "(a) The forces with no condition imposed, diverging at the singular instant.",
            ),
        )
        + _crossing_panels("III", "(b)"),
        (
            "III: forces with no",
            "III: boundary",
            "III: Eq. 36",
            "III: rrps'",
            "III: simulator",
            "III: the conditions",
            "III: single polynomial",
        ),
        _text_fig17,
    ),
)


def figure_text(fig: PaperFigure, summary: dict) -> str:
    """The figure's sentences, or a note that its data are missing from ``summary``.

    Parameters
    ----------
    fig : PaperFigure
    summary : dict
        ``summary.json`` of :func:`rrps.report.reproduce`.

    Returns
    -------
    str
    """
    try:
        return fig.text(summary)
    except (KeyError, IndexError, TypeError, StopIteration) as err:
        return f"(the reproduction holds no data for this figure: {err!r})"
