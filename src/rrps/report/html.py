"""The reproduction's HTML page: sections per configuration, each paper figure beside
its counterpart and its rows, the planner and families tables, the summary."""

from __future__ import annotations

import html
import math

from rrps import paper
from rrps.report import reproduction as rp
from rrps.report import sections
from rrps.report.rows import SECTIONS, _fmt3, _section_of, summary_lines

__all__ = []


_EQ_NOTES = {
    ("23", 2, 1): "the paper repeats its (1, 3) entry here; the correct entry is "
    "3 (4 s_theta + 4 c_theta - 2 c_2theta). Equal at theta = 0, so the "
    "singularity there is unaffected",
    ("34", 2, 1): "the paper has + 21 sqrt(3)/4 where the correct entry has - 21 sqrt(3)/4 "
    "(a constant 21 sqrt(3)/2 = 18.19 apart)",
}


def _num(v, f: str = "{:.4g}") -> str:
    """A table cell: ``v`` formatted, or '-' where there is none."""
    return "-" if v is None else f.format(v)


def _families_html(fam: list[dict]) -> str:
    """The table of crossing plans per trajectory family (peak beside its lower bound)."""
    e = html.escape

    head = (
        "case",
        "family",
        "status",
        "peak |tau| (N)",
        "certified lower bound (N)",
        "gap",
        "static lower bound (N)",
        "ratio",
        "force ripple per leg",
        "peak q-ddot (m/s^2)",
        "duration (s)",
        "planning (s)",
        "MuJoCo MAE per leg (N)",
    )
    spline = {r["case"]: r for r in fam if r["family"] == "spline" and r["status"] == "bounded"}

    def status(r):
        if r["status"] == "bounded":
            return r["status"]
        out = (
            f"{r['status']} (smallest violation {_num(r['violation'], '{:.3g}')} on "
            f"{r['violated'] or 'the fine check'})"
        )
        ok = spline.get(r["case"])
        if ok is not None and r["family"] != "spline":
            out += (
                f": the family is the reason, a bounded crossing of these knots at this "
                f"timing exists (the spline's, {_num(ok['peak_N'])} N)"
            )
        return out

    trs = "\n".join(
        "<tr>"
        + "".join(
            f"<td>{e(str(v))}</td>"
            for v in (
                r["label"],
                r["family"],
                status(r),
                _num(r["peak_N"]),
                _num(r.get("certified_bound_N")),
                "-" if r.get("gap_rel") is None else f"{100 * r['gap_rel']:.2g} %",
                _num(r["static_lower_bound_N"]),
                _num(r["ratio"], "{:.3g}"),
                ", ".join(_num(v, "{:.2f}") for v in r.get("ripple") or []) or "-",
                _num(r["peak_qdd_m_s2"]),
                _num(r["duration_s"], "{:.3g}"),
                _num(r["planning_s"], "{:.2f}"),
                _fmt3(r["mujoco_mae_N"]) if r.get("mujoco_mae_N") else "-",
            )
        )
        + "</tr>"
        for r in fam
    )
    return (
        "<h2>Crossing plans per trajectory family, at the paper's duration (2 s)</h2>"
        "<p>Same knots per case; the spline (C^m, planned by the convex core) is rrps' "
        "default, the single polynomial is the paper's method. The certified lower bound: "
        "no monotone motion along the knots' path at this timing peaks below it (the "
        "gap is the plan's peak above it). No plan that starts and ends at rest can "
        "peak below the static force at its end poses. Ripple: each leg's total "
        "variation of tau over twice its range (1: one rise and fall).</p>"
        "<div class='tw'><table><tr>"
        + "".join(f"<th>{e(h)}</th>" for h in head)
        + f"</tr>\n{trs}\n</table></div>"
    )


