"""Built-in mechanisms beside the 3-(rR)PS, described through :mod:`rrps.described.generic`.

* :func:`five_bar`: the planar five-bar (2 DOF; the two base revolutes actuated). Default
  dimensions: the teaching-lab twin of the DexTAR prototype, links
  l = 0.09 m (proximal and distal) and base half-distance d = 0.118 m; its masses are
  rrps' assumption (aluminium links of 0.05 kg), stated in ``describe()``. It moves in a
  horizontal plane (gravity along -z does no work).
* :func:`three_rpr`: the planar 3-RPR (3 DOF; the three prismatic legs actuated).
* :func:`three_rrps`: the 3-(rR)PS itself, described the same way (the reference its
  hand-written kernels are tested against).

Each returns a :class:`rrps.described.generic.GenericModel`; :data:`BUILTIN` names them for the
command line's ``--mechanism``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from rrps.core.lazy import lazy_module
from rrps.described.generic import Body, Description, GenericModel, Loop, angle, planar_rotation

jnp = lazy_module("jax.numpy")

__all__ = ["BUILTIN", "five_bar", "five_bar_locus", "three_rpr", "three_rrps"]


def _rod(mass: float, length: float, radius: float = 0.005) -> tuple:
    """Principal inertias (axial along x, then y, z) of a solid rod, kg m^2."""
    perp = mass * (3 * radius**2 + length**2) / 12
    return (mass * radius**2 / 2, perp, perp)


def five_bar(
    l1: float = 0.09,
    l2: float = 0.09,
    d: float = 0.118,
    m1: float = 0.05,
    m2: float = 0.05,
    m_ee: float = 0.02,
    modes: tuple = (1, -1),
) -> GenericModel:
    """The planar five-bar: bases B_1,2 = (-+d, 0), proximal links l1 to the elbows C_i,
    distal links l2 to the end effector P = x = (x, y), m.

    Parameters
    ----------
    l1, l2, d : float
        m.
    m1, m2 : float
        Proximal and distal link masses, kg (uniform rods).
    m_ee : float
        A point-like end-effector mass at P, carried by distal link 1, kg.
    modes : (int, int)
        The working mode of each leg: +1 puts the elbow counter-clockwise of B_i -> P.
        The default (+1, -1) has both elbows outward of P on the symmetry axis, where the
        mechanism crosses its Type-2 singularity (distal links aligned) at
        y = sqrt(l1^2 - (d - l2)^2) (:func:`five_bar_locus`).

    Returns
    -------
    GenericModel
        x = (x, y) m; q = (theta_1, theta_2) rad, the proximal links' angles from +x.
    """
    closure, inverse, poses = _five_bar_kinematics(l1, l2, d, modes)
    y_s = five_bar_locus(l1, l2, d)
    return GenericModel(
        Description(
            name="five-bar",
            x_names=("x", "y"),
            x_units=("m", "m"),
            q_names=("theta_1", "theta_2"),
            q_units=("rad", "rad"),
            closure=closure,
            inverse=inverse,
            poses=poses,
            bodies=_five_bar_bodies(l1, l2, m1, m2, m_ee),
            loops=(Loop("distal1", (l2, 0, 0), "distal2", (l2, 0, 0)),),
            stroke=(-math.pi / 2, 3 * math.pi / 2),
            reference=(0.0, 0.8 * y_s if y_s == y_s else 0.1),
            output_body="distal1",
            length_scale=l1,
            taylor_scale=l1,
            params={
                "l1_m": l1,
                "l2_m": l2,
                "d_m": d,
                "m1_kg": m1,
                "m2_kg": m2,
                "m_ee_kg": m_ee,
                "modes": list(modes),
                "source": "l = 0.09 m, d = 0.118 m: the DexTAR teaching twin; "
                "masses assumed by rrps",
                "builtin": {
                    "name": "five-bar",
                    "args": {
                        "l1": l1,
                        "l2": l2,
                        "d": d,
                        "m1": m1,
                        "m2": m2,
                        "m_ee": m_ee,
                        "modes": list(modes),
                    },
                },
            },
        )
    )


def _five_bar_kinematics(l1: float, l2: float, d: float, modes: tuple):
    """(closure, inverse, poses) of :func:`five_bar`: g_i = |P - C_i|^2 - l2^2 with the
    elbow C_i = B_i + l1 (cos theta_i, sin theta_i); bodies proximal1, 2, distal1, 2."""

    base = [(-d, 0.0), (d, 0.0)]

    def elbows(x, q):
        return [
            (bx + l1 * jnp.cos(q[i]), by + l1 * jnp.sin(q[i])) for i, (bx, by) in enumerate(base)
        ]

    def closure(x, q):
        return jnp.stack([(x[0] - cx) ** 2 + (x[1] - cy) ** 2 - l2**2 for cx, cy in elbows(x, q)])

    def inverse(x):
        out = []
        for (bx, by), s in zip(base, modes):
            dx, dy = x[0] - bx, x[1] - by
            r2 = dx * dx + dy * dy
            u = (l1 * l1 + r2 - l2 * l2) / (2 * l1 * jnp.sqrt(r2))
            out.append(angle(dx, dy) + s * angle(u, jnp.sqrt(1 - u * u)))
        return jnp.stack(out)

    def poses(x, q):
        out = []
        for i, (bx, by) in enumerate(base):
            out.append(
                (
                    jnp.stack([bx + 0 * x[0], by + 0 * x[0], 0 * x[0]]),
                    planar_rotation(jnp.cos(q[i]), jnp.sin(q[i])),
                )
            )
        for cx, cy in elbows(x, q):
            out.append(
                (jnp.stack([cx, cy, 0 * x[0]]), planar_rotation((x[0] - cx) / l2, (x[1] - cy) / l2))
            )
        return out

    return closure, inverse, poses


def _five_bar_bodies(l1: float, l2: float, m1: float, m2: float, m_ee: float) -> tuple:
    """The five-bar's links as uniform rods; distal link 1 carries the end-effector mass."""
    I_ee = 0.4 * m_ee * 0.01**2
    prox = [
        Body(f"proximal{i + 1}", m1, _rod(m1, l1), (l1 / 2, 0, 0), "world", "hinge", actuated=i)
        for i in range(2)
    ]
    com1 = (m2 * l2 / 2 + m_ee * l2) / (m2 + m_ee)
    rod1 = _rod(m2, l2)
    dist = [
        Body(
            "distal1",
            m2 + m_ee,
            (
                rod1[0] + I_ee,
                rod1[1] + m2 * (l2 / 2 - com1) ** 2 + m_ee * (l2 - com1) ** 2 + I_ee,
                rod1[2] + m2 * (l2 / 2 - com1) ** 2 + m_ee * (l2 - com1) ** 2 + I_ee,
            ),
            (com1, 0, 0),
            "proximal1",
            "hinge",
        ),
        Body("distal2", m2, _rod(m2, l2), (l2 / 2, 0, 0), "proximal2", "hinge"),
    ]
    return tuple(prox + dist)


