"""Figures (matplotlib, Agg). Drawing only: the data come from :mod:`rrps.singularity`.

Each ``plot_*`` function takes a result record and returns a matplotlib Figure;
:func:`save_figure` writes it as PNG and SVG, atomically.
"""

from __future__ import annotations

import functools
import itertools
import math
import textwrap
import warnings
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from rrps._doc import shared
from rrps.atomic import atomic_path
from rrps.defaults import figure_formats
from rrps.errors import InputError
from rrps.protocol import skeleton
from rrps.singularity import MapData

#: the package's matplotlib style (rrps.mplstyle), applied to every figure drawn here
STYLE = Path(__file__).with_name("rrps.mplstyle")


def _styled(fn):
    """Draw ``fn``'s figure in the package style (the caller's rcParams are untouched)."""

    @functools.wraps(fn)
    def wrapper(*args, **kw):
        with matplotlib.rc_context(fname=str(STYLE)):
            return fn(*args, **kw)

    return wrapper


def _subplots(*grid, figsize, **kw):
    """(Figure, axes) on a bare matplotlib Figure, constrained layout: no pyplot, so no
    backend is chosen or changed (a notebook keeps its own; files are drawn by Agg)."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(*grid, **kw)


def _title(ax, text: str, width: int | None = None, panel: bool = False) -> None:
    """A title in lines of about equal length: the figure's, centred over the whole figure
    (a title centred over axes narrowed by a legend beside them runs off the figure's
    edge), or with ``panel`` the axes' own; at most ``width`` characters per line (default:
    what 95 % of the figure's width holds at the title's size, the text's mean character
    width measured in the style's font)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    prop = FontProperties(size=matplotlib.rcParams["axes.titlesize"])
    size = prop.get_size_in_points()
    if width is None:
        flat = text.replace("\n", " ")
        em = TextToPath().get_text_width_height_descent(flat, prop, ismath=False)[0] / len(flat)
        width = max(20, int(0.95 * ax.figure.get_figwidth() * 72 / em))
    wrapped = "\n".join(_balanced(part, width) for part in text.split("\n"))
    if panel:
        ax.set_title(wrapped)
    else:
        ax.figure.suptitle(wrapped, fontsize=size)


