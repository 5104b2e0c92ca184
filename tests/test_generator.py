"""The generated objects (the tuning/training distribution): classes, sizes, masses, settling.

Geometric truth per class (issue 10 item 4): round ones have width/length >= 0.85, thin ones
are 2-3 cm thick (also measured by rays on the settled object), rods are long and slim,
non-convex ones really are (their solid is well under their hull), sizes 4-25 cm, densities and
friction within their material's range, the class mix as stated, the same seed the same
objects, and objects settle on the table of the env at their first placement.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from shapegrasp_env.envs.object_pool import ObjectPool
from shapegrasp_env.sim import scene as scene_mod
from shapegrasp_env.sim.generator import (
    CLASS_LIMITS,
    CLASS_MATERIALS,
    CLASS_SHARES,
    CLASSES,
    MATERIALS,
    MAX_MASS_KG,
    MIN_MASS_KG,
    generate_object,
    generate_objects,
    generated_class,
    generated_material,
)
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object
from shapegrasp_env.sim.objects import (
    HAND_MAX_EXTENT,
    graspable_size,
    lowest_point,
    object_points,
)
from shapegrasp_env.sim.placement import sample_pose, settle
from shapegrasp_env.sim.solid import solid_volume

SAMPLE = 120  # six cycles of the class schedule


@pytest.fixture(scope="module")
def sample() -> list[ObjectSpec]:
    return generate_objects(SAMPLE, seed=0)


def by_class(objs: list[ObjectSpec], cls: str) -> list[ObjectSpec]:
    return [o for o in objs if generated_class(o) == cls]


def shape_of(obj: ObjectSpec) -> str:
    """The shape part of a generated name: gen<seed>_<index>_<class>_<shape>_<material>."""
    rest = obj.name.split("_", 3)[3]
    return rest.removesuffix("_" + generated_material(obj))


# --------------------------------------------------------------- the mix
def test_class_mix_follows_the_stated_shares(sample: list[ObjectSpec]) -> None:
    counts = Counter(generated_class(o) for o in sample)
    cycles = SAMPLE // sum(CLASS_SHARES.values())
    assert counts == {c: CLASS_SHARES[c] * cycles for c in CLASSES}
    # Every class's first cycle already holds its share (the schedule spreads them).
    first = Counter(generated_class(o) for o in sample[:20])
    assert first == CLASS_SHARES
    shapes = Counter((generated_class(o), shape_of(o)) for o in sample)
    for cls, expected in {
        "round": {"ball", "spheroid", "fruit"},
        "thin": {"disk", "tray", "tile", "rimmed_plate"},
        "rod": {"cylinder", "capsule", "bar", "hex_prism"},
        "nonconvex": {"attached", "container", "ring", "bent_rod", "angle", "cluster"},
    }.items():
        assert {s for c, s in shapes if c == cls} == expected, cls


# --------------------------------------------------------------- sizes per class
def test_every_object_fits_the_hand_and_is_4_to_25_cm(sample: list[ObjectSpec]) -> None:
    for obj in sample:
        size = graspable_size(obj)
        assert size.fits_hand(), obj.name
        assert 0.04 <= size.max_extent <= HAND_MAX_EXTENT, obj.name
        lim = CLASS_LIMITS[generated_class(obj)]
        assert lim.min_width[0] <= size.min_width <= lim.min_width[1], obj.name


def test_round_objects_are_round(sample: list[ObjectSpec]) -> None:
    rounds = by_class(sample, "round")
    assert len(rounds) >= 18
    for obj in rounds:
        size = graspable_size(obj)
        assert size.min_width / size.max_extent >= 0.85, obj.name
        assert 0.04 <= size.min_width and size.max_extent <= 0.15, obj.name


def test_thin_objects_are_2_to_3_cm_thick_and_wide(sample: list[ObjectSpec]) -> None:
    for obj in by_class(sample, "thin"):
        size = graspable_size(obj)
        assert 0.02 <= size.min_width <= 0.03, obj.name
        assert size.max_extent >= 2.5 * size.min_width, obj.name  # a plate, not a block


def test_rods_are_long_and_slim(sample: list[ObjectSpec]) -> None:
    for obj in by_class(sample, "rod"):
        size = graspable_size(obj)
        assert 0.025 <= size.min_width <= 0.05, obj.name
        assert 0.08 <= size.min_width / size.max_extent <= 0.3, obj.name


def test_non_convex_objects_are_not_their_hull(sample: list[ObjectSpec]) -> None:
    """Cups, rings, angles and bent rods fill well under their convex hull."""
    checked = 0
    for obj in by_class(sample, "nonconvex"):
        if shape_of(obj) in {"container", "ring", "angle", "bent_rod"}:
            hull = ConvexHull(object_points(obj)).volume
            assert solid_volume(obj) < 0.85 * hull, obj.name
            checked += 1
    assert checked >= 10


# --------------------------------------------------------------- mass and friction
def test_solid_volume_matches_closed_forms() -> None:
    r, d = 0.04, 0.05  # two spheres overlapping in a lens
    lens = math.pi * (4 * r + d) * (2 * r - d) ** 2 / 12
    two = ObjectSpec("two", (GeomSpec("sphere", (r,)), GeomSpec("sphere", (r,), (d, 0, 0))), 1.0)
    assert solid_volume(two) == pytest.approx(2 * 4 / 3 * math.pi * r**3 - lens, rel=0.02)
    nested = ObjectSpec("nested", (GeomSpec("box", (0.05, 0.04, 0.03)),
                                   GeomSpec("box", (0.02, 0.02, 0.02))), 1.0)  # fmt: skip
    assert solid_volume(nested) == pytest.approx(8 * 0.05 * 0.04 * 0.03, rel=0.02)
    parts = (GeomSpec("capsule", (0.02, 0.05)), GeomSpec("cylinder", (0.01, 0.2), (0.1, 0, 0)))
    capsules = ObjectSpec("caps", parts, 1.0)
    expected = math.pi * 0.02**2 * 0.1 + 4 / 3 * math.pi * 0.02**3 + math.pi * 0.01**2 * 0.4
    assert solid_volume(capsules) == pytest.approx(expected, rel=0.03)
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(30, 3)) * 0.03
    rock = ObjectSpec("rock", (GeomSpec("mesh", vertices=pts),
                               GeomSpec("sphere", (0.001,), (0.5, 0, 0))), 1.0)  # fmt: skip
    assert solid_volume(rock) == pytest.approx(ConvexHull(pts).volume, rel=0.03)


def test_masses_densities_and_friction_are_those_of_their_material(
    sample: list[ObjectSpec],
) -> None:
    for obj in sample:
        cls, material = generated_class(obj), generated_material(obj)
        assert material in CLASS_MATERIALS[cls], obj.name
        lo, hi = MATERIALS[material].density
        density = obj.mass / solid_volume(obj)
        assert lo * 0.999 <= density <= hi * 1.001, f"{obj.name}: {density:.0f} kg/m^3"
        assert MIN_MASS_KG * 0.999 <= obj.mass <= MAX_MASS_KG * 1.001, obj.name
        f_lo, f_hi = MATERIALS[material].friction
        assert f_lo <= obj.friction <= f_hi, obj.name
    assert len({generated_material(o) for o in sample}) >= 8  # the materials really vary


# --------------------------------------------------------------- seeding and speed
def _same(a: ObjectSpec, b: ObjectSpec) -> bool:
    if a != b:
        return False
    for g, h in zip(a.geoms, b.geoms, strict=True):
        if g.kind == "mesh" and not np.array_equal(g.vertices, h.vertices):
            return False
    return True


def test_same_seed_same_objects_and_prefix_stable() -> None:
    a = generate_objects(24, seed=5)
    b = generate_objects(24, seed=5)
    assert all(_same(x, y) for x, y in zip(a, b, strict=True))
    assert all(_same(x, y) for x, y in zip(a[:7], generate_objects(7, seed=5), strict=True))
    assert _same(a[13], generate_object(5, 13))
    c = generate_objects(24, seed=6)
    assert sum(_same(x, y) for x, y in zip(a, c, strict=True)) == 0
    with pytest.raises(ValueError, match="kind 'unicorn'"):
        generate_object(0, 0, kind="unicorn")
    assert generated_class(generate_object(0, 0, kind="rod")) == "rod"


def test_hundreds_generate_in_seconds() -> None:
    t0 = time.perf_counter()
    objs = generate_objects(100, seed=9)
    elapsed = time.perf_counter() - t0
    assert len(objs) == 100
    assert elapsed < 20.0, f"{elapsed:.1f} s for 100 objects"  # ~1.5 s alone; shared machine


# --------------------------------------------------------------- on a table
TABLE_Z = 0.40


def _settled(obj: ObjectSpec, seed: int, mode: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.4, 0.02],
                            pos=[0, 0, TABLE_Z - 0.02])  # fmt: skip
    pos, quat = sample_pose(obj, np.random.default_rng(seed), TABLE_Z, (0.0, 0.0), mode)
    add_object(spec, obj, pos, quat, body_name="obj")
    model = spec.compile()
    data = mujoco.MjData(model)
    settle(model, data, ["obj"], max_time_s=5.0)
    return model, data


def _top_height(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Highest point of the object above the table, from rays cast straight down."""
    centre = data.xpos[model.body("obj").id]
    xs = np.linspace(-0.13, 0.13, 27)
    body_geoms = {i for i in range(model.ngeom) if model.geom_bodyid[i] == model.body("obj").id}
    top = -np.inf
    geomid = np.array([-1], dtype=np.int32)
    for x in xs:
        for y in xs:
            start = np.array([centre[0] + x, centre[1] + y, 1.0])
            dist = mujoco.mj_ray(model, data, start, np.array([0, 0, -1.0]), None, 1, -1, geomid)
            if dist >= 0 and int(geomid[0]) in body_geoms:
                top = max(top, 1.0 - dist)
    return top - TABLE_Z


