"""Every input answered: generated invocations of every command, run in process.

Each invocation is built field by field from a pool of values that rrps must accept in
some context ("good") and a pool it must refuse in every context ("bad", tagged). The
outcomes allowed:

* exit 0: stdout JSON (with --json) is RFC 8259 JSON; every file written is finite
  (no 'nan' or 'inf' in a CSV, strict JSON, an MJCF that MuJoCo loads); stderr is empty;
  and no field was tagged bad (else: a silent acceptance);
* exit 2 or 3: exactly one stderr line, ``rrps: error:`` or ``rrps: check failed:``, and
  the sandbox exactly as it was (no file left behind, none changed).

Anything else (an exception, a warning, exit 1, a run over SLOW_S) is a defect. Hypothesis
runs derandomized (a fixed seed). The counts per command and outcome are written to
$RRPS_FUZZ_REPORT (JSON) when it is set.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import os
import random
import shutil
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from rrps.cli import run
from tests.conftest import plan_iii

pytestmark = pytest.mark.slow

#: longest a single invocation may take before it counts as a hang, s
SLOW_S = 45.0
COUNTS: Counter = Counter()
SLOWEST: dict = {}

BAD_NUMBERS = [
    "nan",
    "inf",
    "-inf",
    "1e309",
    "abc",
    "",
    " ",
    "1e300",
    "-1e300",
    "9" * 400,
    "1..2",
    "0x10",
    "--",
    "1e5000",
]


@pytest.fixture(scope="module", autouse=True)
def _png_only():
    """The figures' SVG copies are left out here ($RRPS_FIGURE_FORMATS): the fuzz checks
    exit codes, messages and the files written, and the PNG draws every artist of every
    figure (the SVG is a second rendering of the same artists, 40 % of a figure's save
    time). tests/test_inputs.py checks the variable itself."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RRPS_FIGURE_FORMATS", "png")
        yield


#: the examples each command's fuzz runs (scaled by $RRPS_FUZZ_SCALE), filled by _fuzz
EXPECTED: dict = {}


def _fuzz(command, n):
    """Hypothesis settings of n examples (times $RRPS_FUZZ_SCALE) for a fuzz test of
    ``command``, and a check, when the test ends, that all n were run and counted (so
    the total holds when the tests are spread over pytest-xdist workers)."""
    n = max(1, int(n * float(os.environ.get("RRPS_FUZZ_SCALE", "1"))))
    EXPECTED[command] = n
    conf = settings(
        max_examples=n,
        deadline=None,
        derandomize=True,
        database=None,
        phases=(Phase.explicit, Phase.generate),  # a failure reports its argv
        suppress_health_check=list(HealthCheck),
    )

    def deco(test):
        test = conf(test)

        @functools.wraps(test)
        def run_all(*args, **kwargs):
            before = _ran(command)
            test(*args, **kwargs)
            assert _ran(command) - before >= n, f"{command}: {_ran(command) - before} of {n} ran"

        return run_all

    return deco


def _ran(command) -> int:
    return sum(v for (c, _), v in COUNTS.items() if c == command)


# --------------------------------------------------------------------------- input files
def _motion_csv(x0, x1, n=21, T=1.0):
    from rrps.trajectory import rest_to_rest

    t = np.linspace(0, T, n)
    x, xd, xdd = rest_to_rest(np.array(x0), np.array(x1), T)(t)
    rows = [",".join(f"{v:.15g}" for v in (t[i], *x[i], *xd[i], *xdd[i])) for i in range(n)]
    return "t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3\n" + "\n".join(rows) + "\n"


D = np.radians
T_SMALL = _motion_csv([0, 0.1, 0], [0, 0.5, 0])
T_CHART = _motion_csv([0, D(-20), 0], [0, D(20), 0])  # passes theta = 0 exactly
T_III = _motion_csv([0, D(40), 0.33802], [0, D(80), 0.33802])  # passes 60 deg exactly


