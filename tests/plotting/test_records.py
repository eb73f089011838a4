"""Every result record draws itself: ``plot()`` on a plan, an inverse-dynamics run, a map,
a closed-loop run and a MuJoCo check gives the figure rrps' writers save for it, through
the plotting back end loaded when ``plot()`` is called (the numeric core does not import
plotting); their ``to_csv()`` holds a column per actuator, for any number of them."""

import math
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

from rrps.paper import EQ34_Z
from rrps.planning import plan, single_dof_knots
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, Mechanism
from rrps.singularity import LinePath, model_map

III = Mechanism(config=Configuration.named("III"))


def _axes_labels(fig: Figure) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def test_a_plan_plots_its_crossing():
    kn = single_dof_knots((0.0, 0.0, EQ34_Z), 1, [math.radians(v) for v in (30, 60, 90)], (0, 1, 2))
    p = plan(III, kn, (1,))
    fig = p.plot()
    assert isinstance(fig, Figure) and any("N" in y for y in _axes_labels(fig))
    assert p.plot("mine")._suptitle.get_text().startswith("mine")


def test_an_inverse_dynamics_run_and_a_map_plot_themselves():
    t = np.linspace(0, 1, 21)
    x = np.column_stack([0 * t, 0.8 + 0.2 * t, 0 * t + EQ34_Z])
    res = as_model(III).inverse_dynamics(x, 0 * x + [0, 0.2, 0], 0 * x, t=t)
    fig = res.plot()
    assert isinstance(fig, Figure) and len(fig.axes[0].lines) >= 3
    m = model_map(as_model(III), LinePath(1, 0.6, 1.4, (0.0, 0.0, EQ34_Z)), 0, (-0.5, 0.5), 21)
    assert isinstance(m.plot(), Figure)


