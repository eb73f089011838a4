"""A mechanism from a table of joints and links: what a TOML or YAML file
describes, made into a :class:`rrps.described.generic.Description` with no code from the user.

The mechanism is a platform held by n legs, one per output coordinate. Each leg runs from a
base point A_i to a platform point b_i and puts one constraint on the platform:

* **prismatic legs** ``RPR`` (planar), ``UPS`` and ``SPS`` (spatial): a cylinder jointed to
  the base at A_i, a rod that slides in it (the actuated P, q_i its length, m) and ends at
  the platform joint: g_i = |P_i(x) - A_i|^2 - q_i^2;
* **crank legs** ``RRR`` (planar), ``RUS`` and ``RSS`` (spatial): a crank of length l1 turned
  about ``axis`` at A_i (the actuated R, q_i its angle from ``zero``, rad) and a link of
  length l2 from the elbow C_i(q_i) to the platform joint: g_i = |P_i(x) - C_i(q_i)|^2 - l2^2.

P_i(x) = p(x) + R(x) b_i with p = (x, y, z) and R = Rz(yaw) Ry(pitch) Rx(roll) from the
coordinates the file lists (the others held at their ``fixed`` values). A planar mechanism
moves in the plane z = 0 (coordinates among x, y, yaw; R joints about z). Without a
rotation coordinate the platform is a point: every leg meets it at b_i = 0.

The cylinder's (or link's) spin about its own axis is fixed by a universal joint whose first
axis is ``axis`` (world; the crank's axis for a link): the body frame is x along the leg,
y = x cross axis (normalised), z = x cross y. A spherical joint there (``SPS``, ``RSS``)
leaves that spin idle; rrps models it as the universal joint, which is the same for the
platform (the legs are rods, symmetric about their axes). That frame, and so the universal
joint, degenerates when the leg is along ``axis``: keep the legs inclined to it.

Units in the table: m, kg, kg m^2, and degrees for angles (the reference pose's and the
fixed values' angles, and a crank leg's stroke), as on the command line. The functions it
builds take radians, like the rest of rrps' Python.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rrps.core.lazy import lazy_module
from rrps.described.generic import Body, Description, GenericModel, Loop, angle, planar_rotation
from rrps.errors import BadValue

jax = lazy_module("jax")
jnp = lazy_module("jax.numpy")

__all__ = ["COORDINATES", "LEG_TYPES", "from_table"]

#: the platform coordinates a table may list, with their units
COORDINATES = {"x": "m", "y": "m", "z": "m", "yaw": "rad", "pitch": "rad", "roll": "rad"}
#: leg types: (actuated joint 'P' or 'R', planar)
LEG_TYPES = {
    "RPR": ("P", True),
    "UPS": ("P", False),
    "SPS": ("P", False),
    "RRR": ("R", True),
    "RUS": ("R", False),
    "RSS": ("R", False),
}
_PARTS = {"P": ("lower", "upper"), "R": ("crank", "link")}
_DEFAULT_RADIUS = 0.01


def from_table(table: dict, where: str = "mechanism") -> GenericModel:
    """The mechanism a table of joints and links describes (see the module).

    Parameters
    ----------
    table : dict
        The parsed file: ``name``, optional ``gravity`` (m/s^2), ``[platform]``
        (``coordinates``, ``fixed``, ``mass``, ``inertia``, ``com``, ``reference``,
        ``length_scale``), ``[actuators]`` (``stroke``) and one ``[[legs]]`` entry per
        coordinate (``type``, ``base``, ``platform``, the two parts' ``mass``, ``length``
        and ``radius``; crank legs also ``axis``, ``zero``, ``mode``; spatial legs
        ``axis``).
    where : str
        Prefix of the fields named in errors, as ``where:legs[2].type`` (e.g. the file's
        name).

    Returns
    -------
    GenericModel

    Raises
    ------
    rrps.errors.BadValue
        A field out of its range, named as ``legs[2].type``.
    """
    spec = _spec(table, where if where.endswith(":") else where + ":")
    closure, inverse, poses = _kinematics(spec)
    bodies, loops = _bodies(spec)
    # with all three angles the chart has singularities of its own (pitch = +-90 deg): the
    # chart-free Jacobian tells them apart; with fewer the chart is regular (default twist)
    twist = _twist(spec, inverse) if len(spec["rot"]) == 3 else None
    desc = Description(
        name=spec["name"],
        x_names=tuple(spec["coords"]),
        x_units=tuple(COORDINATES[c] for c in spec["coords"]),
        q_names=tuple(f"q_{i + 1}" for i in range(spec["n"])),
        q_units=(("m" if spec["act"] == "P" else "rad"),) * spec["n"],
        closure=closure,
        inverse=inverse,
        poses=poses,
        bodies=bodies,
        loops=loops,
        stroke=spec["stroke"],
        reference=tuple(spec["reference"]),
        output_body="platform",
        length_scale=spec["L"],
        gravity=tuple(spec["gravity"]),
        twist=twist,
        params={"legs": [lg["type"] for lg in spec["legs"]], "table": table},
        taylor_scale=spec["L"],
        perturb_geometry=lambda rng, geometry: from_table(_moved(table, rng, geometry), where).desc,
    )
    return GenericModel(desc)


# --------------------------------------------------------------------------- the table
def _num(v, field: str, lo: float = -math.inf, hi: float = math.inf, open_lo=False) -> float:
    """A finite number in [lo, hi] (or (lo, hi] with ``open_lo``), else BadValue."""
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if ok:
        ok = (v > lo if open_lo else v >= lo) and v <= hi
    if not ok:
        rng = f"{'(' if open_lo else '['}{lo:g}, {hi:g}]"
        raise BadValue(field, v, f"a finite number in {rng}")
    return float(v)


def _vec(v, field: str, n: int = 3, unit: bool = False) -> np.ndarray:
    """n finite numbers (a unit direction, normalised, if ``unit``)."""
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise BadValue(field, v, f"a list of {n} finite numbers")
    out = np.array([_num(c, f"{field}[{i}]") for i, c in enumerate(v)])
    if unit:
        norm = float(np.linalg.norm(out))
        if norm < 1e-9:
            raise BadValue(field, v, "a direction (not all zero)")
        out = out / norm
    return out


def _get(t: dict, key: str, field: str, default=None, kind=None):
    if not isinstance(t, dict):
        raise BadValue(field.rsplit(".", 1)[0], t, "a table")
    v = t.get(key, default)
    if v is None:
        raise BadValue(f"{field}", "missing", "a value (see docs/tutorial.md, section 7)")
    if kind is not None and not isinstance(v, kind):
        raise BadValue(field, v, f"a {kind.__name__}")
    return v


def _spec(table: dict, where: str) -> dict:
    """The table checked and in SI units (radians): a plain dict the builders read."""
    if not isinstance(table, dict):
        raise BadValue(where, table, "a table of name, platform, actuators and legs")
    known = {"name", "gravity", "platform", "actuators", "legs"}
    for k in table:
        if k not in known:
            raise BadValue(f"{where}{k}", "given", f"one of {', '.join(sorted(known))}")
    plat = _get(table, "platform", f"{where}platform", kind=dict)
    coords = _coordinates(plat, f"{where}platform.coordinates")
    legs = _get(table, "legs", f"{where}legs", kind=list)
    if len(legs) != len(coords):
        raise BadValue(
            f"{where}legs",
            f"{len(legs)} legs",
            f"one leg per coordinate ({len(coords)}: {', '.join(coords)})",
        )
    rot = [c for c in coords if COORDINATES[c] == "rad"]
    planar = set(coords) <= {"x", "y", "yaw"}
    spec: dict[str, Any] = {
        "name": str(table.get("name", where.rstrip(":"))),
        "coords": coords,
        "n": len(coords),
        "rot": rot,
        "planar": planar,
        "gravity": _vec(table.get("gravity", [0.0, 0.0, -9.81]), f"{where}gravity"),
    }
    spec["legs"] = [
        _leg(lg, f"{where}legs[{i + 1}]", planar, bool(rot)) for i, lg in enumerate(legs)
    ]
    acts = {lg["act"] for lg in spec["legs"]}
    if len(acts) > 1:
        raise BadValue(
            f"{where}legs",
            "prismatic and crank legs",
            "one kind of actuated joint for all legs (one stroke, one unit)",
        )
    spec["act"] = acts.pop()
    spec.update(_platform(plat, f"{where}platform", coords, spec["legs"]))
    spec["stroke"] = _stroke(table.get("actuators", {}), f"{where}actuators.stroke", spec["act"])
    return spec


def _coordinates(plat: dict, field: str) -> list:
    coords = _get(plat, "coordinates", field, kind=list)
    if not coords or len(set(coords)) != len(coords) or any(c not in COORDINATES for c in coords):
        raise BadValue(field, coords, "distinct names among " + ", ".join(COORDINATES))
    return [c for c in COORDINATES if c in coords]  # in the order x, y, z, yaw, pitch, roll


def _leg(lg: dict, field: str, planar: bool, turns: bool) -> dict:
    """One leg, checked: type, A_i, b_i, the two parts, axes (unit), mode."""
    kind = _get(lg, "type", f"{field}.type", kind=str).upper()
    if kind not in LEG_TYPES:
        raise BadValue(f"{field}.type", kind, "one of " + ", ".join(LEG_TYPES))
    act, flat = LEG_TYPES[kind]
    if flat != planar:
        raise BadValue(
            f"{field}.type",
            kind,
            ("RPR or RRR: the platform moves in the plane (coordinates among x, y, yaw)")
            if planar
            else "UPS, SPS, RUS or RSS: the platform "
            "moves in space (a coordinate z, roll or pitch)",
        )
    out = {
        "type": kind,
        "act": act,
        "base": _vec(_get(lg, "base", f"{field}.base"), f"{field}.base"),
        "b": _vec(lg.get("platform", [0.0, 0.0, 0.0]), f"{field}.platform"),
    }
    if planar and (abs(out["base"][2]) > 0 or abs(out["b"][2]) > 0):
        raise BadValue(
            f"{field}.base",
            list(out["base"]),
            "points in the plane z = 0 (a planar mechanism; its platform points too)",
        )
    if not turns and np.any(np.abs(out["b"]) > 0):
        raise BadValue(
            f"{field}.platform",
            list(out["b"]),
            "[0, 0, 0]: without a "
            "rotation coordinate the platform is a point and every leg meets it",
        )
    for part in _PARTS[act]:
        t = _get(lg, part, f"{field}.{part}", kind=dict)
        out[part] = (
            _num(
                _get(t, "mass", f"{field}.{part}.mass"),
                f"{field}.{part}.mass",
                0.0,
                1e4,
                open_lo=True,
            ),
            _num(
                _get(t, "length", f"{field}.{part}.length"),
                f"{field}.{part}.length",
                0.0,
                100.0,
                open_lo=True,
            ),
            _num(
                t.get("radius", _DEFAULT_RADIUS), f"{field}.{part}.radius", 0.0, 1.0, open_lo=True
            ),
        )
    axis = _vec(lg.get("axis", [0.0, 0.0, 1.0]), f"{field}.axis", unit=True)
    if planar and np.linalg.norm(axis[:2]) > 1e-12:
        raise BadValue(
            f"{field}.axis", list(axis), "[0, 0, 1]: a planar mechanism's R joints turn about z"
        )
    out["axis"] = axis
    if act == "R":
        out.update(_crank(lg, field, axis))
    return out


def _crank(lg: dict, field: str, axis) -> dict:
    """A crank leg's zero direction e1 (unit, normal to the axis), e2 = axis x e1, mode."""
    default = np.cross(axis, [0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0, 0])
    e1 = _vec(lg.get("zero", list(default)), f"{field}.zero")
    e1 = e1 - axis * (e1 @ axis)
    if np.linalg.norm(e1) < 1e-9:
        raise BadValue(f"{field}.zero", lg.get("zero"), "a direction not along the axis")
    e1 = e1 / np.linalg.norm(e1)
    mode = lg.get("mode", 1)
    if mode not in (1, -1):
        raise BadValue(f"{field}.mode", mode, "1 or -1 (the elbow's side of A_i -> P_i)")
    return {"e1": e1, "e2": np.cross(axis, e1), "mode": float(mode)}


