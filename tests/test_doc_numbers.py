"""Every number rrps computes that the README or a documentation page states is checked
here against a fresh computation, at the precision the page prints it (within half a unit
of its last digit); every other number with a unit on a page is an input, a setting, a
tolerance or the paper's printed value, listed per page in GIVEN. A number added to a page
fails ``test_every_number_is_checked_or_given`` until it is one or the other, and a
computed number that goes stale fails ``test_the_pages_numbers_are_computed``.

A claim is a page's text with ``{}`` where each checked number stands (whitespace matches
any line break), and the function that computes those numbers. Claims whose numbers a
page's own example prints are checked where the example runs (CHECKED_ELSEWHERE).
Measured times are not typed in the pages: they are in benchmarks/README.md, dated, with
the command that measures each.
"""

import functools
import math
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md"] + sorted(
    f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md") if p.name != "cli.md"
)  # cli.md: generated from --help

_NUM = r"-?\d+(?:\.\d+)?(?:e-?\d+)?"
#: a number with a unit (or a percentage): what the pages state as a quantity
TOKEN = re.compile(
    r"(?<![\w.])" + _NUM + r"\s?(?:\(N m\)\^2 s|N\^2 s|N m|kg m\^2|N s|N|ms|s"
    r"|%|deg|rad/s\^2|rad/s|m/s\^2|mm|m|fps|px|1/s|kN|MN)(?![\w^])"
)


def text_of(page: str) -> str:
    """A page's text with every run of white space one space."""
    return re.sub(r"\s+", " ", (ROOT / page).read_text())


def claim_matches(text: str, template: str) -> list[tuple[tuple[int, int], list[str]]]:
    """Where ``template`` (``{}`` for a number) occurs in ``text``: (span, numbers)."""
    parts = [re.sub(r"\\ ", r"\\s+", re.escape(p)) for p in template.split("{}")]
    pattern = f"({_NUM})".join(parts)
    return [(m.span(), list(m.groups())) for m in re.finditer(pattern, text)]


def agrees(printed: str, value: float) -> bool:
    """Whether ``value`` rounds to ``printed`` (half a unit of its last digit)."""
    mant, _, exp = printed.partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    unit = 10.0 ** (int(exp or 0) - decimals)
    return abs(float(printed) - value) <= 0.5 * unit * (1 + 1e-9)


def check_claim(page: str, template: str, values) -> None:
    """Assert that ``template`` is on ``page`` and its numbers are ``values``."""
    found = claim_matches(text_of(page), template)
    assert found, f"{page}: no text like {template!r}"
    for _, printed in found:
        values = list(values)
        assert len(printed) == len(values), (page, template)
        bad = [(p, v) for p, v in zip(printed, values) if not agrees(p, v)]
        assert not bad, f"{page}: {template!r} states {printed}, rrps computes {values}"


# ------------------------------------------------------------------ what rrps computes
@functools.cache
def _mech(key: str):
    from rrps.report import reproduction as rp
    from rrps.rrps3.model import Mechanism, Params

    return Mechanism(Params(), rp.paper_case(key)["config"])


@functools.cache
def _case_plan(key: str):
    from rrps.report import reproduction as rp

    return rp.case_plan(_mech(key), key)[0]


@functools.cache
def _given(key: str):
    """The paper's own boundary values planned as stated (forced)."""
    from rrps.report import reproduction as rp

    return rp.paper_values_plan(_mech(key), key)


@functools.cache
def _config_III():
    from rrps import paper
    from rrps.report import reproduction as rp

    return rp.config_III_plans(_mech("III"), rp.paper_case("III"), paper.PAPER_PLANS["III"])


def _physical_points_deg(key: str) -> list[float]:
    from rrps import paper
    from rrps.report import reproduction as rp
    from rrps.rrps3.model import Params

    case = next(c for c in paper.paper_paths() if c["key"] == key)
    _, _, pts = rp.path_points(Params(), case)
    return [math.degrees(p.value) for p in pts if p.kind == "physical"]


def _polynomial_rel(pkey: str) -> float:
    """The printed polynomial's largest relative difference, t^4..t^11, from the one its
    boundary values give."""
    from rrps.report import reproduction as rp

    pp = rp.paper_polynomial(pkey, _mech(pkey))
    return float(np.max(np.abs(pp.ours[4:] - pp.printed[4:]) / np.abs(pp.printed[4:])))


