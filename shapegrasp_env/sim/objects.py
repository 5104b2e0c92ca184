"""The named object library, after the paper's 30 test objects (Fig. 5), and object sizes.

Every object is built from MuJoCo primitives (compounds where the shape asks for it), with a
realistic size, mass and friction (sliding coefficient against the hand; see docs/objects.md
for the table and what each stands for). Objects are defined in the pose they rest in when
placed "upright"; the ``*_lying`` / ``*_flat`` variants are the same object turned over.

``graspable_size`` reports an object's smallest width and its largest extent, which tests
hold against the Barrett hand's limits (``HAND_MIN_WIDTH`` .. ``HAND_MAX_WIDTH`` across,
``HAND_MAX_EXTENT`` at most).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import cache

import numpy as np
from scipy.spatial import ConvexHull

from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec

# Barrett BH8-262 (hardware.md): inner 70 mm + outer 50 mm links, finger bases 50 mm apart.
HAND_MIN_WIDTH = 0.02  # thinner than this the fingertips cannot pinch it off a surface
HAND_MAX_WIDTH = 0.15  # wider than this the fingers cannot close around it
HAND_MAX_EXTENT = 0.25  # largest dimension an object may have and still be lifted cleanly


@dataclass(frozen=True)
class GraspableSize:
    """Smallest width (m) of an object's convex hull over all directions, and its largest."""

    min_width: float
    max_extent: float

    def fits_hand(self) -> bool:
        """Whether the Barrett hand can enclose the object across its smallest width."""
        return (
            HAND_MIN_WIDTH <= self.min_width <= HAND_MAX_WIDTH
            and self.max_extent <= HAND_MAX_EXTENT
        )