def _platform(plat: dict, field: str, coords: list, legs: list) -> dict:
    """The platform's body, the reference pose (rad), the fixed coordinates, L."""
    for k in plat:
        if k not in ("coordinates", "fixed", "mass", "inertia", "com", "reference", "length_scale"):
            raise BadValue(
                f"{field}.{k}",
                "given",
                "one of coordinates, fixed, mass, inertia, com, reference, length_scale",
            )
    fixed = plat.get("fixed", {})
    if not isinstance(fixed, dict) or any(k not in COORDINATES or k in coords for k in fixed):
        raise BadValue(f"{field}.fixed", fixed, "a table of coordinates not listed")
    held = {
        c: _num(fixed.get(c, 0.0), f"{field}.fixed.{c}", -360, 360) * _si(c)
        for c in COORDINATES
        if c not in coords
    }
    ref = _vec(
        _get(plat, "reference", f"{field}.reference"), f"{field}.reference", len(coords)
    ) * np.array([_si(c) for c in coords])
    com = _vec(plat.get("com", [0.0, 0.0, 0.0]), f"{field}.com")
    if not any(COORDINATES[c] == "rad" for c in coords) and np.any(np.abs(com) > 0):
        raise BadValue(f"{field}.com", list(com), "[0, 0, 0] for a point platform")
    inertia = _vec(_get(plat, "inertia", f"{field}.inertia"), f"{field}.inertia")
    for i, v in enumerate(inertia):
        _num(v, f"{field}.inertia[{i}]", 0.0, 1e4, open_lo=True)
    spread = max([float(np.linalg.norm(lg["b"])) for lg in legs] + [0.0])
    L = plat.get(
        "length_scale", spread if spread > 0 else max(lg[_PARTS[lg["act"]][0]][1] for lg in legs)
    )
    return {
        "held": held,
        "reference": ref,
        "com": com,
        "inertia": inertia,
        "mass": _num(_get(plat, "mass", f"{field}.mass"), f"{field}.mass", 0.0, 1e4, open_lo=True),
        "L": _num(L, f"{field}.length_scale", 0.0, 100.0, open_lo=True),
    }


