"""A mechanism described from scratch for rrps (docs/tutorial.md): a mass hung on two
prismatic legs in a vertical plane (a planar 2-RPR with a point-like platform).

The legs are hinged at A_1 = (-a, 0, 0) and A_2 = (a, 0, 0) about the world y axis and meet
at the mass P = (x, 0, z); their lengths q_1, q_2 are actuated. When P is on the line
through the anchors (z = 0) the legs are collinear and cannot hold a vertical force: a
Type-2 singularity that a motion crosses with bounded forces only if the mass is in free
fall there along z (paper Eq. 14 with n = e_z), less what the legs' own inertia needs.
"""

import jax.numpy as jnp

from rrps.described.generic import Body, Description, GenericModel, Loop

A_HALF = 0.4            # m, half the distance between the anchors
MASS = 1.5              # kg, the mass at P (a small sphere of radius 0.03 m)
LEG = (0.4, 0.3)        # kg, the cylinder hinged at A_i and the rod sliding in it
LENGTH = (0.3, 0.3)     # m, their lengths
ANCHORS = ((-A_HALF, 0.0, 0.0), (A_HALF, 0.0, 0.0))


def _rod(m, length, r=0.01):
    """Principal inertias of a rod along the body x axis, kg m^2."""
    perp = m * (3 * r * r + length * length) / 12
    return (m * r * r / 2, perp, perp)


def closure(x, q):
    """g_i = |P - A_i|^2 - q_i^2 (m^2): one equation per leg."""
    return jnp.stack([(x[0] - ax) ** 2 + x[1] ** 2 - q[i] ** 2
                      for i, (ax, _, _) in enumerate(ANCHORS)])


def inverse(x):
    """q_i = |P - A_i| (m)."""
    return jnp.stack([jnp.sqrt((x[0] - ax) ** 2 + x[1] ** 2) for ax, _, _ in ANCHORS])


def poses(x, q):
    """World frames (p, R) of the bodies, in the order of BODIES. A leg's frame has x along
    the leg, y along the hinge (the world y axis); the rod's frame sits at P."""
    P = jnp.stack([x[0], 0.0 * x[0], x[1]])
    legs, rods = [], []
    for i, a in enumerate(ANCHORS):
        u = (P - jnp.asarray(a)) / q[i]
        R = jnp.stack([u, jnp.array([0.0, 1.0, 0.0]) + 0 * u,
                       jnp.cross(u, jnp.array([0.0, 1.0, 0.0]))], axis=1)
        legs.append((jnp.asarray(a) + 0 * u, R))
        rods.append((P, R))
    return legs + rods + [(P, jnp.eye(3) + 0 * P[0])]


BODIES = (
    Body("cylinder1", LEG[0], _rod(LEG[0], LENGTH[0], 0.02), (LENGTH[0] / 2, 0, 0), "world",
         "hinge", axis=(0.0, 1.0, 0.0)),
    Body("cylinder2", LEG[0], _rod(LEG[0], LENGTH[0], 0.02), (LENGTH[0] / 2, 0, 0), "world",
         "hinge", axis=(0.0, 1.0, 0.0)),
    Body("rod1", LEG[1], _rod(LEG[1], LENGTH[1]), (-LENGTH[1] / 2, 0, 0), "cylinder1", "slide",
         axis=(1.0, 0.0, 0.0), actuated=0),
    Body("rod2", LEG[1], _rod(LEG[1], LENGTH[1]), (-LENGTH[1] / 2, 0, 0), "cylinder2", "slide",
         axis=(1.0, 0.0, 0.0), actuated=1),
    Body("mass", MASS, (0.4 * MASS * 0.03 ** 2,) * 3, (0, 0, 0), "world", "free"),
)


def two_leg() -> GenericModel:
    """The described mechanism, ready for every rrps stage."""
    return GenericModel(Description(
        name="two-leg hanger", x_names=("x", "z"), x_units=("m", "m"),
        q_names=("q_1", "q_2"), q_units=("m", "m"), closure=closure, inverse=inverse,
        poses=poses, bodies=BODIES,
        loops=(Loop("mass", (0.0, 0.0, 0.0), "rod1", (0.0, 0.0, 0.0)),
               Loop("mass", (0.0, 0.0, 0.0), "rod2", (0.0, 0.0, 0.0))),
        stroke=(0.1, 1.0), reference=(0.05, -0.2), output_body="mass",
        length_scale=A_HALF, taylor_scale=0.3,
        params={"a_m": A_HALF, "mass_kg": MASS, "legs_kg": list(LEG)}))
