"""Figures fit for a paper: one package style, titles never clipped and in lines of about
equal length, one complete legend (a colour per leg, a line style per source, no entry for
an absent line), axes named with units."""

from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from rrps import plotting as pl

LONG = (
    "Configuration III (alpha = 90 deg): planned crossing, rrps (solid) and MuJoCo inverse "
    "dynamics (dashed); MAE [1.2e-11 3.3e-12 1.0e-11] N, a title far wider than the axes"
)


def _drawn(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _inside(fig, artist, renderer) -> bool:
    b, f = artist.get_window_extent(renderer), fig.bbox
    return b.x0 >= f.x0 - 1 and b.x1 <= f.x1 + 1 and b.y0 >= f.y0 - 1 and b.y1 <= f.y1 + 1


def test_forces_figure_title_legend_and_axes():
    t = np.linspace(0, 2, 50)
    tau = np.column_stack([np.sin(t), np.cos(t), t])
    fig = pl.plot_forces(t, tau, LONG, reference=tau + 0.01)
    ax = fig.axes[0]
    r = _drawn(fig)
    title = fig.get_suptitle()
    assert "\n" in title and _inside(fig, fig._suptitle, r)
    assert all(len(ln.split()) > 1 for ln in title.split("\n"))  # no orphan word
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert labels == ["leg 1", "leg 2", "leg 3", "rrps", "MuJoCo"]
    styles = [h.get_linestyle() for h in ax.get_legend().legend_handles]
    assert styles[3] == "-" and styles[4] == "--"
    assert "(N)" in ax.get_ylabel() and ax.get_xlabel() == "t (s)"


def test_tracking_legend_names_mujoco_once():
    t = np.linspace(0, 1, 20)
    q = np.full((20, 3), 0.3)
    fig = pl.plot_tracking(t, q, q + 1e-4, np.full(20, 1e-4), LONG, 1e-3, 0.05, (0.5,))
    labels = [x.get_text() for x in fig.axes[0].get_legend().get_texts()]
    assert labels.count("MuJoCo") == 1 and "leg 3" in labels
    r = _drawn(fig)
    assert _inside(fig, fig._suptitle, r)
    for ax in fig.axes:  # each legend beside its data, inside the figure
        leg, data = ax.get_legend(), ax.get_window_extent(r)
        assert _inside(fig, leg, r) and leg.get_window_extent(r).x0 >= data.x1


def test_a_title_over_a_legend_stays_on_the_figure_and_names_no_absent_line():
    """A legend beside the axes narrows them: the title is centred over the figure, inside
    it; without a second source the legend has no line style entry for one."""
    t = np.linspace(0, 1, 50)
    tau = np.column_stack([np.sin(t), np.cos(t), t])
    fig = pl.plot_forces(
        t,
        tau,
        "Configuration II (alpha = 30 deg, beta = 30 deg), chart "
        "native\nno crossing condition; det A = 0 at t = 0.353, 0.500, "
        "0.652 s",
        marks=[(0.353, "physical")],
    )
    r = _drawn(fig)
    assert _inside(fig, fig._suptitle, r)
    assert fig.get_suptitle().count("\n") == 1  # each part on one line: it fits
    labels = [x.get_text() for x in fig.axes[0].get_legend().get_texts()]
    assert labels == ["leg 1", "leg 2", "leg 3", "det A = 0 (physical)"]


def test_the_style_is_applied_and_the_callers_rcparams_are_not():
    before = matplotlib.rcParams["axes.spines.top"]
    fig = pl.plot_forces(np.arange(3.0), np.zeros((3, 3)), "t")
    assert fig.axes[0].spines["top"].get_visible() is False  # the package style
    assert matplotlib.rcParams["axes.spines.top"] == before
    assert pl.STYLE.exists()


def test_coordinate_axis_is_named_with_its_unit():
    t = np.linspace(0, 2, 30)
    x = np.zeros((30, 3))
    x[:, 1] = t
    fig = pl.plot_crossing(
        t,
        x,
        [(1, "theta")],
        t - 1,
        np.zeros((30, 3)),
        [{"t_s": 1.0, "kind": "physical"}],
        "crossing",
    )
    assert fig.axes[0].get_ylabel() == r"$\theta$ (deg)"


def test_zeros_of_det_A_are_marked_by_kind():
    """Every figure against t marks the zeros of det A, each kind once in the legend."""
    from matplotlib.collections import LineCollection

    t = np.linspace(0, 2, 40)
    q = np.zeros((40, 3))
    marks = [(0.5, "physical"), (1.0, "chart"), (1.5, "physical")]
    for fig in (
        pl.plot_forces(t, q, "f", marks=marks),
        pl.plot_actuators(t, q, q, q, "a", marks=marks),
    ):
        ax = fig.axes[0]
        drawn = [
            seg[0][0]
            for c in ax.collections
            if isinstance(c, LineCollection)
            for seg in c.get_segments()
            if seg[0][0] == seg[1][0]
        ]
        assert sorted(drawn) == [0.5, 1.0, 1.5]
        labels = [x.get_text() for x in ax.get_legend().get_texts()]
        assert labels.count("det A = 0 (physical)") == 1 and "det A = 0 (chart)" in labels


def test_surface_maps_have_a_colour_bar():
    from rrps.singularity import MapData

    d = MapData(
        "cartesian",
        ("x", "y", "z"),
        np.random.default_rng(0).random((50, 3)),
        {"title": "surface", "path_xyz": [[0, 0, 0], [0, 0, 0.1]]},
    )
    fig = pl.plot_map(d)
    assert len(fig.axes) == 2 and "(m)" in fig.axes[1].get_ylabel()


def test_interactive_surface_is_self_contained(tmp_path):
    """The plotly view inlines its library (no network: no script src) and holds the
    surface and the path."""
    import re

    from rrps.singularity import MapData

    d = MapData(
        "cartesian",
        ("x", "y", "z"),
        np.random.default_rng(1).random((40, 3)),
        {"title": "surface", "path_xyz": [[0, 0, 0], [0, 0, 0.1]]},
    )
    page = pl.write_surface_html(d, tmp_path / "s.html").read_text()
    assert len(page) > 1_000_000 and not re.search(r"<script[^>]+src=", page)
    assert "physical singularity surface" in page and '"name":"path"' in page


def test_surface_is_drawn_as_a_mesh_with_the_singular_points():
    """A map with a mesh is drawn as triangles (not a scatter), with the path and its
    singular points in the legend and a colour bar."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from rrps.singularity import MapData, iso_mesh

    ax = tuple(np.linspace(-0.5, 0.5, 21) for _ in range(3))
    X, Y, Z = np.meshgrid(*ax, indexing="ij")
    v, f = iso_mesh(X**2 + Y**2 + Z**2 - 0.09, ax)
    d = MapData(
        "cartesian",
        ("x", "y", "z"),
        v,
        {
            "title": "sphere",
            "mesh": (v, f),
            "path_xyz": [[0, 0, -0.4], [0, 0, 0.4]],
            "singular_xyz": [[0, 0, 0.3]],
        },
    )
    fig = pl.plot_map(d)
    polys = [c for c in fig.axes[0].collections if isinstance(c, Poly3DCollection)]
    assert len(polys) == 1 and len(fig.axes) == 2
    labels = [t.get_text() for t in fig.legends[0].get_texts()]  # below the view
    assert labels == ["path", "physical singular point on the path"]
    # the box holds the whole surface and path: nothing drawn reaches past the axes
    (x0, x1), (y0, y1), (z0, z1) = (
        fig.axes[0].get_xlim(),
        fig.axes[0].get_ylim(),
        fig.axes[0].get_zlim(),
    )
    assert x0 <= v[:, 0].min() and v[:, 0].max() <= x1 and y0 <= v[:, 1].min()
    assert v[:, 1].max() <= y1 and z0 <= -0.4 and 0.4 <= z1


def test_projection_figure_names_the_plane_axes():
    from rrps.singularity import MapData, iso_mesh, plane_projection

    ax = tuple(np.linspace(-0.5, 0.5, 21) for _ in range(3))
    X, Y, Z = np.meshgrid(*ax, indexing="ij")
    v, f = iso_mesh(X**2 + Y**2 + Z**2 - 0.09, ax)
    d = MapData(
        "workspace",
        ("x", "y", "z"),
        v,
        {
            "title": "sphere",
            "mesh": (v, f),
            "path_xyz": [[0, 0, 0], [0.1, 0.1, 0.1]],
            "singular_xyz": [],
        },
    )
    fig = pl.plot_projection(plane_projection(d, (0, 1, -1)), "sphere", "y - z = 0")
    assert fig.axes[0].get_xlabel() == "along x (m)"
    assert fig.axes[0].get_ylabel() == "along (y + z)/sqrt 2 (m)"
    assert "y - z = 0" in fig.get_suptitle()
    r = _drawn(fig)  # the section's curves reach the axes' corners: the legend is below
    leg, data = fig.legends[0], fig.axes[0].get_window_extent(r)
    assert fig.axes[0].get_legend() is None
    assert _inside(fig, leg, r) and leg.get_window_extent(r).y1 <= data.y0


def test_animation_frames_share_one_layout(tmp_path):
    """The animation draws one figure and moves it: frame k shows t_k, the cursor sits at
    t_k, the bars hold tau(t_k); the MP4 has one frame per time."""
    import subprocess

    import imageio_ffmpeg

    from rrps.rrps3.builtin import as_model
    from rrps.rrps3.model import Mechanism
    from rrps.sim.control import Frames

    mech = Mechanism()
    t = np.linspace(0, 1, 4)
    x = np.array([0.0, 0.3, 0.0])
    tau = np.outer(t, [1.0, -2.0, 3.0])
    fr = Frames(t, (as_model(mech).skeleton(x),) * 4, tau, (0.5,), t, tau)
    fig, draw, _ = pl._frame_figure(mech, fr, "test", (320, 240))
    draw(2)
    axf, axb = fig.axes[1], fig.axes[2]
    assert axf.lines[3].get_xdata()[0] == t[2]
    assert [b.get_height() for b in axb.patches] == list(tau[2])
    out = pl.write_animation(mech, fr, tmp_path / "a.mp4", "test", fps=4, px=(320, 240))
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(out), "-map", "0:v", "-f", "null", "-"],
        capture_output=True,
        text=True,
    )
    assert "frame=    4" in probe.stderr or "frame=4" in probe.stderr.replace(" ", "")


def test_a_blitted_frame_is_the_full_draw():
    """write_animation draws the static parts once and then only what moves (blitting):
    each frame must be the figure a full draw gives, the mechanism moving across the 3-D
    view, its title, the cursor and the bars included."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from rrps.rrps3.builtin import as_model
    from rrps.rrps3.model import Mechanism
    from rrps.sim.control import Frames

    mech = Mechanism()
    t = np.linspace(0, 1, 6)
    model = as_model(mech)
    sk = tuple(model.skeleton(np.array([0.1 * s, 0.2 + 0.3 * np.sin(3 * s), 0.0])) for s in t)
    tau = np.outer(t - 0.4, [1.0, -2.0, 3.0])
    fr = Frames(t, sk, tau, (0.5,), t, tau)
    with matplotlib.rc_context(fname=str(pl.STYLE)):
        fig, draw, moving = pl._frame_figure(mech, fr, "test", (640, 360))
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        fig.set_layout_engine("none")
        background = pl._background(canvas, moving())
        for k in (0, 3, 5):
            draw(k)
            pl._blit_frame(canvas, background, fig, moving())
            blit = np.asarray(canvas.buffer_rgba())[:, :, :3].astype(int)
            canvas.draw()
            full = np.asarray(canvas.buffer_rgba())[:, :, :3].astype(int)
            off = np.abs(blit - full).max(axis=2) > 2
            assert off.mean() < 1e-3, (k, int(off.sum()))
    assert not np.array_equal(sk[0].plate, sk[5].plate)  # the frames differ: it compares motion


def test_a_failed_familys_panel_stays_inside_the_coordinates_range(tmp_path):
    """Configuration III's single polynomial at the paper's times 0, 1, 2 s finds no
    bounded plan; its candidate motion leaves [30, 90] deg. The report's panel of it draws
    no coordinate outside that range (the axes are the range, widened by 5 %), marks the
    stretches outside and counts the further zeros of det A, and says why in its title;
    write_plan draws that panel for such a plan and no actuator figure."""
    import math

    from rrps.paper import EQ34_Z
    from rrps.planning import PlanStatus, plan, single_dof_knots
    from rrps.report import write_plan
    from rrps.rrps3.model import Configuration, Mechanism

    III = Mechanism(config=Configuration.named("III"))
    kn = single_dof_knots(
        (0.0, 0.0, EQ34_Z), 1, [math.radians(v) for v in (30, 60, 90)], (0.0, 1.0, 2.0)
    )
    p = plan(III, kn, (1,), family="polynomial")
    assert p.status is PlanStatus.NO_BOUNDED_PLAN
    assert np.degrees(np.max(np.abs(p.samples.x[:, 1]))) > 90.5  # it does leave the range
    fig = pl.plot_failed_plan(
        p.samples.t,
        p.samples.x,
        [(1, "theta")],
        p.bounds,
        [(k.t, np.asarray(k.x)) for k in p.knots],
        [(o.t, o.kind) for o in p.other],
        "reason",
        "title",
    )
    lo, hi = np.degrees(p.bounds["theta"])
    ax = fig.axes[0]
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), float)
        y = y[np.isfinite(y)]
        assert np.all((y >= lo - 1e-9) & (y <= hi + 1e-9)) or not len(y), line.get_label()
    b, t = ax.get_ylim()
    assert lo - 0.051 * (hi - lo) <= b and t <= hi + 0.051 * (hi - lo)
    assert "no bounded plan: reason" in fig.get_suptitle()
    files = [Path(f).name for f in write_plan(p, (1,), tmp_path / "poly")["files"]]
    assert "crossing.png" in files and "actuators.png" not in files