def test_the_numeric_core_does_not_load_matplotlib():
    code = (
        "import sys, rrps.planning, rrps.singularity, rrps.protocol, rrps.sim.verify;"
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _closed_loop_record(n: int = 2):
    from rrps.sim.verify import ClosedLoopResult, Failure

    t = np.linspace(0, 1, 11)
    q_ref = np.column_stack([np.sin(t + i) for i in range(n)])
    q_sim = q_ref + 1e-4 * t[:, None]
    tau = np.column_stack([np.cos(t * (i + 1)) for i in range(n)])
    z = 0 * t
    return ClosedLoopResult(
        t, q_ref, q_sim, z, z, tau, z, True, "crossed", 1e-4, None, 1.0, Failure.NONE, 1.0,
        units=("rad", "N m"), t_s=(0.5,), name="two joints",
    )  # fmt: skip


def test_a_closed_loop_run_tables_and_plots_itself_for_any_number_of_actuators():
    r = _closed_loop_record(2)
    lines = r.to_csv().splitlines()
    assert lines[0] == "t,q1_ref,q2_ref,q1_sim,q2_sim,tau1,tau2,p_err,R_err,gap"
    tab = np.loadtxt(lines[1:], delimiter=",")
    assert tab.shape == (11, 10) and np.allclose(tab[:, 3:5], r.q_sim, rtol=1e-14)
    fig = r.plot()
    assert fig.axes[0].get_ylabel() == "joint angle q (rad)"
    assert fig._suptitle.get_text() == "two joints: closed loop in MuJoCo: crossed"
    assert len(_closed_loop_record(4).to_csv().splitlines()[0].split(",")) == 1 + 3 * 4 + 3


def test_a_motion_check_tables_plots_and_names_the_check_that_failed():
    """passed, or the first of non-finite, leg drift and rotation drift that failed: the
    status enum can fail each way."""
    from rrps.errors import BadValue
    from rrps.sim.verify import ForwardResult, InverseCheck, MotionCheck, MotionStatus

    t = np.linspace(0, 1, 5)
    x = np.tile([0.0, 0.8, EQ34_Z], (5, 1))
    res = as_model(III).inverse_dynamics(x, 0 * x, 0 * x, t=t)
    e = np.full(3, 1e-3)
    chk = InverseCheck(res.tau, res.tau + 1e-3, np.zeros((5, 9)), e, e, 0.0)

    def check(dq, dR):
        q = as_model(III).inverse_kinematics(x)
        fw = ForwardResult(t, q, x, dq, 0.0, dR, "RK4", 1e-4, q, 0 * t)
        return MotionCheck(t, res, chk, fw, None, 1e-3, 0.01, dq <= 1e-3 and dR <= 0.01, "III")

    assert check(1e-4, 1e-3).status is MotionStatus.PASSED
    assert check(2e-3, 1e-3).status is MotionStatus.LEG_DRIFT
    assert check(1e-4, 0.02).status is MotionStatus.ROTATION_DRIFT
    assert check(float("nan"), 0.0).status is MotionStatus.NON_FINITE
    d = check(2e-3, 0.02).to_dict()
    assert d["forward"]["status"] == "the legs drifted beyond tol_q" and not d["forward"]["passed"]
    c = check(1e-4, 1e-3)
    lines = c.to_csv().splitlines()
    assert lines[0] == "t,tau1,tau2,tau3,tau1_mujoco,tau2_mujoco,tau3_mujoco"
    tab = np.loadtxt(lines[1:], delimiter=",")
    assert np.allclose(tab[:, 4:] - tab[:, 1:4], 1e-3, atol=1e-12)
    assert len(c.plot("forces").axes[0].lines) == 6
    assert "pass" in c.plot("tracking")._suptitle.get_text()
    with pytest.raises(BadValue, match="which"):
        c.plot("bad")


def test_a_study_tables_plots_and_judges_its_draws():
    """A study's verdict over its draws (every one crossed, some failed, none crossed), a
    row per draw in its table, its figures by name."""
    from dataclasses import replace

    from rrps.errors import BadValue
    from rrps.sim.verify import Failure, Study, StudyLevel, StudyStatus

    ok = _closed_loop_record(3)
    bad = replace(ok, success=False, reason="leg tracking error", failure=Failure.TRACKING)
    one = Study("crossing", (StudyLevel(0.05, 5e-4, (ok, ok)), StudyLevel(0.1, 1e-3, (ok, bad))))
    assert one.status is StudyStatus.SOME_FAILED and one.draws == 2
    assert Study("pd", (StudyLevel(0.05, 0.0, (ok,)),)).status is StudyStatus.ALL_CROSSED
    assert Study("ff", (StudyLevel(0.05, 0.0, (bad,)),)).status is StudyStatus.NONE_CROSSED
    d = one.to_dict()
    assert d["status"] == "some draws failed" and d["success_rate"] == 0.75
    assert [lv["successes"] for lv in d["levels"]] == [2, 1]
    assert d["per_draw"][3]["failure"] == "leg tracking error" and d["per_draw"][3]["rel"] == 0.1
    lines = one.to_csv().splitlines()
    assert lines[0].startswith("rel,geometry,success,") and len(lines) == 1 + 4
    assert [row.split(",")[2] for row in lines[1:]] == ["1", "1", "1", "0"]
    assert len(one.plot("bands").axes) == 2 and len(one.plot("success").axes[0].lines) >= 1
    with pytest.raises(BadValue, match="which"):
        one.plot("bad")


def test_dynamics_a_pose_and_a_map_describe_themselves():
    """to_dict and a status enum on the inverse dynamics (unbounded where a force is not
    finite), a pose (its kind, drawn by plot()) and a map (partial where samples lie
    outside the workspace)."""
    from dataclasses import replace

    from rrps.described.mechanisms import five_bar
    from rrps.protocol import DynamicsStatus
    from rrps.singularity import MapStatus, PoseKind, analyse_pose

    t = np.linspace(0, 1, 11)
    x = np.column_stack([0 * t, 0.8 + 0.2 * t, 0 * t + EQ34_Z])
    res = as_model(III).inverse_dynamics(x, 0 * x, 0 * x, t=t)
    d = res.to_dict()
    assert res.status is DynamicsStatus.FINITE and d["samples"] == 11 and len(d["tau_max"]) == 3
    bad = replace(res, tau=np.where(t[:, None] == 0.5, np.nan, res.tau))
    assert (
        bad.status is DynamicsStatus.UNBOUNDED
        and bad.to_dict()["status"] == "unbounded at a physical singularity"
    )
    at = analyse_pose(III, [0.0, math.radians(60), EQ34_Z])
    assert at.kind is PoseKind.PHYSICAL and f"{at.kind}" == str(at.kind) == "physical"
    pd = at.to_dict()
    assert pd["kind"] == "physical" and pd["q_units"] == ["m"] * 3 and len(pd["null_vector"]) == 3
    assert "null_vector" not in analyse_pose(III, [0.0, math.radians(30), EQ34_Z]).to_dict()
    assert isinstance(at.plot(), Figure)
    m = model_map(as_model(III), LinePath(1, 0.6, 1.4, (0.0, 0.0, EQ34_Z)), 0, (-0.5, 0.5), 21)
    assert m.status is MapStatus.COMPLETE and m.to_dict()["samples"] == 21 * 21
    fb = model_map(five_bar(), LinePath(1, 0.05, 0.2, (0.0, 0.08)), 0, (-0.05, 0.05), 21)
    assert fb.status is MapStatus.PARTIAL and fb.to_dict()["points"][0]["kind"] == "physical"