def five_bar_locus(l1: float = 0.09, l2: float = 0.09, d: float = 0.118) -> float:
    """y of the five-bar's Type-2 singularity on its symmetry axis x = 0, m: the distal links
    aligned along y = const, the elbows at (-+l2, y), so (d - l2)^2 + y^2 = l1^2.

    Parameters
    ----------
    l1, l2, d : float
        m.

    Returns
    -------
    float
        m (NaN if the links are too short to align there).
    """
    h = l1 * l1 - (d - l2) ** 2
    return math.sqrt(h) if h >= 0 else float("nan")


def three_rpr(
    ra: float = 0.5,
    rb: float = 0.2,
    m_p: float = 1.0,
    m_lower: float = 0.3,
    m_upper: float = 0.2,
    l_lower: float = 0.25,
    l_upper: float = 0.25,
    stroke: tuple = (0.1, 0.9),
) -> GenericModel:
    """The planar 3-RPR: base joints A_i on a circle of radius ``ra`` at 90 + 120 i degrees,
    platform joints b_i at radius ``rb`` at the same angles in the platform frame; each leg
    a passive revolute at A_i, an actuated prismatic, a passive revolute at the platform.

    Parameters
    ----------
    ra, rb : float
        m.
    m_p : float
        Platform mass, kg (a disc of radius rb).
    m_lower, m_upper : float
        The two parts of each leg, kg (rods): the cylinder hinged at A_i and the rod that
        slides in it and ends at the platform joint.
    l_lower, l_upper : float
        Their lengths, m.
    stroke : (float, float)
        Leg length range, m.

    Returns
    -------
    GenericModel
        x = (x, y, phi) (m, m, rad), the platform's centre and rotation; q the leg lengths,
        m. At x = 0 the three legs are radial and meet at the centre: a Type-2 singularity
        (the platform can turn about it), crossed by a rotation through phi = 0.
    """
    ang = [math.pi / 2 + 2 * math.pi * i / 3 for i in range(3)]
    b = [(rb * math.cos(a), rb * math.sin(a)) for a in ang]
    closure, inverse, poses = _three_rpr_kinematics(
        [(ra * math.cos(a), ra * math.sin(a)) for a in ang], b
    )
    disc = (m_p * rb**2 / 4, m_p * rb**2 / 4, m_p * rb**2 / 2)
    bodies = (
        [
            Body(
                f"cylinder{i + 1}",
                m_lower,
                _rod(m_lower, l_lower, 0.01),
                (l_lower / 2, 0, 0),
                "world",
                "hinge",
            )
            for i in range(3)
        ]
        + [
            Body(
                f"rod{i + 1}",
                m_upper,
                _rod(m_upper, l_upper),
                (-l_upper / 2, 0, 0),
                f"cylinder{i + 1}",
                "slide",
                (1.0, 0.0, 0.0),
                actuated=i,
            )
            for i in range(3)
        ]
        + [Body("platform", m_p, disc, (0, 0, 0), "world", "free")]
    )
    loops = tuple(
        Loop("platform", (bx, by, 0.0), f"rod{i + 1}", (0.0, 0.0, 0.0))
        for i, (bx, by) in enumerate(b)
    )
    return GenericModel(
        Description(
            name="3-RPR",
            x_names=("x", "y", "phi"),
            x_units=("m", "m", "rad"),
            q_names=("q_1", "q_2", "q_3"),
            q_units=("m", "m", "m"),
            closure=closure,
            inverse=inverse,
            poses=poses,
            bodies=tuple(bodies),
            loops=loops,
            stroke=stroke,
            reference=(0.02, -0.01, 0.3),
            output_body="platform",
            length_scale=rb,
            taylor_scale=rb,
            params={
                "ra_m": ra,
                "rb_m": rb,
                "m_p_kg": m_p,
                "m_lower_kg": m_lower,
                "m_upper_kg": m_upper,
                "l_lower_m": l_lower,
                "l_upper_m": l_upper,
                "stroke_m": list(stroke),
                "source": "rrps' example dimensions",
                "builtin": {
                    "name": "3-rpr",
                    "args": {
                        "ra": ra,
                        "rb": rb,
                        "m_p": m_p,
                        "m_lower": m_lower,
                        "m_upper": m_upper,
                        "l_lower": l_lower,
                        "l_upper": l_upper,
                        "stroke": list(stroke),
                    },
                },
            },
        )
    )


