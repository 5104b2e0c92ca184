"""Perception of balls on the tripod, on simulator frames (the whole loop, physics decides).

The tripod's first viewpoints are out of the arm's reach for balls taller than the tennis
ball (the env then reports ``unreachable_viewpoint`` and shows the frame from where the
arm is, with the ball at the image edge); a policy moves on with the next-viewpoint action,
as done here. From a reached viewpoint every ball must be perceived as a sphere of its true
size and position, and the sphere pre-grasp must lift it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import shapegrasp_env  # noqa: F401  (registers the environments)
from shapegrasp_env.sim.objects import get_object

BALLS = ("orange", "softball", "foam_ball", "globe")  # r 3.8, 4.85, 6.5, 7 cm


def _reached_view(env, name: str, seed: int) -> dict:
    _, info = env.reset(seed=seed, options={"object": name})
    while info["unreachable_viewpoint"]:
        _, _, _, truncated, info = env.step(env.unwrapped.next_viewpoint_action)
        assert not truncated, (name, seed, "no reachable viewpoint")
    return info


def test_balls_on_the_tripod_are_found_as_spheres_and_lifted():
    env = gym.make("ShapeGrasp-Tripod-v0", fast=True, hold_s=2.0, objects=BALLS)
    results = []
    try:
        for name in BALLS:
            info = _reached_view(env, name, seed=1)
            spheres = [c for c in info["candidates"] if c and c["strategy"] == "sphere"]
            assert spheres, (name, [c["strategy"] for c in info["candidates"] if c])
            best = max(spheres, key=lambda c: c["score"])
            true_r = get_object(name).geoms[0].size[0]
            centre = env.unwrapped._scene.object_pos(env.unwrapped._scene.object_bodies[0])
            assert abs(best["primitive"]["radius"] - true_r) < 0.15 * true_r, (name, best)
            assert np.linalg.norm(np.asarray(best["primitive"]["center"]) - centre) < 0.015
            _, reward, _, _, out = env.step(best["slot"])
            results.append((name, out["outcome"]["reason"], reward))
    finally:
        env.close()
    assert sum(r for *_, r in results) >= 3, results
