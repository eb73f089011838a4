import math
import os

import pytest
from hypothesis import settings

from rrps.rrps3.model import Configuration, Mechanism

# the tests compute every report: the reproduction's results cache is off unless a test
# turns it on in a folder of its own (read by this process and the ones it starts)
os.environ["RRPS_REPORT_CACHE"] = "off"

settings.register_profile("rrps", max_examples=40, deadline=None, derandomize=True)
settings.load_profile("rrps")

D = math.radians

#: the architectures of the paper's Section 5, and the paper's own chart for Config I
CONFIGS = {
    "I": Configuration.named("I"),
    "I_paper": Configuration.named("I", chart="paper"),
    "I_60": Configuration.named("I", beta=D(60)),
    "I_60_paper": Configuration.named("I", beta=D(60), chart="paper"),  # generalised chart
    "II_30": Configuration.named("II", alpha=D(30), beta=D(30)),
    "II_45": Configuration.named("II", alpha=D(45), beta=D(45)),
    "III": Configuration.named("III"),
    # per-leg alpha, leg 1 as Configuration I, legs 2 and 3 as Configuration III
    "mixed_0_90_90": Configuration.per_leg((0.0, D(90), D(90))),
}


@pytest.fixture(scope="session", autouse=True)
def _shared_plans(tmp_path_factory, worker_id):
    """The reproduction's plans (rrps.report.reproduction.case_plan) shared by every process of
    this run, pytest-xdist's workers and the reproduction's own: a case that
    tests/sim/test_control.py planned is loaded by tests/cli/test_cli.py::test_reproduce_quick,
    not planned again (each costs 4 to 25 s of CPU). The folder is this run's alone."""
    from rrps.report import reproduction as rp

    base = tmp_path_factory.getbasetemp()
    folder = (base if worker_id == "master" else base.parent) / "shared-plans"
    folder.mkdir(exist_ok=True)
    rp.share_plans(str(folder))
    yield
    rp.share_plans(None)


@pytest.fixture(params=sorted(CONFIGS))
def mech(request):
    return Mechanism(config=CONFIGS[request.param])


def random_x(mech, rng, n=None):
    """Poses away from the charts' own singular points (theta = 0, pi)."""
    shape = (3,) if n is None else (n, 3)
    x = rng.uniform(-1.2, 1.2, shape)
    x[..., 1] = rng.uniform(0.2, 1.2, shape[:-1]) * rng.choice([-1, 1], shape[:-1])
    if mech.config.name == "III":
        x[..., 2] = rng.uniform(0.2, 0.45, shape[:-1])
    return x


#: ``rrps plan``'s arguments for Configuration III's crossing (theta 30 -> 60 -> 90 deg at
#: the paper's z, Section 5.3), without its times; ``III_PLAN``: at the paper's 0, 1, 2 s
III_PATH = [
    "--config",
    "III",
    "--vary",
    "theta",
    "--fix",
    "phi=0,z=0.33799",
    "--through",
    "30,60,90",
]
III_PLAN = [*III_PATH, "--times", "0,1,2"]


def plan_iii(folder, times: str):
    """``rrps plan`` of Configuration III's crossing (theta 30 -> 60 -> 90 deg at the
    paper's z) at ``times`` into ``folder``; returns the folder."""
    import contextlib
    import io

    from rrps.cli import run

    with contextlib.redirect_stdout(io.StringIO()):
        assert run(["plan", *III_PATH, "--times", times, "--out", str(folder)]) == 0
    return folder


#: the conventions page's mixed configuration (one alpha per leg, 0, 90, 90 deg) planned
#: through its physical singularity at theta = -29.4962 deg: ``rrps plan``'s arguments
MIXED_PLAN = (
    "plan --alpha 0,90,90 --vary theta --fix phi=30,psi=-30 "
    "--through -50,-29.4962,-10 --times 0,1,2"
).split()


def gone_pid() -> str:
    """The pid of a process that has exited (a short child's), for the temporary files a
    killed run leaves (``.<name>.tmp-<pid>``)."""
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