def _si(coordinate: str) -> float:
    """SI units per table unit of a coordinate: rad per deg for an angle, 1 for a length."""
    return math.pi / 180 if COORDINATES[coordinate] == "rad" else 1.0


def _stroke(act: dict, field: str, kind: str) -> tuple:
    s = _get(act, "stroke", field)
    lo, hi = _vec(s, field, 2) * (math.pi / 180 if kind == "R" else 1.0)
    if not lo < hi or (kind == "P" and lo <= 0):
        raise BadValue(
            field,
            s,
            "[q_min, q_max] with q_min < q_max" + (", q_min > 0 (m)" if kind == "P" else " (deg)"),
        )
    return (float(lo), float(hi))


# --------------------------------------------------------------------------- kinematics
def _platform_pose(spec: dict, x):
    """p (3,) and R (3, 3) = Rz(yaw) Ry(pitch) Rx(roll) of the platform at x (holomorphic)."""

    v = {c: x[i] for i, c in enumerate(spec["coords"])}
    z = 0.0 * x[0]
    val = {c: v.get(c, spec["held"].get(c, 0.0) + z) for c in COORDINATES}
    p = jnp.stack([val["x"], val["y"], val["z"]])
    cy, sy, cp, sp = (
        jnp.cos(val["yaw"]),
        jnp.sin(val["yaw"]),
        jnp.cos(val["pitch"]),
        jnp.sin(val["pitch"]),
    )
    cr, sr = jnp.cos(val["roll"]), jnp.sin(val["roll"])
    R = jnp.stack(
        [
            jnp.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr]),
            jnp.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr]),
            jnp.stack([-sp, cp * sr, cp * cr]),
        ]
    )
    return p, R


