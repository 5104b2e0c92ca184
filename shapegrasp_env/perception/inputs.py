"""Validation of a frame's inputs, shared by ``detect`` and the centroid baseline."""

from __future__ import annotations

import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics


def check_inputs(depth, intrinsics: CameraIntrinsics, world_T_camera) -> None:
    """ValueError naming what was expected for a malformed frame or pose."""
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
    T = np.asarray(world_T_camera)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"world_T_camera must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise ValueError("world_T_camera[:3, :3] must be a rotation matrix")