def _balanced(line: str, width: int) -> str:
    """``line`` wrapped in as few lines of at most ``width`` characters as it needs, of
    about equal length (no last line of one word)."""
    lines = textwrap.wrap(line, width)
    if len(lines) < 2:
        return line
    for w in range(-(-len(line) // len(lines)), width + 1):
        even = textwrap.wrap(line, w)
        if len(even) <= len(lines):
            return "\n".join(even)
    return "\n".join(lines)


#: how a zero of det A is marked on figures against t, by kind
MARKS: dict[str, dict[str, Any]] = {
    "physical": dict(color="tab:red", ls="--", lw=1.0),
    "chart": dict(color="0.45", ls=":", lw=1.0),
}


def _mark(axs, marks) -> list:
    """Vertical lines at the zeros of det A, (t, kind) pairs (MARKS); legend proxies.

    One line collection per kind and axes: a motion that winds through the singular
    surface hundreds of times (a failed single polynomial) is drawn in a fraction of the
    time of one line per zero (a figure of 763 zeros: 2.7 s, against 10.1 s)."""
    from matplotlib.lines import Line2D

    kinds = sorted({k for _, k in marks})
    for kind in kinds:
        st = MARKS.get(kind, MARKS["chart"])
        ts = [t for t, k in marks if k == kind]
        for a in np.atleast_1d(axs):
            a.vlines(
                ts,
                0,
                1,
                transform=a.get_xaxis_transform(),
                colors=st["color"],
                linestyles=st["ls"],
                linewidths=st["lw"],
            )
    return [Line2D([], [], label=f"det A = 0 ({k})", **MARKS.get(k, MARKS["chart"])) for k in kinds]


def _source_legend(ax, sources, legs: int = 3, colors=None, extra=()) -> None:
    """One legend: a colour per leg, then a line style per source (each named once)."""
    from matplotlib.lines import Line2D

    colors = colors or [f"C{i}" for i in range(legs)]
    handles = [Line2D([], [], color=colors[i], label=f"leg {i + 1}") for i in range(legs)]
    handles += [Line2D([], [], color="k", ls=ls, label=name) for name, ls in sources]
    handles += list(extra)
    _legend_beside(ax, handles=handles)


def _legend_beside(ax, **kw) -> None:
    """The axes' legend to their right, outside the data (constrained layout makes room)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)


__all__ = [
    "crossing_frame",
    "plot_actuators",
    "plot_cartesian",
    "plot_crossing",
    "plot_failed_plan",
    "plot_projection",
    "plot_design_map",
    "plot_pareto",
    "plot_det_along_path",
    "plot_forces",
    "plot_map",
    "force_clip",
    "plot_mechanism",
    "plot_plan",
    "plot_orientation",
    "plot_study_bands",
    "plot_success",
    "plot_tracking",
    "plot_workspace",
    "poster_path",
    "save_figure",
    "write_animation",
    "write_surface_html",
]


def _axis_scale(name: str, lengths=("z",)) -> tuple[float, str]:
    """Display factor and unit for a coordinate: degrees for angles, m for lengths (the
    3-(rR)PS's z; a described mechanism's ``lengths``)."""
    return (1.0, "m") if name in lengths else (180.0 / math.pi, "deg")


def _label(name: str, lengths=("z",)) -> str:
    f, unit = _axis_scale(name, lengths)
    sym = {"phi": r"$\phi$", "theta": r"$\theta$", "psi": r"$\psi$", "z": "$z$"}.get(name)
    return f"{sym or '$' + name + '$'} ({unit})"


@_styled
def plot_orientation(data: MapData):
    """Singularity curves and the path in a 2-D slice (Figs. 6b, 11a-14a, 16b).

    Parameters
    ----------
    data : MapData
        From :func:`rrps.singularity.orientation_map`.

    Returns
    -------
    matplotlib.figure.Figure
        Black, det A = 0 (every Type-2 and chart singularity); red dashed, det J = 0
        (physical only); blue, the path; markers, the singular points on it.
    """
    n0, n1 = data.meta["shape"]
    un, vn = data.meta["u_name"], data.meta["v_name"]
    lengths = tuple(data.meta.get("lengths", ("z",)))
    fu, _ = _axis_scale(un, lengths)
    fv, _ = _axis_scale(vn, lengths)
    U = data.table[:, 0].reshape(n1, n0) * fu
    V = data.table[:, 1].reshape(n1, n0) * fv
    dA = data.table[:, 2].reshape(n1, n0)
    dJ = data.table[:, 3].reshape(n1, n0)
    fig, ax = _subplots(figsize=(6.4, 5.0))
    mag = np.log10(np.abs(dJ) + 1e-300)
    # the shading over the six decades below the largest |det J| (exact zeros, at -300,
    # would stretch it white)
    top = float(np.max(mag))
    low = max(float(np.percentile(mag[mag > -290], 1)) if np.any(mag > -290) else top - 6, top - 6)
    pc = ax.pcolormesh(
        U, V, mag, shading="auto", cmap="Greys_r", alpha=0.35, rasterized=True, vmin=low, vmax=top
    )
    fig.colorbar(pc, ax=ax, label=r"$\log_{10}|\det J|$ (chart-free, scaled)")
    ax.contour(U, V, dA, levels=[0.0], colors="k", linewidths=1.4)
    ax.contour(U, V, dJ, levels=[0.0], colors="tab:red", linewidths=1.4, linestyles="--")
    v0 = data.meta["path_other_value"] * fv
    ax.plot([U.min(), U.max()], [v0, v0], color="tab:blue", lw=2.0)
    for p in data.meta["points"]:
        style = (
            dict(marker="o", color="tab:red", ms=8)
            if p["kind"] == "physical"
            else dict(marker="x", color="k", ms=9, mew=2)
        )
        ax.plot([p["value"] * fu], [v0], ls="none", **style)
    from matplotlib.lines import Line2D

    # legend entries only for what is drawn: a zero contour where the values change sign
    kinds = {p["kind"] for p in data.meta["points"]}
    handles = []
    if np.nanmin(dA) < 0 < np.nanmax(dA):
        handles.append(Line2D([], [], color="k", lw=1.4, label=r"$\det A = 0$ (chart + physical)"))
    if np.nanmin(dJ) < 0 < np.nanmax(dJ):
        handles.append(
            Line2D([], [], color="tab:red", lw=1.4, ls="--", label=r"$\det J = 0$ (physical)")
        )
    handles.append(Line2D([], [], color="tab:blue", lw=2, label="path"))
    if "physical" in kinds:
        handles.append(
            Line2D([], [], color="tab:red", marker="o", ls="none", label="physical singularity")
        )
    if kinds - {"physical"}:
        handles.append(
            Line2D([], [], color="k", marker="x", mew=2, ls="none", label="chart singularity")
        )
    ax.figure.legend(handles=handles, loc="outside lower center", ncol=2)
    ax.set_xlabel(_label(un, lengths))
    ax.set_ylabel(_label(vn, lengths))
    chart = " (paper's chart)" if data.meta.get("chart") == "paper" else ""
    _title(ax, data.meta["title"] + chart)
    return fig


#: at most this many surface points are drawn (the CSV keeps them all)
MAX_SCATTER = 12000


def _scatter3d(ax, P: np.ndarray):
    """The surface's points, coloured by height; the scatter (None if there are none)."""
    if len(P) > MAX_SCATTER:
        P = P[np.random.default_rng(0).choice(len(P), MAX_SCATTER, replace=False)]
    if not len(P):
        return None
    return ax.scatter(
        P[:, 0],
        P[:, 1],
        P[:, 2],
        s=0.8,
        c=P[:, 2],
        cmap="viridis",
        alpha=0.5,
        depthshade=False,
        rasterized=True,
    )


def _mesh3d(ax, verts: np.ndarray, faces: np.ndarray):
    """The surface's triangles, coloured by height; a mappable for the colour bar."""
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tri = verts[faces]
    norm = Normalize(float(verts[:, 2].min()), float(verts[:, 2].max()))
    colours = colormaps["viridis"](norm(tri[:, :, 2].mean(axis=1)))
    colours[:, 3] = 0.55
    ax.add_collection3d(
        Poly3DCollection(tri, facecolors=colours, edgecolors="none", rasterized=True)
    )
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    return ScalarMappable(norm=norm, cmap="viridis")


def _surface_figure(data: MapData, subtitle: str):
    """A singularity surface as a triangle mesh (``meta['mesh']``; a scatter of its points
    without one), the path (``meta['path_xyz']``) in blue, its physical singular points
    (``meta['singular_xyz']``) in red and, for the workspace map, the tetrahedron's edges
    (``meta['vertices']``) in black."""
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    # the orientation workspace's surface folds over itself inside the tetrahedron, many
    # layers deep: drawn fainter there, so that the path and its singular point inside it
    # show through
    verts, faces = data.meta.get("mesh", (np.zeros((0, 3)), np.zeros((0, 3), int)))
    sc = (
        _mesh3d(ax, np.asarray(verts), np.asarray(faces))
        if len(faces)
        else _scatter3d(ax, data.table)
    )
    if sc is not None:
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.08, label="z of the surface (m)")
    if "vertices" in data.meta:
        V = np.asarray(data.meta["vertices"])
        for i in range(4):
            for j in range(i + 1, 4):
                ax.plot(*np.stack([V[i], V[j]]).T, color="k", lw=0.8)
    if "path_xyz" in data.meta:
        ax.plot(*np.asarray(data.meta["path_xyz"]).T, color="tab:blue", lw=2.5, label="path")
    S = np.asarray(data.meta.get("singular_xyz", []), float).reshape(-1, 3)
    if len(S):
        ax.scatter(
            *S.T,
            color="tab:red",
            s=40,
            edgecolors="k",
            depthshade=False,
            label="physical singular point on the path",
        )
    if "path_xyz" in data.meta:
        fig.legend(loc="outside lower center", ncol=2)
    # the box holds everything drawn: the surface, the tetrahedron, the path
    inside = [
        np.asarray(verts, float).reshape(-1, 3),
        S,
        np.asarray(data.meta.get("vertices", []), float).reshape(-1, 3),
        np.asarray(data.meta.get("path_xyz", []), float).reshape(-1, 3),
    ]
    if not len(faces):
        inside.append(np.asarray(data.table, float)[:, :3])
    pts = np.vstack([a for a in inside if len(a)])
    for lim, v in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), pts.T):
        pad = 0.02 * (np.ptp(v) or 1.0)
        lim(np.min(v) - pad, np.max(v) + pad)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    _title(ax, data.meta["title"] + "\n" + subtitle)
    return fig


@_styled
def plot_workspace(data: MapData):
    """Physical singularity surface inside the tetrahedral workspace (Fig. 5).

    Parameters
    ----------
    data : MapData
        From :func:`rrps.singularity.workspace_map` (the paper's axes: the moving-frame
        origin's coordinates along t_2, t_3, t_1, origin Q).

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _surface_figure(data, "physical singularity surface in the workspace")


@_styled
def plot_cartesian(data: MapData):
    """Config III's physical singularity surface in Cartesian space (Fig. 16a).

    Parameters
    ----------
    data : MapData
        From :func:`rrps.singularity.cartesian_map`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _surface_figure(data, "physical singularity surface, platform centre")


def _vector_name(e) -> str:
    """'x', or '(y + z)/sqrt 2' for a unit vector along the axes."""
    names, parts = "xyz", []
    nz = [(names[i], float(c)) for i, c in enumerate(e) if abs(c) > 1e-9]
    if len(nz) == 1:
        return nz[0][0] if nz[0][1] > 0 else "-" + nz[0][0]
    for name, c in nz:
        parts.append(("- " if c < 0 else "+ ") + name)
    k = round(1 / abs(nz[0][1]) ** 2)
    return "(" + " ".join(parts).lstrip("+ ") + f")/sqrt {k}"