def _elbow(lg: dict, qi):
    """C_i = A_i + l1 (cos q e1 + sin q e2), and the crank's direction."""

    d = jnp.cos(qi) * jnp.asarray(lg["e1"]) + jnp.sin(qi) * jnp.asarray(lg["e2"])
    return jnp.asarray(lg["base"]) + lg["crank"][1] * d, d


def _leg_q(lg: dict, P):
    """The inverse kinematics of one leg at its platform point P (holomorphic)."""

    d = P - jnp.asarray(lg["base"])
    if lg["act"] == "P":
        return jnp.sqrt(d @ d)
    l1, l2 = lg["crank"][1], lg["link"][1]
    u, v = d @ jnp.asarray(lg["e1"]), d @ jnp.asarray(lg["e2"])
    rho = jnp.sqrt(u * u + v * v)
    c = (d @ d + l1 * l1 - l2 * l2) / (2 * l1 * rho)
    return angle(u, v) + lg["mode"] * angle(c, jnp.sqrt(1 - c * c))


def _frame(u, a, planar: bool):
    """A leg body's frame: x along the unit u; planar: z = world z; else y = u x a
    (normalised), the universal joint's second axis, z = x cross y."""

    if planar:
        return planar_rotation(u[0], u[1])
    y = jnp.cross(u, jnp.asarray(a))
    y = y / jnp.sqrt(y @ y)
    return jnp.stack([u, y, jnp.cross(u, y)], axis=1)


