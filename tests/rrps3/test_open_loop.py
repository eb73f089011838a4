"""Why open-loop MuJoCo runs drift, and a forward check that can fail.

Open loop, a parallel mechanism driven by the forces of its own motion is a saddle in
Configurations II and III (real eigenvalue pairs +-r: gravity tips the platform like an
inverted pendulum that only stiffness in the drive could hold) and marginally stable in
Configuration I. rrps' linearisation and MuJoCo's own (mjd_transitionFD) agree.
"""

import contextlib
import io
import json
import math

import numpy as np
import pytest

from rrps.cli import run
from rrps.protocol import open_loop_rates
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, Mechanism
from rrps.trajectory import rest_to_rest
from tests.test_doc_numbers import CHECKED_ELSEWHERE, check_claim

D = math.radians
CASES = {  # the issue's Configuration II motion, and one each in I and III
    "II": (Configuration.named("II", alpha=D(30), beta=D(30)), [0, D(-20), 0], [0, D(-10), 0]),
    "III": (Configuration.named("III"), [0, D(40), 0.33], [0, D(50), 0.33]),
    "I": (Configuration.named("I"), [0, D(20), 0], [0, D(30), 0]),
}


def samples(key, t):
    cfg, x0, x1 = CASES[key]
    return Mechanism(config=cfg), rest_to_rest(np.array(x0), np.array(x1), 1.0)(np.asarray(t))


@pytest.mark.simulator
@pytest.mark.parametrize("key", ["II", "III"])
def test_open_loop_rates_agree_with_mujoco(key):
    from rrps.sim.verify import mujoco_open_loop_rates

    mech, (x, xd, xdd) = samples(key, [0.0, 0.5, 1.0])
    ours = np.max(open_loop_rates(as_model(mech), x, xd, xdd).real, axis=1)
    theirs = mujoco_open_loop_rates(mech, x, xd, xdd)[:, -1]
    assert np.all(ours > 15)  # unstable: errors grow e-fold in under 70 ms
    assert np.allclose(ours, theirs, rtol=0.02)
    claim = CHECKED_ELSEWHERE["docs/commands.md"]  # the rates the page states
    check_claim("docs/commands.md", claim[key], [ours.min(), ours.max()])
    if key == "II":
        check_claim("docs/commands.md", claim["mujoco"], [theirs[0], ours[0]])


def test_configuration_I_is_marginally_stable_open_loop():
    mech, (x, xd, xdd) = samples("I", [0.0, 0.5, 1.0])
    assert np.max(open_loop_rates(as_model(mech), x, xd, xdd).real) < 0.1


def _csv(path, key, n=201):
    mech, (x, xd, xdd) = samples(key, np.linspace(0, 1, n))
    t = np.linspace(0, 1, n)
    rows = [",".join(repr(float(v)) for v in (t[i], *x[i], *xd[i], *xdd[i])) for i in range(n)]
    path.write_text("t,x1,x2,x3,xd1,xd2,xd3,xdd1,xdd2,xdd3\n" + "\n".join(rows) + "\n")
    return str(path)


def _call(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.simulator
def test_verify_fails_open_loop_on_the_issues_motion(tmp_path):
    """The issue's Configuration II motion drifts 0.44 m open loop: verify says FAIL,
    exits 3 with one line naming the drift, the tolerance and the growth rate, and writes
    nothing; Configuration I's passes."""
    out = tmp_path / "v"
    code, stdout, err = _call(
        [
            "verify",
            "--config",
            "II",
            "--trajectory",
            _csv(tmp_path / "m.csv", "II"),
            "--out",
            str(out),
            "--json",
        ]
    )
    d = json.loads(stdout)
    assert code == 3 and err.count("\n") == 1 and "forward check failed" in err
    assert "unstable" in err and not out.exists()
    assert d["forward"]["passed"] is False and d["forward"]["drift_q_m"] > 0.1
    assert d["forward"]["open_loop_growth_rate_1_s"] > 15
    code, stdout, err = _call(
        [
            "verify",
            "--config",
            "I",
            "--trajectory",
            _csv(tmp_path / "m1.csv", "I"),
            "--out",
            str(out),
            "--json",
        ]
    )
    d = json.loads(stdout)
    assert code == 0 and d["forward"]["passed"] and d["forward"]["drift_q_m"] < 1e-5
    assert (out / "tracking.png").exists()
    code, _, err = _call(
        [
            "verify",
            "--config",
            "I",
            "--trajectory",
            str(tmp_path / "m1.csv"),
            "--out",
            str(tmp_path / "w"),
            "--tol-q",
            "1e-9",
        ]
    )
    assert code == 3 and "tolerance 1e-09 m" in err  # the same run fails a tighter check
