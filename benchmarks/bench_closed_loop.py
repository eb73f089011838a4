"""Closed-loop MuJoCo runs (rrps simulate): simulated steps per second of one run per law,
against a bare MuJoCo loop (mj_step with constant controls, what a user would write) on
the same model. The Configuration III crossing plan of the reproduction (2 s, 20,000
steps of 1e-4 s; control every 1 ms).

    python benchmarks/bench_closed_loop.py
"""

import math
import time

import mujoco
import numpy as np

from rrps.planning import plan, single_dof_knots
from rrps.rrps3.builtin import as_model
from rrps.rrps3.model import Configuration, Mechanism
from rrps.sim import control as ctl
from rrps.sim import verify as ver


def main() -> None:
    D = math.radians
    mech = Mechanism(config=Configuration.named("III"))
    p = plan(mech, single_dof_knots((0, 0, 0.33799), 1, [D(30), D(60), D(90)], [0, 1, 2]), (1,))
    ref = ctl.reference_from_plan(p)
    steps = int(round(p.duration / ver.TIMESTEP))
    m = as_model(mech).mujoco().load(x_ref=p.motion(np.array([0.0]))[0][0])
    data = mujoco.MjData(m.model)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m.model, data)
    bare = steps / (time.perf_counter() - t0)
    print(f"bare MuJoCo loop: {bare:,.0f} steps/s")
    for law in ("ff", "pd", "crossing", "computed"):
        c = ctl.make(law, ref)
        t0 = time.perf_counter()
        r = ver.closed_loop(c)
        dt = time.perf_counter() - t0
        done = len(r.t) * round(ver.CONTROL_DT / ver.TIMESTEP)
        print(
            f"{law:9s}: {done / dt:,.0f} steps/s ({dt:.2f} s for {done} steps, "
            f"{'crossed' if r.success else 'failed: ' + r.reason})"
        )


if __name__ == "__main__":
    main()