def _mutate_row(text, row, col, value):
    lines = text.splitlines()
    cells = lines[row].split(",")
    cells[col] = value
    lines[row] = ",".join(cells)
    return "\n".join(lines) + "\n"


GOOD_TRAJ = [
    T_SMALL,
    T_CHART,
    T_III,
    "\ufeff" + T_SMALL,
    T_SMALL.replace("\n", "\r\n"),
    T_SMALL.replace("xdd3\n", "xdd3,extra\n", 1),
]
BAD_TRAJ = [
    _mutate_row(T_SMALL, 5, 3, "nan"),
    _mutate_row(T_SMALL, 5, 3, "inf"),
    T_SMALL.replace(",xd2", ",xdz"),
    _mutate_row(T_SMALL, 8, 0, "0.3"),
    _mutate_row(T_SMALL, 3, 2, "abc"),
    T_SMALL.splitlines()[0] + "\n",
    "\n".join(T_SMALL.splitlines()[:2]) + "\n",
    "",
    _mutate_row(T_SMALL, 21, 0, "1e300"),
    T_SMALL.replace("0.1", "0.1\x00", 1),
    _mutate_row(T_SMALL, 4, 4, "x" * 200000),
    _mutate_row(T_SMALL, 2, 0, "0"),
]  # t repeated
GOOD_PARAMS = [
    "",
    "a = 0.25\n",
    "m_p = 2.0\nq_max = 0.7\n",
    "[params]\nb = 0.12\n",
    "\ufeffe_1 = 0.08\n",
]
BAD_PARAMS = [
    "a = -1\n",
    "a = 1e400\n",
    "m_1 = 0\n",
    "a = 'x'\n",
    "zz = 1\n",
    "a = true\n",
    "a = 1" + "0" * 400 + "\n",
    "a = nan\n",
    "not toml [",
    "q_min = 0.5\nq_max = 0.4\n",
    "[params]\na = 0.25\n[other]\nb = 1\n",
    "t_p = 1e-9\n",
    "d_1 = 0\n",
    "g = 1e6\n",
]
GOOD_LIMITS = ["tau_max = 400\n", "qd_max = [1, 1, 1]\nqdd_max = 50\n"]
BAD_LIMITS = [
    "tau_max = -1\n",
    "tau_max = [1, 2]\n",
    "speed = 1\n",
    "",
    "tau_max = 'x'\n",
    "tau_max = nan\n",
    "tau_max = 1e400\n",
]


class Box:
    """One example's sandbox: input files, output targets, and a snapshot of its tree."""

    def __init__(self):
        self.root = Path(tempfile.mkdtemp(prefix="rrps-fuzz-"))
        (self.root / "afile").write_text("x")
        (self.root / "existing.out").write_text("old")
        (self.root / "adir").mkdir()
        (self.root / "emptydir").mkdir()
        os.mkfifo(self.root / "fifo")
        os.symlink(self.root / "existing.out", self.root / "link.out")

    def file(self, name, text):
        p = self.root / name
        p.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
        return str(p)

    def snapshot(self):
        out = {}
        for dirpath, dirs, files in os.walk(self.root):
            for n in dirs + files:
                p = Path(dirpath) / n
                st_ = p.lstat()
                out[str(p)] = (st_.st_mode, None if p.is_dir() else (st_.st_size, st_.st_mtime_ns))
        return out

    def close(self):
        shutil.rmtree(self.root, ignore_errors=True)


class Draw:
    """The choices of one example, from a random.Random seeded by hypothesis: uniform and
    independent (hypothesis' own draws favour the first value and would make nearly every
    field bad, and the same fields bad together)."""

    def __init__(self, data):
        self.rnd = random.Random(data.draw(st.integers(0, 2**63 - 1)))

    def draw(self, strategy_or_list):
        return self.rnd.choice(strategy_or_list)


def pick(data, good, bad, p_bad):
    """(value, tagged bad) from the two pools; p_bad the chance of a bad value."""
    if bad and data.rnd.random() < p_bad:
        return data.draw(bad), True
    return data.draw(good), False


