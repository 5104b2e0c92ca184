"""Seeded generated "unknown" objects: the tuning and training distribution of the project.

``generate_objects(n, seed)`` gives ``n`` objects that cover the kinds of things a robot finds
on a table, each graspable in principle by the Barrett hand (its smallest width within the
hand's span, at most 24.5 cm overall, at most 1 kg) and resting on the table in a stable pose
when placed as defined. Object ``i`` of a seed depends only on ``(seed, i)``, so
``generate_objects(5, s)[:3] == generate_objects(3, s)`` and splits are different seeds.

Classes (``CLASSES``) in a fixed repeating order (``CLASS_SHARES``: a 20-object cycle), each
with its geometric limits (``CLASS_LIMITS``) checked on the finished object:

- ``box``: boxes, cans (standing cylinders) and superquadrics (box-like to ellipsoidal);
- ``round``: balls and fruit (spheres, spheroids, lumpy convex fruit), width/length >= 0.85;
- ``thin``: disks, plates, trays, polygonal tiles and rimmed plates, 2-3 cm thick;
- ``rod``: cylinders, capsules, square bars and hexagonal prisms, 4-10 times as long as thick;
- ``blob``: irregular convex shapes (random polytopes, lumpy ellipsoids);
- ``nonconvex``: compounds of convex parts (so MuJoCo collides with the true shape, and no
  decomposition runs at generation time): primitives stuck onto a base (mug/lamp-like), cups
  and bowls (open containers), rings (tape rolls), bent rods (banana/hook-like), L/T/U
  angles, clusters of overlapping lumps (potato/rock-like).

Mass: every object gets a material (``MATERIALS``: foam, cardboard, plastic, wood, rubber,
produce, ceramic, metal containers, stone) of those plausible for its class; its density is
drawn in the material's range of effective densities (mass / solid volume, the solid being
the union of the object's parts, ``solid.solid_volume``) so that the mass is 10 g-1 kg, and its
friction coefficient in the material's range. The material is the last part of the name
(``gen<seed>_<index>_<class>_<shape>_<material>``); ``generated_material`` reads it back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.objects import (
    HAND_MAX_EXTENT,
    HAND_MAX_WIDTH,
    HAND_MIN_WIDTH,
    axis_angle_quat,
    graspable_size,
    object_points,
    quat_mul,
)
from shapegrasp_env.sim.solid import solid_volume

CLASSES = ("box", "round", "thin", "rod", "blob", "nonconvex")
KINDS = CLASSES  # the name the rest of the project used for them
# Objects of each class in every cycle of 20 (sum 20): boxes/cans are the commonest things on
# a table; non-convex ones are many shapes in one class.
CLASS_SHARES = {"box": 4, "round": 3, "thin": 3, "rod": 2, "blob": 3, "nonconvex": 5}
MIN_MASS_KG = 0.01
MAX_MASS_KG = 1.0
_MARGIN = 0.005  # stay this far inside the hand's limits
_MAX_TRIES = 200


@dataclass(frozen=True)
class SizeLimits:
    """Limits on an object's smallest width, largest extent (m) and their ratio."""

    min_width: tuple[float, float]
    max_extent: tuple[float, float] = (0.04, HAND_MAX_EXTENT - _MARGIN)
    aspect: tuple[float, float] = (0.0, 1.0)  # min_width / max_extent

    def admit(self, min_width: float, max_extent: float) -> bool:
        aspect = min_width / max_extent
        return (
            self.min_width[0] <= min_width <= self.min_width[1]
            and self.max_extent[0] <= max_extent <= self.max_extent[1]
            and self.aspect[0] <= aspect <= self.aspect[1]
        )


_WIDE = HAND_MAX_WIDTH - _MARGIN
CLASS_LIMITS = {
    "box": SizeLimits(min_width=(0.03, _WIDE)),
    "round": SizeLimits(min_width=(0.04, _WIDE), max_extent=(0.04, 0.15), aspect=(0.85, 1.0)),
    "thin": SizeLimits(
        min_width=(HAND_MIN_WIDTH, 0.03),
        max_extent=(0.06, HAND_MAX_EXTENT - _MARGIN),
        aspect=(0, 0.4),
    ),
    "rod": SizeLimits(
        min_width=(0.025, 0.05), max_extent=(0.1, HAND_MAX_EXTENT - _MARGIN), aspect=(0.08, 0.3)
    ),
    "blob": SizeLimits(min_width=(0.03, _WIDE)),
    "nonconvex": SizeLimits(min_width=(0.025, _WIDE)),
}