@_styled
def plot_projection(proj: dict, title: str, plane: str):
    """A singularity surface seen on a plane (paper Fig. 6a): its section by the plane,
    the path and its physical singular points projected on it, and the tetrahedron's
    vertices.

    Parameters
    ----------
    proj : dict
        :func:`rrps.singularity.plane_projection`.
    title : str
    plane : str
        The plane, e.g. 'y - z = 0'.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import LineCollection

    fig, ax = _subplots(figsize=(6.4, 5.2))
    if len(proj["section"]):
        ax.add_collection(
            LineCollection(
                proj["section"], colors="k", lw=1.2, label="physical singularity curve (det J = 0)"
            )
        )
    V = np.asarray(proj["vertices"])
    if len(V):
        ax.scatter(*V.T, marker="^", color="0.4", s=30, label="tetrahedron vertices (projected)")
    P = np.asarray(proj["path"])
    ax.plot(*P.T, color="tab:blue", lw=2.5, label="path")
    S = np.asarray(proj["singular"])
    if len(S):
        ax.scatter(
            *S.T, color="tab:red", s=50, edgecolors="k", zorder=5, label="physical singular point"
        )
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"along {_vector_name(proj['e_u'])} (m)")
    ax.set_ylabel(f"along {_vector_name(proj['e_v'])} (m)")
    # below the axes: beside them, the legend would squeeze the equal-aspect section
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=2)
    _title(ax, f"{title}\nsection by the plane {plane}, the path projected on it")
    return fig


@_styled
def plot_map(data: MapData):
    """The figure of a map, by its kind.

    Parameters
    ----------
    data : MapData

    Returns
    -------
    matplotlib.figure.Figure
    """
    return {
        "orientation": plot_orientation,
        "workspace": plot_workspace,
        "cartesian": plot_cartesian,
    }[data.kind](data)


@_styled
def plot_det_along_path(s, detA, measure, name: str, points, title: str):
    """det A (normalised) and the chart-free measure along a path.

    Parameters
    ----------
    s : array_like, shape (N,)
        The path coordinate.
    detA : array_like, shape (N,)
    measure : array_like, shape (N,)
        sigma_min / sigma_max of J.
    name : str
        The path coordinate's name.
    points : sequence of SingularPoint
        Marked.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    f, _ = _axis_scale(name)
    fig, ax = _subplots(2, 1, figsize=(6.4, 5.0), sharex=True)
    ax[0].plot(np.asarray(s) * f, np.asarray(detA) / np.max(np.abs(detA)), color="k")
    ax[0].axhline(0, color="0.6", lw=0.8)
    ax[0].set_ylabel(r"$\det A / \max|\det A|$")
    ax[1].semilogy(np.asarray(s) * f, np.maximum(measure, 1e-17), color="tab:red")
    ax[1].set_ylabel(r"$\sigma_{min}/\sigma_{max}$ of $J$")
    for p in points:
        for a in ax:
            a.axvline(
                p["value"] * f,
                color="tab:red" if p["kind"] == "physical" else "0.3",
                ls="--" if p["kind"] == "physical" else ":",
                lw=1,
            )
    ax[1].set_xlabel(_label(name))
    _title(ax[0], title)
    return fig


def save_figure(fig, base: str | Path) -> list[Path]:
    """Write a figure as PNG (150 dpi) and SVG (or the formats of $RRPS_FIGURE_FORMATS:
    :func:`figure_formats`), atomically, and release it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    base : str or Path
        The files' path without the extension.

    Returns
    -------
    list of Path
        base.png, base.svg.
    """
    base = Path(base)
    out = []
    try:
        for ext in figure_formats():
            target = base.parent / f"{base.name}.{ext}"
            with atomic_path(target) as tmp:
                fig.savefig(tmp, format=ext, dpi=150)
            out.append(target)
            fig.set_layout_engine("none")  # laid out once: the SVG keeps the PNG's layout
    finally:
        fig.clear()
    return out


@_styled
def plot_forces(
    t,
    tau,
    title: str,
    reference=None,
    ref_label: str = "MuJoCo",
    clip=None,
    marks=(),
    units=("m", "N"),
):
    """Actuator forces tau_i(t) (Figs. 7, 11b-15, 17).

    Parameters
    ----------
    t : array_like, shape (N,)
        s.
    tau : array_like, shape (N, 3)
        N, rrps' (solid).
    title : str
    reference : array_like, shape (N, 3), optional
        Another source's forces (dashed, as the paper's ADAMS curves).
    ref_label : str
        Its name.
    clip : float, optional
        The y-axis limit, N (forces that grow without bound near a singularity).
    marks : sequence of (float, str)
        Zeros of det A on the motion, (t s, kind), marked by kind (MARKS).
    units : (str, str)
        The actuated coordinate's and the force's units (a revolute motor: rad, N m).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _subplots(figsize=(6.4, 4.2))
    for i in range(np.shape(tau)[1]):
        ax.plot(t, tau[:, i], color=f"C{i}", lw=1.6)
        if reference is not None:
            ax.plot(t, reference[:, i], color=f"C{i}", lw=1.0, ls="--")
    if clip is not None:
        ax.set_ylim(-clip, clip)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(rf"actuator force $\tau$ ({units[1]})")
    sources = [("rrps", "-"), (ref_label, "--")] if reference is not None else []
    _source_legend(ax, sources, legs=np.shape(tau)[1], extra=_mark(ax, marks))
    _title(ax, title)
    return fig


@_styled
def plot_tracking(
    t, q_plan, q_sim, angle, title: str, tol_q=None, tol_R=None, t_s=(), units=("m", "N")
):
    """A forward or closed-loop run against its plan.

    Parameters
    ----------
    t : array_like, shape (M,)
        s.
    q_plan, q_sim : array_like, shape (M, 3)
        Planned (solid) and simulated (dashed) leg lengths, m.
    angle : array_like, shape (M,)
        The platform's rotation error, rad.
    title : str
    tol_q, tol_R : float, optional
        The tolerances (m, rad), drawn as horizontal lines.
    t_s : sequence of float
        The planned crossings, s, drawn as vertical lines.
    units : (str, str)
        The actuated coordinate's and the force's units.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs = _subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    qu = units[0]
    for i in range(np.shape(q_plan)[1]):
        axs[0].plot(t, q_plan[:, i], color=f"C{i}", lw=1.6)
        axs[0].plot(t, q_sim[:, i], color=f"C{i}", lw=1.0, ls="--")
    axs[0].set_ylabel("leg length q (m)" if qu == "m" else f"joint angle q ({qu})")
    _source_legend(axs[0], [("planned (rrps)", "-"), ("MuJoCo", "--")], legs=np.shape(q_plan)[1])
    floor = 1e-9  # below a nanometre (or nanoradian) the errors are rounding
    axs[1].semilogy(
        t,
        np.maximum(np.max(np.abs(q_sim - q_plan), axis=1), floor),
        label=f"{'leg' if qu == 'm' else 'joint'} error ({qu})",
    )
    axs[1].semilogy(t, np.maximum(np.asarray(angle), floor), label="platform rotation error (rad)")
    for v, ls, what in (
        (tol_q, ":", f"{'leg' if qu == 'm' else 'joint'} tolerance ({qu})"),
        (tol_R, "-.", "branch limit (rad)"),
    ):
        if v is not None:
            axs[1].axhline(v, color="r", ls=ls, lw=1.0, label=what)
    for ax in axs:
        for k, ts in enumerate(t_s):
            ax.axvline(ts, color="0.4", lw=0.8, label="t_s" if k == 0 and ax is axs[1] else None)
        ax.grid(alpha=0.3)
    axs[1].set_xlabel("t (s)")
    axs[1].set_ylabel("error (m, rad)")
    _legend_beside(axs[1])
    _title(axs[0], title)
    return fig


