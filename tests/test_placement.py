"""Seeded placement on the table / tripod, and settling in the robot's real scenes."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from shapegrasp_env.sim import scene as scenes
from shapegrasp_env.sim.objects import get_object, lowest_point, named_objects, quat_to_mat
from shapegrasp_env.sim.placement import POSE_MODES, SettleError, sample_pose, settle


@pytest.mark.parametrize("mode", POSE_MODES)
def test_pose_rests_gap_above_the_surface(mode: str) -> None:
    obj = get_object("water_bottle")
    pos, quat = sample_pose(obj, np.random.default_rng(3), 0.4, (0.5, 0.1), mode=mode, gap=0.002)
    assert pos[2] + lowest_point(obj, quat) == pytest.approx(0.402, abs=1e-9)
    np.testing.assert_allclose(pos[:2], (0.5, 0.1))
    assert np.linalg.norm(quat) == pytest.approx(1.0)
    axis_z = quat_to_mat(quat)[2, 2]
    if mode in ("upright", "fixed"):
        assert axis_z == pytest.approx(1.0)
    if mode == "lying":
        assert abs(axis_z) < 1e-9


def test_poses_are_seeded_and_varied() -> None:
    obj = get_object("tea_box")
    a = [sample_pose(obj, np.random.default_rng(s), 0.0, xy_jitter=0.05) for s in range(5)]
    b = [sample_pose(obj, np.random.default_rng(s), 0.0, xy_jitter=0.05) for s in range(5)]
    for (pa, qa), (pb, qb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(pa, pb)
        np.testing.assert_array_equal(qa, qb)
    yaws = {round(math.atan2(quat_to_mat(q)[1, 0], quat_to_mat(q)[0, 0]), 3) for _, q in a}
    assert len(yaws) == 5  # rotated differently
    assert all(np.abs(p[:2]).max() <= 0.05 for p, _ in a)
    with pytest.raises(ValueError, match="valid: upright"):
        sample_pose(obj, np.random.default_rng(0), 0.0, mode="sideways")


@pytest.mark.parametrize(
    ("kind", "name", "mode"),
    [
        ("table", "soda_can", "upright"),
        ("table", "water_bottle", "lying"),
        ("table", "tape_roll_flat", "upright"),
        ("table", "globe", "upright"),
        ("tripod", "mug", "upright"),
    ],
)
def test_objects_settle_in_the_robot_scenes(kind: str, name: str, mode: str) -> None:
    obj = get_object(name)
    surface = scenes.TABLE_TOP_Z if kind == "table" else scenes.TRIPOD_TOP_Z
    pos, quat = sample_pose(
        obj, np.random.default_rng(0), surface, scenes.OBJECT_SITE_XY, mode=mode
    )
    scene = scenes.build_scene(kind, [scenes.PlacedObject(obj, tuple(pos), tuple(quat))])
    settle(scene.model, scene.data, scene.object_bodies)
    assert not np.any(scene.data.warning.number)
    body = scene.object_bodies[0]
    rest = scene.object_pos(body)
    assert np.linalg.norm(rest[:2] - np.asarray(scenes.OBJECT_SITE_XY)) < 0.03
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, scene.data.xmat[scene.model.body(body).id])
    assert rest[2] + lowest_point(obj, q) == pytest.approx(surface, abs=0.004)


def test_settle_raises_when_objects_keep_moving() -> None:
    obj = get_object("tennis_ball")
    pos, quat = sample_pose(
        obj, np.random.default_rng(0), scenes.TABLE_TOP_Z, scenes.OBJECT_SITE_XY
    )
    scene = scenes.build_scene("table", [scenes.PlacedObject(obj, tuple(pos), tuple(quat))])
    body = scene.object_bodies[0]
    dof = scene.model.jnt_dofadr[scene.model.body(body).jntadr[0]]
    scene.data.qvel[dof : dof + 2] = [0.0, 1.5]  # rolling across the table and off it
    with pytest.raises(SettleError, match=body):
        settle(scene.model, scene.data, [body], max_time_s=0.3)
    with pytest.raises(ValueError, match="no body named"):
        settle(scene.model, scene.data, ["nope"])


@pytest.mark.parametrize("name", sorted(named_objects()))
def test_every_named_object_settles_upright_in_the_table_scene(name: str) -> None:
    obj = get_object(name)
    pos, quat = sample_pose(
        obj, np.random.default_rng(1), scenes.TABLE_TOP_Z, scenes.OBJECT_SITE_XY
    )
    scene = scenes.build_scene("table", [scenes.PlacedObject(obj, tuple(pos), tuple(quat))])
    settle(scene.model, scene.data, scene.object_bodies)
    assert not np.any(scene.data.warning.number)
    R = scene.data.xmat[scene.model.body(scene.object_bodies[0]).id].reshape(3, 3)
    assert R[2, 2] > math.cos(math.radians(10)), f"{name} toppled"
    rest = scene.object_pos(scene.object_bodies[0])
    assert np.linalg.norm(rest[:2] - np.asarray(scenes.OBJECT_SITE_XY)) < 0.03