def test_a_studys_bands_keep_their_legend_beside_the_data():
    """The bands of a study fill their axes: the legend stands beside them, inside the
    figure."""
    from types import SimpleNamespace

    from rrps.sim.verify import StudyLevel

    t = np.linspace(0, 2, 50)
    runs = [
        SimpleNamespace(
            t=t,
            q_ref=np.zeros((50, 3)),
            q_sim=np.full((50, 3), k * 1e-4),
            tau=np.full((50, 3), 10.0 + k),
        )
        for k in (1, 2, 3)
    ]
    fig = pl.plot_study_bands([StudyLevel(0.05, 5e-4, tuple(runs))], "III")
    r = _drawn(fig)
    leg, data = fig.axes[0].get_legend(), fig.axes[0].get_window_extent(r)
    assert _inside(fig, leg, r) and leg.get_window_extent(r).x0 >= data.x1


@pytest.mark.parametrize(
    "name, x, planar",
    [("five-bar", (0.0, 0.08), True), ("3-rpr", (0.0, 0.0, 0.0), True), ("rrps", None, False)],
)
def test_a_mechanism_view_is_one_drawing_for_every_mechanism(name, x, planar):
    """plot_mechanism draws any model from its skeleton: a planar mechanism on 2-D axes
    (x, y at equal scales; seen from above in 3-D its labels crowded each other), the
    3-(rR)PS in 3-D with its revolute axes and, at a physical pose, the gained twist; the
    legend stays on the figure, below the axes (inside them, a corner held Configuration
    II's gained-omega arrow), and covers no drawn point."""
    import math

    from rrps.described.mechanisms import BUILTIN
    from rrps.rrps3.model import Configuration, Mechanism
    from rrps.singularity import analyse_pose

    if name == "rrps":
        model = Mechanism(
            config=Configuration.named("II", alpha=math.radians(30), beta=math.radians(30))
        )
        x = (0.0, math.radians(-31.2089817), 0.0)  # physical (paper Section 5.2)
    else:
        model = BUILTIN[name]()
    an = analyse_pose(model, np.asarray(x))
    fig = pl.plot_mechanism(model, an)
    ax, r = fig.axes[0], _drawn(fig)
    (leg,) = fig.legends
    labels = [t.get_text() for t in leg.get_texts()]
    assert (ax.name == "3d") is not planar and _inside(fig, leg, r)
    assert ax.get_legend() is None and leg.get_window_extent(r).y1 <= ax.get_window_extent(r).y0
    assert "leg 1" in labels
    if planar:
        box = leg.get_window_extent(r)
        for line in ax.lines:
            for px, py in ax.transData.transform(np.asarray(line.get_xydata())):
                assert not box.contains(px, py), (name, line.get_label())
        assert ax.get_aspect() == 1.0 or ax.get_box_aspect() == 1
    else:
        assert "revolute axes $t_i$" in labels and "gained $v$" in labels


