"""``ransac.admissible_evidence`` (the default since 2026-12-15): a lumpy generated blob whose
best sphere is too large for a sphere hypothesis got no candidate at all when every fit competed
with the plane, and gets planar ones when only admissible curved fits do (docs/perception.md,
"Admissible evidence")."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from shapegrasp_env.config import replace
from shapegrasp_env.perception import CameraIntrinsics, PerceptionConfig, PerceptionPipeline
from shapegrasp_env.sim.scene import OBJECT_SITE_XY

# generated blobs (procedural_seed 21, the blob benchmark) whose first view had no descriptor
# candidate with every fit competing (docs/evaluation_results/blob_dev/)
SEEDS = (13, 28)


@pytest.fixture(scope="module")
def first_views():
    env = gym.make("ShapeGrasp-Table-v0", procedural=200, procedural_seed=21,
                   procedural_classes=("blob",), fast=True)
    try:
        out = []
        for seed in SEEDS:
            obs, info = env.reset(seed=seed)
            camera = info["camera"]
            out.append((obs["depth"], CameraIntrinsics(**camera["intrinsics"]),
                        np.asarray(camera["world_T_camera"])))
        return out
    finally:
        env.close()


def test_admissible_evidence_gives_a_lumpy_blob_a_box_candidate(first_views) -> None:
    assert PerceptionConfig().ransac.admissible_evidence  # the default
    every_fit = PerceptionPipeline(replace(PerceptionConfig(),
                                           {"ransac": {"admissible_evidence": False}}))
    admissible = PerceptionPipeline(PerceptionConfig())
    for depth, intrinsics, world_T_camera in first_views:
        rng = np.random.default_rng(0)
        assert every_fit.detect(depth, intrinsics, world_T_camera, rng=rng).pregrasps == []
        found = admissible.detect(depth, intrinsics, world_T_camera,
                                  rng=np.random.default_rng(0)).pregrasps
        boxes = [p for p in found if p.strategy == "box"]
        assert boxes, [p.strategy for p in found]
        # on the object, not on the table around it: the palm over the object site
        assert np.linalg.norm(boxes[0].position[:2] - np.asarray(OBJECT_SITE_XY)) < 0.1
        # approached from above, as a table-top box grasp should be
        assert boxes[0].approach[2] < -0.9