def _joints(spec: dict, p, R) -> list:
    """The platform joints P_i = p + R b_i (world, m) at the platform pose (p, R)."""

    return [p + R @ jnp.asarray(lg["b"]) for lg in spec["legs"]]


def _closure_at(spec: dict, p, R, q):
    """g (n,) at the platform pose (p, R) and the actuated coordinates q."""

    out = []
    for i, (lg, P) in enumerate(zip(spec["legs"], _joints(spec, p, R))):
        d = P - (jnp.asarray(lg["base"]) if lg["act"] == "P" else _elbow(lg, q[i])[0])
        out.append(d @ d - (q[i] ** 2 if lg["act"] == "P" else lg["link"][1] ** 2))
    return jnp.stack(out)


def _kinematics(spec: dict):
    """(closure, inverse, poses) of the described mechanism (see the module)."""

    legs, planar = spec["legs"], spec["planar"]

    def closure(x, q):
        p, R = _platform_pose(spec, x)
        return _closure_at(spec, p, R, q)

    def inverse(x):
        Ps = _joints(spec, *_platform_pose(spec, x))
        return jnp.stack([_leg_q(lg, P) for lg, P in zip(legs, Ps)])

    def poses(x, q):
        plat = _platform_pose(spec, x)
        lower, upper = [], []
        for i, (lg, P) in enumerate(zip(legs, _joints(spec, *plat))):
            A = jnp.asarray(lg["base"]) + 0 * x[0]
            if lg["act"] == "P":
                R = _frame((P - A) / q[i], lg["axis"], planar)
                lower.append((A, R))
                upper.append((P, R))
            else:
                C, dirn = _elbow(lg, q[i])
                ax = jnp.asarray(lg["axis"]) + 0 * x[0]  # the crank: x along it, z the axis
                lower.append((A, jnp.stack([dirn, jnp.cross(ax, dirn), ax], axis=1)))
                upper.append((C, _frame((P - C) / lg["link"][1], lg["axis"], planar)))
        return lower + upper + [plat]

    return closure, inverse, poses


# --------------------------------------------------------------------------- bodies
def _rod(mass: float, length: float, radius: float) -> tuple:
    """Principal inertias (axial along x, then y, z) of a solid rod, kg m^2."""
    perp = mass * (3 * radius**2 + length**2) / 12
    return (mass * radius**2 / 2, perp, perp)


