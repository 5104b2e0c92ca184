"""MJCF assets: every file compiles and steps without warnings; the models match their sources."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from shapegrasp_env.sim import physics
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.scene import (
    ASSETS,
    HAND_XML,
    OBJECT_SITE_XY,
    TABLE_TOP_Z,
    TRIPOD_TOP_Z,
    PlacedObject,
    build_scene,
)

ROBOT_FILES = [ASSETS / "puma560" / "puma560.xml", HAND_XML]
BOX = ObjectSpec("box", (GeomSpec("box", (0.03, 0.04, 0.05)),), mass=0.3)


@pytest.mark.parametrize("path", ROBOT_FILES, ids=lambda p: p.name)
def test_robot_files_compile_and_step_without_warning(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    physics.step(model, data, 500)
    assert not physics.warning_counts(data).any()


@pytest.mark.parametrize("kind", ["tripod", "table", "clutter"])
def test_every_scene_compiles_and_steps_without_warning(kind):
    top = TRIPOD_TOP_Z if kind == "tripod" else TABLE_TOP_Z
    objects = [PlacedObject(BOX, (OBJECT_SITE_XY[0], OBJECT_SITE_XY[1], top + 0.05))]
    if kind == "clutter":
        objects.append(PlacedObject(BOX, (OBJECT_SITE_XY[0] + 0.12, OBJECT_SITE_XY[1], top + 0.05)))
    scene = build_scene(kind, objects)
    physics.step(scene.model, scene.data, 1000)  # 2 s, arm torques zero: it sags, must not blow up
    assert not physics.warning_counts(scene.data).any()
    for name in scene.object_bodies:  # objects rest where they were put (table / sticky top)
        assert scene.object_pos(name)[2] == pytest.approx(top + 0.05, abs=0.005)


def test_scene_constants_match_the_xml():
    table = build_scene("table")
    m, d = table.model, table.data
    g = m.geom("table_top").id
    assert d.geom_xpos[g][2] + m.geom_size[g][2] == pytest.approx(TABLE_TOP_Z)
    lo = d.geom_xpos[g][:2] - m.geom_size[g][:2]
    hi = d.geom_xpos[g][:2] + m.geom_size[g][:2]
    assert np.all(lo + 0.1 < OBJECT_SITE_XY) and np.all(np.array(OBJECT_SITE_XY) < hi - 0.1)
    tripod = build_scene("tripod")
    m, d = tripod.model, tripod.data
    g = m.geom("tripod_pad").id
    assert d.geom_xpos[g][2] + m.geom_size[g][1] == pytest.approx(TRIPOD_TOP_Z)
    assert d.geom_xpos[g][:2] == pytest.approx(OBJECT_SITE_XY)


def _dh(theta, d, a, alpha):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, d], [0, 0, 0, 1]])


def test_puma_kinematics_is_the_standard_dh_table():
    """Flange pose of the MJCF equals the product of the DH transforms (hardware.md) + d6."""
    table = [(0.672, 0, math.pi / 2), (0, 0.4318, 0), (0.15005, 0.0203, -math.pi / 2),
             (0.4318, 0, math.pi / 2), (0, 0, -math.pi / 2), (0, 0, 0)]
    model = mujoco.MjModel.from_xml_path(str(ROBOT_FILES[0]))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        T = np.eye(4)
        for qi, (d, a, alpha) in zip(q, table, strict=True):
            T = T @ _dh(qi, d, a, alpha)
        T = T @ _dh(0, 0.05625, 0, 0)
        s = model.site("flange").id
        assert data.site_xpos[s] == pytest.approx(T[:3, 3], abs=1e-9)
        assert data.site_xmat[s].reshape(3, 3) == pytest.approx(T[:3, :3], abs=1e-9)


def test_puma_masses_and_limits_follow_corke():
    model = mujoco.MjModel.from_xml_path(str(ROBOT_FILES[0]))
    masses = [model.body(f"link{i}").mass[0] for i in range(2, 7)]
    assert masses == pytest.approx([17.4, 4.8, 0.82, 0.34, 0.09])
    limits = np.degrees(model.jnt_range)
    assert limits == pytest.approx(np.array([[-160, 160], [-45, 225], [-225, 45], [-110, 170],
                                             [-100, 100], [-266, 266]]), abs=0.01)


def test_hand_frame_convention_and_dimensions():
    """palm site: +z out of the palm; finger 3 at -x, fingers 1/2 at +x, +-y; links 70/50 mm."""
    scene = build_scene("table")
    m, d = scene.model, scene.data
    T = scene.palm_pose()

    def local(body: str) -> np.ndarray:
        return T[:3, :3].T @ (d.xpos[m.body(body).id] - T[:3, 3])

    f1, f2, f3 = local("f1_inner"), local("f2_inner"), local("f3_inner")
    assert f3[0] == pytest.approx(-0.05, abs=1e-6) and f3[1] == pytest.approx(0.0, abs=1e-6)
    assert f1[0] == pytest.approx(0.05, abs=1e-6) and f2[0] == pytest.approx(0.05, abs=1e-6)
    assert f1[1] == pytest.approx(0.025, abs=1e-6) and f2[1] == pytest.approx(-0.025, abs=1e-6)
    assert min(f1[2], f2[2], f3[2]) > 0  # knuckles stand in front of the palm face
    for f in ("f1", "f2", "f3"):
        inner = d.xpos[m.body(f"{f}_inner").id]
        outer = d.xpos[m.body(f"{f}_outer").id]
        assert np.linalg.norm(outer - inner) == pytest.approx(0.07)
    hand_mass = sum(m.body_mass[b] for b in scene.hand_bodies)
    assert hand_mass == pytest.approx(1.238, abs=1e-3)


def test_wrist_camera_looks_along_the_approach_and_clear_of_the_hand():
    scene = build_scene("table")
    m, d = scene.model, scene.data
    cam = m.camera("wrist_depth").id
    assert m.cam_fovy[cam] == pytest.approx(45.0)
    look = -d.cam_xmat[cam].reshape(3, 3)[:, 2]  # MuJoCo cameras look along their -z
    T = scene.palm_pose()
    assert np.dot(look, T[:3, 2]) > 0.99
    offset = T[:3, :3].T @ (d.cam_xpos[cam] - T[:3, 3])
    assert np.hypot(offset[0], offset[1]) > 0.1  # beside the finger ring