def test_a_success_plot_and_a_pareto_plot_keep_legend_and_title_on_the_figure():
    """Rates anywhere in [0, 1] and designs anywhere in the plane: each legend stands beside
    the axes, the title (too wide for one line at the figure's width) is wrapped onto the
    figure, and the geometry errors label the ticks instead of lying over the rates at 0."""
    import pandas as pd

    from rrps.report.sweep import pareto_front

    rates = {"crossing": [1.0, 0.95, 0.75], "ff": [0.9, 0.6, 0.2], "pd": [0.0, 0.0, 0.0]}
    levels = [(0.02, 2e-4), (0.05, 5e-4), (0.1, 1e-3)]
    studies = {
        law: [dict(rel=r, geometry=g, success_rate=v) for (r, g), v in zip(levels, vs)]
        for law, vs in rates.items()
    }
    rng = np.random.default_rng(1)
    df = pd.DataFrame(
        {"configuration": ["I", "II", "III", "mixed"] * 10, "free_fraction": rng.uniform(size=40)}
    )
    df["peak_N"] = 20 + 200 * df["free_fraction"] ** 2 + rng.uniform(0, 80, 40)
    for fig in (pl.plot_success(studies), pl.plot_pareto(df, pareto_front(df))):
        r = _drawn(fig)
        leg, data = fig.axes[0].get_legend(), fig.axes[0].get_window_extent(r)
        assert _inside(fig, leg, r) and leg.get_window_extent(r).x0 >= data.x1
        assert _inside(fig, fig._suptitle, r)
    ticks = [t.get_text() for t in pl.plot_success(studies).axes[0].get_xticklabels()]
    assert ticks == ["0.02\n0.2 mm", "0.05\n0.5 mm", "0.1\n1 mm"]