# ------------------------------------------------------------------ quaternion helpers
def quat_mul(a: Iterable[float], b: Iterable[float]) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_to_mat(q: Iterable[float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def axis_angle_quat(axis: Iterable[float], angle: float) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` (rad) about ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def rotate_object(obj: ObjectSpec, quat: Iterable[float], name: str | None = None) -> ObjectSpec:
    """The same object with all its geoms rotated by ``quat`` about the body origin."""
    R = quat_to_mat(quat)
    geoms = tuple(
        replace(
            g,
            pos=tuple(float(v) for v in R @ np.asarray(g.pos)),
            quat=tuple(float(v) for v in quat_mul(quat, g.quat)),
        )
        for g in obj.geoms
    )
    return replace(obj, name=name or obj.name, geoms=geoms)


# ------------------------------------------------------------------ geometry queries
def _fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])


_SPHERE = _fibonacci_sphere(200)
_CIRCLE = np.column_stack([np.cos(np.linspace(0, 2 * math.pi, 48, endpoint=False)),
                           np.sin(np.linspace(0, 2 * math.pi, 48, endpoint=False))])  # fmt: skip


def geom_points(g: GeomSpec) -> np.ndarray:
    """Points whose convex hull is (to < 0.5%) the geom's, in the object's body frame."""
    s = g.size
    if g.kind == "sphere":
        local = _SPHERE * s[0]
    elif g.kind == "ellipsoid":
        local = _SPHERE * np.asarray(s[:3])
    elif g.kind == "box":
        local = np.array(
            [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        ) * np.asarray(s[:3])
    elif g.kind == "cylinder":
        ring = np.column_stack([_CIRCLE * s[0], np.zeros(len(_CIRCLE))])
        local = np.vstack([ring + [0, 0, s[1]], ring - [0, 0, s[1]]])
    elif g.kind == "capsule":
        local = np.vstack([_SPHERE * s[0] + [0, 0, s[1]], _SPHERE * s[0] - [0, 0, s[1]]])
    else:
        local = np.asarray(g.vertices, dtype=np.float64)
    return local @ quat_to_mat(g.quat).T + np.asarray(g.pos)


def object_points(obj: ObjectSpec) -> np.ndarray:
    """Hull points of all the object's geoms, body frame (N, 3)."""
    return np.vstack([geom_points(g) for g in obj.geoms])


_DIRECTIONS = _fibonacci_sphere(2000)
_DIRECTIONS = _DIRECTIONS[_DIRECTIONS[:, 2] >= 0]  # widths are symmetric in +-d


def graspable_size(obj: ObjectSpec) -> GraspableSize:
    """Smallest and largest width of the object's convex hull.

    Widths are measured along ~1000 spread directions plus every hull face normal (a convex
    polytope's smallest width is usually attained normal to a face), so boxes and prisms are
    exact and curved shapes within about a percent.
    """
    pts = object_points(obj)
    dirs = np.vstack([_DIRECTIONS, ConvexHull(pts).equations[:, :3]])
    proj = pts @ dirs.T
    widths = proj.max(axis=0) - proj.min(axis=0)
    return GraspableSize(min_width=float(widths.min()), max_extent=float(widths.max()))


def lowest_point(obj: ObjectSpec, quat: Iterable[float]) -> float:
    """Lowest z of the object's surface (body origin at 0) when its body is rotated by ``quat``."""
    return float((object_points(obj) @ quat_to_mat(quat).T)[:, 2].min())


# ------------------------------------------------------------------ the library
_X90 = axis_angle_quat((1, 0, 0), math.pi / 2)  # turns a z-up object onto its side


def _g(kind: str, size, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)) -> GeomSpec:
    return GeomSpec(kind, tuple(float(v) for v in size), tuple(float(v) for v in pos), tuple(quat))


def _ring(
    outer: float, inner: float, half_width: float, segments: int = 14
) -> tuple[GeomSpec, ...]:
    """A hollow ring (tape roll) about z, made of ``segments`` boxes."""
    r = 0.5 * (outer + inner)
    half_t = 0.5 * (outer - inner)
    half_len = r * math.tan(math.pi / segments) + 1e-4  # boxes just meet at the ring's middle
    geoms = []
    for k in range(segments):
        a = 2 * math.pi * k / segments
        centre = (r * math.cos(a), r * math.sin(a), 0.0)
        geoms.append(
            _g("box", (half_t, half_len, half_width), centre, axis_angle_quat((0, 0, 1), a))
        )
    return tuple(geoms)


def _obj(name, category, represents, geoms, mass, friction, rgba) -> tuple[ObjectSpec, str]:
    spec = ObjectSpec(
        name, tuple(geoms), mass=mass, friction=friction, category=category, rgba=rgba
    )
    return spec, represents


def _library() -> list[tuple[ObjectSpec, str]]:
    """(object, what paper object it stands for). Masses/sizes: typical retail items."""
    red, green, blue = (0.8, 0.15, 0.1, 1.0), (0.2, 0.6, 0.2, 1.0), (0.15, 0.3, 0.8, 1.0)
    yellow, white, brown = (0.95, 0.8, 0.1, 1.0), (0.92, 0.92, 0.9, 1.0), (0.55, 0.35, 0.2, 1.0)
    grey, orange = (0.6, 0.6, 0.62, 1.0), (0.95, 0.5, 0.1, 1.0)
    items = [
        # balls and round things
        _obj("tennis_ball", "ball", "ball (small)", [_g("sphere", (0.0335,))], 0.057, 0.9, yellow),
        _obj("softball", "ball", "ball (medium)", [_g("sphere", (0.0485,))], 0.18, 0.8, white),
        _obj(
            "rubber_ball", "ball", "ball (small, bouncy)", [_g("sphere", (0.025,))], 0.04, 1.0, red
        ),
        _obj(
            "foam_ball", "ball", "ball (large, light)", [_g("sphere", (0.065,))], 0.035, 0.9, orange
        ),
        _obj("globe", "ball", "globe (low friction)", [_g("sphere", (0.07,))], 0.25, 0.25, blue),
        _obj("apple", "ball", "fruit", [_g("ellipsoid", (0.04, 0.04, 0.036))], 0.18, 0.6, red),
        _obj("orange", "ball", "fruit", [_g("sphere", (0.038,))], 0.14, 0.7, orange),
        # bottles and cans (upright and lying)
        _obj(
            "water_bottle",
            "bottle",
            "bottle standing",
            [
                _g("cylinder", (0.033, 0.075)),
                _g("cylinder", (0.024, 0.012), (0, 0, 0.087)),
                _g("cylinder", (0.014, 0.016), (0, 0, 0.115)),
            ],
            0.30,
            0.5,
            (0.6, 0.8, 0.95, 1.0),
        ),
        _obj("soda_can", "can", "can standing", [_g("cylinder", (0.033, 0.061))], 0.35, 0.45, red),
        _obj(
            "chips_can",
            "can",
            "tall can standing",
            [_g("cylinder", (0.038, 0.115))],
            0.20,
            0.5,
            green,
        ),
        _obj(
            "spray_can",
            "can",
            "spray can",
            [_g("cylinder", (0.033, 0.085)), _g("cylinder", (0.025, 0.02), (0, 0, 0.105))],
            0.30,
            0.45,
            grey,
        ),
        _obj(
            "glue_stick", "can", "small cylinder", [_g("cylinder", (0.015, 0.05))], 0.04, 0.5, white
        ),
        _obj("thermos", "can", "travel mug", [_g("cylinder", (0.036, 0.09))], 0.30, 0.7, grey),
        # cups
        _obj(
            "mug",
            "cup",
            "cup with handle",
            [_g("cylinder", (0.041, 0.048)), _g("box", (0.006, 0.012, 0.033), (0.052, 0, 0))],
            0.33,
            0.6,
            white,
        ),
        _obj("paper_cup", "cup", "cup", [_g("cylinder", (0.037, 0.045))], 0.02, 0.5, white),
        # boxes of several sizes
        _obj("tea_box", "box", "box (medium)", [_g("box", (0.035, 0.065, 0.04))], 0.10, 0.6, green),
        _obj(
            "cereal_box", "box", "box (large)", [_g("box", (0.03, 0.065, 0.1))], 0.30, 0.6, yellow
        ),
        _obj(
            "sugar_box",
            "box",
            "box (medium, heavy)",
            [_g("box", (0.045, 0.03, 0.06))],
            0.50,
            0.6,
            white,
        ),
        _obj(
            "biscuit_box", "box", "box (flat)", [_g("box", (0.025, 0.07, 0.09))], 0.25, 0.6, brown
        ),
        _obj(
            "toothpaste_box",
            "box",
            "box (long)",
            [_g("box", (0.02, 0.025, 0.095))],
            0.12,
            0.6,
            blue,
        ),
        _obj("wooden_cube", "box", "toy block", [_g("box", (0.03, 0.03, 0.03))], 0.15, 0.6, brown),
        _obj("sponge", "box", "soft box", [_g("box", (0.045, 0.035, 0.02))], 0.02, 1.0, yellow),
        # tape roll (a hollow ring) standing on its rim and lying flat
        _obj(
            "tape_roll_upright",
            "tape",
            "tape roll upright",
            [
                replace(
                    g,
                    pos=tuple(quat_to_mat(_X90) @ np.asarray(g.pos)),
                    quat=tuple(quat_mul(_X90, g.quat)),
                )
                for g in _ring(0.05, 0.038, 0.025)
            ],
            0.10,
            0.6,
            brown,
        ),
        _obj(
            "tape_roll_flat",
            "tape",
            "tape roll lying flat",
            _ring(0.05, 0.038, 0.025),
            0.10,
            0.6,
            brown,
        ),
        # disks and plates
        _obj("plate", "disk", "plate", [_g("cylinder", (0.1, 0.01))], 0.40, 0.4, white),
        _obj(
            "toy_disk", "disk", "frisbee-like disk", [_g("cylinder", (0.09, 0.012))], 0.12, 0.5, red
        ),
        _obj("jar_lid", "disk", "small disk", [_g("cylinder", (0.045, 0.01))], 0.03, 0.5, grey),
        # irregular figurine and toys
        _obj(
            "wizard_figurine",
            "figurine",
            "wizard figurine (low friction)",
            [
                _g("cylinder", (0.035, 0.008), (0, 0, -0.072)),
                _g("cylinder", (0.03, 0.03), (0, 0, -0.034)),
                _g("cylinder", (0.023, 0.018), (0, 0, 0.014)),
                _g("sphere", (0.02,), (0, 0, 0.05)),
                _g("capsule", (0.01, 0.018), (0.004, 0, 0.082), axis_angle_quat((0, 1, 0), 0.25)),
                _g("capsule", (0.006, 0.04), (0.035, 0, -0.02), axis_angle_quat((0, 1, 0), 0.1)),
            ],
            0.30,
            0.25,
            (0.35, 0.3, 0.6, 1.0),
        ),
        _obj(
            "rubber_duck",
            "toy",
            "toy (irregular, round)",
            [
                _g("ellipsoid", (0.055, 0.04, 0.035)),
                _g("sphere", (0.026,), (0.03, 0, 0.045)),
                _g("cylinder", (0.03, 0.004), (-0.005, 0, -0.03)),  # flat bottom it floats on
                _g("box", (0.013, 0.011, 0.004), (0.062, 0, 0.043)),
            ],
            0.06,
            0.9,
            yellow,
        ),
        _obj(
            "toy_car",
            "toy",
            "toy (box-like)",
            [
                _g("box", (0.06, 0.03, 0.013), (0, 0, 0.003)),
                _g("box", (0.03, 0.026, 0.012), (-0.005, 0, 0.028)),
            ]
            + [
                _g("cylinder", (0.016, 0.006), (x, y, -0.006), _X90)
                for x in (-0.04, 0.04)
                for y in (-0.031, 0.031)
            ],
            0.12,
            0.7,
            blue,
        ),
        _obj(
            "toy_brick",
            "toy",
            "toy building brick",
            [_g("box", (0.032, 0.016, 0.012))]
            + [
                _g("cylinder", (0.0047, 0.003), (x, y, 0.015))
                for x in (-0.024, -0.008, 0.008, 0.024)
                for y in (-0.008, 0.008)
            ],
            0.025,
            0.5,
            red,
        ),
        _obj(
            "teddy_bear",
            "toy",
            "plush toy (sitting)",
            [
                _g("ellipsoid", (0.04, 0.045, 0.05)),
                _g("sphere", (0.034,), (0, 0, 0.075)),
                _g("sphere", (0.012,), (0, 0.025, 0.105)),
                _g("sphere", (0.012,), (0, -0.025, 0.105)),
                _g("cylinder", (0.032, 0.006), (0, 0, -0.049)),  # what it sits on
                _g(
                    "capsule",
                    (0.014, 0.02),
                    (0.035, 0.025, -0.041),
                    axis_angle_quat((0, 1, 0), math.pi / 2),
                ),
                _g(
                    "capsule",
                    (0.014, 0.02),
                    (0.035, -0.025, -0.041),
                    axis_angle_quat((0, 1, 0), math.pi / 2),
                ),
            ],
            0.10,
            1.0,
            brown,
        ),
        _obj(
            "banana",
            "figurine",
            "fruit (curved)",
            [
                _g(
                    "capsule",
                    (0.017, 0.03),
                    (0.05 * math.sin(a), 0, 0.05 * (1 - math.cos(a))),
                    axis_angle_quat((0, 1, 0), math.pi / 2 + a),
                )
                for a in (-0.6, 0.0, 0.6)
            ],
            0.12,
            0.6,
            yellow,
        ),
        _obj(
            "flashlight",
            "can",
            "cylinder with a head",
            [_g("cylinder", (0.018, 0.07)), _g("cylinder", (0.026, 0.02), (0, 0, 0.085))],
            0.15,
            0.6,
            grey,
        ),
    ]
    lying = [
        ("water_bottle", "water_bottle_lying", "bottle lying"),
        ("soda_can", "soda_can_lying", "can lying"),
        ("chips_can", "chips_can_lying", "tall can lying"),
        ("flashlight", "flashlight_lying", "cylinder with a head, lying"),
    ]
    by_name = {o.name: o for o, _ in items}
    items += [(rotate_object(by_name[src], _X90, name=dst), what) for src, dst, what in lying]
    return items


@cache
def _catalogue() -> dict[str, tuple[ObjectSpec, str]]:
    return {o.name: (o, what) for o, what in _library()}


def named_objects() -> dict[str, ObjectSpec]:
    """All named objects, by name (a new dict each call; the specs are immutable)."""
    return {name: o for name, (o, _) in _catalogue().items()}


def represents(name: str) -> str:
    """Which kind of paper test object ``name`` stands for."""
    return _catalogue()[get_object(name).name][1]


def get_object(name: str) -> ObjectSpec:
    """The named object ``name``; ``ValueError`` listing the valid names otherwise."""
    cat = _catalogue()
    if name not in cat:
        raise ValueError(f"unknown object {name!r}; valid names: {', '.join(sorted(cat))}")
    return cat[name][0]
