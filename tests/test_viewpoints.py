"""The paper's five viewpoints, and the arm taking the wrist sensor there (or saying it can't)."""

from __future__ import annotations

import numpy as np
import pytest

from shapegrasp_env.sim import scene as scenes
from shapegrasp_env.sim.objects import get_object
from shapegrasp_env.sim.placement import sample_pose, settle
from shapegrasp_env.sim.sensor import DepthSensor
from shapegrasp_env.sim.viewpoints import (
    UnreachableViewpoint,
    look_at,
    observe_from,
    paper_viewpoints,
)


def test_look_at_is_opencv_convention() -> None:
    T = look_at([1.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_allclose(T[:3, 2], -np.array([1.0, 0, 1]) / np.sqrt(2))  # z: forward
    assert T[2, 1] < 0  # y: image down is world down-ish
    assert abs(T[2, 0]) < 1e-12  # x: horizontal
    top = look_at([0, 0, 1.0], [0, 0, 0])  # straight down still gives a valid frame
    np.testing.assert_allclose(top[:3, 2], [0, 0, -1])


def test_paper_viewpoints_surround_the_object_from_above() -> None:
    obj = np.array([0.62, 0.15, 0.45])
    poses = paper_viewpoints(obj)
    assert len(poses) == 5
    to_robot = -obj[:2] / np.linalg.norm(obj[:2])
    azimuths = []
    for T in poses:
        offset = T[:3, 3] - obj
        assert 0.5 <= np.linalg.norm(offset) <= 1.0
        assert offset[2] > 0.3  # above the object
        assert offset[:2] @ to_robot > 0  # from the robot's side of the table
        ray = T[:3, 2]
        np.testing.assert_allclose(ray, -offset / np.linalg.norm(offset), atol=1e-12)  # looks at it
        azimuths.append(np.arctan2(offset[1], offset[0]))
    assert np.ptp(azimuths) > np.radians(60)  # spread around the object


@pytest.fixture(scope="module")
def table_scene():
    obj = get_object("soda_can")
    pos, quat = sample_pose(
        obj, np.random.default_rng(0), scenes.TABLE_TOP_Z, scenes.OBJECT_SITE_XY
    )
    scene = scenes.build_scene("table", [scenes.PlacedObject(obj, tuple(pos), tuple(quat))])
    settle(scene.model, scene.data, scene.object_bodies)
    return scene


def test_arm_takes_the_sensor_to_all_five_viewpoints(table_scene) -> None:
    scene = table_scene
    sensor = DepthSensor(scene.model)
    body = scene.object_bodies[0]
    centre = scene.object_pos(body)
    can_geoms = np.flatnonzero(scene.model.geom_bodyid == scene.model.body(body).id)
    rng = np.random.default_rng(0)
    for T in paper_viewpoints(centre):
        frame = observe_from(scene, sensor, T, rng)
        assert not np.any(scene.data.warning.number)
        np.testing.assert_allclose(frame.world_T_camera[:3, 3], T[:3, 3], atol=0.01)
        assert frame.world_T_camera[:3, 2] @ T[:3, 2] > np.cos(np.radians(2))  # same view axis
        # The object is in the middle of the image, seen by the sensor (not just geometry).
        ideal = sensor.render_ideal(scene.data, frame.world_T_camera)
        on_can = np.isin(ideal.geom_id, can_geoms)
        assert on_can.sum() > 500
        v, u = np.argwhere(on_can).mean(axis=0)
        k = frame.intrinsics
        assert abs(u - k.cx) < 20 and abs(v - k.cy) < 20
        assert (frame.depth[on_can] > 0).mean() > 0.8
        assert np.linalg.norm(scene.object_pos(body) - centre) < 0.005  # the arm did not hit it


def test_unreachable_viewpoint_is_reported(table_scene) -> None:
    scene = table_scene
    sensor = DepthSensor(scene.model)
    q_before = scene.arm_q
    far = look_at([2.5, 1.5, 1.8], scenes.OBJECT_SITE_XY + (scenes.TABLE_TOP_Z,))
    with pytest.raises(UnreachableViewpoint, match="no arm configuration"):
        observe_from(scene, sensor, far, np.random.default_rng(0))
    np.testing.assert_allclose(scene.arm_q, q_before)  # nothing moved for a pose it can't reach
