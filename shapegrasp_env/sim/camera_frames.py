"""The one place where MuJoCo camera frames become OpenCV camera frames.

MuJoCo cameras look along their local -z with +y up; OpenCV cameras (what perception takes)
look along +z with +y down and +x right. The two differ by a rotation of pi about x.
"""

from __future__ import annotations

import numpy as np

# Columns: OpenCV axes expressed in the MuJoCo camera frame.
MJCAM_R_CV = np.diag([1.0, -1.0, -1.0])


def pose_matrix(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from a 3x3 rotation and a translation."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def mujoco_to_opencv(world_T_mjcam: np.ndarray) -> np.ndarray:
    """``world_T_camera`` in the OpenCV convention from a MuJoCo camera's world pose."""
    out = np.array(world_T_mjcam, dtype=np.float64, copy=True)
    out[:3, :3] = out[:3, :3] @ MJCAM_R_CV
    return out


def opencv_to_mujoco(world_T_cvcam: np.ndarray) -> np.ndarray:
    """Inverse of :func:`mujoco_to_opencv` (the rotation is its own inverse)."""
    return mujoco_to_opencv(world_T_cvcam)


def camera_pose_opencv(data, camera_id: int) -> np.ndarray:
    """World pose of MuJoCo camera ``camera_id`` in ``data``, OpenCV convention."""
    world_T_mjcam = pose_matrix(data.cam_xmat[camera_id].reshape(3, 3), data.cam_xpos[camera_id])
    return mujoco_to_opencv(world_T_mjcam)