def _three_rpr_kinematics(A: list, b: list):
    """(closure, inverse, poses) of :func:`three_rpr` for base joints A_i and platform joints
    b_i (platform frame): g_i = |p + R b_i - A_i|^2 - q_i^2; bodies cylinder1-3, rod1-3
    (frames at the platform joint), platform."""

    def tips(x):
        c, s = jnp.cos(x[2]), jnp.sin(x[2])
        return [(x[0] + c * bx - s * by, x[1] + s * bx + c * by) for bx, by in b]

    def closure(x, q):
        return jnp.stack(
            [
                (px - ax) ** 2 + (py - ay) ** 2 - q[i] ** 2
                for i, ((px, py), (ax, ay)) in enumerate(zip(tips(x), A))
            ]
        )

    def inverse(x):
        return jnp.stack(
            [jnp.sqrt((px - ax) ** 2 + (py - ay) ** 2) for (px, py), (ax, ay) in zip(tips(x), A)]
        )

    def poses(x, q):
        z = 0 * x[0]
        legs, ups = [], []
        for i, ((px, py), (ax, ay)) in enumerate(zip(tips(x), A)):
            R = planar_rotation((px - ax) / q[i], (py - ay) / q[i])
            legs.append((jnp.stack([ax + z, ay + z, z]), R))
            ups.append((jnp.stack([px, py, z]), R))
        plat = (jnp.stack([x[0], x[1], z]), planar_rotation(jnp.cos(x[2]), jnp.sin(x[2])))
        return legs + ups + [plat]

    return closure, inverse, poses


