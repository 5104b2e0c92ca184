"""MuJoCo camera pose -> OpenCV convention: +z looks at what the camera sees, +y points down."""

import mujoco
import numpy as np

from shapegrasp_env.sim.camera_frames import camera_pose_opencv, mujoco_to_opencv, opencv_to_mujoco

SCENE = """
<mujoco>
  <worldbody>
    <camera name="cam" pos="1 0 1" xyaxes="0 1 0 -1 0 1"/>
  </worldbody>
</mujoco>
"""


def test_opencv_axes_follow_the_mujoco_camera() -> None:
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    T = camera_pose_opencv(data, 0)
    x_mj, y_mj = np.array([0, 1, 0]), np.array([-1, 0, 1]) / np.sqrt(2)
    look = -np.cross(x_mj, y_mj)  # MuJoCo cameras look along their -z
    np.testing.assert_allclose(T[:3, 2], look, atol=1e-9)
    np.testing.assert_allclose(T[:3, 1], -y_mj, atol=1e-9)
    np.testing.assert_allclose(T[:3, 0], x_mj, atol=1e-9)
    np.testing.assert_allclose(T[:3, 3], [1, 0, 1])


def test_conversion_round_trips() -> None:
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3] = q * np.sign(np.linalg.det(q))
    T[:3, 3] = rng.normal(size=3)
    np.testing.assert_allclose(opencv_to_mujoco(mujoco_to_opencv(T)), T, atol=1e-12)