def out_path(data, box, folder, p_bad):
    r = box.root
    good = (
        [str(r / "new" / "run"), str(r / "emptydir"), str(r / "newdir")]
        if folder
        else [str(r / "new" / "o.out"), str(r / "existing.out"), str(r / "link.out")]
    )
    bad = ["", str(r / "afile" / "x"), str(r / "fifo"), "/proc/rrps-fuzz/x"]
    bad += [str(r / "afile")] if folder else [str(r / "adir")]
    return pick(data, good, bad, p_bad)


# --------------------------------------------------------------------------- the check
def _strict_json(text):
    def refuse(name):
        raise ValueError(f"{name} in JSON")

    return json.loads(text, parse_constant=refuse)


def _check_file(path: Path):
    """A file a successful run wrote: non-empty, strict JSON, CSV cells finite, and an MJCF
    that MuJoCo loads."""
    data = path.read_bytes()
    assert data, f"empty file {path}"
    if path.suffix == ".json":
        _strict_json(data.decode())
    text = data.decode("utf-8", "replace")
    if text.startswith("t,"):
        cells = {c.strip().lower() for line in text.splitlines() for c in line.split(",")}
        assert not cells & {"nan", "inf", "-inf", "+inf"}, f"non-finite cell in {path}"
    if text.lstrip().startswith("<mujoco"):
        import mujoco

        mujoco.MjModel.from_xml_string(text)


def invoke(command, argv, box, bad):
    """Run ``argv`` and check its outcome (module docstring); count it."""
    before = box.snapshot()
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    dt = time.perf_counter() - t0
    after = box.snapshot()
    e = err.getvalue()
    assert dt < SLOW_S, f"{argv} took {dt:.1f} s"
    SLOWEST[command] = max(SLOWEST.get(command, 0.0), dt)
    if code == 0:
        assert not bad, f"silent acceptance of {argv}"
        assert e == "", f"stderr on exit 0: {e!r}"
        if "--json" in argv and not {"--help", "-h", "--version"} & set(argv):
            _strict_json(out.getvalue())
        for p, (mode, meta) in after.items():
            if meta is not None and before.get(p) != (mode, meta) and Path(p).is_file():
                _check_file(Path(p))
        COUNTS[(command, "exit 0")] += 1
    else:
        assert code in (2, 3), f"exit {code} for {argv}: {e!r}"
        prefix = "rrps: error: " if code == 2 else "rrps: check failed: "
        assert e.startswith(prefix) and e.count("\n") == 1 and e.endswith("\n"), (argv, e)
        assert after == before, f"files changed by a failed run {argv}"
        COUNTS[(command, f"exit {code}")] += 1
        if os.environ.get("RRPS_FUZZ_TRACE"):
            print(code, bad, argv[:12], e.strip()[:160])


# --------------------------------------------------------------------------- argv builders
#: coherent mechanism options: (config, alpha, beta, chart); None omits the option
MECHS = [
    ("I", None, None, None),
    ("I", None, "60", None),
    ("I", None, None, "paper"),
    ("II", None, None, None),
    ("II", "45", "45", None),
    ("III", None, None, None),
    ("ii", "30", "30", "native"),
    ("I", "0", "54.7356", None),
    ("III", "90", None, None),
    ("II", "0.01", "1", None),
    ("II", "89.99", "89", None),
]
MECH_BAD = {
    "--config": ["IV", "", "0"],
    "--alpha": ["nan", "inf", "-5", "95", "abc", "1e309"],
    "--beta": ["0", "90", "nan", "-1", "100", "89.999999999"],
    "--chart": ["other", ""],
}


