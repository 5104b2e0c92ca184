"""The object library and the generator: enough objects, hand-sized, physically sane, settling."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from shapegrasp_env.sim import physics
from shapegrasp_env.sim.generator import CLASSES, generate_objects
from shapegrasp_env.sim.object_spec import add_object
from shapegrasp_env.sim.objects import (
    HAND_MAX_EXTENT,
    HAND_MAX_WIDTH,
    HAND_MIN_WIDTH,
    get_object,
    graspable_size,
    lowest_point,
    named_objects,
    quat_to_mat,
    represents,
)
from shapegrasp_env.sim.placement import sample_pose, settle
from shapegrasp_env.sim.solid import solid_volume

TABLE_Z = 0.40


def table_scene(obj, mode: str, seed: int):
    """Floor, a 0.8 x 0.8 m table top at TABLE_Z and ``obj`` placed on it; returns model, data."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.4, 0.02], pos=[0, 0, TABLE_Z - 0.02]
    )
    pos, quat = sample_pose(obj, np.random.default_rng(seed), TABLE_Z, (0.0, 0.0), mode=mode)
    add_object(spec, obj, pos, quat, body_name="obj")
    model = spec.compile()
    return model, mujoco.MjData(model)


def settle_and_check(obj, mode: str = "upright", seed: int = 0, max_travel: float = 0.03):
    model, data = table_scene(obj, mode, seed)
    t = settle(model, data, ["obj"], max_time_s=5.0)
    assert not np.any(data.warning.number), f"{obj.name}: MuJoCo warnings"
    bid = model.body("obj").id
    # Rests on the table top, not sunk into it nor fallen off.
    body_R = data.xmat[bid].reshape(3, 3)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, data.xmat[bid])
    bottom = data.xpos[bid][2] + lowest_point(obj, q)
    assert abs(bottom - TABLE_Z) < 0.004, f"{obj.name}: bottom at {bottom:.4f}"
    assert np.linalg.norm(data.xpos[bid][:2]) < max_travel, "slid or rolled away"
    return t, body_R


def test_library_has_the_paper_kinds_of_objects() -> None:
    objs = named_objects()
    assert len(objs) >= 30
    cats = {o.category for o in objs.values()}
    assert {"ball", "bottle", "can", "cup", "box", "tape", "disk", "figurine", "toy"} <= cats
    for name in (
        "globe",
        "wizard_figurine",
        "tape_roll_upright",
        "tape_roll_flat",
        "water_bottle_lying",
    ):
        assert name in objs
    # Several ball sizes and box sizes.
    balls = sorted(graspable_size(o).min_width for o in objs.values() if o.category == "ball")
    assert balls[-1] > 2 * balls[0]
    # The paper's slippery ones are the low-friction ones.
    low = {n for n, o in objs.items() if o.friction <= 0.3}
    assert {"globe", "wizard_figurine"} <= low
    assert all(represents(n) for n in objs)


def test_get_object_names_the_valid_ones() -> None:
    assert get_object("globe").name == "globe"
    with pytest.raises(ValueError, match="valid names: .*globe"):
        get_object("globus")


def test_masses_and_densities_are_realistic() -> None:
    """Density over the solid's volume (a cup's walls, not its hull): foam to stone."""
    for o in list(named_objects().values()) + generate_objects(20, seed=3):
        assert 0.01 <= o.mass <= 1.0, o.name
        density = o.mass / solid_volume(o)
        assert 20 <= density <= 3000, f"{o.name}: {density:.0f} kg/m^3"
        assert 0.1 <= o.friction <= 1.2


@pytest.mark.parametrize("name", sorted(named_objects()))
def test_named_object_fits_hand_and_settles_upright(name: str) -> None:
    obj = get_object(name)
    size = graspable_size(obj)
    assert HAND_MIN_WIDTH <= size.min_width <= HAND_MAX_WIDTH, f"min width {size.min_width:.3f}"
    assert size.max_extent <= HAND_MAX_EXTENT, f"max extent {size.max_extent:.3f}"
    _, R = settle_and_check(obj, "upright")
    # The library's upright pose is a stable rest pose: the body z axis stays where it was.
    assert R[2, 2] > math.cos(math.radians(10)), f"{name} toppled (z axis {R[:, 2]})"


def test_fifty_generated_objects_fit_the_hand_and_settle() -> None:
    """Dropped in a random orientation, every one comes to rest on the table (no redraw)."""
    objs = generate_objects(50, seed=11)
    assert {o.category for o in objs} == {f"generated_{c}" for c in CLASSES}
    for i, obj in enumerate(objs):
        assert graspable_size(obj).fits_hand(), obj.name
        settle_and_check(obj, "random", seed=i, max_travel=0.2)  # tumbling may carry them a bit


def test_lying_mode_puts_a_bottle_on_its_side() -> None:
    _, R = settle_and_check(get_object("water_bottle"), "lying", seed=2)
    assert abs(R[2, 2]) < math.sin(math.radians(15))  # body axis horizontal
    R0 = quat_to_mat(
        sample_pose(get_object("soda_can"), np.random.default_rng(0), 0.0, mode="lying")[1]
    )
    assert abs(R0[2, 2]) < 1e-9


def test_settle_reports_warnings() -> None:
    model, data = table_scene(get_object("tennis_ball"), "upright", 0)
    data.qvel[:3] = [0.0, 0.0, np.inf]  # a broken state is reported, not stepped over
    with pytest.raises(physics.SimulationError):
        settle(model, data, ["obj"])
