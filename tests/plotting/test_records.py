"""Every result record draws itself: ``plot()`` on a plan, an inverse-dynamics run and a
map gives the figure rrps' writers save for it, through the plotting back end loaded when
``plot()`` is called (the numeric core does not import plotting)."""

import math
import subprocess
import sys

import numpy as np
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
        "import sys, rrps.planning, rrps.singularity, rrps.protocol;"
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
