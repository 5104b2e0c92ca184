"""Seeded generated "unknown" objects: superquadrics, random convex shapes, primitive compounds.

``generate_objects(n, seed)`` gives ``n`` objects sized for the Barrett hand. Object ``i`` of a
seed depends only on ``(seed, i)``, so ``generate_objects(5, s)[:3] == generate_objects(3, s)``
and training / evaluation splits are simply different seeds.

- superquadrics (superellipsoids) with shape exponents in [0.3, 1.0], the convex range, as
  meshes (MuJoCo collides with their convex hull, which here is the shape itself);
- random convex polytopes: the hull of 10-30 points drawn in an ellipsoid;
- compounds: a standing box or cylinder with 1-3 other primitives stuck onto its upper half
  (non-convex overall, each part convex, so MuJoCo collides with the true shape); they are
  meant to be placed "upright" (without rolling friction in MuJoCo's default contacts, a
  tumbled round compound can roll for a long time).

Every object is redrawn until its smallest width and largest extent fit the hand
(``objects.graspable_size``), with a margin. Mass follows a density drawn per object
(100-600 kg/m^3: hollow containers and foam to solid wood; 20 g-0.8 kg), friction in [0.3, 1.0].
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull

from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.objects import (
    HAND_MAX_EXTENT,
    HAND_MAX_WIDTH,
    HAND_MIN_WIDTH,
    graspable_size,
    object_points,
)

KINDS = ("superquadric", "convex", "compound")
_MARGIN = 0.005  # stay this far inside the hand's limits
_MAX_TRIES = 200


def _random_quat(rng: np.random.Generator) -> tuple[float, float, float, float]:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q * np.sign(q[0] or 1.0))


def _half_extents(rng: np.random.Generator) -> np.ndarray:
    """Half extents: smallest 1.5-6 cm, the others up to 11 cm."""
    small = rng.uniform(0.015, 0.06)
    others = rng.uniform(small, 0.11, size=2)
    return rng.permutation(np.array([small, *others]))


def _spow(x: np.ndarray, e: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** e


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


def _mesh_geom(points: np.ndarray) -> GeomSpec:
    hull = ConvexHull(points)
    verts = points[hull.vertices]
    return GeomSpec("mesh", vertices=verts - verts.mean(axis=0))


def _superquadric(rng: np.random.Generator) -> tuple[GeomSpec, ...]:
    abc = _half_extents(rng)
    return (_mesh_geom(superquadric_vertices(abc, rng.uniform(0.3, 1.0), rng.uniform(0.3, 1.0))),)


def _convex(rng: np.random.Generator) -> tuple[GeomSpec, ...]:
    abc = _half_extents(rng)
    n = int(rng.integers(10, 31))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = d * rng.uniform(0.6, 1.0, size=(n, 1)) ** (1 / 3) * abc
    return (_mesh_geom(pts),)


def _primitive(
    rng: np.random.Generator, scale: float, pos=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)
) -> GeomSpec:
    kind = str(rng.choice(["box", "cylinder", "sphere", "capsule", "ellipsoid"]))
    s = rng.uniform(0.4, 1.0, size=3) * scale
    size = {"sphere": s[:1], "cylinder": s[:2], "capsule": s[:2], "box": s, "ellipsoid": s}[kind]
    return GeomSpec(kind, tuple(float(v) for v in size), tuple(float(v) for v in pos), quat)


def _compound(rng: np.random.Generator) -> tuple[GeomSpec, ...]:
    """A standing box or cylinder with 1-3 primitives stuck onto its top half (mug-, lamp-like)."""
    s = rng.uniform(0.4, 1.0, size=3) * rng.uniform(0.03, 0.075)
    base = (
        GeomSpec("box", tuple(float(v) for v in s))
        if rng.random() < 0.5
        else GeomSpec("cylinder", (float(s[0]), float(s[2])))
    )
    geoms = [base]
    base_pts = object_points(ObjectSpec("b", (base,), 1.0))
    top_half = base_pts[base_pts[:, 2] >= 0]
    for _ in range(int(rng.integers(1, 4))):
        anchor = top_half[rng.integers(len(top_half))]  # on the upper half of the base's surface
        geoms.append(_primitive(rng, rng.uniform(0.012, 0.035), anchor, _random_quat(rng)))
    return tuple(geoms)


_BUILDERS = {"superquadric": _superquadric, "convex": _convex, "compound": _compound}


def _fits(obj: ObjectSpec) -> bool:
    size = graspable_size(obj)
    return (
        HAND_MIN_WIDTH + _MARGIN + 0.01 <= size.min_width <= HAND_MAX_WIDTH - _MARGIN
        and size.max_extent <= HAND_MAX_EXTENT - _MARGIN
    )


def generate_object(seed: int, index: int, kind: str | None = None) -> ObjectSpec:
    """Object ``index`` of generator seed ``seed`` (kind cycles through ``KINDS`` if not given)."""
    kind = kind or KINDS[index % len(KINDS)]
    if kind not in _BUILDERS:
        raise ValueError(f"unknown generated object kind {kind!r}; valid: {', '.join(KINDS)}")
    rng = np.random.default_rng([int(seed), int(index)])
    for _ in range(_MAX_TRIES):
        geoms = _BUILDERS[kind](rng)
        probe = ObjectSpec(f"gen{seed}_{index:04d}_{kind}", geoms, mass=1.0)
        if not _fits(probe):
            continue
        volume = float(ConvexHull(object_points(probe)).volume)
        mass = float(np.clip(rng.uniform(100.0, 600.0) * volume, 0.02, 0.8))
        rgba = (*(float(c) for c in rng.uniform(0.2, 0.95, size=3)), 1.0)
        return ObjectSpec(probe.name, geoms, mass=mass, friction=float(rng.uniform(0.3, 1.0)),
                          category=f"generated_{kind}", rgba=rgba)  # fmt: skip
    raise RuntimeError(
        f"no {kind} object of seed {seed}, index {index} fit the hand in {_MAX_TRIES} tries"
    )


def generate_objects(n: int, seed: int) -> list[ObjectSpec]:
    """``n`` generated objects of seed ``seed``, kinds in turn (superquadric, convex, compound)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return [generate_object(seed, i) for i in range(n)]