def _rel_90(pkey: str) -> float:
    from rrps.report import reproduction as rp

    return rp.paper_polynomial(pkey, _mech(pkey)).rel_90


def _printed_at(pkey: str, k: int) -> float:
    from rrps import paper

    return paper.printed_polynomial_check(pkey)["theta_at_knots_deg"][k]


def _gravity():
    from rrps.report import reproduction as rp

    return rp.gravity_terms(_mech("III"), _given("III").crossings[0])


@functools.cache
def _III_knots():
    from rrps.report import reproduction as rp

    return rp.case_question(_mech("III").params, "III")[1]


@functools.cache
def _shortest(limit: float):
    from rrps.planning import Limits, plan

    pl = plan(_mech("III"), _III_knots(), (1,), objective="time", limits=Limits(tau=(limit,) * 3))
    c = pl.certificate
    return [pl.duration, c["shortest_duration_s"], 100 * c["gap_rel"]]


@functools.cache
def _theta_z():
    from rrps.planning import path_knots, plan

    kn = path_knots(
        (0.0, 0.0, 0.0),
        (1, 2),
        [[math.radians(v) for v in (30, 60, 90)], [0.33799, 0.33799, 0.32]],
        (0, 1, 2),
    )
    pl = plan(_mech("III"), kn, (1, 2))
    return [pl.peak, pl.certificate["lower_bound_N"], 100 * pl.certificate["gap_rel"]]


@functools.cache
def _mixed() -> dict:
    """The conventions page's mixed configuration (alpha 0, 90, 90 deg), planned."""
    import contextlib
    import io
    import json
    import tempfile

    from rrps.cli import run
    from tests.conftest import MIXED_PLAN

    buf = io.StringIO()
    with tempfile.TemporaryDirectory() as out, contextlib.redirect_stdout(buf):
        assert run([*MIXED_PLAN, "--json", "--out", f"{out}/plan"]) == 0
    return json.loads(buf.getvalue())


def _animations() -> list[float]:
    from rrps.cli.planning import animate
    from rrps.plotting import FRAME_PX
    from rrps.report import reproduction as rp

    fps = next(o.default for o in animate.params if o.name == "fps")
    return [
        rp.ANIMATION_FPS,
        rp.ANIMATION_SLOW,
        rp.ANIMATION_PLAY_FPS,
        *rp.ANIMATION_PX,
        fps,
        *FRAME_PX,
    ]


def _report_pace() -> list[float]:
    """How much slower than real time the report's videos play near t_s, and within what
    time of it."""
    from rrps.report import reproduction as rp

    return [rp.ANIMATION_SLOW * rp.ANIMATION_FPS / rp.ANIMATION_PLAY_FPS, rp.ANIMATION_WINDOW]


def _cert(key: str) -> dict:
    return _case_plan(key).certificate


