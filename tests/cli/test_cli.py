"""The command line: outputs, units, and one-line errors with exit code 2."""

import html
import json
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from rrps.cli import run


def call(capsys, *args):
    code = run(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_pose_json_config_III(capsys):
    z = repr(3 * math.sqrt(13) / 32)
    code, out, err = call(capsys, "pose", "--config", "III", "--x", f"0,60,{z}", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["x"][1] == 60.0 and d["rank_A"] == 2 and d["kind"] == "physical"
    assert len(d["A"]) == 3 and d["B"][0][0] == pytest.approx(-2 * d["q"][0])


def test_pose_text_regular(capsys):
    code, out, _ = call(capsys, "pose", "--config", "I", "--x", "10,20,30")
    assert code == 0 and "kind = regular" in out


def test_singularities_json_schema(capsys):
    code, out, err = call(
        capsys,
        "singularities",
        "--config",
        "II",
        "--alpha",
        "30",
        "--beta",
        "30",
        "--vary",
        "theta=-90:90",
        "--fix",
        "phi=0,psi=0",
        "--json",
    )
    assert code == 0, err
    d = json.loads(out)
    pts = d["points"]
    assert [round(p["value"], 3) for p in pts] == [-31.209, 0.0, 32.087, 77.045]
    assert [p["kind"] for p in pts] == ["physical", "chart", "physical", "physical"]
    for p in pts:
        assert set(p) >= {"value", "order", "kind", "null_vector"} and len(p["null_vector"]) == 3


def test_singularities_config_I_paper_chart(capsys):
    code, out, _ = call(
        capsys,
        "singularities",
        "--config",
        "I",
        "--chart",
        "paper",
        "--vary",
        "theta=-90:90",
        "--json",
    )
    d = json.loads(out)
    assert code == 0 and len(d["points"]) == 1
    assert d["points"][0]["kind"] == "physical" and d["points"][0]["order"] == 2


def test_jacobian_symbolic(capsys):
    code, out, err = call(
        capsys,
        "jacobian",
        "--config",
        "III",
        "--vary",
        "theta",
        "--fix",
        "phi=0,z=3*sqrt(13)/32",
        "--symbolic",
        "--scale",
        "paper",
    )
    assert code == 0, err
    assert "A[2,3] = 8*sqrt(3)*sin(theta) + 12*sqrt(13)" in out
    code, out, _ = call(
        capsys,
        "jacobian",
        "--config",
        "III",
        "--vary",
        "theta",
        "--fix",
        "phi=0,z=0.33799",
        "--symbolic",
        "--latex",
    )
    assert code == 0 and r"\mathbf{A}" in out and "33799/100000" in out


def test_jacobian_in_the_papers_order_compares_with_eq23(capsys):
    """--order paper prints A in Eq. 23's rows (paper leg j = our leg
    j + 1) and columns (theta, phi, psi): every entry then equals the printed one but the
    known wrong entry (2, 1) (tests/paper/test_paper.py), evaluated at several theta."""
    import sympy as sp

    from rrps import paper

    code, out, err = call(
        capsys,
        "jacobian",
        "--config",
        "I",
        "--chart",
        "paper",
        "--vary",
        "theta",
        "--symbolic",
        "--scale",
        "paper",
        "--order",
        "paper",
    )
    assert code == 0, err
    assert "columns theta, phi, psi" in out and "the paper's legs 1, 2, 3 (our legs 2, 3, 1)" in out
    theta = sp.Symbol("theta", real=True)
    entries = {}
    for line in out.splitlines():
        m = re.match(r"\s+A\[(\d),(\d)\] = (.*)", line)
        if m:
            entries[(int(m[1]), int(m[2]))] = sp.sympify(m[3], locals={"theta": theta})
    assert len(entries) == 9
    for th in (-2.0, -0.4, 0.3, 1.7):
        printed = paper.eq23(np.array([th]))[0]
        for (i, j), e in entries.items():
            v = float(e.subs(theta, th))
            if (i, j) == (2, 1):
                assert abs(v - printed[i - 1, j - 1]) > 1e-3  # the paper's misprint
            else:
                assert v == pytest.approx(printed[i - 1, j - 1], abs=1e-9), (i, j, th)


def test_view_draws_the_mechanism(tmp_path, capsys):
    """rrps view: the mechanism at Config III's physical singularity,
    with the gained twist drawn; a regular pose has no twist arrows; bad input exits 2 and
    writes nothing."""
    from rrps.plotting import plot_mechanism
    from rrps.rrps3.model import Configuration, Mechanism
    from rrps.singularity import analyse_pose

    out = tmp_path / "pose.png"
    code, text, err = call(
        capsys, "view", "--config", "III", "--x", "0,60,0.33802", "--out", str(out)
    )
    assert code == 0, err
    assert "physical" in text and out.stat().st_size > 10_000 and out.with_suffix(".svg").exists()
    mech = Mechanism(config=Configuration.named("III"))
    arrows = [
        len(
            plot_mechanism(mech, analyse_pose(mech, [0, math.radians(th), 0.33802]))
            .axes[0]
            .collections
        )
        for th in (60, 45)
    ]
    assert arrows[0] >= arrows[1] + 1  # the gained twist's arrows at the singular pose
    bad = tmp_path / "bad.png"
    for argv in (["--x", "0,60"], ["--x", "0,60,0.9"]):
        code, _, err = call(capsys, "view", "--config", "III", *argv, "--out", str(bad))
        assert code == 2 and err.count("\n") == 1 and not bad.exists()
    code, _, err = call(capsys, "view", "--x", "0,10,0", "--out", str(tmp_path / "a.jpg"))
    assert code == 2 and "png" in err


def test_animate_writes_an_mp4(tmp_path, capsys):
    """rrps animate: a planned crossing as H.264 MP4; every frame of
    the right size, t_s among them; bad input exits 2 and writes nothing."""
    import imageio_ffmpeg

    plan_dir = tmp_path / "p"
    code, _, err = call(
        capsys,
        "plan",
        "--config",
        "III",
        "--vary",
        "theta",
        "--fix",
        "phi=0,z=0.33802",
        "--through",
        "30,60,90",
        "--times",
        "0,1,2",
        "--out",
        str(plan_dir),
    )
    assert code == 0, err
    out = tmp_path / "crossing.mp4"
    code, text, err = call(
        capsys, "animate", "--plan", str(plan_dir / "plan.json"), "--out", str(out), "--fps", "5"
    )
    assert code == 0, err
    assert text.startswith("11 frames") or text.startswith("12 frames"), text
    with warnings.catch_warnings():  # ffmpeg runs in a subprocess: JAX warns at the fork
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called")
        n, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
        probe = subprocess.run(
            [imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(out)], capture_output=True, text=True
        ).stderr
    assert n == int(text.split()[0]) and "960x544" in probe and "h264" in probe
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    poster = tmp_path / "crossing_poster.png"  # the frame at t_s, the video's poster
    assert poster.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and str(poster) in text
    for argv, field in (
        (["--out", str(tmp_path / "a.gif")], "mp4"),
        (["--out", str(tmp_path / "b.mp4"), "--fps", "0"], "fps"),
    ):
        code, _, err = call(capsys, "animate", "--plan", str(plan_dir / "plan.json"), *argv)
        assert code == 2 and field in err
    assert not (tmp_path / "b.mp4").exists()


def test_map_writes_figures(tmp_path, capsys):
    code, out, err = call(
        capsys,
        "map",
        "--config",
        "II",
        "--vary",
        "theta=-60:60",
        "--fix",
        "phi=0,psi=0",
        "--resolution",
        "41",
        "--out",
        str(tmp_path),
    )
    assert code == 0, err
    names = sorted(os.listdir(tmp_path))
    for stem in ("orientation", "workspace", "det_along_path"):
        assert f"{stem}.png" in names and f"{stem}.svg" in names and f"{stem}.csv" in names
    assert not [n for n in names if n.startswith(".")]  # no temporary files left


@pytest.mark.parametrize(
    "args,field",
    [
        (["pose", "--config", "III", "--x", "0,60"], "x = '0,60'"),
        (["pose", "--config", "II", "--alpha", "120", "--x", "0,0,0"], "alpha = 120"),
        (["pose", "--config", "III", "--x", "0,10,2.0"], "unreachable"),
        (["pose", "--config", "I", "--x", "a,b,c"], "x = 'a'"),
        (["pose", "--config", "IV", "--x", "0,0,0"], "config = 'IV'"),
        (["singularities", "--config", "I", "--vary", "theta=90:-90"], "vary"),
        (["singularities", "--config", "I", "--vary", "omega=0:1"], "vary = 'omega'"),
        (["singularities", "--config", "III", "--vary", "theta=0:90"], "fix z"),
        (["jacobian", "--config", "III", "--vary", "theta", "--fix", "z=0.3"], "symbolic"),
        (
            ["jacobian", "--config", "III", "--symbolic", "--vary", "theta", "--fix", "phi=0"],
            "fix z",
        ),
        (
            ["plan", "--config", "III", "--vary", "theta", "--fix", "phi=0"]
            + ["--through", "30,60,90", "--times", "0,1,2"],
            "fix z",
        ),
        (["pose", "--bogus"], "bogus"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, args, field):
    code, out, err = call(capsys, *args)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("rrps: error: ") and field in err
    assert "Traceback" not in err


def test_malformed_toml(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("a = [1,\n")
    code, _, err = call(capsys, "pose", "--params", str(f), "--x", "0,10,0")
    assert code == 2 and "not valid TOML" in err and err.count("\n") == 1
    f.write_text("a = 0\n")
    code, _, err = call(capsys, "pose", "--params", str(f), "--x", "0,10,0")
    assert code == 2 and "a = 0" in err


def test_params_file_changes_the_result(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("a = 0.3\n")
    _, out1, _ = call(capsys, "pose", "--x", "0,10,0", "--json")
    _, out2, _ = call(capsys, "pose", "--params", str(f), "--x", "0,10,0", "--json")
    assert json.loads(out1)["q"] != json.loads(out2)["q"]


def test_help_states_units(capsys):
    code, out, _ = call(capsys, "--help")
    assert code == 0 and "degrees" in out and "radians" in out


def test_console_script_exit_code():
    """A real process: the installed entry point exits 2 with one line and no traceback."""
    r = subprocess.run(
        [sys.executable, "-m", "rrps", "pose", "--x", "1,2"], capture_output=True, text=True
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.slow
def test_reproduce_quick(tmp_path, capsys, monkeypatch):
    # the default report: PNG only (--full or --formats add SVG and PDF), and one small
    # robustness study
    monkeypatch.delenv("RRPS_FIGURE_FORMATS", raising=False)
    code, out, err = call(capsys, "reproduce", "--quick", "--out", str(tmp_path))
    assert code == 0, err
    html = (tmp_path / "index.html").read_text()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "Eq. 23" in html and "Eq. 34" in html
    pts = summary["cases"]["III"]["points"]
    assert any(p["kind"] == "physical" and abs(p["value"] - math.pi / 3) < 1e-9 for p in pts)
    for f in (
        "III_cartesian.png",
        "I_54.7_paper_workspace.png",
        "II_30_30_orientation.png",
        "III_closed_loop.png",
        "robustness_crossing/bands.png",
    ):
        assert (tmp_path / f).exists()
    assert not list(tmp_path.rglob("*.svg")) and not list(tmp_path.rglob("*.pdf"))
    assert not (tmp_path / "robustness_success.png").exists()  # one level: no line
    cr = summary["crossings"]
    for key in ("I_54.7_paper", "I_60", "II_30_30", "II_45_45", "III"):
        assert cr[key]["mujoco"]["closed_loop"]["tracked"], key
    # the planner table: the five crossings and the further cases, each bounded with a
    # certified bound at or below its peak (the five-bar's static floor is 0)
    tab = summary["planner"]
    assert [r["case"] for r in tab] == [
        "I_54.7_paper",
        "I_60",
        "II_30_30",
        "II_45_45",
        "III",
        "III_wide",
        "III_rate_1.42",
        "five_bar",
    ]
    assert all(r["static_lower_bound_N"] <= r["certified_bound_N"] <= r["peak_N"] for r in tab)
    assert "certified optimum per case" in html and "--full" in html
    # the paper's single polynomial finds no bounded plan where the spline does: the family
    # is the reason, and the families table says so
    assert "the family is the reason" in html
    rob = cr["robustness"]
    assert (
        set(rob) == {"crossing"}
        and [lv["rel"] for lv in rob["crossing"]["levels"]] == [0.05]
        and "Robustness" in html
        and "95% interval" in html
    )
    assert "The default report" in html and "rrps reproduce --full</code> adds" in html
    assert summary["formats"] == ["png"] and summary["full"] is False
    # tests/data/reproduce_quick_rows.json is the quick run's table, re-pinned only when a
    # result changes on purpose (CHANGELOG.md, "Pinned reproduction rows", says when and
    # why). Every row's text is pinned, and its numbers within the tolerances of
    # _assert_rows_match.
    pinned = json.loads(
        (Path(__file__).parents[1] / "data" / "reproduce_quick_rows.json").read_text()
    )
    _assert_rows_match(pinned, [{k: r[k] for k in PINNED} for r in summary["table"]])
    # every row says whether it agrees with the paper; the run ends with the count
    # and the most important differences, first the paper's boundary values
    st = summary["statements"]
    assert {r["verdict"] for r in summary["table"]} <= {"agrees", "differs", "rrps"}
    assert st["agrees"] >= 8 and st["differs"] >= 15 and len(st["top"]) == 5
    assert "boundary values" in st["top"][0] and "(and 4 more like it)" in st["top"][0]
    assert st["top"][0] in out and "Summary" in html and "differ (" in out
    # one section per configuration in the paper's order, then rrps' own study; every
    # figure shown once, in its case's section; notes shared by rows become footnotes
    pos = [html.index(f'id="s{s}"') for s in ("5.1", "5.2", "5.3", "beyond")]
    assert pos == sorted(pos)
    imgs = re.findall(r'<img src="([^"]+)"', html)
    assert len(imgs) == len(set(imgs)) >= 30 and all((tmp_path / f).exists() for f in imgs)
    s52 = html[pos[1] : pos[2]]
    assert "II_30_30_orientation.png" in s52 and "III_cartesian.png" not in s52
    assert re.search(r"see \[\d+\]", html) and 'class="fn">[1]' in html
    # the paper's figures in its order, each with rrps' panels, sentences and statements;
    # the mechanism at its singular poses (Fig. 4), the projection (Fig. 6a), and the five
    # crossings animated
    nums = re.findall(r'<article class="pf" id="[^"]+"><h3>(Figs?\. [\d-]+)', html)
    assert nums == ["Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "Figs. 8-10"] + [
        f"Fig. {k}" for k in range(11, 18)
    ], nums
    assert "Not produced" not in html and "holds no data" not in html
    assert "the vertex (0.153, 0.153, 0.153) m" in html  # Fig. 5's sentence, from the run
    assert summary["cases"]["I_54.7_paper"]["projection"]["path_off_plane_m"] < 1e-12
    for f in (
        "I_54.7_paper_mechanism.png",
        "II_30_30_mechanism.png",
        "III_mechanism.png",
        "I_54.7_paper_projection.png",
        "I_54.7_paper_projection.csv",
    ):
        assert (tmp_path / f).exists(), f
    for key in ("I_54.7_paper", "I_60", "II_30_30", "II_45_45", "III"):
        assert (tmp_path / f"{key}_crossing.mp4").stat().st_size > 10_000, key
        assert html.count(f'<video controls muted preload="metadata" src="{key}_crossing.mp4"') == 1
    _in_browser(tmp_path / "index.html")


SECTIONS = ["s5.1", "s5.2", "s5.3", "sbeyond"]


def _artefacts(tmp: Path) -> Path:
    """Where screenshots go: $RRPS_ARTIFACTS (CI keeps it), else the test's folder."""
    out = Path(os.environ.get("RRPS_ARTIFACTS", tmp))
    out.mkdir(parents=True, exist_ok=True)
    return out


def _need_browser():
    from tests.browser import chromium

    if chromium() is None:
        if os.environ.get("CI"):
            pytest.fail("CI needs Debian's chromium for the browser test (.ci/run installs it)")
        pytest.skip("no chromium on this machine (apt-get install chromium)")


def _in_browser(index: Path):
    """The report in headless Chromium, at laptop and phone width: no
    console error, no broken image or video, every section there; screenshots kept."""
    from tests.browser import inspect_page

    _need_browser()
    for width, name in ((1280, "report_desktop.png"), (420, "report_narrow.png")):
        r = inspect_page(index, _artefacts(index.parent) / name, width)
        assert not r["errors"] and not r["broken"], r
        assert r["sections"] == SECTIONS, r["sections"]
        assert r["overflow"] <= 1, f"the page is {r['overflow']} px wider than {width} px"
        assert not _legibility_faults(r, width, index.parent), _legibility_faults(
            r, width, index.parent
        )
        shots = _artefacts(index.parent)  # the top, each configuration, Fig. 15
        for part in ("top", "s5_1", "s5_2", "s5_3", "fig15"):
            assert (shots / f"{name[:-4]}_{part}.png").stat().st_size > 1000, part
    local = [h for h in r["links"] if h.endswith(".html")]
    assert len(local) == 3 and all((index.parent / h).exists() for h in local), local
    for h in local:  # the interactive 3-D views: plotly inlined, no error, offline
        v = inspect_page(index.parent / h, _artefacts(index.parent) / f"view_{h}.png")
        assert not v["errors"] and v["plots"] == 1, (h, v["errors"])


#: the smallest rendered share of a figure's pixel width: the figures' 12 pt text, saved
#: at 150 dpi (25 px), renders no smaller than the page's 16 px body text
LEGIBLE_SCALE = 0.64


def _legibility_faults(r: dict, width: int, folder: Path) -> list[str]:
    """What a reader could not read or use in :func:`tests.browser.inspect_page`'s answer
    at ``width`` px: figures more than two to a row at 1280 px (one at 420 px) or shown
    below LEGIBLE_SCALE of their pixel width, images not linked to their file, videos
    without a poster, captions that are not sentences, words split inside table cells."""
    faults = [f"split in a table: {w}" for w in r["split_words"]]
    wide = 540 if width >= 1280 else 0.8 * (width - 40)
    for f in r["figures"]:
        if f["kind"] == "other":
            continue
        if f["width"] < wide:
            faults.append(f"{f['src']}: {f['width']} px wide at {width} px")
        if f["kind"] == "img" and width >= 1280 and f["width"] < LEGIBLE_SCALE * f["natural"]:
            faults.append(f"{f['src']}: shown at {f['width']} of {f['natural']} px")
        if f["kind"] == "img" and not f["linked"]:
            faults.append(f"{f['src']}: not linked to its file")
        if f["kind"] == "video" and not (f["poster"] and (folder / f["poster"]).exists()):
            faults.append(f"{f['src']}: no poster")
        c = f["caption"]
        if not (re.match(r"[A-Z(0-9]|det", c) and c.endswith(".") and len(c.split()) >= 6):
            faults.append(f"{f['src']}: caption not a sentence: {c!r}")
    return faults


def test_browser_check_can_fail(tmp_path):
    """The browser check sees a console error, a broken image and a missing section."""
    from tests.browser import inspect_page

    _need_browser()
    page = tmp_path / "index.html"
    page.write_text(
        '<!DOCTYPE html><html><body><section id="s5.1"></section>'
        '<img src="missing.png"><video src="missing.mp4"></video>'
        '<script>console.error("boom")</script>'
        '<div style="width:3000px">wide</div></body></html>'
    )
    r = inspect_page(page, tmp_path / "shot.png", width=420)
    assert r["errors"] and r["broken"] == ["missing.png", "missing.mp4"]
    assert r["sections"] != SECTIONS
    assert r["overflow"] > 1000
    assert (tmp_path / "shot.png").stat().st_size > 1000
    # the legibility checks, on what the old report did: three figures to a row, words
    # broken anywhere in narrow cells, phrases for captions, videos without posters
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.8))
    fig.add_subplot().plot([0, 1])
    fig.savefig(tmp_path / "a.png", dpi=150)
    page.write_text(
        "<!DOCTYPE html><html><head><style>figure{margin:0}figure img,figure video"
        '{width:100%}</style></head><body style="width:1248px">'
        '<div style="display:grid;grid-template-columns:repeat(3,1fr)">'
        '<figure><img src="a.png"><figcaption>forces_before</figcaption></figure>'
        '<figure><video src="v.mp4"></video><figcaption>The crossing, animated over two '
        "seconds.</figcaption></figure></div>"
        '<table><tr><td style="width:40px;max-width:40px;overflow-wrap:anywhere">'
        "polynomial ratio 1.0001</td></tr></table></body></html>"
    )
    r = inspect_page(page, tmp_path / "shot.png", width=1280)
    faults = " | ".join(_legibility_faults(r, 1280, tmp_path))
    for want in (
        "a.png: 4",
        "shown at",
        "not linked",
        "v.mp4: no poster",
        "caption not a sentence: 'forces_before'",
        "split in a table: polynomial",
    ):
        assert want in faults, (want, faults)


PINNED = ("item", "paper", "ours", "diff", "note")


_NOISE = re.compile(r"\d(?:\.\d+)?e-(?:0?9|[1-9]\d)\b")


def _rounding_masked(rows):
    return [
        {k: _NOISE.sub("~0", v) if isinstance(v, str) else v for k, v in r.items()} for r in rows
    ]


_NUMBER = re.compile(r"(?<![A-Za-z_\d.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
_GROUP = re.compile(r"\(([^()]*)\)")
#: rows on planned motions (their plans, the MuJoCo checks and closed-loop runs of them)
_PLANNED = re.compile(r"rrps' crossing|simulator check|Robustness|effort at beta")
#: a planned motion that a multi-start NLP makes is a local optimum, which moves between
#: machines (CPU, BLAS, library builds) though it is the same on one machine run after
#: run: such rows' numbers have moved by up to 4.4 % of their scale between two hosts,
#: and the MuJoCo agreement of their plans (rounding and solref) by more. Their numbers
#: must agree to PLAN_REL of their scale (a number's own size, or the largest in its
#: parenthesised group), or both lie
#: below PLAN_NOISE (in the row's unit: N, m, deg); the run's own checks (``tracked``,
#: the MuJoCo agreement in tests/planning/test_planning.py) hold their physics. Other rows are
#: computed without an optimiser: their numbers agree to the printed digits (OTHER_REL).
PLAN_REL, PLAN_NOISE, OTHER_REL = 0.10, 0.01, 2e-3


def _numbers(text: str):
    """(text with its numbers replaced by #, [(number, scale)]); ~0 (masked noise) is 0."""
    text = re.sub(r"~(?=0)", "", text)
    groups = [m.span() for m in _GROUP.finditer(text)]
    vals = [(m.start(), float(m.group())) for m in _NUMBER.finditer(text)]
    out = []
    for pos, v in vals:
        span = next(((a, b) for a, b in groups if a <= pos < b), None)
        grp = [abs(w) for p, w in vals if span and span[0] <= p < span[1]] or [abs(v)]
        out.append((v, max(grp)))
    return _NUMBER.sub("#", text), out


def _assert_rows_match(pinned, rows):
    """Each row's text equal to its pin with numbers masked; its numbers within PLAN_REL
    (rows on planned motions, or both below PLAN_NOISE) or OTHER_REL of their scale."""
    assert len(rows) == len(pinned), (len(rows), len(pinned))
    for want, got in zip(pinned, _rounding_masked(rows)):
        planned = bool(_PLANNED.search(want["item"]))
        rel = PLAN_REL if planned else OTHER_REL
        for k in PINNED:
            (tw, nw), (tg, ng) = _numbers(str(want[k])), _numbers(str(got[k]))
            assert tg == tw, (want["item"], k, got[k], want[k])
            for (a, sa), (b, sb) in zip(nw, ng):
                if planned and max(abs(a), abs(b)) < PLAN_NOISE:
                    continue
                assert abs(a - b) <= rel * max(sa, sb), (want["item"], k, a, b, got[k])


def test_statement_summary_counts_and_orders():
    """The summary counts verdicts and lists one headline per kind of difference in the
    order of report.FINDINGS, at most five; rows without a verdict are rrps' own."""
    from rrps.report import FINDINGS, statement_summary

    rows = (
        [{"verdict": "agrees"}] * 3
        + [{}] * 2
        + [
            {"verdict": "differs", "finding": k, "headline": f"{k} {i}"}
            for k in reversed(FINDINGS)
            for i in range(2)
        ]
    )
    st = statement_summary(rows)
    assert (st["agrees"], st["differs"], st["rrps_only"]) == (3, 2 * len(FINDINGS), 2)
    assert st["top"] == [f"{k} 0 (and 1 more like it)" for k in FINDINGS[:5]]


def test_row_pin_masks_only_rounding_noise():
    """The pin's mask hides values below 1e-8 and nothing else: a changed force, time or
    error in a row is still caught."""
    row = {"ours": "MAE (9.83e-12, 2.1e-15) N, max 9.811e-09 N; peak |tau| 13.26 N, 1.3e-06 m"}
    assert (
        _rounding_masked([row])[0]["ours"]
        == "MAE (~0, ~0) N, max ~0 N; peak |tau| 13.26 N, 1.3e-06 m"
    )
    changed = {"ours": row["ours"].replace("13.26", "13.27")}
    assert _rounding_masked([changed]) != _rounding_masked([row])


def test_row_pin_fails_on_a_changed_row():
    """The pin's tolerances: a planned row passes at 4.4 % off (the spread measured between
    machines) and fails at 11 %, or on any change of its words; a row computed without an
    optimiser fails at 0.5 %."""

    def rows(peak, words="peak", item="II_45_45: rrps' crossing"):
        return [
            dict(
                {k: "-" for k in PINNED},
                item=item,
                ours=f"{words} |tau| {peak} N at (0.48, 1.535) s; legs 1.2e-05 m",
            )
        ]

    _assert_rows_match(rows(222.0), rows(212.2))
    _assert_rows_match(
        rows(222.0), [dict(rows(222.0)[0], ours=rows(222.0)[0]["ours"].replace("1.2e-05", "3e-03"))]
    )  # both ~0
    for bad in (rows(197.0), rows(222.0, "mean"), rows(222.0) * 2):
        with pytest.raises(AssertionError):
            _assert_rows_match(rows(222.0), bad)
    other = "III: singularity at theta = 60.0000 deg"
    with pytest.raises(AssertionError):
        _assert_rows_match(rows(222.0, item=other), rows(223.1, item=other))


def test_full_adds_every_controller_level_and_format(monkeypatch):
    """What `rrps reproduce --full` adds to the default report: every controller of the
    robustness study (each in one worker's group) at every level, the SVG and PDF copies;
    the page says which report it is. --formats, then $RRPS_FIGURE_FORMATS, win over
    both defaults."""
    from rrps import report
    from rrps.report import html as page_html
    from rrps.report import reproduction as rp
    from rrps.report import run

    assert run._robustness_groups(False) == (rp.ROBUSTNESS_LAWS[:1],)
    groups = run._robustness_groups(True)
    assert len(groups) == 2 and sorted(sum(groups, ())) == sorted(rp.ROBUSTNESS_LAWS)
    monkeypatch.delenv("RRPS_FIGURE_FORMATS", raising=False)
    assert report.report_formats(None, False) == ("png",)
    assert report.report_formats(None, True) == ("png", "svg", "pdf")
    assert report.report_formats(("png", "pdf"), True) == ("png", "pdf")
    monkeypatch.setenv("RRPS_FIGURE_FORMATS", "png,svg")
    assert report.report_formats(None, True) == ("png", "svg")
    page = [page_html._full_html({"full": f, "formats": ["png"]}) for f in (False, True)]
    assert "The default report" in page[0] and "--full</code> adds" in page[0]
    assert "The full report" in page[1]
    assert all(all(html.escape(a) in p for a in page_html.FULL_ADDS) for p in page)


def test_help_lists_every_command_with_a_whole_sentence(capsys):
    """`rrps --help` describes each command in a complete short sentence (the
    descriptions were cut mid-sentence)."""
    assert run(["--help"]) == 0
    out = capsys.readouterr().out
    commands = out.split("Commands:")[1].strip().splitlines()
    assert len(commands) == 13
    for line in commands:
        assert line.rstrip().endswith(".") and not line.rstrip().endswith("..."), line


def test_paper_figures_cover_section_5_and_say_when_data_are_missing():
    """rrps.report.sections lists Figs. 4-17 in the paper's order, each in its section; a figure
    whose data the summary lacks says so instead of inventing text."""
    from rrps.report.sections import FIGURES, figure_text

    nums = []
    for f in FIGURES:
        lo, _, hi = f.number.split(" ", 1)[1].partition("-")
        nums += list(range(int(lo), int(hi or lo) + 1))
    assert nums == list(range(4, 18))
    assert [f.section for f in FIGURES] == sorted(f.section for f in FIGURES)
    for f in FIGURES:
        assert figure_text(f, {"params": {"a": 0.25, "b": 0.125}}).startswith(
            "(the reproduction holds no data"
        )


def test_per_leg_alpha_on_the_command_line_and_in_toml(capsys, tmp_path):
    """--alpha 0,90,90 (or alpha = [0, 90, 90] in the params file) gives the mixed
    configuration; a wrong count, or a named configuration with mixed alphas, exits 2
    with one line naming the field."""
    code, out, _ = call(capsys, "pose", "--alpha", "0,90,90", "--x", "0,20,10", "--json")
    d = json.loads(out)
    assert code == 0 and d["configuration"] == "mixed" and d["alphas_deg"] == [0, 90, 90]
    f = tmp_path / "p.toml"
    f.write_text("a = 0.25\nalpha = [0, 90, 90]\nbeta = 50\n")
    code, out, _ = call(capsys, "pose", "--params", str(f), "--x", "0,20,10", "--json")
    d2 = json.loads(out)
    assert code == 0 and d2["alphas_deg"] == [0, 90, 90] and d2["beta_deg"] == 50
    assert d2["p"] != d["p"]  # beta 50 deg, not 54.7
    for args, field in (
        (["--alpha", "0,90"], "alpha"),
        (["--config", "II", "--alpha", "0,90,90"], "config"),
        (["--config", "mixed", "--alpha", "30"], "alpha"),
    ):
        code, _, err = call(capsys, "pose", *args, "--x", "0,20,10")
        assert code == 2 and err.count("\n") == 1 and f"{field} = " in err, err
    f.write_text("alpha = [0, 90]\n")
    code, _, err = call(capsys, "pose", "--params", str(f), "--x", "0,20,10")
    assert code == 2 and "alpha = " in err


def test_the_reproductions_processes_plan_a_case_once(tmp_path, monkeypatch):
    """rrps.report.reproduction.share_plans: a plan made by one process is loaded by the next that
    asks for it (the crossing stage and the robustness study share ROBUSTNESS_KEY's plan);
    without a shared folder each process plans again."""
    from rrps.report import reproduction as rp

    made = []
    monkeypatch.setattr(
        rp,
        "_plan_case",
        lambda mech, key, family, **kw: made.append(key) or (f"plan of {key} {family}", 1.0),
    )
    monkeypatch.setattr(rp, "_PLANS", {})
    suite = rp.share_plans(str(tmp_path))  # the suite's shared folder (conftest.py)
    try:
        first = rp.case_plan("mech", "III")
        rp._PLANS.clear()  # as in another process
        assert rp.case_plan("mech", "III") == first and made == ["III"]
        assert rp.case_plan("mech", "III", family="polynomial") != first and len(made) == 2
        rp.share_plans(None)
        rp._PLANS.clear()
        rp.case_plan("mech", "III")
        assert len(made) == 3  # the check can fail: nothing shared, planned again
    finally:
        rp.share_plans(suite)


@pytest.mark.slow
def test_an_unchanged_rerun_comes_from_the_results_cache(tmp_path, capsys, monkeypatch):
    """`rrps reproduce` twice with nothing changed: the second run copies the report from
    the results cache, every file byte for byte the first run's; a cache entry with an
    altered file is not used (the report is computed again from the kept stages, its table
    the same as the first run's, a damaged stage file computed again) and is replaced;
    --no-cache computes every stage afresh."""
    import filecmp

    cache = tmp_path / "cache"
    monkeypatch.setenv("RRPS_REPORT_CACHE", str(cache))
    monkeypatch.setenv("RRPS_FIGURE_FORMATS", "png")
    monkeypatch.chdir(tmp_path)  # --out relative, as the README's command gives it

    def reproduce(name, *extra):
        code, out, err = call(capsys, "reproduce", "--quick", "--out", name, *extra)
        assert code == 0, err
        return "from the results cache" in out

    def same(a, b):
        files = [
            {p.relative_to(tmp_path / d) for p in (tmp_path / d).rglob("*") if p.is_file()}
            for d in (a, b)
        ]
        _, mismatch, errors = filecmp.cmpfiles(
            tmp_path / a, tmp_path / b, sorted(files[0]), shallow=False
        )
        return files[0] == files[1] and not mismatch and not errors

    def stages():  # {stage file: its inode} (a file written again gets a new one)
        return {p.name: p.stat().st_ino for p in (cache / "stages").glob("*.pickle")}

    assert not reproduce("first")
    assert reproduce("second") and same("first", "second")
    kept = stages()
    assert sorted({n.split("-")[0] for n in kept}) == ["crossing_case", "planner", "robustness"]
    assert len(kept) == 7  # five cases, one study, the planner table
    (entry,) = [p for p in cache.iterdir() if not p.name.startswith(".") and p.name != "stages"]
    with open(entry / "III_orientation.csv", "a") as fh:
        fh.write("0,0,0\n")
    damaged = sorted(n for n in kept if n.startswith("crossing_case"))[0]
    with open(cache / "stages" / damaged, "r+b") as fh:
        fh.seek(-3, 2)
        fh.write(b"\x00\x01\x02")
    assert not reproduce("third")
    table = [
        json.loads((tmp_path / d / "summary.json").read_text())["table"] for d in ("first", "third")
    ]
    assert table[0] == table[1]
    again = stages()
    assert [n for n in kept if again[n] != kept[n]] == [damaged]
    assert reproduce("fourth") and same("third", "fourth")
    assert not reproduce("fifth", "--no-cache")
    assert not set(stages().items()) & set(again.items())  # every stage computed afresh