@_styled
def plot_actuators(t, q, qd, qdd, title: str, marks=(), units=("m", "N")):
    """Actuator displacement, velocity and acceleration against t (Figs. 8-10).

    Parameters
    ----------
    t : array_like, shape (N,)
        s.
    q, qd, qdd : array_like, shape (N, 3)
        m, m/s, m/s^2.
    title : str
    marks : sequence of (float, str)
        Zeros of det A on the motion, (t s, kind).
    units : (str, str)
        The actuated coordinate's and the force's units.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs = _subplots(3, 1, figsize=(6.4, 6.4), sharex=True)
    u = units[0]
    labels = (f"q ({u})", rf"$\dot q$ ({u}/s)", rf"$\ddot q$ ({u}/s$^2$)")
    for ax, v, lab in zip(axs, (q, qd, qdd), labels):
        for i in range(np.shape(v)[1]):
            ax.plot(t, v[:, i], lw=1.4, label=f"{'leg' if u == 'm' else 'joint'} {i + 1}")
        ax.set_ylabel(lab)
    _source_legend(axs[0], [], legs=np.shape(q)[1], extra=_mark(axs, marks))
    _title(axs[0], title)
    axs[-1].set_xlabel("t (s)")
    return fig


@_styled
def plot_crossing(
    t,
    x,
    names,
    delta,
    tau,
    crossings,
    title: str,
    clip=None,
    others=(),
    lengths=("z",),
    units=("m", "N"),
):
    """A planned crossing against t.

    Parameters
    ----------
    t : array_like, shape (N,)
        s.
    x : array_like, shape (N, 3)
    names : sequence of str
        The moving coordinates (plotted in deg, or m for z).
    delta : array_like, shape (N,)
        det A (normalised for the plot).
    tau : array_like, shape (N, 3)
        N.
    crossings : sequence
        The planned knots on det A = 0, each marked (red: physical, grey: chart).
    title : str
    clip : float, optional
        The force axis' limit, N.
    others : sequence of (float, str)
        The motion's other zeros of det A, (t s, kind), marked by kind too.
    lengths : sequence of str
        The coordinates in m (the others are drawn in deg).
    units : (str, str)
        The actuated coordinate's and the force's units.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs = _subplots(3, 1, figsize=(6.4, 7.0), sharex=True)
    for j, nm in names:
        f, _ = _axis_scale(nm, lengths)
        axs[0].plot(t, x[:, j] * f, lw=1.5, label=_label(nm, lengths))
    axs[0].legend()
    axs[0].set_ylabel(_label(names[0][1], lengths) if len(names) == 1 else "moving coordinates")
    d = np.asarray(delta)
    axs[1].plot(t, d / np.max(np.abs(d)), color="k", lw=1.2)
    axs[1].axhline(0, color="0.6", lw=0.8)
    axs[1].set_ylabel(r"$\det A / \max|\det A|$")
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
    for i in range(np.shape(tau)[1]):
        axs[2].plot(t, tau[:, i], color=colors[i % 6], lw=1.5, label=f"leg {i + 1}")
    if clip is not None:
        axs[2].set_ylim(-clip, clip)
    axs[2].set_ylabel(rf"$\tau$ ({units[1]})")
    axs[2].set_xlabel("t (s)")
    marks = [(c["t_s"], c["kind"]) for c in crossings] + list(others)
    _source_legend(axs[2], [], legs=np.shape(tau)[1], colors=list(colors), extra=_mark(axs, marks))
    _title(axs[0], title)
    return fig


def force_clip(plan) -> float | None:
    """y-limit for an unbounded plan's forces: 10 x the 90th percentile of the finite |tau|
    (None, no limit, when bounded).

    Parameters
    ----------
    plan : rrps.planning.Plan

    Returns
    -------
    float or None
        N (or N m).
    """
    fin = np.abs(plan.samples.tau[np.isfinite(plan.samples.tau)])
    return None if plan.bounded or not len(fin) else 10 * float(np.percentile(fin, 90))


def _failure_reason(d: dict) -> str:
    """One clause: the failed plan's smallest violation and where, and its extra zeros."""
    sol = d.get("solver") or {}
    where = sol.get("violated") or "the fine check"
    v = sol.get("violation")
    extra = len(d.get("other_singular_crossings") or [])
    return (
        f"smallest violation {v:.3g} on {where}" if v is not None else f"violated on {where}"
    ) + (f"; {extra} more zeros of det A" if extra else "")


@_styled
def plot_plan(plan, title: str | None = None):
    """A plan's crossing figure (:meth:`rrps.planning.Plan.plot`, ``crossing.png`` of
    ``rrps plan``): the moving coordinates, det A and tau against t (:func:`plot_crossing`),
    or, for a plan that found no bounded motion, the failure (:func:`plot_failed_plan`).

    Parameters
    ----------
    plan : rrps.planning.Plan
    title : str, optional
        Default: the mechanism and the plan's rule.

    Returns
    -------
    matplotlib.figure.Figure
    """
    d, s = plan.to_dict(), plan.samples
    varied = list(plan.varied)
    names = list(zip(varied, d["piecewise"]["coordinates"]))
    title = title or f"{d['mechanism']}: planned crossing ({plan.rule} rule)"
    lengths = [
        n for n, u in zip(d["piecewise"]["coordinates"], d["piecewise"]["units"]) if u == "m"
    ]
    others = [(o.t, o.kind) for o in plan.other]
    if plan.status.value == "no_bounded_plan":  # drawn as a failure, not as a motion
        knots = [(k.t, np.asarray(k.x)) for k in plan.knots]
        return plot_failed_plan(
            s.t, s.x, names, plan.bounds, knots, others, _failure_reason(d), title, lengths=lengths
        )
    return plot_crossing(
        s.t,
        s.x,
        names,
        s.delta,
        s.tau,
        d["boundary"] if isinstance(d["boundary"], list) else [d["boundary"]],
        title,
        clip=force_clip(plan),
        others=others,
        lengths=lengths,
        units=tuple(d["actuator_units"]),
    )