def _planner_html(rows: list[dict]) -> str:
    """The planner table: per case the convex planner's peak, its certified lower bound,
    the gap, the static floor, the ripple and the time, beside the multi-start NLP."""
    if not rows:
        return ""
    e = html.escape

    head = (
        "case",
        "peak |tau| (N; N m for the five-bar)",
        "certified lower bound",
        "gap",
        "static floor",
        "force ripple per actuator",
        "planning (s)",
        "multi-start NLP peak",
        "multi-start NLP (s)",
    )
    trs = "\n".join(
        "<tr>"
        + "".join(
            f"<td>{e(str(v))}</td>"
            for v in (
                r["case"],
                _num(r["peak_N"]),
                _num(r["certified_bound_N"]),
                "-" if r["gap_rel"] is None else f"{100 * r['gap_rel']:.2g} %",
                _num(r["static_lower_bound_N"]),
                ", ".join(_num(v, "{:.2f}") for v in r["ripple"] or []) or "-",
                _num(r["planning_s"], "{:.2f}"),
                _num(r["multistart_peak_N"]),
                _num(r["multistart_s"], "{:.2f}"),
            )
        )
        + "</tr>"
        for r in rows
    )
    compared = any(r["multistart_s"] is not None for r in rows)
    return (
        "<h2>The planner: certified optimum per case</h2><p>The convex planner (rrps' "
        "default for the spline family): its peak, the certified lower bound no "
        "monotone time law along the knots' path at that timing beats, their gap, the "
        "static floor (the largest static force at the end poses), each actuator's "
        "force ripple and the time to plan (the first call of a mechanism includes "
        "compiling its kernel). III_wide: theta may overshoot to 120 deg (the turning "
        "point found by a one-dimensional search); III_rate_1.42: the paper's rate at "
        "t_s fixed; five_bar: through its singular locus. "
        + (
            "Beside each, the multi-start NLP the convex core replaced."
            if compared
            else "<code>rrps reproduce --full</code> adds the multi-start NLP the convex core "
            "replaced beside each row."
        )
        + "</p><div class='tw'><table><tr>"
        + "".join(f"<th>{e(h)}</th>" for h in head)
        + f"</tr>\n{trs}\n</table></div>"
    )


def _summary_html(st: dict) -> str:
    e = html.escape
    head, *top = summary_lines(st)
    items = "".join(f"<li>{e(t.split('. ', 1)[1])}</li>" for t in top)
    return f"<p>{e(head)}. The most important differences:</p><ol>{items}</ol>"


_CSS = """body{font-family:sans-serif;font-size:16px;max-width:1400px;margin:auto;padding:1em;
line-height:1.4}table{border-collapse:collapse;width:100%}td,th{border:1px solid #aaa;
padding:4px;vertical-align:top;font-size:90%;overflow-wrap:normal;word-break:normal;
hyphens:none}.tw{overflow-x:auto}.tw table{min-width:760px}th{background:#eee}
.v-differs{background:#fde8e8}.v-agrees{background:#e8f6e8}.figs{display:grid;gap:12px;
grid-template-columns:repeat(2,minmax(0,1fr))}figure{margin:0}
figure img,figure video{width:100%;height:auto;display:block}figcaption{font-size:90%}
.fn{font-size:85%}.cmp td:last-child,.cmp th:last-child{white-space:nowrap}
article.pf{border-top:1px solid #ccc;margin:1.2em 0;padding-top:.4em}h3{margin:.4em 0}
.ids td:first-child{white-space:nowrap;font-family:monospace}
@media (max-width:760px){.figs{grid-template-columns:1fr}}
@media print{.figs{grid-template-columns:1fr 1fr}figure,tr{break-inside:avoid}video{display:none}
body{max-width:none}}"""


def _footnotes(rows: list[dict]) -> dict:
    """{note: number} for every note that more than one row shares."""
    seen: dict = {}
    for r in rows:
        if r["note"]:
            seen[r["note"]] = seen.get(r["note"], 0) + 1
    return {n: i + 1 for i, n in enumerate(k for k, c in seen.items() if c > 1)}


