"""The paper's perception, pure numpy/scipy: depth image in, pre-grasps out.

This package never imports ``shapegrasp_env.sim`` or ``shapegrasp_env.envs``.
See ``docs/perception.md``.
"""

from shapegrasp_env.perception.camera import CameraIntrinsics, as_pose, depth_to_world_points
from shapegrasp_env.perception.centroid import centroid_pregrasp
from shapegrasp_env.perception.config import PerceptionConfig, ThresholdSet
from shapegrasp_env.perception.inputs import check_inputs
from shapegrasp_env.perception.pipeline import Detection, PerceptionPipeline
from shapegrasp_env.perception.pregrasp import PRESHAPES, STRATEGIES, PreGrasp, Region
from shapegrasp_env.perception.primitives import (
    BoxPrimitive,
    ClusterPrimitive,
    CylinderPrimitive,
    DiskPrimitive,
    FitQuality,
    SpherePrimitive,
)
from shapegrasp_env.perception.tracking import HypothesisTracker, Track

__all__ = [
    "BoxPrimitive",
    "CameraIntrinsics",
    "ClusterPrimitive",
    "CylinderPrimitive",
    "Detection",
    "DiskPrimitive",
    "FitQuality",
    "HypothesisTracker",
    "PRESHAPES",
    "PerceptionConfig",
    "PerceptionPipeline",
    "PreGrasp",
    "Region",
    "STRATEGIES",
    "SpherePrimitive",
    "ThresholdSet",
    "Track",
    "as_pose",
    "centroid_pregrasp",
    "check_inputs",
    "depth_to_world_points",
]