@_styled
def plot_failed_plan(
    t, x, names, bounds: dict, knots, others, reason: str, title: str, lengths=("z",)
):
    """A family's failed plan, drawn as a failure and never as a motion: the asked knots,
    the candidate motion only where it stays inside its coordinate's range (the axes are
    that range), the stretches where it leaves it shaded, and the further zeros of det A
    it would meet as a rug with their count.

    Parameters
    ----------
    t : array_like, shape (N,)
        s.
    x : array_like, shape (N, n)
    names : sequence of (int, str)
        The moving coordinates' columns and names (deg, or m for those in ``lengths``).
    bounds : dict
        {name: (lo, hi)} in rad or m: each coordinate's allowed range.
    knots : sequence of (float, ndarray)
        (t, x) of the asked knots.
    others : sequence of (float, str)
        The candidate motion's other zeros of det A, (t s, kind).
    reason : str
        Why the family found no bounded plan (one sentence).
    title : str
    lengths : sequence of str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs = _subplots(
        2, 1, figsize=(6.4, 5.6), sharex=True, gridspec_kw={"height_ratios": (3, 1)}
    )
    t = np.asarray(t, float)
    for j, nm in names:
        f, _ = _axis_scale(nm, lengths)
        span = [k[1][j] for k in knots]  # the knots' range where no bounds are given
        lo, hi = (v * f for v in bounds.get(nm, (min(span), max(span))))
        y = np.asarray(x[:, j], float) * f
        out = (y < lo) | (y > hi) | ~np.isfinite(y)
        (line,) = axs[0].plot(
            t,
            np.where(out, np.nan, y),
            lw=1.5,
            label=f"{_label(nm, lengths)}, where inside its range",
        )
        axs[0].plot(
            [k[0] for k in knots],
            [k[1][j] * f for k in knots],
            "o",
            color=line.get_color(),
            ms=7,
            label="asked knots",
        )
        for a, b in _runs(t, out):
            axs[0].axvspan(a, b, color="tab:red", alpha=0.12, lw=0)
        pad = 0.05 * (hi - lo or 1.0)
        axs[0].set_ylim(lo - pad, hi + pad)
        axs[0].axhline(lo, color="0.5", lw=0.8, ls=":")
        axs[0].axhline(hi, color="0.5", lw=0.8, ls=":")
    axs[0].plot([], [], color="tab:red", alpha=0.3, lw=8, label="outside the range")
    axs[0].legend(loc="best")
    axs[0].set_ylabel("moving coordinate")
    ts = [o[0] for o in others]
    axs[1].eventplot([ts] if ts else [[]], colors="tab:red", lineoffsets=0.5, linelengths=0.8)
    axs[1].set_yticks([])
    axs[1].set_ylim(0, 1)
    axs[1].set_ylabel(f"{len(ts)} more\ndet A = 0")
    axs[1].set_xlabel("t (s)")
    axs[1].set_xlim(t[0], t[-1])
    _title(axs[0], f"{title}\nno bounded plan: {reason}")
    return fig


def _runs(t, mask) -> list[tuple[float, float]]:
    """The (start, end) times of each run of True in ``mask`` along ``t``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(t[a], t[min(b, len(t) - 1)]) for a, b in zip(edges[::2], edges[1::2])]


def _padded(arrays) -> np.ndarray:
    n = max(len(a) for a in arrays)
    return np.array([np.concatenate([a, np.full(n - len(a), np.nan)]) for a in arrays])


@_styled
def plot_study_bands(levels, title: str):
    """A closed-loop study's bands over the draws.

    Parameters
    ----------
    levels : sequence of rrps.sim.verify.StudyLevel
        A study's levels (:func:`rrps.sim.verify.study`).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Per level, the median and range over the draws of the leg tracking error
        max_i |q_i - q_ref,i| (m, log axis) and of max_i |tau_i| (N).
    """
    fig, axs = _subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
    for lv in levels:
        runs = lv.runs
        t = max((r.t for r in runs), key=len)
        err = _padded([np.max(np.abs(r.q_sim - r.q_ref), axis=1) for r in runs]) + 1e-16
        tau = _padded([np.max(np.abs(r.tau), axis=1) for r in runs])
        lab = f"{lv.rel:g} rel, {lv.geometry * 1e3:g} mm"
        for ax, v in ((axs[0], err), (axs[1], tau)):
            with warnings.catch_warnings():  # instants after every draw has stopped
                warnings.simplefilter("ignore", RuntimeWarning)
                med, lo, hi = (np.nanmedian(v, 0), np.nanmin(v, 0), np.nanmax(v, 0))
            (line,) = ax.plot(t, med, lw=1.4, label=lab)
            ax.fill_between(t, lo, hi, color=line.get_color(), alpha=0.2)
    axs[0].set_yscale("log")
    axs[0].set_ylabel("leg tracking error (m)")
    axs[1].set_ylabel(r"max $|\tau|$ (N)")
    axs[1].set_xlabel("t (s)")
    _legend_beside(axs[0])
    for ax in axs:
        ax.grid(alpha=0.3)
    _title(axs[0], title + ": median and range over the draws")
    return fig