@dataclass(frozen=True)
class Material:
    """Effective density (kg/m^3: mass over solid volume) and friction ranges of a material.

    Effective densities are those of whole household objects, hollow ones included (an empty
    bottle is far lighter than solid plastic): a foam ball ~30-150, a cereal box ~200, a full
    330 ml can ~830, solid wood 400-850, fruit 600-1050, solid plastic 900-1400, glazed
    ceramic ~2300 as a solid piece (less for hollow ware), stone 2200-2800. Friction is the
    object's own sliding coefficient (contacts combine it with the hand's, docs/robot.md):
    dry values of the material, glazed ceramic lowest, rubber and foam highest.
    """

    density: tuple[float, float]
    friction: tuple[float, float]


MATERIALS = {
    "foam": Material((30.0, 150.0), (0.7, 1.0)),  # foam balls, sponges, plush
    "cardboard": Material((100.0, 800.0), (0.5, 0.7)),  # packaging with contents, books
    "hollow_plastic": Material((80.0, 500.0), (0.3, 0.6)),  # bottles, tubs, toys
    "solid_plastic": Material((900.0, 1400.0), (0.3, 0.6)),
    "wood": Material((400.0, 850.0), (0.4, 0.7)),
    "rubber": Material((400.0, 1300.0), (0.8, 1.0)),  # hollow and solid rubber
    "produce": Material((600.0, 1050.0), (0.4, 0.8)),  # fruit and vegetables
    "ceramic": Material((600.0, 2400.0), (0.25, 0.5)),  # glazed, from hollow ware to solid
    "metal_can": Material((60.0, 1100.0), (0.3, 0.5)),  # tins, empty to full
    "stone": Material((2200.0, 2800.0), (0.5, 0.8)),
}
CLASS_MATERIALS = {
    "box": ("cardboard", "hollow_plastic", "wood", "metal_can", "solid_plastic"),
    "round": ("foam", "rubber", "produce", "hollow_plastic", "wood"),
    "thin": ("wood", "cardboard", "hollow_plastic", "solid_plastic", "ceramic"),
    "rod": ("wood", "hollow_plastic", "solid_plastic", "metal_can"),
    "blob": ("stone", "produce", "foam", "rubber", "hollow_plastic", "wood"),
    "nonconvex": ("ceramic", "hollow_plastic", "wood", "solid_plastic", "rubber"),
}


def _schedule() -> tuple[str, ...]:
    """One cycle of classes, each spread evenly over the cycle (largest deficit first)."""
    total = sum(CLASS_SHARES.values())
    counts = dict.fromkeys(CLASSES, 0)
    order = []
    for k in range(1, total + 1):
        name = max(CLASSES, key=lambda c: CLASS_SHARES[c] * k / total - counts[c])
        counts[name] += 1
        order.append(name)
    return tuple(order)


SCHEDULE = _schedule()


