"""The paper's perception, pure numpy/scipy: depth image in, pre-grasps out.

This package never imports ``shapegrasp_env.sim`` or ``shapegrasp_env.envs``.
"""

from shapegrasp_env.perception.camera import CameraIntrinsics

__all__ = ["CameraIntrinsics"]
