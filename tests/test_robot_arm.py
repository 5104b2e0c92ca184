"""PUMA 560 arm: IK within joint limits, physical joint moves, operational-space holding."""

from __future__ import annotations

import numpy as np
import pytest

from shapegrasp_env.sim.arm import (
    ArmController,
    forward_palm,
    move_arm_to,
    rotation_error,
    run_control,
    solve_ik,
)
from shapegrasp_env.sim.hand_frame import hand_pose
from shapegrasp_env.sim.scene import OBJECT_SITE_XY, TABLE_TOP_Z, build_scene


def test_ik_recovers_poses_of_random_configurations_within_limits():
    scene = build_scene("table")
    rng = np.random.default_rng(1)
    lo, hi = scene.arm_range[:, 0], scene.arm_range[:, 1]
    solved = 0
    for _ in range(8):
        q = scene.arm_q + rng.uniform(-0.5, 0.5, 6)
        q = np.clip(q, lo + 0.05, hi - 0.05)
        target = forward_palm(scene, q)
        sol = solve_ik(scene, target)
        assert sol is not None
        assert np.all(sol >= lo) and np.all(sol <= hi)
        got = forward_palm(scene, sol)
        assert np.linalg.norm(got[:3, 3] - target[:3, 3]) < 1e-3
        assert np.linalg.norm(rotation_error(target[:3, :3], got[:3, :3])) < 5e-3
        solved += 1
    assert solved == 8


def test_ik_returns_none_out_of_reach_and_leaves_the_scene_alone():
    scene = build_scene("table")
    before = scene.data.qpos.copy()
    assert solve_ik(scene, hand_pose((1.7, 0.0, 0.6), (1, 0, 0), (0, 0, 1))) is None
    assert np.array_equal(scene.data.qpos, before)
    with pytest.raises(ValueError, match="4x4"):
        solve_ik(scene, np.eye(3))


def test_grasp_poses_around_the_object_site_are_reachable():
    """Side approaches from four directions and top-down, with their intermediate poses."""
    scene = build_scene("table")
    x, y = OBJECT_SITE_XY
    c = np.array([x, y, TABLE_TOP_Z + 0.08])
    for ang in (0, 45, -45, 90):
        a = np.radians(ang)
        d = np.array([np.cos(a), np.sin(a), 0.0])
        for back in (0.05, 0.15):
            assert solve_ik(scene, hand_pose(c - back * d, d, (0, 0, 1))) is not None, (ang, back)
    for back in (0.05, 0.25):
        assert solve_ik(scene, hand_pose(c + (0, 0, back), (0, 0, -1), (0, 1, 0))) is not None


def test_move_arm_to_gets_there_physically():
    scene = build_scene("table")
    x, y = OBJECT_SITE_XY
    target = hand_pose((x - 0.15, y, TABLE_TOP_Z + 0.15), (1, 0, 0), (0, 0, 1))
    q = solve_ik(scene, target)
    t0 = scene.data.time
    assert move_arm_to(scene, q)
    assert scene.data.time > t0 + 0.5  # it took simulated time: no teleporting
    assert np.abs(scene.arm_q - q).max() < 0.01
    assert np.linalg.norm(scene.palm_pose()[:3, 3] - target[:3, 3]) < 0.01


def test_operational_space_law_holds_and_tracks_a_pose():
    scene = build_scene("table")
    arm = ArmController(scene)
    goal = scene.palm_pose()
    goal[:3, 3] += (0.0, 0.05, -0.05)
    arm.hold_pose(goal)
    run_control(scene, arm, 1.5)
    err = scene.palm_pose()[:3, 3] - goal[:3, 3]
    assert np.linalg.norm(err) < 0.005
    # compliant gains: a 10 N push moves the palm much more than at full gains
    deflection = {}
    for scale in (1.0, 0.01):
        scene.reset()
        arm = ArmController(scene)
        start = scene.palm_pose()
        arm.hold_pose(start, scale)
        scene.data.xfrc_applied[scene.model.body("bh8_palm").id, :3] = (0.0, 0.0, 10.0)
        run_control(scene, arm, 1.0)
        deflection[scale] = np.linalg.norm(scene.palm_pose()[:3, 3] - start[:3, 3])
    assert deflection[0.01] > 10 * deflection[1.0]


def test_task_space_torques_are_the_textbook_formula_to_the_last_bit():
    """The buffered law is ``tau = J^T (J M^-1 J^T + 1e-6 I)^-1 (kp e - kd v)`` computed the
    plain way (numpy, fresh arrays): identical numbers, so speed work cannot move outcomes."""
    import mujoco

    from shapegrasp_env.sim.arm import pose_error

    scene = build_scene("table")
    m, d = scene.model, scene.data
    d.qvel[scene.arm_dofadr] = (0.3, -0.2, 0.1, 0.5, -0.4, 0.2)
    mujoco.mj_forward(m, d)
    arm = ArmController(scene)
    goal = scene.palm_pose()
    goal[:3, 3] += (0.03, -0.02, 0.04)
    goal[:3, :3] = goal[:3, :3] @ np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]])
    for scale in (1.0, 0.01, 1.0):
        arm.hold_pose(goal, scale)
        arm.update()
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, scene.palm_site)
        J = np.vstack([jacp, jacr])
        Minv_JT = np.zeros((6, m.nv))
        mujoco.mj_solveM(m, d, Minv_JT, J)
        Lam = np.linalg.inv(J @ Minv_JT.T + 1e-6 * np.eye(6))
        site = scene.palm_site
        e = pose_error(goal, d.site_xpos[site], d.site_xmat[site].reshape(3, 3))
        w = 2.0 * np.pi * 3.0
        kp = np.array([w * w] * 6) * scale
        kd = 2.0 * np.sqrt(kp)
        expected = (J.T @ (Lam @ (kp * e - kd * (J @ d.qvel))))[scene.arm_dofadr]
        assert np.array_equal(d.ctrl[scene.arm_act], expected), scale