# ------------------------------------------------------------------ shape helpers
def _spow(x: np.ndarray, e: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** e


def _directions(n: int) -> np.ndarray:
    """``n`` unit vectors spread evenly over the sphere (Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])


_LUMP_DIRECTIONS = _directions(96)
_Y90 = tuple(float(v) for v in axis_angle_quat((0, 1, 0), math.pi / 2))  # z axis onto x


def _quat(q: np.ndarray) -> tuple[float, float, float, float]:
    return tuple(float(v) for v in q)  # type: ignore[return-value]


def _random_quat(rng: np.random.Generator) -> tuple[float, float, float, float]:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return _quat(q * np.sign(q[0] or 1.0))


def _yaw(a: float) -> np.ndarray:
    return axis_angle_quat((0, 0, 1), a)


def _g(kind: str, size, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec(
        kind,
        tuple(float(v) for v in size),
        tuple(float(v) for v in pos),
        _quat(np.asarray(quat, dtype=float)),
    )


def _mesh_geom(points: np.ndarray, pos=(0.0, 0.0, 0.0)) -> GeomSpec:
    """A convex mesh geom: the hull of ``points``, its vertices about their mean, at ``pos``."""
    verts = points[ConvexHull(points).vertices]
    mean = verts.mean(axis=0)
    return GeomSpec(
        "mesh", pos=tuple(float(v) for v in np.asarray(pos) + mean), vertices=verts - mean
    )


def _half_extents(rng: np.random.Generator, smallest=(0.015, 0.06), largest=0.11) -> np.ndarray:
    """Half extents: the smallest in ``smallest``, the others between it and ``largest``."""
    small = rng.uniform(*smallest)
    others = rng.uniform(small, largest, size=2)
    return rng.permutation(np.array([small, *others]))


def superquadric_vertices(
    abc: np.ndarray, e1: float, e2: float, n_eta: int = 9, n_omega: int = 14
) -> np.ndarray:
    """Surface points of the superellipsoid with half axes ``abc`` and exponents ``e1, e2``."""
    eta = np.linspace(-math.pi / 2, math.pi / 2, n_eta)
    omega = np.linspace(-math.pi, math.pi, n_omega, endpoint=False)
    ee, oo = np.meshgrid(eta[1:-1], omega)
    ce, se = _spow(np.cos(ee), e1), _spow(np.sin(ee), e1)
    pts = np.stack(
        [abc[0] * ce * _spow(np.cos(oo), e2), abc[1] * ce * _spow(np.sin(oo), e2), abc[2] * se], -1
    )
    poles = np.array([[0, 0, -abc[2]], [0, 0, abc[2]]])
    return np.vstack([pts.reshape(-1, 3), poles])


def lumpy_points(rng: np.random.Generator, abc: np.ndarray, bumps: int, amplitude: float):
    """Points of an ellipsoid with half axes ``abc`` whose radius has smooth random bumps."""
    centres = rng.normal(size=(bumps, 3))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    heights = rng.uniform(-amplitude, amplitude, size=bumps)
    widths = rng.uniform(0.3, 0.7, size=bumps)
    cosines = _LUMP_DIRECTIONS @ centres.T  # (directions, bumps)
    radius = 1.0 + (heights * np.exp((cosines - 1.0) / widths**2)).sum(axis=1)
    return _LUMP_DIRECTIONS * radius[:, None] * abc


def _prism_points(outline: np.ndarray, half_height: float) -> np.ndarray:
    """Corners of the prism over the 2-D ``outline`` (N, 2), from -half_height to +half_height."""
    n = len(outline)
    return np.vstack(
        [np.c_[outline, np.full(n, -half_height)], np.c_[outline, np.full(n, half_height)]]
    )


def _ring_boxes(
    r_out: float, r_in: float, half_h: float, z: float, segments: int, tilt: float = 0.0
) -> list[GeomSpec]:
    """A ring of boxes about the z axis (walls of a cup, a tape roll, a plate's rim).

    ``tilt`` (rad) leans each box outward about its tangent, as a bowl's wall; the ring then
    has ``r_out``/``r_in`` at its bottom and widens upward.
    """
    half_t = 0.5 * (r_out - r_in)
    r_mid = 0.5 * (r_out + r_in) + math.sin(tilt) * half_h
    top = r_out + 2 * math.sin(tilt) * half_h
    half_len = top * math.tan(math.pi / segments) + 1e-4  # boxes meet at the widest point
    geoms = []
    for k in range(segments):
        a = 2 * math.pi * k / segments
        quat = quat_mul(_yaw(a), axis_angle_quat((0, 1, 0), tilt))
        pos = (r_mid * math.cos(a), r_mid * math.sin(a), z)
        geoms.append(_g("box", (half_t, half_len, half_h), pos, quat))
    return geoms


# ------------------------------------------------------------------ class builders
# Each builder returns (geoms, shape name); geoms are in the pose the object rests in.
def _box_class(rng: np.random.Generator) -> tuple[list[GeomSpec], str]:
    shape = str(rng.choice(["box", "cylinder", "superquadric"], p=[0.35, 0.35, 0.3]))
    if shape == "box":
        return [_g("box", _half_extents(rng))], shape
    if shape == "cylinder":  # cans, jars, tubs, standing
        return [_g("cylinder", (rng.uniform(0.015, 0.065), rng.uniform(0.02, 0.11)))], shape
    abc = _half_extents(rng)
    e1, e2 = rng.uniform(0.3, 1.0), rng.uniform(0.3, 1.0)
    return [_mesh_geom(superquadric_vertices(abc, e1, e2))], shape


def _round_class(rng: np.random.Generator) -> tuple[list[GeomSpec], str]:
    shape = str(rng.choice(["ball", "spheroid", "fruit"]))
    r = rng.uniform(0.02, 0.07)
    if shape == "ball":
        return [_g("sphere", (r,))], shape
    axes = rng.permutation(r * np.array([1.0, *rng.uniform(0.87, 1.0, size=2)]))
    # A spheroid is a finely faceted mesh, not MuJoCo's ellipsoid: a primitive ellipsoid set
    # down off its rest pose rocks and rolls for many seconds (the facets stop it as a real
    # fruit's irregularities do).
    bumps = 0 if shape == "spheroid" else int(rng.integers(2, 6))
    return [_mesh_geom(lumpy_points(rng, axes, bumps, 0.06))], shape


def _thin_class(rng: np.random.Generator) -> tuple[list[GeomSpec], str]:
    shape = str(rng.choice(["disk", "tray", "tile", "rimmed_plate"]))
    t = rng.uniform(0.0205, 0.0295)  # full thickness, inside the 2-3 cm of the class
    if shape == "disk":
        return [_g("cylinder", (rng.uniform(0.03, 0.12), t / 2))], shape
    if shape == "tray":  # trays, books, boards
        return [_g("box", (rng.uniform(0.03, 0.11), rng.uniform(0.03, 0.11), t / 2))], shape
    if shape == "tile":  # an irregular convex polygon
        n = int(rng.integers(3, 9))
        # A triangle gets three well spread corners (random ones are often a sliver).
        angles = np.sort(rng.uniform(0, 2 * math.pi, n)) if n > 3 else np.arange(3) * 2.1
        radii = rng.uniform(0.04, 0.11) * rng.uniform(0.8, 1.0, n)
        outline = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        return [_mesh_geom(_prism_points(outline, t / 2))], shape
    radius = rng.uniform(0.05, 0.115)
    base_t = t * rng.uniform(0.45, 0.65)
    rim_half = 0.5 * (t - base_t)
    base = _g("cylinder", (radius, base_t / 2), (0, 0, -t / 2 + base_t / 2))
    rim = _ring_boxes(
        radius,
        radius - rng.uniform(0.006, 0.012),
        rim_half,
        -t / 2 + base_t + rim_half,
        segments=16,
    )
    return [base, *rim], shape


def _rod_class(rng: np.random.Generator) -> tuple[list[GeomSpec], str]:
    """Rods lying along x (their rest pose)."""
    shape = str(rng.choice(["cylinder", "capsule", "bar", "hex_prism"]))
    d = rng.uniform(0.025, 0.05)
    length = min(d * rng.uniform(4.0, 10.0), 0.235)
    if shape == "cylinder":
        return [_g("cylinder", (d / 2, length / 2), quat=_Y90)], shape
    if shape == "capsule":
        return [_g("capsule", (d / 2, (length - d) / 2), quat=_Y90)], shape
    if shape == "bar":
        return [_g("box", (length / 2, d / 2, d / 2 * rng.uniform(0.8, 1.0)))], shape
    a = np.arange(6) * math.pi / 3
    hexagon = np.column_stack([np.cos(a), np.sin(a)]) * d / math.sqrt(3)  # flat to flat = d
    pts = _prism_points(hexagon, length / 2)[:, [2, 0, 1]]  # the prism's axis along x
    return [_mesh_geom(pts)], shape


def _blob_class(rng: np.random.Generator) -> tuple[list[GeomSpec], str]:
    shape = str(rng.choice(["polytope", "lumpy"]))
    abc = _half_extents(rng, smallest=(0.015, 0.05), largest=0.1)
    if shape == "polytope":  # the hull of 10-30 points drawn in an ellipsoid
        n = int(rng.integers(10, 31))
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return [_mesh_geom(d * rng.uniform(0.6, 1.0, size=(n, 1)) ** (1 / 3) * abc)], shape
    return [_mesh_geom(lumpy_points(rng, abc, int(rng.integers(3, 9)), 0.2))], shape


def _attached(rng: np.random.Generator) -> list[GeomSpec]:
    """A standing box or cylinder with 1-3 primitives stuck onto its top half (mug/lamp-like)."""
    s = rng.uniform(0.4, 1.0, size=3) * rng.uniform(0.03, 0.075)
    base = _g("box", s) if rng.random() < 0.5 else _g("cylinder", (s[0], s[2]))
    base_pts = object_points(ObjectSpec("b", (base,), 1.0))
    top_half = base_pts[base_pts[:, 2] >= 0]
    geoms = [base]
    for _ in range(int(rng.integers(1, 4))):
        anchor = top_half[rng.integers(len(top_half))]
        kind = str(rng.choice(["box", "cylinder", "sphere", "capsule", "ellipsoid"]))
        size = rng.uniform(0.4, 1.0, size=3) * rng.uniform(0.012, 0.035)
        size = {"sphere": size[:1], "cylinder": size[:2], "capsule": size[:2]}.get(kind, size)
        geoms.append(_g(kind, size, anchor, _random_quat(rng)))
    return geoms


def _container(rng: np.random.Generator) -> list[GeomSpec]:
    """An open cup (vertical wall) or bowl (flared wall): a bottom disk and a ring of walls."""
    bowl = rng.random() < 0.5
    radius = rng.uniform(0.04, 0.07) if bowl else rng.uniform(0.03, 0.06)
    height = rng.uniform(0.04, 0.08) if bowl else rng.uniform(0.06, 0.14)
    tilt = math.radians(rng.uniform(10.0, 30.0)) if bowl else 0.0
    wall, bottom = rng.uniform(0.005, 0.008), rng.uniform(0.005, 0.01)
    half_wall = 0.5 * (height - bottom) / math.cos(tilt)
    z_wall = -height / 2 + bottom + math.cos(tilt) * half_wall
    base = _g("cylinder", (radius, bottom / 2), (0, 0, -height / 2 + bottom / 2))
    return [base, *_ring_boxes(radius, radius - wall, half_wall, z_wall, 14, tilt)]


def _ring(rng: np.random.Generator) -> list[GeomSpec]:
    """A tape-roll-like ring lying flat."""
    r_out = rng.uniform(0.035, 0.07)
    return _ring_boxes(r_out, r_out * rng.uniform(0.5, 0.8), rng.uniform(0.015, 0.03), 0.0, 14)


def _bent_rod(rng: np.random.Generator) -> list[GeomSpec]:
    """Capsules along a circular arc in the table plane (banana-, hook-, handle-like)."""
    r = rng.uniform(0.0125, 0.022)
    arc_r, arc = rng.uniform(0.06, 0.16), math.radians(rng.uniform(50.0, 150.0))
    n = int(rng.integers(3, 6))
    half_chord = arc_r * math.sin(arc / (2 * n))
    geoms = []
    for k in range(n):
        a = -arc / 2 + (k + 0.5) * arc / n
        pos = (arc_r * math.sin(a), arc_r * (1 - math.cos(a)), 0.0)
        geoms.append(_g("capsule", (r, half_chord), pos, quat_mul(_yaw(a), _Y90)))
    return geoms


def _angle(rng: np.random.Generator) -> list[GeomSpec]:
    """An L, T or U of square-section bars lying flat."""
    shape = str(rng.choice(["L", "T", "U"]))
    c, h = rng.uniform(0.025, 0.045), rng.uniform(0.0125, 0.025)
    la, lb = rng.uniform(3 * c, 0.2), rng.uniform(max(0.05, 1.5 * c), 0.13)  # arms apart
    geoms = [_g("box", (la / 2, c / 2, h))]
    ends = {"L": [la / 2 - c / 2], "T": [0.0], "U": [-la / 2 + c / 2, la / 2 - c / 2]}[shape]
    for x in ends:
        geoms.append(_g("box", (c / 2, lb / 2, h), (x, c / 2 + lb / 2 - 1e-3, 0.0)))
    return geoms


def _cluster(rng: np.random.Generator) -> list[GeomSpec]:
    """2-4 overlapping lumps (potato-, rock-, peanut-like)."""
    r0 = rng.uniform(0.025, 0.05)
    centres, radii = [np.zeros(3)], [r0]
    for _ in range(int(rng.integers(1, 4))):
        r = r0 * rng.uniform(0.6, 1.0)
        j = int(rng.integers(len(centres)))
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        centres.append(centres[j] + d * (radii[j] + r) * rng.uniform(0.5, 0.8))
        radii.append(r)
    geoms = []
    for c, r in zip(centres, radii, strict=True):
        axes = r * rng.uniform(0.8, 1.0, size=3)
        geoms.append(_mesh_geom(lumpy_points(rng, axes, 4, 0.12), pos=c))
    return geoms


_NONCONVEX = {
    "attached": _attached,
    "container": _container,
    "ring": _ring,
    "bent_rod": _bent_rod,
    "angle": _angle,
    "cluster": _cluster,
}


def _nonconvex_class(rng: np.random.Generator) -> tuple[list[GeomSpec], str]:
    shape = str(rng.choice(list(_NONCONVEX)))
    return _NONCONVEX[shape](rng), shape


_BUILDERS = {
    "box": _box_class,
    "round": _round_class,
    "thin": _thin_class,
    "rod": _rod_class,
    "blob": _blob_class,
    "nonconvex": _nonconvex_class,
}


# ------------------------------------------------------------------ objects
def _centred(geoms: list[GeomSpec]) -> tuple[GeomSpec, ...]:
    """The geoms shifted so the centre of their bounding box is the body origin."""
    pts = object_points(ObjectSpec("probe", tuple(geoms), 1.0))
    shift = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    return tuple(
        GeomSpec(
            g.kind,
            g.size,
            tuple(float(v) for v in np.asarray(g.pos) - shift),
            g.quat,
            vertices=g.vertices,
            faces=g.faces,
        )
        for g in geoms
    )


def _material(rng: np.random.Generator, cls: str, volume: float) -> tuple[str, float, float] | None:
    """(material, density, friction) of a class's material whose range gives 10 g-1 kg."""
    for name in rng.permutation(CLASS_MATERIALS[cls]):
        mat = MATERIALS[str(name)]
        lo = max(mat.density[0], MIN_MASS_KG / volume)
        hi = min(mat.density[1], MAX_MASS_KG / volume)
        if lo <= hi:
            return str(name), float(rng.uniform(lo, hi)), float(rng.uniform(*mat.friction))
    return None


def generated_material(obj: ObjectSpec) -> str:
    """The material a generated object was given (the last part of its name)."""
    for name in MATERIALS:
        if obj.name.endswith("_" + name):
            return name
    raise ValueError(f"{obj.name!r} is not a generated object (no material in its name)")


def generated_class(obj: ObjectSpec) -> str:
    """The class (``CLASSES``) of a generated object."""
    cls = obj.category.removeprefix("generated_")
    if cls not in CLASSES:
        raise ValueError(f"{obj.name!r} (category {obj.category!r}) is not a generated object")
    return cls


def class_from_name(name: str) -> str | None:
    """The class of a generated object from its name alone (records keep names, not specs);
    None for a name that is not ``gen<seed>_<index>_<class>_...``."""
    parts = name.split("_")
    if len(parts) > 3 and parts[0].startswith("gen") and parts[2] in CLASSES:
        return parts[2]
    return None


def generate_object(seed: int, index: int, kind: str | None = None) -> ObjectSpec:
    """Object ``index`` of generator seed ``seed``; ``kind`` (a class) follows ``SCHEDULE``."""
    cls = kind or SCHEDULE[index % len(SCHEDULE)]
    if cls not in _BUILDERS:
        raise ValueError(f"unknown generated object kind {cls!r}; valid: {', '.join(CLASSES)}")
    rng = np.random.default_rng([int(seed), int(index)])
    for _ in range(_MAX_TRIES):
        geom_list, shape = _BUILDERS[cls](rng)
        geoms = _centred(geom_list)
        size = graspable_size(ObjectSpec("probe", geoms, 1.0))
        if not CLASS_LIMITS[cls].admit(size.min_width, size.max_extent):
            continue
        volume = solid_volume(ObjectSpec("probe", geoms, 1.0))
        drawn = _material(rng, cls, volume)
        if drawn is None:
            continue
        material, density, friction = drawn
        rgba = (*(float(c) for c in rng.uniform(0.2, 0.95, size=3)), 1.0)
        return ObjectSpec(
            f"gen{seed}_{index:04d}_{cls}_{shape}_{material}",
            geoms,
            mass=density * volume,
            friction=friction,
            category=f"generated_{cls}",
            rgba=rgba,
        )
    raise RuntimeError(
        f"no {cls} object of seed {seed}, index {index} fit the hand in {_MAX_TRIES} tries"
    )


def generate_objects(n: int, seed: int) -> list[ObjectSpec]:
    """``n`` generated objects of seed ``seed``, classes in ``SCHEDULE`` order."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return [generate_object(seed, i) for i in range(n)]