def three_rrps(mech=None) -> GenericModel:
    """The 3-(rR)PS described through :mod:`rrps.described.generic`: the reference the hand-written
    kernels (:class:`rrps.rrps3.builtin.ThreeRRPS`) are tested against, and a worked example of
    a spatial description (legs hinged about t_i, sliding along u_i, spherical joints).

    Parameters
    ----------
    mech : Mechanism, optional
        Parameters and configuration (default: the paper's Table 1, Configuration I).

    Returns
    -------
    GenericModel
        The same x, q, bodies and inertias as :func:`rrps.rrps3.dynamics.inertia_parameters`;
        its chart-free Jacobian is the default (A scaled), so its zeros of det A are all
        called physical, chart ones included.
    """
    from rrps.rrps3.dynamics import inertia_parameters
    from rrps.rrps3.mjcf import default_reference
    from rrps.rrps3.model import ChartKind, Mechanism

    mech = Mechanism() if mech is None else mech
    p = mech.params
    closure, inverse, poses = _three_rrps_kinematics(mech)
    bodies, loops = _three_rrps_bodies(mech, inertia_parameters(mech))
    tilt = mech.config.chart_kind is ChartKind.TILT
    return GenericModel(
        Description(
            name=f"3-(rR)PS generic, {mech.config.label()}",
            x_names=tuple(mech.config.coordinate_names),
            x_units=("rad", "rad", "m") if tilt else ("rad", "rad", "rad"),
            q_names=("q_1", "q_2", "q_3"),
            q_units=("m", "m", "m"),
            closure=closure,
            inverse=inverse,
            poses=poses,
            bodies=bodies,
            loops=loops,
            stroke=(p.q_min, p.q_max),
            reference=tuple(default_reference(mech)),
            output_body="platform",
            length_scale=p.b,
            gravity=(0.0, 0.0, -p.g),
            params=dict(p.__dict__),
        )
    )


def _three_rrps_kinematics(mech):
    """(closure, inverse, poses) of :func:`three_rrps` from the JAX configuration vector
    (:func:`rrps.rrps3.dynamics.config_vector`): g_i = |L_i|^2 - q_i^2; bodies platform, then per
    leg lower_i (at A_i) and upper_i (at B_i), framed (t_i, u_i x t_i, u_i)."""
    import numpy as np

    from rrps.rrps3 import kinematics as kin
    from rrps.rrps3.dynamics import config_vector

    geom, kind = kin.geom_arrays(mech), mech.config.kernel
    t_axes = [np.asarray(t, float) for t in mech.t_axes]

    def legs(x):
        c = config_vector(geom, x, kind)
        return c[0:3], c[3:12].reshape(3, 3), [c[12 + 3 * i : 15 + 3 * i] for i in range(3)]

    def closure(x, q):
        return jnp.stack([L @ L for L in legs(x)[2]]) - q * q

    def inverse(x):
        return jnp.stack([jnp.sqrt(L @ L) for L in legs(x)[2]])

    def poses(x, q):
        pc, R, Ls = legs(x)
        out = [(pc, R)]
        for i, L in enumerate(Ls):
            u = L / q[i]
            t = jnp.asarray(t_axes[i])
            F = jnp.stack([t, jnp.cross(u, t), u], axis=1)  # columns t, u x t, u
            out.append((jnp.asarray(mech.base_points[i], float) + 0 * L, F))
            out.append((jnp.asarray(mech.base_points[i], float) + L, F))
        return out

    return closure, inverse, poses


def _three_rrps_bodies(mech, ip: dict) -> tuple:
    """(bodies, loops) of :func:`three_rrps`: the spec's masses and inertias
    (:func:`rrps.rrps3.dynamics.inertia_parameters`), the spherical joints as loops."""
    bodies = [
        Body("platform", ip["m_p"], (ip["I_u"], ip["I_u"], ip["I_w"]), (0, 0, 0), "world", "free")
    ]
    loops = []
    for i in range(3):
        bodies.append(
            Body(
                f"lower{i + 1}",
                ip["m_1"],
                (ip["I1_perp"], ip["I1_perp"], ip["I1_axial"]),
                (0, 0, ip["e_1"]),
                "world",
                "hinge",
                (1.0, 0.0, 0.0),
            )
        )
        bodies.append(
            Body(
                f"upper{i + 1}",
                ip["m_2"],
                (ip["I2_perp"], ip["I2_perp"], ip["I2_axial"]),
                (0, 0, -ip["e_2"]),
                f"lower{i + 1}",
                "slide",
                (0.0, 0.0, 1.0),
                actuated=i,
            )
        )
        loops.append(
            Loop("platform", tuple(mech.platform_points[i]), f"upper{i + 1}", (0.0, 0.0, 0.0))
        )
    return tuple(bodies), tuple(loops)


#: the built-in mechanisms of ``--mechanism`` (the 3-(rR)PS is rrps.rrps3.builtin's)
BUILTIN: dict[str, Callable[..., GenericModel]] = {"five-bar": five_bar, "3-rpr": three_rpr}