#: page -> [(template, the numbers it states)]
CLAIMS = {
    "docs/planner.md": [
        (
            "Configuration III at 0, 1, 2 s waits {} s at the end",
            lambda: [_case_plan("III").solver["waits_s"][-1]],
        ),
        (
            "pulled, it crosses at {} N against the static floor {} N",
            lambda: [_case_plan("II_45_45").peak, max(_case_plan("II_45_45").static)],
        ),
        (
            "it arrives on time at {} N, against the bound {} N.",
            lambda: [_case_plan("II_30_30").peak, _cert("II_30_30")["lower_bound_N"]],
        ),
        ("| 30 N | {} s | {} s | {} % |", lambda: _shortest(30.0)),
        ("| 50 N | {} s | {} s | {} % |", lambda: _shortest(50.0)),
        (
            "gets the bound {} N, its static floor",
            lambda: [_mixed()["certificate"]["lower_bound_N"]],
        ),
        ("0.32 m at 0, 1, 2 s: {} N (bound {} N, gap {} %)", _theta_z),
    ],
    "docs/planning.md": [
        (
            "z = 3 sqrt(13)/32): {} N, certified bound {} N (gap {} %), static floor {} N.",
            lambda: [
                _case_plan("III").peak,
                _cert("III")["lower_bound_N"],
                100 * _cert("III")["gap_rel"],
                max(_case_plan("III").static),
            ],
        ),
        (
            "(Configuration III at rest at both ends: {} s, certified shortest {} s)",
            lambda: _shortest(30.0)[:2],
        ),
    ],
    "docs/conventions.md": [
        (
            "plans to {} N against a static bound of {} N",
            lambda: [_mixed()["peak_N"], _mixed()["static_lower_bound_N"]],
        ),
    ],
    "docs/commands.md": [
        (
            "bars; {} x {} pixels, `--fps` frames per second of motion time (default {}, real "
            "time)",
            lambda: [_animations()[i] for i in (6, 7, 5)],
        ),
        ("{} times slower within {} s of each t_s.", _report_pace),
    ],
    "docs/report.md": [
        (
            "{} frames per second of motion time, {} times as many near each t_s, played at {} "
            "per second, at {} x {} pixels; `rrps animate` draws {} fps in real time at {} x {}",
            _animations,
        ),
    ],
    "docs/findings.md": [
        (
            "at -{} and {} deg (30/30) and at -{} deg (45/45)",
            lambda: [
                -_physical_points_deg("II_30_30")[0],
                _physical_points_deg("II_30_30")[1],
                -_physical_points_deg("II_45_45")[0],
            ],
        ),
        (
            "(residual {} N s: tau ~ {}/(t - t_s) N)",
            lambda: [_given("I_54.7_paper").crossings[0].conditions[1].residual] * 2,
        ),
        (
            "needs theta-ddot = {} rad/s^2 at the paper's rate",
            lambda: [_config_III().poly.crossings[0].jet[2][1]],
        ),
        (
            "leaves sigma = {} N s (tau ~ {}/(t - t_s) N)",
            lambda: [_given("III").crossings[0].conditions[0].residual] * 2,
        ),
        ("With g = 0 the same condition gives {} rad/s^2", lambda: [_gravity().accel_without_g]),
        (
            "the polynomial through {} rad/s^2 re-crosses",
            lambda: [_config_III().poly.crossings[0].jet[2][1]],
        ),
        (
            "with a peak of {} N against a static lower bound of {} N",
            lambda: [_case_plan("III").peak, max(_case_plan("III").static)],
        ),
        (
            "it still crosses, but at {} N (the motion must dwell and then turn hard to meet {} "
            "rad/s^2)",
            lambda: [_config_III().spline.peak, _config_III().poly.crossings[0].jet[2][1]],
        ),
        ("theta in 0.5-120 deg ({} N)", lambda: [_config_III().fast.peak]),
        (
            "(30/30: {} N, two crossings; 45/45: {} N against a static floor of {} N)",
            lambda: [
                _case_plan("II_30_30").peak,
                _case_plan("II_45_45").peak,
                max(_case_plan("II_45_45").static),
            ],
        ),
        (
            "the stated boundary values give their coefficients within {}-{} %",
            lambda: sorted(100 * _rel_90(k) for k in ("II_30_30", "II_45_45")),
        ),
        (
            "Eqs. 26 and 36 follow from Eqs. 25 and 35 within {} % and {} %",
            lambda: [100 * _polynomial_rel("I_54.7_paper"), 100 * _polynomial_rel("III")],
        ),
        (
            "(Eq. 26 evaluated at t = 1 s gives {} deg, not 0)",
            lambda: [_printed_at("I_54.7_paper", 1)],
        ),
    ],
}

#: claims whose numbers a page's example prints, checked where the example runs:
#: page -> {name: template}
CHECKED_ELSEWHERE = {
    "docs/tutorial.md": {
        "plan": "max(p.static)) # bounded, {} N against {} N",
        "falling": 'm/s^2") # about {}: falling at t_s',
        "rise": "rise.lower_bound) # bounded, {} N against {} N",
        "pd": "`pd` tracks the plan and peaks at {} N, near the planned {} N.",
        "crossing": "it commands {} N, {} times the planned peak.",
    },
    "docs/commands.md": {
        "II": "with r from {} to {} 1/s along the Configuration II motion",
        "III": "and from {} to {} 1/s in Configuration III",
        "mujoco": "gives the same rates ({} against {} 1/s at the start of the Configuration II",
    },
    "docs/python.md": {"five-bar": "print(p.status, p.tau_max) # bounded, peak {} N m"},
}