def mech_args(data, box, p_bad, mechs=MECHS):
    """(argv, tagged bad, chart kind 'zxz' or 'tilt')."""
    values = list(data.draw(mechs))
    kind = "tilt" if values[0] == "III" else "zxz"
    bad = False
    for j, opt in enumerate(MECH_BAD):
        if data.rnd.random() < p_bad / 2:
            values[j], bad = data.draw(MECH_BAD[opt]), True
    args = [a for opt, v in zip(MECH_BAD, values) if v is not None for a in (opt, v)]
    v, b = pick(data, [None, None, "good"], ["bad", "", "missing", "dir"], p_bad / 2)
    bad |= b
    if v == "good":
        args += ["--params", box.file("p.toml", data.draw(GOOD_PARAMS))]
    elif v == "bad":
        args += ["--params", box.file("p.toml", data.draw(BAD_PARAMS))]
    elif v is not None:
        args += [
            "--params",
            {"": "", "missing": str(box.root / "none.toml"), "dir": str(box.root / "adir")}[v],
        ]
    return args, bad, kind


def traj_args(data, box, p_bad):
    v, b = pick(data, ["good"], ["bad", "", "missing", "dir"], p_bad)
    if v == "good":
        return ["--trajectory", box.file("m.csv", data.draw(GOOD_TRAJ))], b
    if v == "bad":
        return ["--trajectory", box.file("m.csv", data.draw(BAD_TRAJ))], b
    return [
        "--trajectory",
        {"": "", "missing": str(box.root / "none.csv"), "dir": str(box.root / "adir")}[v],
    ], b


X_GOOD = {
    "zxz": ["0,10,0", "10,-20,5", "0,0,0", "0,90,0", "5,30,-5"],
    "tilt": ["0,60,0.33802", "5,30,0.3", "0,0,0.3", "0,45,0.35"],
}
X_BAD = [
    "1,2",
    "1,2,3,4",
    "a,b,c",
    "nan,0,0",
    "0,1e300,0",
    ",,",
    "0,10," + "9" * 400,
    "0;10;0",
    "0,10,inf",
]
FIX_GOOD = {
    "zxz": [None, "phi=0,psi=0", "psi=5", "phi=0"],
    "tilt": ["phi=0,z=0.33802", "phi=0,z=0.3", "z=0.3"],
}
FIX_BAD = [
    "phi",
    "phi=nan",
    "phi=0,phi=1",
    "foo=1",
    "phi=1e300",
    "=",
    "phi=0;psi=0",
    "phi=inf",
    "z=1e300",
]
VARY_GOOD = {
    "zxz": ["theta=-90:90", "psi=-30:30", "phi=-10:10", "theta=-20:20"],
    "tilt": ["theta=30:90", "theta=-20:20", "z=0.25:0.45"],
}
VARY_BAD = [
    "theta",
    "theta=90:-90",
    "theta=0:0",
    "foo=0:1",
    "theta=a:b",
    "theta=-1e300:1e300",
    "theta=nan:1",
    ":",
    "",
]


def build(data, box, p_bad, fields, command, mechs=MECHS):
    """argv for ``command``: the mechanism options, then ``fields`` = [(option, good,
    bad)] (good: a list, or a dict by chart kind; None omits the option; '<flag>' adds
    a bare flag)."""
    args, bad, kind = mech_args(data, box, p_bad, mechs)
    for opt, good, badv in fields:
        v, b = pick(data, good[kind] if isinstance(good, dict) else good, badv, p_bad)
        bad |= b
        if v == "<flag>":
            args.append(opt)
        elif v is not None:
            args += [opt, v]
    return [command] + args, bad


def run_example(data, command, p_bad, fields, out=None, traj=False, mechs=MECHS):
    data = Draw(data)
    box = Box()
    try:
        argv, bad = build(data, box, p_bad, fields, command, mechs)
        if traj:
            a, b = traj_args(data, box, p_bad)
            argv, bad = argv + a, bad | b
        if out is not None:
            o, b = out_path(data, box, out == "folder", p_bad)
            argv, bad = argv + ["--out", o], bad | b
        invoke(command, argv, box, bad)
    finally:
        box.close()


# --------------------------------------------------------------------------- the commands
@_fuzz("pose", 4400)
@given(st.data())
def test_fuzz_pose(data):
    run_example(data, "pose", 0.15, [("--x", X_GOOD, X_BAD), ("--json", [None, "<flag>"], [])])