def _panel_html(f: str, c: str) -> str:
    """One panel of a figure block: an image, a video or a link to an interactive view."""
    e = html.escape
    if f.endswith(".mp4"):  # the poster: write_animation's frame at the crossing
        poster = f[: -len(".mp4")] + "_poster.png"
        body = (
            f'<video controls muted preload="metadata" src="{e(f)}" '
            f'poster="{e(poster)}" aria-label="{e(c)}"><a href="{e(f)}">{e(c)}</a></video>'
        )
    elif f.endswith(".html"):
        return f'<figure><p class="iv"><a href="{e(f)}">Open {e(c)}</a></p></figure>'
    else:  # the full-size file one click away
        body = f'<a href="{e(f)}"><img src="{e(f)}" alt="{e(c)}" loading="lazy"></a>'
    return f"<figure>{body}<figcaption>{e(c)}</figcaption></figure>"


def _compare_html(fig, rows) -> str:
    """The statements a paper figure carries: the paper and rrps side by side."""
    e = html.escape
    mine = [r for r in rows if fig.rows and r["item"].startswith(fig.rows)]
    if not mine:
        return ""
    trs = "".join(
        f'<tr class="v-{e(r.get("verdict", "rrps"))}"><td>{e(r["item"])}</td>'
        f"<td>{e(str(r['paper']))}</td><td>{e(str(r['ours']))}</td>"
        f"<td>{e(r.get('verdict', 'rrps'))}</td></tr>"
        for r in mine
    )
    return (
        '<div class="tw"><table class="cmp"><tr><th>statement</th><th>paper</th>'
        f"<th>rrps</th><th>verdict</th></tr>{trs}</table></div>"
    )


def _paper_figure_html(fig, rows, files: set, summary: dict) -> str:
    """One paper figure: its number and caption, rrps' panels, the sentences, the
    statements it carries."""
    e = html.escape
    anchor = fig.number.replace(". ", "").replace(" ", "").lower()
    panels = "".join(_panel_html(f, c) for f, c in fig.panels if f in files)
    missing = [f for f, _ in fig.panels if f not in files]
    miss = f'<p class="fn">Not produced in this run: {e(", ".join(missing))}</p>' if missing else ""
    return (
        f'<article class="pf" id="{e(anchor)}"><h3>{e(fig.number)}: {e(fig.shows)}</h3>'
        f'<p>{e(sections.figure_text(fig, summary))}</p><div class="figs">{panels}</div>'
        f"{miss}{_compare_html(fig, rows)}</article>"
    )


def _section_html(sec: str, title: str, rows, figures, notes: dict, summary: dict) -> str:
    """One section: the paper's figures in order (:data:`rrps.report.sections.FIGURES`), its
    statements (repeated notes as footnotes), then rrps' further figures."""
    e = html.escape
    mine = [r for r in rows if r.get("section") == sec]
    cell = lambda r: f"see [{notes[r['note']]}]" if r["note"] in notes else e(r["note"])
    trs = "\n".join(
        f'<tr class="v-{e(r.get("verdict", "rrps"))}">'
        + "".join(f"<td>{e(str(r[k]))}</td>" for k in ("item", "paper", "ours", "diff"))
        + f"<td>{cell(r)}</td></tr>"
        for r in mine
    )
    used = sorted({notes[r["note"]] for r in mine if r["note"] in notes})
    fns = "".join(f'<p class="fn">[{i}] {e(n)}</p>' for n, i in notes.items() if i in used)
    files = {f for f, _ in figures}
    paper_figs = [f for f in sections.FIGURES if f.section == sec]
    shown = {f for pf in sections.FIGURES for f, _ in pf.panels}
    blocks = "".join(_paper_figure_html(f, rows, files, summary) for f in paper_figs)
    further = "\n".join(
        _panel_html(f, c)
        for f, c in figures
        if _section_of(f) == sec and f not in shown and f.endswith((".png", ".html", ".mp4"))
    )
    table = (
        '<h3>Every statement of this section</h3><div class="tw"><table><tr>'
        "<th>item</th><th>paper</th><th>rrps</th><th>difference</th><th>note</th></tr>"
        f"\n{trs}\n</table></div>{fns}"
        if mine
        else ""
    )
    extra = f'<h3>Further figures</h3><div class="figs">{further}</div>' if further else ""
    return f'<section id="s{e(sec)}"><h2>{e(title)}</h2>{blocks}{table}{extra}</section>'