def test_settled_thin_objects_measure_2_to_3_cm_high(sample: list[ObjectSpec]) -> None:
    """Set down as defined (flat: a random drop may leave a tile standing on its edge)."""
    thin = by_class(sample, "thin")[:8]
    for i, obj in enumerate(thin):
        model, data = _settled(obj, seed=i, mode="upright")
        height = _top_height(model, data)
        assert 0.0195 <= height <= 0.0305, f"{obj.name}: {height * 1000:.1f} mm high"


def test_generated_objects_settle_in_the_table_env_at_the_first_placement(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """One quick reset each for two cycles' worth of classes; none is redrawn or lost."""
    placements = Counter()
    real_place = ObjectPool.place

    def counting_place(self, kind, rng, options, config, **kwargs):
        placements[options.get("object")] += 1
        return real_place(self, kind, rng, options, config, **kwargs)

    monkeypatch.setattr(ObjectPool, "place", counting_place)
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, procedural=12,
                   procedural_seed=4)  # fmt: skip
    try:
        names = env.unwrapped.pool.names
        assert {generated_class(o) for o in env.unwrapped.pool.objects} == set(CLASSES)
        for i, name in enumerate(names):
            env.reset(seed=100 + i, options={"object": name})
            scene = env.unwrapped._scene
            (body,) = scene.object_bodies
            bid = scene.model.body(body).id
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, scene.data.xmat[bid])
            obj = env.unwrapped.pool.by_name(name)
            bottom = scene.data.xpos[bid][2] + lowest_point(obj, quat)
            assert abs(bottom - scene_mod.TABLE_TOP_Z) < 0.004, f"{name}: bottom {bottom:.4f}"
            speed = np.linalg.norm(scene.data.cvel[bid])
            assert speed < 0.05, f"{name} still moving ({speed:.3f})"
            assert placements[name] == 1, f"{name} needed {placements[name]} placements"
    finally:
        env.close()