@_fuzz("singularities", 1000)
@given(st.data())
def test_fuzz_singularities(data):
    run_example(
        data,
        "singularities",
        0.25,
        [
            ("--vary", VARY_GOOD, VARY_BAD),
            ("--fix", FIX_GOOD, FIX_BAD),
            ("--samples", ["11", "51", "101"], ["10", "0", "-1", "1e9", "abc", "1000001"]),
            ("--json", [None, "<flag>"], []),
        ],
    )


@_fuzz("export-mjcf", 1900)
@given(st.data())
def test_fuzz_export_mjcf(data):
    run_example(
        data,
        "export-mjcf",
        0.15,
        [("--x", {k: [None] + v for k, v in X_GOOD.items()}, X_BAD)],
        out="file",
    )


@_fuzz("dynamics", 1900)
@given(st.data())
def test_fuzz_dynamics(data):
    run_example(data, "dynamics", 0.15, [], out="file", traj=True)


@_fuzz("jacobian", 300)
@given(st.data())
def test_fuzz_jacobian(data):
    run_example(
        data,
        "jacobian",
        0.45,
        [
            (
                "--vary",
                {"zxz": ["theta", "phi", "psi"], "tilt": ["theta", "phi"]},
                ["foo", "", "theta=0:1"],
            ),
            (
                "--fix",
                {
                    "zxz": [None, "phi=0,psi=0", "psi=0"],
                    "tilt": ["phi=0,z=3*sqrt(13)/32", "z=0.33799"],
                },
                [
                    "phi=__import__('os').system('touch /tmp/rrps-pwned') or 0",
                    "psi={1:2}",
                    "phi=10**10**10",
                    "phi=0,phi=0",
                    "phi",
                    "phi=nan",
                    "z=10**40",
                    "phi=1/0",
                ],
            ),
            ("--symbolic", ["<flag>"], [None]),
            ("--latex", [None, "<flag>"], []),
            (
                "--scale",
                [None, "1", "paper", "128", "3*sqrt(13)/32"],
                ["10**10**10", "x", "", "nan", "1/0", "0", "9" * 300],
            ),
        ],
        mechs=MECHS[:9],
    )  # alpha = 0.01 or 89.99 deg: SymPy meets its 30 s bound (exit 2)
    assert not os.path.exists("/tmp/rrps-pwned")


@_fuzz("map", 150)
@given(st.data())
def test_fuzz_map(data):
    run_example(
        data,
        "map",
        0.6,
        [
            ("--vary", {"zxz": [None, "theta=-90:90"], "tilt": [None, "theta=30:90"]}, VARY_BAD),
            ("--fix", FIX_GOOD, FIX_BAD),
            ("--against", {"zxz": [None, "psi", "phi"], "tilt": [None, "z", "phi"]}, ["foo", ""]),
            ("--resolution", ["21"], ["20", "2002", "abc", "-1", "nan"]),
        ],
        out="folder",
    )


@_fuzz("verify", 150)
@given(st.data())
def test_fuzz_verify(data):
    run_example(data, "verify", 0.4, [("--json", [None, "<flag>"], [])], out="folder", traj=True)


PLAN_FIELDS = [
    ("--vary", ["theta"], ["foo", ""]),
    ("--fix", ["phi=0,z=0.33799"], FIX_BAD),
    ("--through", ["30,60,90"], ["30,60", "a,b,c", "30,nan,90", "30,60,1e300", ""]),
    (
        "--times",
        ["0,0.634,1"],
        ["0,1", "1,0.5,2", "0,0,1", "0,1,1e300", "-1,0,1", "0,nan,1", "0,0.0001,1"],
    ),
    ("--rate", [None, "free"], ["1e300", "nan", "1,2", "abc"]),
    ("--accel", [None], ["-1e308", "inf"]),
    ("--jerk", [None], ["1e308", "x"]),
    ("--family", [None, "spline", "polynomial"], ["bezier", ""]),
    ("--objective", [None, "peak"], ["fast", ""]),
    (
        "--bounds",
        [None, "theta=0.5:120"],
        ["theta=120:0.5", "theta=0", "foo=1:2", "theta=nan:1", "theta=1:2,theta=3:4"],
    ),
    ("--max-duration", [None], ["-1", "0", "nan", "1e9"]),
    ("--json", [None, "<flag>"], []),
]