@_styled
def plot_success(studies: dict):
    """Success rate against the relative model error, a line per controller, each rate
    with its 95 % interval as a bar.

    Parameters
    ----------
    studies : dict
        {controller: [{'rel', 'geometry', 'success_rate', 'interval95'}, ...]} (a level
        without 'interval95' gets no bar).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _subplots(figsize=(6.4, 4.6))
    styles = zip(
        ("o", "s", "^", "D", "v", "P"), (9, 7.5, 6, 4.5, 4, 4), ("-", "--", "-.", ":", "-", "--")
    )
    first = next(iter(studies.values()))
    step = 0.06 * (max(lv["rel"] for lv in first) - min(lv["rel"] for lv in first) or 1.0)
    for k, ((law, levels), (mk, size, ls)) in enumerate(zip(studies.items(), styles)):
        # each controller a little to the side, so the 95 % intervals do not overlap
        shift = (k - (len(studies) - 1) / 2) * step / len(studies)
        x = [lv["rel"] + shift for lv in levels]
        y = [lv["success_rate"] for lv in levels]
        ci = [lv.get("interval95", (lv["success_rate"],) * 2) for lv in levels]
        err = [[yi - c[0] for yi, c in zip(y, ci)], [c[1] - yi for yi, c in zip(y, ci)]]
        ax.errorbar(
            x, y, yerr=err, fmt=ls, marker=mk, ms=size, mfc="none", mew=1.4, capsize=3, label=law
        )
    # each level's geometry error under its tick (inside the axes it lay over the rates at 0)
    ax.set_xticks(
        [lv["rel"] for lv in first],
        [f"{lv['rel']:g}\n{lv['geometry'] * 1e3:g} mm" for lv in first],
    )
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("relative error of masses, inertias, centres of mass;\ngeometry error")
    ax.set_ylabel("success rate")
    ax.grid(alpha=0.3)
    _legend_beside(ax, title="controller")  # inside, it covered the rates between 0 and 1
    _title(ax, "closed-loop crossings on perturbed mechanisms (bars: 95 % Wilson intervals)")
    return fig


@_styled
def plot_mechanism(mech, analysis, title: str = ""):
    """The mechanism at one pose in 3-D (the 3-(rR)PS's is the counterpart of the paper's
    Fig. 4): its base joints, links coloured by leg, joint axes, the output body, and at
    a physical singularity the gained twist as arrows.

    Parameters
    ----------
    mech : Mechanism or rrps.protocol.MechanismModel
        Its ``skeleton`` (:class:`rrps.protocol.Skeleton`; the 3-(rR)PS: base, legs A_i
        B_i, revolute axes t_i, platform).
    analysis : rrps.singularity.PoseAnalysis
        The pose and its kind (:func:`rrps.singularity.analyse_pose`).
    title : str, optional
        Default: the mechanism, the pose's kind and det A.

    Returns
    -------
    matplotlib.figure.Figure

    Notes
    -----
    A gained twist (omega b; v) spans the kernel of the chart-free J: the platform can
    move with it while the actuators are locked. It is drawn at the output body's origin:
    omega (red, direction of the rotation axis) and v (black), 1.5 times the plate's
    radius long; the platform is purple, the legs in their colours of every figure. A
    mechanism whose chart-free J is not a 6-D twist gets no arrows.
    """
    from rrps.rrps3.builtin import as_model

    model = as_model(mech)
    fig = Figure(figsize=(6.4, 5.8), layout="constrained")
    sk = skeleton(model, analysis.point.x)
    pts = _skeleton_points([sk])
    ax = _skeleton_axes(fig, pts)
    twist = analysis.null_twist if len(analysis.null_twist) == 6 else ()
    _draw_skeleton(ax, sk, _leg_colors(sk), pts, twist)
    # below the axes: inside, a corner of the 3-D box holds the mechanism or its arrows
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncol=3)
    label = model.describe()["mechanism"]
    _title(ax, title or f"{label}: {analysis.kind} pose, det A = {analysis.det_A:.3g}")
    return fig


#: the platform's colour in the 3-D views: none of the legs' (C0, C1, C2, ...)
PLATFORM = "tab:purple"


def _leg_colors(sk) -> list[str]:
    """One colour per actuated joint: leg i in C(i) in every figure."""
    return [f"C{i}" for i in range(int(np.max(sk.leg, initial=-1)) + 1)]


def _skeleton_points(sks) -> np.ndarray:
    """Every point of the skeletons (for one set of axis limits over an animation)."""
    return np.vstack(
        [np.vstack([sk.segments.reshape(-1, 3), sk.plate, sk.base, sk.origin[None]]) for sk in sks]
    )


def _skeleton_axes(fig, points: np.ndarray, spec=None):
    """The axes a skeleton is drawn on: 3-D, or 2-D (x, y) for a planar mechanism (every
    point at z = 0), where a 3-D view seen from above would crowd its labels."""
    args = () if spec is None else (spec,)
    if np.ptp(points[:, 2]) < 1e-9:
        return fig.add_subplot(*args)
    return fig.add_subplot(*args, projection="3d")


def _draw_skeleton(ax, sk, colors, points: np.ndarray, twist=()) -> None:
    """A :class:`rrps.protocol.Skeleton` on a 3-D axis (or a 2-D one, x and y, for a planar
    mechanism): the base joints (outlined when they form a plate), links coloured by leg
    (``colors``, one per actuated joint), joint axes dashed, the output body, and a gained
    twist (omega b; v) as arrows at its origin; equal scales around ``points``."""
    k = 3 if ax.name == "3d" else 2  # coordinates drawn

    def line(P, **kw):
        return ax.plot(*np.asarray(P)[:, :k].T, **kw)

    if sk.base_outline:
        line(np.vstack([sk.base, sk.base[:1]]), color="0.3", lw=2, label="base")
        ax.scatter(*sk.base[:, :k].T, color="0.3", s=18)
    else:
        ax.scatter(*sk.base[:, :k].T, color="0.3", s=18, label="base joints", zorder=4)
    seen = set()
    for (a, b), leg in zip(sk.segments, sk.leg):
        lab = f"leg {leg + 1}" if leg >= 0 and leg not in seen else None
        seen.add(leg)
        line(np.stack([a, b]), color=colors[leg] if leg >= 0 else "0.5", lw=2.5, label=lab)
    for j, (a, b) in enumerate(sk.axes):
        line(
            np.stack([a, b]),
            color="k",
            lw=1,
            ls="--",
            label="revolute axes $t_i$" if not j else None,
        )
    _draw_plate(ax, sk, k)
    if len(twist) and k == 3:
        r = float(np.max(np.linalg.norm(sk.plate - sk.origin, axis=1), initial=0.0))
        r = r or 0.25 * float(np.max(np.ptp(points, axis=0)))
        w, v = np.asarray(twist[:3]), np.asarray(twist[3:])
        for vec, col, lab in ((w, "tab:red", r"gained $\omega$ (axis)"), (v, "k", "gained $v$")):
            if np.linalg.norm(vec) > 1e-6:
                d = vec / np.linalg.norm(vec) * 1.5 * r
                ax.quiver(*sk.origin, *d, color=col, lw=2, arrow_length_ratio=0.2, label=lab)
    _equal_axes(ax, points)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if k == 3:
        ax.set_zlabel("z (m)")


def _draw_plate(ax, sk, k: int) -> None:
    """The output body: its polygon, filled, or a point where the loops close on it (``k``:
    the coordinates drawn, 3 or 2)."""
    if len(sk.plate) > 2:
        P = np.vstack([sk.plate, sk.plate[:1]])[:, :k]
        ax.plot(*P.T, color=PLATFORM, lw=2.5, label="platform")
        if k == 3:
            ax.add_collection3d(_triangle(sk.plate, PLATFORM))
        else:
            ax.fill(*P.T, color=PLATFORM, alpha=0.25, lw=0)
        ax.scatter(*sk.plate[:, :k].T, color=PLATFORM, s=18)
    else:
        ax.scatter(
            *(sk.plate if len(sk.plate) else sk.origin[None])[:, :k].T,
            color=PLATFORM,
            s=30,
            label="output point",
            zorder=5,
        )


def _triangle(B: np.ndarray, color: str):
    """The platform plate as a translucent triangle."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    return Poly3DCollection([B], facecolor=color, alpha=0.25, edgecolor="none")


def _equal_axes(ax, pts: np.ndarray) -> None:
    """Equal scales on the axes (three, or x and y on a 2-D axis), around the points (a
    true-shape view)."""
    k = 3 if ax.name == "3d" else 2
    lo, hi = pts[:, :k].min(axis=0), pts[:, :k].max(axis=0)
    mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3) * 1.15
    setters = [ax.set_xlim, ax.set_ylim] + ([ax.set_zlim] if k == 3 else [])
    for set_lim, m in zip(setters, mid):
        set_lim(m - half, m + half)
    ax.set_box_aspect((1, 1, 1) if k == 3 else 1)


#: the animation's frame size, pixels (even, as H.264 needs) and dpi
FRAME_PX = (960, 544)
FRAME_DPI = 96


def _frame_figure(mech, fr, title: str, px: tuple[int, int], play_fps: float | None = None):
    """The animation's figure, ``draw(k)``, which moves it to frame k (the mechanism is
    redrawn, the title, the time cursor and the bars are updated), and ``moving()``, the
    artists that change from frame to frame. The layout is computed once, at frame 0, and
    then frozen so that no frame moves the panels; the 3-D view keeps one set of axis
    limits over the whole motion."""
    from rrps.protocol import actuator_units

    w, h = px
    fig = Figure(figsize=(w / FRAME_DPI, h / FRAME_DPI), dpi=FRAME_DPI, layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.25, 1))
    pts = _skeleton_points(fr.skeletons)
    ax3 = _skeleton_axes(fig, pts, grid[:, 0])
    top = float(np.max(np.abs(fr.tau_fine))) or 1.0
    axf, axb = fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    n, unit = fr.tau.shape[1], actuator_units(mech)[1]
    cols = [f"C{i}" for i in range(n)]  # each leg in its colour of every static figure
    for i in range(n):
        axf.plot(fr.t_fine, fr.tau_fine[:, i], color=cols[i], label=f"leg {i + 1}")
    cursor = axf.axvline(fr.t[0], color="k", lw=1.2)
    for ts in fr.t_s:
        axf.axvline(ts, **MARKS["physical"])
    axf.set_xlabel("t (s)")
    axf.set_ylabel(rf"$\tau$ ({unit})")
    axf.legend(ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0))  # above: no cursor
    axb.set_axisbelow(True)  # the grid under the bars
    bars = axb.bar([f"leg {i + 1}" for i in range(n)], fr.tau[0], color=cols, edgecolor="k")
    axb.set_ylim(-1.05 * top, 1.05 * top)
    axb.set_ylabel(rf"$\tau(t)$ ({unit})")
    made: list = []  # the 3-D artists of the frame on show

    def draw(k: int):
        for a in made:
            a.remove()
        before = set(ax3.get_children())
        _draw_skeleton(ax3, fr.skeletons[k], cols, pts)
        made[:] = [a for a in ax3.get_children() if a not in before]
        rate = fr.density[k] / play_fps if play_fps and len(fr.density) else 1.0
        slow = f", {rate:.2g}x slower than real time" if rate > 1.001 else ""
        _title(ax3, f"{title}\nt = {fr.t[k]:.3f} s{slow}", 40, panel=True)  # its width
        cursor.set_xdata([fr.t[k], fr.t[k]])
        for b, v in zip(bars, fr.tau[k]):
            b.set_height(float(v))
        return fig

    draw(0)
    return fig, draw, lambda: [*made, ax3.title, cursor, *bars]