#: page -> the numbers with units it states that rrps does not compute (inputs, settings,
#: tolerances, the paper's printed values)
_FIGURE_CASE = {"1 s", "2 s", "60 deg", "90 deg"}  # the README's figure: its knots
_AT_TS = {"0.1 mm", "0.1 deg"}  # the closed loop's tolerances at t_s
GIVEN = {
    "README.md": _FIGURE_CASE,
    "docs/index.md": _FIGURE_CASE,
    "docs/findings.md": {
        "60 deg",
        "0 deg",
        "30 deg",
        "45 deg",
        "-60 deg",
        "3.86 rad/s^2",
        "1.42 rad/s",
        "0.67 rad/s^2",
        "90 deg",
        "2 s",
        "1 s",
        "-1.57 rad",
    }
    | _AT_TS,
    "docs/install.md": {"5 %", "95 %"},  # the default study's level, Wilson's 95 %
    "docs/planner.md": {  # knots, settings, tolerances
        "-10 deg",
        "60 deg",
        "90 deg",
        "2 s",
        "0.1 s",
        "0.01 N",
        "0.1 %",
        "0.2 %",
        "1 %",
        "2 %",
    }
    | _AT_TS,
    "docs/planning.md": {
        "0.1 %",
        "1 mm",
        "1e-6 s",
        "2 %",
        "2 s",
        "20 %",
        "50 %",
        "8 %",
        "5 %",
        "99 %",
        "1 %",
        "2m",
    }
    | _AT_TS,  # 2m: a degree, 2m + 1
    "docs/python.md": {"0.09 m", "0.118 m", "2 s"},  # the five-bar's links; the motion
    "docs/sweeps.md": {"54.7 deg"},
    "docs/tutorial.md": {"0.5 mm", "1e-6 N", "2e-3 m"},  # an input; the bounds asserted
    "docs/conventions.md": {  # Table 1, the paper's poses, the knots
        "-29.4962 deg",
        "-30 deg",
        "0.01 m",
        "0.015 m",
        "0.09 m",
        "0.1 m",
        "10 m/s^2",
        "5 %",
        "54.7356 deg",
        "60 deg",
        "90 deg",
    },
    "docs/development.md": {  # tolerances, the browser test's widths
        "1 mm",
        "5 %",
        "5 mm",
        "1280 px",
        "420 px",
        "64 %",
    }
    | _AT_TS,
    "docs/closed-loop.md": {  # defaults, tolerances, study levels
        "0.5 mm",
        "1 mm",
        "1 ms",
        "10 %",
        "5 %",
        "5 mm",
        "50 N",
        "60 rad/s",
        "95 %",
    }
    | _AT_TS,
    "docs/commands.md": {  # inputs, defaults, allowed ranges
        "-10 deg",
        "0.1 s",
        "0.33 m",
        "1 %",
        "1 m",
        "1 mm",
        "1 s",
        "10 m",
        "100 m/s^2",
        "1e-3 s",
        "1e-4 s",
        "1e6 s",
        "2 %",
        "30 deg",
        "30 s",
        "3600 s",
        "50 deg",
        "54.7356 deg",
        "60 deg",
        "60 s",
        "720 deg",
        "89 deg",
    },
}


def _claims(page: str):
    return CLAIMS.get(page, []) + [(t, None) for t in CHECKED_ELSEWHERE.get(page, {}).values()]


@pytest.mark.parametrize("page", PAGES)
def test_every_number_is_checked_or_given(page):
    """Each number with a unit on a page lies in a checked claim or is given."""
    text = text_of(page)
    spans = [s for t, _ in _claims(page) for s, _ in claim_matches(text, t)]
    loose = sorted(
        {m.group() for m in TOKEN.finditer(text) if not any(a <= m.start() < b for a, b in spans)}
        - GIVEN.get(page, set())
    )
    assert not loose, f"{page}: computed or given? {loose}"


@pytest.mark.parametrize("page", sorted(CLAIMS))
def test_the_pages_numbers_are_computed(page):
    """Each claim of a page is on it and its numbers are what rrps computes now."""
    for template, compute in CLAIMS[page]:
        check_claim(page, template, compute())


def test_a_stale_number_fails():
    """The check can fail: a number off by one unit in its last digit, or a claim the page
    no longer holds."""
    assert agrees("20.97", 20.9712) and not agrees("20.97", 20.9762)
    assert agrees("2.4e-3", 2.44e-3) and not agrees("2.4e-3", 2.46e-3)
    assert agrees("-0.60", -0.6049) and not agrees("24.7", 24.15)
    with pytest.raises(AssertionError, match="rrps computes"):
        check_claim("docs/findings.md", "with a peak of {} N against", [24.7])
    with pytest.raises(AssertionError, match="no text like"):
        check_claim("docs/findings.md", "a peak of {} kN", [1.0])