@_fuzz("plan", 250)
@given(st.data())
def test_fuzz_plan(data):
    data = Draw(data)
    box = Box()
    try:
        argv, bad = ["plan", "--config", "III"], False
        for opt, good, badv in PLAN_FIELDS:
            v, b = pick(data, good, badv, 0.3)
            bad |= b
            argv += [opt] if v == "<flag>" else [] if v is None else [opt, v]
        v, b = pick(data, [None], ["bad", "missing"], 0.1)
        if v:
            argv += [
                "--limits",
                box.file("l.toml", data.draw(BAD_LIMITS))
                if v == "bad"
                else str(box.root / "none.toml"),
            ]
        o, b2 = out_path(data, box, True, 0.1)
        invoke("plan", argv + ["--out", o], box, bad | b | b2)
    finally:
        box.close()


@_fuzz("reproduce", 300)
@given(st.data())
def test_fuzz_reproduce(data):
    """reproduce with one field always bad (a good run takes a minute: test_reproduce_quick
    covers it)."""
    data = Draw(data)
    box = Box()
    try:
        which = data.draw(["out", "params"])
        o, _ = out_path(data, box, True, 1.0 if which == "out" else 0.0)
        argv = ["reproduce", "--out", o, "--quick"]
        if which == "params":
            v = data.draw(["bad", "", "missing", "dir"])
            argv += [
                "--params",
                box.file("p.toml", data.draw(BAD_PARAMS))
                if v == "bad"
                else {"": "", "missing": str(box.root / "no.toml"), "dir": str(box.root / "adir")}[
                    v
                ],
            ]
        invoke("reproduce", argv, box, True)
    finally:
        box.close()


@pytest.fixture(scope="module")
def fast_plan(tmp_path_factory):
    """plan.json of a short Configuration III crossing (1 s), for the simulate fuzz."""
    return str(plan_iii(tmp_path_factory.mktemp("fuzzplan") / "p", "0,0.634,1") / "plan.json")


SIM_FIELDS = [
    ("--controller", ["pd", "crossing", "ff", "computed"], ["lqr", ""]),
    ("--perturb", [None, "0", "0.05"], ["nan", "-0.1", "0.9", "a", ""]),
    ("--geometry", [None, "0", "0.0005"], ["-1", "1", "nan", "0,0,0"]),
    ("--draws", [None, "1", "2"], ["0", "-1", "x", "100000"]),
    ("--seed", [None, "1"], ["-1", "x"]),
    ("--omega", [None, "60"], ["0", "nan", "1e9"]),
    ("--zeta", [None, "1"], ["0", "nan"]),
    ("--damping", [None, "0.01"], ["0", "nan", "1"]),
    ("--noise", [None, "0,0", "1e-6,1e-5"], ["1", "a,b", "-1,0", "nan,0"]),
    ("--delay", [None, "0", "2"], ["-1", "1000"]),
    ("--tau-limit", [None, "500"], ["0", "-5", "nan"]),
    ("--tol-q", [None], ["0", "nan", "5"]),
    ("--workers", [None, "1"], ["0", "x", "65"]),
    ("--scheduler", [None], ["nonsense", "", "localhost:8786"]),
    ("--json", [None, "<flag>"], []),
]