def _background(canvas, moving):
    """The figure without its ``moving`` artists (drawn once; every frame starts from
    it), and where the full draw puts the 3-D axes' title (axes coordinates)."""
    canvas.draw()  # every artist in its final place (the title's is set in a draw)
    where = canvas.figure.axes[0].title.get_position()
    for a in moving:
        a.set_visible(False)
    canvas.draw()
    for a in moving:
        a.set_visible(True)
    return canvas.copy_from_bbox(canvas.figure.bbox), where


def _blit_frame(canvas, background, fig, moving) -> None:
    """Draw one frame over the static ``background`` (:func:`_background`): the 3-D axes
    draws only its mechanism and title (its panes, grid and ticks are in the background),
    as ``Axes3D.draw`` orders them; the cursor and the bars are drawn on top."""
    ax3 = fig.axes[0]
    renderer = canvas.get_renderer()
    pixels, where = background
    canvas.restore_region(pixels)
    # drawn without its axis, the 3-D axes would move its title: it keeps the place the
    # full draw gave it and is drawn on its own
    still = [
        a for a in ax3.get_children() if a.get_visible() and (a not in moving or a is ax3.title)
    ]
    for a in still:
        a.set_visible(False)
    ax3.set_axis_off()
    ax3.patch.set_visible(False)
    try:
        ax3.draw(renderer)
    finally:
        ax3.set_axis_on()
        ax3.patch.set_visible(True)
        for a in still:
            a.set_visible(True)
    ax3.title.set_position(where)
    for a in moving:
        if a.axes is not ax3 or a is ax3.title:
            a.axes.draw_artist(a)


