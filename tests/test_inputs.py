"""Every bad-input example, answered, as a regression test.

Outcomes: exit 2 with one stderr line naming the field (and nothing written), or exit 0
with finite output. The generated invocations are in test_fuzz.py.
"""

import contextlib
import io
import json
import math
import os
import stat

import numpy as np
import pytest

from rrps.cli import run
from rrps.errors import BadValue, InputError
from rrps.rrps3.model import PARAM_RANGES, Configuration, Mechanism, Params
from tests.conftest import III_PLAN

D = math.radians
III_Z = 0.33802


def call(argv):
    """(exit code, stdout, stderr) of ``rrps argv`` in process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    return code, out.getvalue(), err.getvalue()


def refused(argv, *needles):
    """Assert exit 2, one stderr line holding every needle, nothing on stdout."""
    code, out, err = call(argv)
    assert code == 2, (code, err)
    assert err.startswith("rrps: error: ") and err.count("\n") == 1, err
    for n in needles:
        assert n in err, (n, err)
    assert out == ""
    return err


def motion_csv(path, x0, x1, n=21, T=1.0, mid=None):
    """A quintic rest-to-rest motion as a trajectory CSV; ``mid`` replaces the middle
    sample's x (to put it exactly on a pose)."""
    from rrps.trajectory import rest_to_rest

    t = np.linspace(0, T, n)
    x, xd, xdd = rest_to_rest(np.array(x0, float), np.array(x1, float), T)(t)
    if mid is not None:
        x[n // 2] = mid
    rows = [",".join(repr(float(v)) for v in (t[i], *x[i], *xd[i], *xdd[i])) for i in range(n)]
    path.write_text("t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3\n" + "\n".join(rows) + "\n")
    return path


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# --------------------------------------------------------------------------- singular poses
def test_dynamics_refuses_a_sample_on_a_physical_singularity(tmp_path):
    """Issue: Config III, a sample at theta = 60 deg exactly, exited 0 with 1.15e16 N."""
    z = 3 * math.sqrt(13) / 32
    traj = motion_csv(tmp_path / "m.csv", [0, D(40), z], [0, D(80), z], mid=[0, D(60), z])
    out = tmp_path / "f.csv"
    refused(
        ["dynamics", "--config", "III", "--trajectory", str(traj), "--out", str(out)],
        "row 11",
        "physical singularity",
    )
    assert not out.exists()


def test_dynamics_gives_bounded_forces_on_a_chart_singularity(tmp_path):
    """Issue: Config II 30/30, a quintic from theta = -20 to 20 deg through theta = 0 (a
    chart singularity: 'rrps pose' says so) was refused; tau there is finite and continuous
    with its neighbours (from the chart-free formulation)."""
    traj = motion_csv(tmp_path / "m.csv", [0, D(-20), 0], [0, D(20), 0], n=41)
    code, _, err = call(["pose", "--config", "II", "--x", "0,0,0", "--json"])
    out = tmp_path / "f.csv"
    code, _, err = call(
        ["dynamics", "--config", "II", "--trajectory", str(traj), "--out", str(out)]
    )
    assert code == 0 and err == ""
    tab = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.all(np.isfinite(tab))
    tau = tab[:, 10:13]
    mid = 20  # t = 0.5 s, theta = 0
    # continuity: the singular sample lies on the curve of its neighbours (cubic fit)
    near = [16, 17, 18, 19, 21, 22, 23, 24]
    fit = [np.polyval(np.polyfit(tab[near, 0], tau[near, j], 4), tab[mid, 0]) for j in range(3)]
    assert np.allclose(tau[mid], fit, rtol=1e-5, atol=1e-6)


def test_chart_free_tau_is_eq_16_and_balances_energy():
    """The chart-free tau equals Eq. 16 at regular poses (every configuration), and at a
    chart-singular pose its power tau . q-dot equals d(K + U)/dt (energy balance)."""
    from rrps.rrps3 import dynamics as dyn
    from rrps.rrps3 import kinematics as kin
    from rrps.trajectory import rest_to_rest

    rng = np.random.default_rng(3)
    for cfg in (
        Configuration.named("I"),
        Configuration.named("I", chart="paper"),
        Configuration.named("II", alpha=D(45), beta=D(45)),
        Configuration.named("III"),
    ):
        mech = Mechanism(config=cfg)
        x = rng.uniform(-0.5, 0.5, (6, 3))
        x[:, 1] = rng.uniform(0.3, 0.8, 6)
        if cfg.name == "III":
            x[:, 2] = 0.33
        xd, xdd = rng.normal(size=(2, 6, 3))
        ref = dyn.inverse_dynamics(mech, x, xd, xdd)
        assert not ref.chart_free.any()
        assert np.allclose(dyn.chart_free_tau(mech, x, xd, xdd), ref.tau, rtol=1e-9, atol=1e-9)
    mech = Mechanism(config=Configuration.named("II", alpha=D(30), beta=D(30)))
    motion = rest_to_rest(np.array([0.1, -0.3, 0.2]), np.array([-0.1, 0.3, -0.2]), 1.0)
    h = 1e-4
    t = np.array([0.5 - 2 * h, 0.5 - h, 0.5, 0.5 + h, 0.5 + 2 * h])
    x, xd, xdd = motion(t)
    assert abs(x[2, 1]) < 1e-12  # theta = 0: det A = 0 in this chart
    res = dyn.inverse_dynamics(mech, x, xd, xdd)
    assert res.chart_free[2] and not res.physical.any()
    K, U = dyn.energy(mech, x, xd)
    E = K + U
    dEdt = (E[0] - 8 * E[1] + 8 * E[3] - E[4]) / (12 * h)
    power = float(res.tau[2] @ kin.q_velocity(mech, x[2], xd[2]))
    assert power == pytest.approx(dEdt, rel=1e-6, abs=1e-8)


def test_singularities_on_a_path_that_is_singular_everywhere():
    """Issue: Config I, --vary psi with theta = 0 reported 0 points after 34 s; det A = 0
    along the whole path, and rrps says so."""
    refused(
        ["singularities", "--config", "I", "--vary", "psi=-60:60"],
        "the whole path",
        "det A = 0 at every point",
    )


# --------------------------------------------------------------------------- outputs
@pytest.fixture
def afile(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    return f


@pytest.mark.parametrize(
    "make",
    [
        lambda t, f: ["export-mjcf", "--out", str(f / "model.xml")],
        lambda t, f: ["export-mjcf", "--out", ""],
        lambda t, f: ["export-mjcf", "--out", "/proc/rrps-test/x"],
        lambda t, f: ["reproduce", "--out", str(f / "rep")],
        lambda t, f: ["plan", *III_PLAN, "--out", "/proc/x", "--json"],
        lambda t, f: ["plan", *III_PLAN, "--out", "", "--json"],
        lambda t, f: ["map", "--out", str(f)],
        lambda t, f: ["export-mjcf", "--out", str(t)],
    ],
)
def test_unwritable_outputs_are_refused_before_any_work(tmp_path, afile, make):
    before = listing(tmp_path)
    err = refused(make(tmp_path, afile), "out")
    assert "cannot be written" in err or "is a file" in err or "is a directory" in err
    assert listing(tmp_path) == before and afile.read_text() == "x"


def test_a_fifo_is_refused_and_a_symlink_written_through(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    refused(["export-mjcf", "--out", str(tmp_path / "fifo")], "not a regular file")
    target = tmp_path / "real.xml"
    target.write_text("old")
    (tmp_path / "link.xml").symlink_to(target)
    assert call(["export-mjcf", "--out", str(tmp_path / "link.xml")])[0] == 0
    assert (tmp_path / "link.xml").is_symlink() and "<mujoco" in target.read_text()


def test_output_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        assert call(["export-mjcf", "--out", str(tmp_path / "m.xml")])[0] == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "m.xml").stat().st_mode) == 0o644


def test_a_failed_run_leaves_an_existing_folder_as_it_was(tmp_path):
    """A plan that fails its check (exit 3) writes nothing into a folder that exists: a
    limit of 10 N per leg, below the crossing's static lower bound (tests/cli/test_cli_plan.py
    ::test_limits_file). (Before: the single polynomial at the paper's times, which has no
    bounded plan either but searches longer before it says so: 44 s against 20 s, each
    measured beside other tests.)"""
    out = tmp_path / "p"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    (tmp_path / "lim.toml").write_text("tau_max = 10\n")
    code, stdout, err = call(
        [
            "plan",
            *III_PLAN,
            "--limits",
            str(tmp_path / "lim.toml"),
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 3 and err.count("\n") == 1
    assert json.loads(stdout)["status"] == "no_bounded_plan"
    assert listing(out) == ["keep.txt"]


# --------------------------------------------------------------------------- files
def test_figure_formats_come_from_the_environment(tmp_path, monkeypatch, capsys):
    """$RRPS_FIGURE_FORMATS picks the files each figure is written as (PNG always, SVG by
    default); a bad value is refused before any work, exit 2, naming the variable and
    what it allows."""
    from matplotlib.figure import Figure

    from rrps.plotting import save_figure

    def saved(name):
        fig = Figure()
        fig.add_subplot().plot([0, 1], [1, 0])
        return sorted(p.name for p in save_figure(fig, tmp_path / name))

    assert saved("a") == ["a.png", "a.svg"]
    monkeypatch.setenv("RRPS_FIGURE_FORMATS", "png")
    assert saved("b") == ["b.png"]
    monkeypatch.setenv("RRPS_FIGURE_FORMATS", "pdf, PNG")
    assert saved("c") == ["c.pdf", "c.png"] and (tmp_path / "c.pdf").stat().st_size > 500
    for bad in ("svg", "png,jpeg", ""):
        monkeypatch.setenv("RRPS_FIGURE_FORMATS", bad)
        with pytest.raises(InputError, match="RRPS_FIGURE_FORMATS"):
            saved("d")
        assert run(["map", "--config", "I", "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "RRPS_FIGURE_FORMATS" in err and "png" in err, err
        assert not (tmp_path / "bad").exists()
    assert not list(tmp_path.glob("d.*"))
    monkeypatch.delenv("RRPS_FIGURE_FORMATS")
    for bad in ("svg", "png,gif"):
        assert run(["reproduce", "--formats", bad, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--formats" in err and "png" in err, err
        assert not (tmp_path / "bad").exists()


def test_csv_errors_and_repeated_times(tmp_path):
    good = motion_csv(tmp_path / "m.csv", [0, 0.1, 0], [0, 0.5, 0]).read_text()
    lines = good.splitlines()
    huge = lines[:3] + [lines[3].replace(lines[3].split(",")[4], "1" * 200000, 1)] + lines[4:]
    (tmp_path / "huge.csv").write_text("\n".join(huge) + "\n")
    refused(
        ["dynamics", "--trajectory", str(tmp_path / "huge.csv"), "--out", str(tmp_path / "o.csv")],
        "trajectory",
        "not valid CSV",
    )
    rep = lines[:3] + [lines[2]] + lines[4:]  # row 3 repeats row 2's time
    (tmp_path / "rep.csv").write_text("\n".join(rep) + "\n")
    refused(
        ["dynamics", "--trajectory", str(tmp_path / "rep.csv"), "--out", str(tmp_path / "o.csv")],
        "row 3",
        "t must increase",
    )
    (tmp_path / "bom.csv").write_text("\ufeff" + good, encoding="utf-8")
    assert (
        call(
            [
                "dynamics",
                "--trajectory",
                str(tmp_path / "bom.csv"),
                "--out",
                str(tmp_path / "o.csv"),
            ]
        )[0]
        == 0
    )


def test_a_long_motion_is_refused_before_allocation(tmp_path):
    """Issue: verify on a motion spanning a very long time tried to allocate 72.8 TiB."""
    traj = motion_csv(tmp_path / "m.csv", [0, 0.1, 0], [0, 0.5, 0], n=3, T=1e5)
    refused(
        ["verify", "--trajectory", str(traj), "--out", str(tmp_path / "v")],
        "trajectory duration",
        "at most 60 s",
    )
    far = tmp_path / "far.csv"
    far.write_text(traj.read_text().replace("\n100000.0,", "\n1e300,"))
    refused(
        ["dynamics", "--trajectory", str(far), "--out", str(tmp_path / "o.csv")], "|t| <= 1e+06 s"
    )


# --------------------------------------------------------------------------- numbers
@pytest.mark.parametrize(
    "text", ["a = 1e400", "a = 1" + "0" * 400, "m_1 = 0", "t_p = 1e-9", "g = 1e6"]
)
def test_params_out_of_range_are_refused(tmp_path, text):
    f = tmp_path / "p.toml"
    f.write_text(text + "\n")
    refused(["pose", "--x", "0,10,0", "--params", str(f)], text.split()[0])


def test_params_api_refuses_huge_numbers():
    with pytest.raises(BadValue, match="a = .* is out of range"):
        Params(a=10**400)


def test_every_allowed_parameter_set_makes_a_model_mujoco_accepts():
    """Issue: MuJoCo refused models rrps wrote (zero masses, tiny meshes). The corners of
    PARAM_RANGES (each parameter at its low or high end, others at Table 1) all load."""
    import mujoco

    from rrps.sim.verify import build_mjcf

    for name, (lo, hi, _) in PARAM_RANGES.items():
        for v in (lo, hi):
            kw = {name: v}
            if name == "q_max" and v <= Params().q_min:
                continue
            if name == "q_min" and v >= Params().q_max:
                kw["q_max"] = 10.0
            try:
                p = Params(**kw)
            except InputError:
                continue
            mech = Mechanism(p, Configuration.named("III"))
            mujoco.MjModel.from_xml_string(build_mjcf(mech, np.array([0.0, 0.3, 0.3])))
    for end in (0, 1):  # every parameter at its low end together, then at its high end
        kw = {k: r[end] for k, r in PARAM_RANGES.items()}
        kw["q_min"], kw["q_max"] = 0.0, 10.0
        mech = Mechanism(Params(**kw), Configuration.named("III"))
        mujoco.MjModel.from_xml_string(build_mjcf(mech, np.array([0.0, 0.3, 0.3])))


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["pose", "--x", "39.798,-16," + "9" * 400], "x = '"),
        (["singularities", "--vary", "theta=-1e300:1e300"], "vary lo"),
        (["pose", "--x", "0,10,0", "--alpha", "nan"], "alpha = nan"),
        (["pose", "--x", "0,10,0", "--params", ""], "params = ''"),
        (["pose", "--config", "II", "--alpha", "1e-11", "--x", "0,10,0"], "alpha = 1e-11"),
        (["pose", "--config", "II", "--alpha", "89.99999999999999", "--x", "0,10,0.3"], "alpha"),
        (["export-mjcf", "--config", "III", "--x", "49.69,58.9,-5", "--out", "OUT"], "unreachable"),
        (
            [
                "singularities",
                "--config",
                "III",
                "--vary",
                "z=0.25:0.45",
                "--fix",
                "phi=5,theta=20,z=0.3",
            ],
            "fix z",
        ),
        (
            ["singularities", "--config", "III", "--vary", "theta=0:90", "--fix", "phi=0,z=5"],
            "unreachable",
        ),
        (["map", "--vary", "theta", "--out", "OUT"], "name=lo:hi"),
        (["map", "--vary", "theta=90:-90", "--out", "OUT"], "lo < hi"),
        (["map", "--vary", "foo=0:1", "--out", "OUT"], "vary = 'foo'"),
        (["jacobian", "--vary", "theta", "--fix", "psi={1:2}", "--symbolic"], "fix psi"),
        (
            [
                "jacobian",
                "--vary",
                "theta",
                "--fix",
                "psi=0",
                "--symbolic",
                "--beta",
                "89.99999999999",
            ],
            "beta = 89.99999999999",
        ),
        (["jacobian", "--symbolic", "--vary", "theta", "--scale", "10**10**10"], "scale"),
        (["jacobian", "--symbolic", "--vary", "theta", "--scale", "0"], "scale"),
        (["jacobian", "--symbolic", "--vary", "theta=0:1"], "vary"),
    ],
)
def test_issue_examples_are_refused(tmp_path, argv, needle):
    argv = [str(tmp_path / "o") if a == "OUT" else a for a in argv]
    refused(argv, needle)
    assert not (tmp_path / "o").exists()


PLAN_III = ["plan", *III_PLAN, "--json"]


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--jerk", "1e308"], "jerk"),
        (["--accel", "-1e308"], "accel"),
        (["--rate", "1e300", "--free-ts"], "rate"),
        (["--times", "0,1,1e300"], "times"),
        (["--max-duration", "1e9"], "max_duration"),
    ],
)
def test_plan_numbers_out_of_range(tmp_path, extra, needle):
    argv = PLAN_III + extra + ["--out", str(tmp_path / "p")]
    if "--times" in extra:
        argv = [
            a
            for i, a in enumerate(argv)
            if not (argv[i - 1] == "--times" and a == "0,1,2")
            and not (a == "--times" and argv[i + 1] == "0,1,2")
        ]
    refused(argv, needle)
    assert not (tmp_path / "p").exists()


def test_symbolic_work_has_a_time_bound(monkeypatch):
    """Issue: Config II at alpha = 60, beta = 40 deg took minutes; past the bound it is
    refused with a message (the bound lowered to 1 s for the test)."""
    import time

    from rrps.cli import geometry as cli

    monkeypatch.setattr(cli, "SYMBOLIC_MAX_S", 1)
    t0 = time.perf_counter()
    refused(
        [
            "jacobian",
            "--config",
            "II",
            "--alpha",
            "60",
            "--beta",
            "40",
            "--vary",
            "theta",
            "--fix",
            "psi=0",
            "--symbolic",
        ],
        "did not finish within 1 s",
    )
    assert time.perf_counter() - t0 < 10


def test_the_time_bound_is_not_lost_in_a_gc_callback():
    """Found in CI: the alarm landed in JAX's garbage-collector callback, where Python
    ignores exceptions, and the symbolic work ran on to exit 0. The alarm now re-fires
    until it lands outside such a callback."""
    import gc
    import time

    from rrps.cli import geometry as cli

    def slow_callback(phase, info):
        if phase == "start":
            time.sleep(0.3)  # the alarm (at 0.1 s) fires in here

    gc.callbacks.append(slow_callback)
    try:
        with pytest.raises(InputError, match="did not finish within 0.1 s"):
            with cli._time_bound(0.1, "test"):
                gc.collect()
                t0 = time.perf_counter()
                while time.perf_counter() - t0 < 3:
                    pass
    finally:
        gc.callbacks.remove(slow_callback)


def test_the_time_bound_survives_a_swallowed_alarm():
    """Found in CI: the alarm's exception was lost in the standard library's WeakSet
    callback, and the bound raised only once, so the work ran on. Now the alarm re-fires
    until its exception reaches the bound: here the work itself swallows the first one."""
    import time

    from rrps.cli import geometry as cli

    def busy(s):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < s:
            pass

    with pytest.raises(InputError, match="did not finish within 0.1 s"):
        with cli._time_bound(0.1, "test"):
            try:
                busy(0.3)
            except Exception:  # code that catches everything loses the first alarm
                pass
            busy(3)


def test_code_that_swallows_exceptions_is_found_at_any_depth():
    """cli._swallows walks the stack: a helper called from a gc callback is inside it; a
    finaliser and the stdlib's weakref callbacks count; plain code does not."""
    import gc
    import sys

    from rrps.cli import geometry as cli

    seen = []

    def helper():
        seen.append(cli._swallows(sys._getframe()))

    def callback(phase, info):
        if phase == "start" and not seen:
            helper()

    class Finalised:
        def __del__(self):
            seen.append(cli._swallows(sys._getframe()))

    gc.callbacks.append(callback)
    try:
        gc.collect()
    finally:
        gc.callbacks.remove(callback)
    Finalised()  # dropped at once: __del__ runs
    assert seen == [True, True] and not cli._swallows(sys._getframe())


def test_no_arguments_prints_the_help():
    code, out, err = call([])
    assert code == 0 and err == "" and "Commands:" in out and out.count("\n") > 5


def test_a_wide_path_finds_the_same_zeros():
    """Found by hand while fuzzing: on theta = -720:720 deg the local analysis used a
    Cauchy circle of 6 rad, lost its digits and reported no zero at all. det A is
    360-deg periodic in theta, so the wide path's zeros inside (-360, 360) are the narrow
    path's."""
    from rrps.singularity import LinePath, find_singularities

    mech = Mechanism()
    fixed = (D(700), 0.0, D(-700))
    narrow = [p.value for p in find_singularities(mech, LinePath(1, D(-360), D(360), fixed))]
    wide = [p.value for p in find_singularities(mech, LinePath(1, D(-720), D(720), fixed))]
    inner = [v for v in wide if D(-359.9) < v < D(359.9)]
    assert len(wide) >= 19 and len(inner) == len([v for v in narrow if abs(v) < D(359.9)])
    assert np.allclose(inner, [v for v in narrow if abs(v) < D(359.9)], atol=1e-9)


def test_the_python_api_refuses_poses_outside_the_stroke():
    """The stroke refusal lives in the API (rrps.rrps3.kinematics.check_stroke,
    and rrps.planning.plan for its knots), so Python users get it too."""
    from rrps.errors import Unreachable
    from rrps.planning import plan, single_dof_knots
    from rrps.rrps3 import kinematics as kin

    mech = Mechanism(config=Configuration.named("III"))
    ok = np.array([0.0, math.radians(60), 0.33799])
    assert np.allclose(kin.check_stroke(mech, ok), kin.inverse_kinematics(mech, ok))
    far = np.array([0.0, math.radians(60), 2.0])  # 2 m up: every leg beyond q_max
    with pytest.raises(Unreachable, match="leg 1"):
        kin.check_stroke(mech, far)
    knots = single_dof_knots(
        (0.0, 0.0, 2.0), 1, [math.radians(v) for v in (30, 60, 90)], [0.0, 1.0, 2.0]
    )
    with pytest.raises(Unreachable, match="knot 1"):
        plan(mech, knots, (1,))