def _bodies(spec: dict) -> tuple:
    """The bodies (lower parts, upper parts, platform; the order of the poses) and loops."""
    lower, upper, loops = [], [], []
    for i, lg in enumerate(spec["legs"]):
        k = i + 1
        if spec["planar"]:
            joint: dict[str, Any] = {"joint": "hinge", "axis": (0.0, 0.0, 1.0)}
        else:  # first axis in the parent's frame (world, or the crank's z), second the body y
            joint = {
                "joint": "universal",
                "axis": tuple(lg["axis"]) if lg["act"] == "P" else (0.0, 0.0, 1.0),
                "axis2": (0.0, 1.0, 0.0),
            }
        if lg["act"] == "P":
            (m1, l1, r1), (m2, l2, r2) = lg["lower"], lg["upper"]
            lower.append(
                Body(f"cylinder{k}", m1, _rod(m1, l1, r1), (l1 / 2, 0.0, 0.0), "world", **joint)
            )
            upper.append(
                Body(
                    f"rod{k}",
                    m2,
                    _rod(m2, l2, r2),
                    (-l2 / 2, 0.0, 0.0),
                    f"cylinder{k}",
                    "slide",
                    (1.0, 0.0, 0.0),
                    actuated=i,
                )
            )
            loops.append(Loop("platform", tuple(lg["b"]), f"rod{k}", (0.0, 0.0, 0.0)))
        else:
            (m1, l1, r1), (m2, l2, r2) = lg["crank"], lg["link"]
            lower.append(
                Body(
                    f"crank{k}",
                    m1,
                    _rod(m1, l1, r1),
                    (l1 / 2, 0.0, 0.0),
                    "world",
                    "hinge",
                    (0.0, 0.0, 1.0),
                    actuated=i,
                )
            )
            upper.append(
                Body(f"link{k}", m2, _rod(m2, l2, r2), (l2 / 2, 0.0, 0.0), f"crank{k}", **joint)
            )
            loops.append(Loop("platform", tuple(lg["b"]), f"link{k}", (l2, 0.0, 0.0)))
    plat = Body(
        "platform", spec["mass"], tuple(spec["inertia"]), tuple(spec["com"]), "world", "free"
    )
    return tuple(lower + upper + [plat]), tuple(loops)


def _twist(spec: dict, inverse):
    """x -> the chart-free Jacobian dg/d(v, L omega) (n, n), rows normalised: the closure's
    rates against the platform's listed translations and its world angular velocity
    (scaled by the length scale L), for a table with all three angles."""

    coords, L = spec["coords"], spec["L"]
    moved = [i for i, c in enumerate(("x", "y", "z")) if c in coords]

    def twist(x):
        p, R = _platform_pose(spec, x)
        q = inverse(x)

        def g(d):
            dp = jnp.zeros(3, d.dtype).at[jnp.asarray(moved, int)].set(d[: len(moved)])
            w = d[len(moved) :] / L
            W = (
                jnp.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) * w[2]
                + jnp.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]) * w[1]
                + jnp.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]) * w[0]
            )
            return _closure_at(spec, p + dp, R + W @ R, q)

        J = jax.jacfwd(g)(jnp.zeros(len(coords), x.dtype))
        return J / jnp.sqrt(jnp.sum(J * J, axis=1))[:, None]

    return twist


def _moved(table: dict, rng, geometry: float) -> dict:
    """The table with every leg's base and platform point moved by geometry u per
    coordinate (m, u uniform in [-1, 1]; a planar mechanism's stay in its plane)."""
    import copy

    t = copy.deepcopy(table)
    planar = set(t["platform"]["coordinates"]) <= {"x", "y", "yaw"}
    for lg in t["legs"]:
        for key in ("base", "platform"):
            if key == "platform" and key not in lg:
                continue  # a point platform's legs meet at its origin
            v = np.asarray(lg[key], float) + geometry * rng.uniform(-1, 1, 3)
            if planar:
                v[2] = 0.0
            lg[key] = [float(c) for c in v]
    return t