@_styled
def crossing_frame(mech, fr, k: int, title: str, px: tuple[int, int] | None = None):
    """One frame of a crossing's animation: the mechanism at t_k (each leg in its colour of
    the static figures: leg 1 blue, 2 orange, 3 green), the planned forces against t with
    a time cursor, and the forces at t_k as bars in the same colours.

    Parameters
    ----------
    mech : Mechanism
    fr : rrps.sim.control.Frames
    k : int
        The frame.
    title : str
    px : (int, int), optional
        Width and height, pixels (even); default :data:`FRAME_PX`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    px = px or FRAME_PX
    with matplotlib.rc_context(_frame_fonts(px[1])):
        return _frame_figure(mech, fr, title, px)[1](k)


def _frame_fonts(h: int) -> dict:
    """rcParams for a video frame ``h`` pixels high: its text scaled with the frame (the
    figures' 12 pt on a 448 px frame shown at its size is as large as the page's body
    text; a thumbnail's would not fit), between 6 and 12 pt."""
    size = float(np.clip(h / 40.0, 6.0, 12.0))
    return {
        k: size
        for k in (
            "font.size",
            "axes.titlesize",
            "axes.labelsize",
            "legend.fontsize",
            "xtick.labelsize",
            "ytick.labelsize",
        )
    }


@shared
def write_animation(
    mech, fr, path, title: str, fps: float = 25.0, px: tuple[int, int] | None = None
) -> Path:
    """Write a crossing's animation as H.264 MP4 (imageio-ffmpeg's own encoder),
    atomically. One figure is drawn and updated frame by frame: its static parts once,
    then per frame only what moves (blitting; the frames are those of a full draw).

    @@mech_only
    fr : rrps.sim.control.Frames
    path : str or Path
        The .mp4 file.
    title : str
    fps : float
        Frames per second of video.
    px : (int, int), optional
        Width and height, pixels (even, as H.264 needs); default :data:`FRAME_PX`.

    Returns
    -------
    Path
        The video; beside it ``<stem>_poster.png``, its frame nearest the first crossing
        (the page shows it before the video plays).
    """
    import subprocess

    import imageio_ffmpeg
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.image import imsave

    path = Path(path)
    w, h = px or FRAME_PX
    at = float(fr.t_s[0]) if len(fr.t_s) else float(fr.t[len(fr.t) // 2])
    k_poster = int(np.argmin(np.abs(np.asarray(fr.t) - at)))
    if w % 2 or h % 2:
        raise InputError(f"px = {w}x{h} is out of range: both must be even")
    with (
        matplotlib.rc_context(fname=str(STYLE)),
        matplotlib.rc_context(_frame_fonts(h)),
        atomic_path(path) as tmp,
        warnings.catch_warnings(),
    ):
        # the encoder runs in a subprocess: JAX warns at its fork, which is benign here
        # (the child execs ffmpeg at once and runs no JAX)
        warnings.filterwarnings(
            "ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning
        )
        cmd = [
            imageio_ffmpeg.get_ffmpeg_exe(),
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-s",
            f"{w}x{h}",
            "-r",
            f"{fps:g}",
            "-i",
            "-",
            "-an",
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-f",
            "mp4",
            str(tmp),
        ]
        fig, draw, moving = _frame_figure(mech, fr, title, (w, h), fps)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()  # the layout, from frame 0, then frozen
        fig.set_layout_engine("none")
        background = _background(canvas, moving())
        with subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        ) as proc:
            assert proc.stdin is not None and proc.stderr is not None  # both PIPE
            for k in range(len(fr.t)):
                draw(k)
                _blit_frame(canvas, background, fig, moving())
                rgb = np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[:, :, :3])
                proc.stdin.write(rgb.tobytes())
                if k == k_poster:
                    with atomic_path(poster_path(path)) as pt:
                        imsave(pt, rgb, format="png")
            proc.stdin.close()
            err = proc.stderr.read().decode(errors="replace")
        fig.clear()
        if proc.returncode:
            raise RuntimeError(f"ffmpeg failed ({proc.returncode}): {err.strip()[:300]}")
    return path


def poster_path(video) -> Path:
    """The poster frame's file of a video written by :func:`write_animation`.

    Parameters
    ----------
    video : str or Path
        The .mp4 file.

    Returns
    -------
    Path
        ``<stem>_poster.png`` beside it.
    """
    video = Path(video)
    return video.with_name(video.stem + "_poster.png")


def write_surface_html(data: MapData, path, title: str = "") -> Path:
    """An interactive 3-D view of a singularity surface and the path on it (plotly), as one
    self-contained HTML file with plotly.js inlined, so that it opens offline.

    Parameters
    ----------
    data : MapData
        A workspace or Cartesian map (:func:`rrps.singularity.workspace_map`,
        ``cartesian_map``), its path in ``meta['path_xyz']``.
    path : str or Path
        The .html file.
    title : str, optional
        Default: the map's title.

    Returns
    -------
    Path
    """
    import plotly.graph_objects as go

    # the orientation workspace's surface folds over itself inside the tetrahedron, many
    # layers deep: drawn fainter there, so that the path and its singular point inside it
    # show through
    verts, faces = data.meta.get("mesh", (np.zeros((0, 3)), np.zeros((0, 3), int)))
    if len(faces):
        V, F = np.asarray(verts, float), np.asarray(faces, int)
        traces = [
            go.Mesh3d(
                x=V[:, 0],
                y=V[:, 1],
                z=V[:, 2],
                i=F[:, 0],
                j=F[:, 1],
                k=F[:, 2],
                intensity=V[:, 2],
                colorscale="Viridis",
                opacity=0.15 if "vertices" in data.meta else 0.45,
                colorbar=dict(title="z (m)"),
                showlegend=True,
                name="physical singularity surface",
            )
        ]
    else:
        P = np.asarray(data.table, float)
        if len(P) > MAX_SCATTER:
            P = P[np.random.default_rng(0).choice(len(P), MAX_SCATTER, replace=False)]
        traces = [
            go.Scatter3d(
                x=P[:, 0],
                y=P[:, 1],
                z=P[:, 2],
                mode="markers",
                name="physical singularity surface",
                marker=dict(
                    size=1.5,
                    color=P[:, 2],
                    colorscale="Viridis",
                    colorbar=dict(title="z (m)"),
                    opacity=0.6,
                ),
            )
        ]
    if "path_xyz" in data.meta:
        Q = np.asarray(data.meta["path_xyz"], float)
        traces.append(
            go.Scatter3d(
                x=Q[:, 0],
                y=Q[:, 1],
                z=Q[:, 2],
                mode="lines",
                name="path",
                line=dict(color="royalblue", width=6),
            )
        )
    S = np.asarray(data.meta.get("singular_xyz", []), float).reshape(-1, 3)
    if len(S):
        traces.append(
            go.Scatter3d(
                x=S[:, 0],
                y=S[:, 1],
                z=S[:, 2],
                mode="markers",
                name="physical singular point on the path",
                marker=dict(size=8, color="red", line=dict(color="black", width=2)),
            )
        )
    if "vertices" in data.meta:  # the tetrahedron workspace's edges
        T = np.asarray(data.meta["vertices"], float)
        e = [
            T[i] if i >= 0 else [np.nan] * 3
            for a, b in itertools.combinations(range(4), 2)
            for i in (a, b, -1)
        ]
        E = np.asarray(e, float)
        traces.append(
            go.Scatter3d(
                x=E[:, 0],
                y=E[:, 1],
                z=E[:, 2],
                mode="lines",
                name="workspace tetrahedron",
                line=dict(color="black", width=2),
            )
        )
    fig = go.Figure(traces)
    # the camera further out than plotly's default, so that the whole box is in view
    fig.update_layout(
        title=title or data.meta.get("title", ""),
        scene=dict(
            xaxis_title="x (m)",
            yaxis_title="y (m)",
            zaxis_title="z (m)",
            aspectmode="data",
            camera=dict(eye=dict(x=1.9, y=1.9, z=1.3)),
        ),
        margin=dict(l=0, r=0, t=40, b=0),
        legend=dict(x=0.01, y=0.99),
    )
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.write_html(str(tmp), include_plotlyjs=True, full_html=True)
    return path


#: how a design map aggregates a metric over the variables it does not show: the best
#: design of each cell (largest fraction, smallest force or mass)
MAP_BEST = {
    "free_fraction": "max",
    "reachable_fraction": "max",
    "peak_N": "min",
    "moving_mass_kg": "min",
    "peak_over_lower_bound": "min",
}
#: the metrics' axis labels
METRIC_LABELS = {
    "free_fraction": "singularity-free fraction of the workspace grid",
    "reachable_fraction": "reachable fraction of the workspace grid",
    "peak_N": "peak |tau| of the reference crossing (N)",
    "moving_mass_kg": "moving mass (kg)",
    "peak_over_lower_bound": "peak |tau| / static lower bound",
}


@_styled
def plot_design_map(df, metric: str, xvar: str, yvar: str, units: dict):
    """A heat map of a design metric over two design variables, each cell the best design
    with those values (:data:`MAP_BEST`), its value written in the cell.

    Parameters
    ----------
    df : pandas.DataFrame
        Sweep results (:func:`rrps.sweeps.design.sweep`) with the variables as columns.
    metric, xvar, yvar : str
    units : dict
        {variable: unit} for the axis labels.

    Returns
    -------
    matplotlib.figure.Figure
    """
    tab = df.pivot_table(
        index=yvar, columns=xvar, values=metric, aggfunc=MAP_BEST.get(metric, "max")
    )
    fig, ax = _subplots(figsize=(6.4, 4.8))
    im = ax.imshow(
        tab.to_numpy(float),
        origin="lower",
        aspect="auto",
        cmap="viridis" if MAP_BEST.get(metric) == "max" else "viridis_r",
    )
    fig.colorbar(im, ax=ax, label=METRIC_LABELS.get(metric, metric))

    def ticks(values):
        return [f"{v:g}" if isinstance(v, float) else str(v) for v in values]

    ax.set_xticks(range(len(tab.columns)), ticks(tab.columns), rotation=30)
    ax.set_yticks(range(len(tab.index)), ticks(tab.index))
    if tab.size <= 144:  # values in the cells while they stay legible
        for (i, j), v in np.ndenumerate(tab.to_numpy(float)):
            if np.isfinite(v):  # black on the light end of the map, white on the dark
                r, g, b, _ = im.cmap(im.norm(v))
                light = 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.45
                ax.text(
                    j,
                    i,
                    f"{v:.3g}",
                    ha="center",
                    va="center",
                    fontsize="small" if tab.size > 36 else None,
                    color="k" if light else "w",
                )
    ax.set_xlabel(f"{xvar} ({units.get(xvar, '-')})")
    ax.set_ylabel(f"{yvar} ({units.get(yvar, '-')})")
    ax.grid(False)
    _title(ax, f"{METRIC_LABELS.get(metric, metric)}: best design per cell")
    return fig


@_styled
def plot_pareto(df, front, x: str = "free_fraction", y: str = "peak_N"):
    """Every design's peak force against its singularity-free fraction, the Pareto front
    (:func:`rrps.report.sweep.pareto_front`) joined in red.

    Parameters
    ----------
    df, front : pandas.DataFrame
    x, y : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _subplots(figsize=(6.4, 4.8))
    for name, part in df.dropna(subset=[x, y]).groupby("configuration"):
        ax.scatter(
            part[x],
            part[y],
            s=18,
            label=f"Configuration {name}" if name != "mixed" else "mixed alpha",
        )
    ax.plot(front[x], front[y], color="tab:red", marker="o", mfc="none", ms=9, label="Pareto front")
    ax.set_xlabel(METRIC_LABELS[x])
    ax.set_ylabel(METRIC_LABELS[y])
    _legend_beside(ax)  # designs fill any corner inside the axes
    _title(ax, "designs: peak crossing force against singularity-free workspace")
    return fig
