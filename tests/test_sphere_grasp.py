"""Environment-level ball grasps: perception's best sphere pre-grasp, taken, lifts the ball.

The whole loop (wrist-camera depth -> sphere fit -> pre-grasp -> physical trial) on balls
resting on the table and on the tripod. Success is decided by physics in the trial, so a
regression in the spherical preshape, the sphere pre-grasp placement or the trial shows up as
a lower rate.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import shapegrasp_env  # noqa: F401  (registers the environments)

BALLS = ("tennis_ball", "orange", "softball")  # 6.7, 7.6 and 9.7 cm
SPHERE_SLOT = 0  # slots 0..2 are the sphere strategy's, best first


def _take_best_sphere(env_id: str, names: tuple[str, ...], seeds: range):
    env = gym.make(env_id, fast=True, hold_s=2.0, objects=names)
    results = []
    try:
        for name in names:
            for seed in seeds:
                obs, info = env.reset(seed=seed, options={"object": name, "placement": "upright"})
                cand = info["candidates"][SPHERE_SLOT]
                assert cand and cand["strategy"] == "sphere", (name, seed, cand)
                assert obs["action_mask"][SPHERE_SLOT] == 1
                assert env.unwrapped.action_masks()[SPHERE_SLOT]
                # the fitted ball is the real one (perceived within 1.5 cm / 25 % of its radius)
                ball = env.unwrapped._scene.object_bodies[0]
                centre = env.unwrapped._scene.object_pos(ball)
                assert np.linalg.norm(np.asarray(cand["primitive"]["center"]) - centre) < 0.015
                _, reward, _, _, info = env.step(SPHERE_SLOT)
                out = info["outcome"]
                results.append((name, seed, out["reason"], out["lift_height"], reward))
    finally:
        env.close()
    return results


def _check(results, min_rate: float) -> None:
    rate = np.mean([r[-1] for r in results])
    assert rate >= min_rate, results
    for name, seed, reason, lift, reward in results:
        assert (reward == 1.0) == (reason is None), (name, seed, reason)
        if reward == 1.0:
            assert lift > 0.8 * 0.30, (name, seed, lift)  # it rose with the hand


def test_ball_on_the_table_best_sphere_slot_is_valid_and_succeeds_in_most_seeds():
    results = _take_best_sphere("ShapeGrasp-Table-v0", BALLS, range(4))
    _check(results, 0.75)


def test_tennis_ball_on_the_tripod_is_grasped_from_its_sphere_slot():
    results = _take_best_sphere("ShapeGrasp-Tripod-v0", ("tennis_ball",), range(3))
    _check(results, 2 / 3)