@_fuzz("simulate", 100)
@given(data=st.data())
def test_fuzz_simulate(data, fast_plan):
    data = Draw(data)
    box = Box()
    try:
        argv, bad = ["simulate"], False
        v, b = pick(data, [fast_plan], ["", "missing", "junk", "other"], 0.2)
        bad |= b
        argv += [
            "--plan",
            {
                "": "",
                "missing": str(box.root / "none.json"),
                "junk": box.file("j.json", "{not json"),
                "other": box.file("o.json", '{"a": 1}'),
            }.get(v, v),
        ]
        for opt, good, badv in SIM_FIELDS:
            v, b = pick(data, good, badv, 0.12)
            bad |= b
            argv += [opt] if v == "<flag>" else [] if v is None else [opt, v]
        o, b = out_path(data, box, True, 0.1)
        invoke("simulate", argv + ["--out", o], box, bad | b)
    finally:
        box.close()


TOKENS = [
    "pose",
    "map",
    "--help",
    "--version",
    "bogus",
    "--x",
    "0,10,0",
    "--json",
    "-h",
    "--config",
    "IV",
    "",
    "--",
    "plan",
    "reproduce",
]


@_fuzz("(top level)", 300)
@given(st.lists(st.sampled_from(TOKENS), max_size=4))
def test_fuzz_top_level(argv):
    """Bare token lists; tagged bad only when the first token can be neither a command
    nor an option rrps has."""
    box = Box()
    try:
        bad = bool(argv) and argv[0] in (
            "bogus",
            "--x",
            "0,10,0",
            "--json",
            "--config",
            "IV",
            "",
            "-h",
        )
        if (
            any(a in ("map", "plan", "reproduce") for a in argv)
            and "--help" not in argv
            and "-h" not in argv
        ):
            argv = argv + ["--out", str(box.root / "afile" / "x")]  # never a long run
        invoke("(top level)", argv, box, bad)
    finally:
        box.close()


def test_fuzz_counts():
    """The counts per command and outcome (for the closing note); at least 10,000
    examples in all."""
    total = sum(COUNTS.values())
    per = {f"{c}: {o}": n for (c, o), n in sorted(COUNTS.items())}
    if os.environ.get("RRPS_FUZZ_REPORT"):
        Path(os.environ["RRPS_FUZZ_REPORT"]).write_text(
            json.dumps(
                {
                    "total": total,
                    "counts": per,
                    "slowest_s": {k: round(v, 2) for k, v in sorted(SLOWEST.items())},
                },
                indent=2,
            )
        )
    if "RRPS_FUZZ_SCALE" not in os.environ:  # each test checks its own examples ran
        assert sum(EXPECTED.values()) >= 10_000, EXPECTED
    if {c for c, _ in COUNTS} == set(EXPECTED):  # every fuzz test ran in this process
        assert total >= sum(EXPECTED.values()), per


def test_the_fuzz_check_can_fail(monkeypatch):
    """invoke() flags a silent acceptance, a second stderr line, and a file left behind by
    a failed run (stand-ins for run())."""
    import tests.cli.test_fuzz as tf

    box = Box()
    try:
        monkeypatch.setattr(tf, "run", lambda argv: 0)
        with pytest.raises(AssertionError, match="silent acceptance"):
            invoke("x", ["pose"], box, True)

        def two_lines(argv):
            print("rrps: error: one\nrrps: error: two", file=__import__("sys").stderr)
            return 2

        monkeypatch.setattr(tf, "run", two_lines)
        with pytest.raises(AssertionError):
            invoke("x", ["pose"], box, True)

        def leaves_a_file(argv):
            (box.root / "left.csv").write_text("t\n")
            print("rrps: error: bad", file=__import__("sys").stderr)
            return 2

        monkeypatch.setattr(tf, "run", leaves_a_file)
        with pytest.raises(AssertionError, match="files changed"):
            invoke("x", ["pose"], box, True)
    finally:
        box.close()
        for k in [k for k in COUNTS if k[0] == "x"]:
            del COUNTS[k]


def test_the_count_check_can_fail():
    """A fuzz test whose examples never reach invoke() fails its count check."""
    try:

        @_fuzz("(count check)", 3)
        @given(st.integers())
        def never_invokes(i):
            pass

        with pytest.raises(AssertionError, match="0 of"):
            never_invokes()
    finally:
        EXPECTED.pop("(count check)", None)