def test_procedural_classes_keep_only_those_objects_with_their_identity() -> None:
    """``procedural_classes`` selects among the N generated objects: exactly those of the
    classes asked for, the same objects (names, masses) in the same order, and episodes draw
    only from them."""
    everything = generate_objects(40, 21)
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, procedural=40,
                   procedural_seed=21, procedural_classes=("blob", "thin"))  # fmt: skip
    try:
        pool = env.unwrapped.pool
        expected = [o for o in everything if generated_class(o) in ("blob", "thin")]
        assert pool.names == [o.name for o in expected] and len(expected) >= 4
        assert [o.mass for o in pool.objects] == [o.mass for o in expected]
        assert {generated_class(o) for o in pool.objects} == {"blob", "thin"}
        for seed in range(3):
            env.reset(seed=seed)
            assert env.unwrapped._scene.object_bodies[0].split("_")[2] in ("blob", "thin")
    finally:
        env.close()


@pytest.mark.parametrize(("kwargs", "says"), [
    ({"procedural": 10, "procedural_classes": ("ball",)}, "unknown class"),
    ({"procedural_classes": ("blob",)}, "needs procedural > 0"),
    ({"procedural": 2, "procedural_seed": 21, "procedural_classes": ("blob",)}, "is empty"),
])  # fmt: skip
def test_bad_procedural_classes_are_errors_naming_the_problem(kwargs, says) -> None:
    with pytest.raises(ValueError, match=says):
        gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, **kwargs)
