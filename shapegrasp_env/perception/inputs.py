"""Validation of a frame's inputs, shared by ``detect`` and the centroid baseline."""

from __future__ import annotations

import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics, as_pose


def check_inputs(depth, intrinsics: CameraIntrinsics, world_T_camera) -> np.ndarray:
    """``world_T_camera`` as a float64 4x4; ValueError naming what was expected for a malformed
    frame, camera or pose (``CameraIntrinsics`` validates itself when built; see ``as_pose``)."""
    if not isinstance(intrinsics, CameraIntrinsics):
        raise ValueError(f"intrinsics must be a CameraIntrinsics, got {type(intrinsics).__name__}")
    if not isinstance(depth, np.ndarray):
        raise ValueError(f"depth must be a numpy array, got {type(depth).__name__}")
    expected = (intrinsics.height, intrinsics.width)
    if depth.ndim != 2 or depth.shape != expected:
        raise ValueError(f"depth must have shape (H, W) = {expected} matching the intrinsics, "
                         f"got {depth.shape}")
    if depth.dtype not in (np.float32, np.float64):
        raise ValueError(f"depth must be float32 (or float64) metres of z-depth, got {depth.dtype}")
    return as_pose(world_T_camera)