def _case_ids_html() -> str:
    """The legend of the case ids the report uses: each paper path's configuration, its
    moving coordinate's range and the paper's figures of it."""
    e = html.escape
    rows = []
    for c in paper.paper_paths():
        chart = {"_paper": "; in the paper's ZXZ chart", "_native": "; in rrps' own chart"}
        how = next((v for k, v in chart.items() if c["key"].endswith(k)), "")
        rows.append(
            f"<tr><td>{e(c['key'])}</td><td>{e(c['config'].label())}: theta from "
            f"{math.degrees(c['lo']):g} to {math.degrees(c['hi']):g} deg, the other "
            f"coordinates fixed{e(how)} (the paper's {e(c['figs'])})</td></tr>"
        )
    return (
        '<details open><summary>Case ids</summary><div class="tw"><table class="ids">'
        + "".join(rows)
        + "</table></div></details>"
    )


#: what ``rrps reproduce --full`` adds to the default report
FULL_ADDS = (
    f"the robustness study of every controller ({', '.join(rp.ROBUSTNESS_LAWS)}) at "
    "every model-error level (the default: the first controller at the first "
    "level)",
    "SVG and PDF copies of every figure (the default: PNG; --formats chooses)",
    "the multi-start NLP, the planner the convex core replaced, beside every row "
    "of the planner table",
)


def _full_html(summary: dict) -> str:
    """The paragraph that says what the report holds beside ``rrps reproduce --full``."""
    items = "".join(f"<li>{html.escape(a)}</li>" for a in FULL_ADDS)
    fmts = ", ".join(summary.get("formats", ["png"])).upper()
    if summary.get("full"):
        return (
            f"<p>The full report (<code>rrps reproduce --full</code>; figures as {fmts}),"
            f" with</p><ul>{items}</ul>"
        )
    return (
        f"<p>The default report (figures as {fmts}); <code>rrps reproduce --full</code>"
        f" adds</p><ul>{items}</ul>"
    )


def _html(rows: list[dict], figures: list[tuple[str, str]], summary: dict) -> str:
    """The report page: the summary, then one section per configuration in the paper's
    order (statements, footnotes, figures), the trajectory families and rrps' own study."""
    e = html.escape
    fam = _families_html(summary.get("crossings", {}).get("families", [])) + _planner_html(
        summary.get("planner", [])
    )
    notes = _footnotes(rows)
    parts = [_section_html(sec, title, rows, figures, notes, summary) for sec, title in SECTIONS]
    body = "\n".join(parts[:3] + [fam] + parts[3:])  # the families after Section 5.3
    toc = " · ".join(f'<a href="#s{e(sec)}">{e(title)}</a>' for sec, title in SECTIONS)
    p = summary["params"]
    ptab = ", ".join(f"{k} = {v:g}" for k, v in p.items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>rrps reproduction: unified singularity crossing of the 3-(rR)PS</title>
<style>{_CSS}</style></head><body>
<h1>rrps reproduction of Machines 2023, 11(3), 361, Section 5</h1>
<p>Parameters (SI): {e(ptab)}. Computed in {summary["seconds"]:.1f} s.</p>
{_full_html(summary)}
<p>Kinds: <b>physical</b>, the chart-free Jacobian J of the platform twist loses rank (a
true Type-2 singularity); <b>chart</b>, only the Euler (ZXZ) or tilt chart degenerates and the
mechanism is regular. Rows: green, rrps agrees with the paper; red, it differs; white,
rrps' own result (the paper states none).</p>
{_case_ids_html()}
<h2>Summary</h2>
{_summary_html(summary["statements"])}
<nav>{toc}</nav>
{body}
<p>Data behind every figure: the CSV files beside it; all numbers: summary.json.</p>
</body></html>
"""
