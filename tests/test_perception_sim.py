"""Perception's pre-grasps on simulator frames of the table, taken by the physical trial."""

from __future__ import annotations

import gymnasium as gym

import shapegrasp_env  # noqa: F401  (registers the environments)


def test_jar_lid_disk_pregrasp_lifts_it():
    """Approached along its normal with the palm ``disk_standoff`` (7 cm) off its face, the
    open fingertips reach past the rim and close on it from outside (at the 1.5 cm palm
    standoff the fingertips met the table 10 cm short of the pre-grasp: a collision)."""
    env = gym.make("ShapeGrasp-Table-v0", fast=True, hold_s=2.0, objects=("jar_lid",))
    wins = []
    try:
        for seed in (26, 126):
            _, info = env.reset(seed=seed, options={"object": "jar_lid"})
            disks = [c for c in info["candidates"] if c and c["strategy"] == "disk"]
            assert disks, [c["strategy"] for c in info["candidates"] if c]
            best = max(disks, key=lambda c: c["score"])
            _, reward, _, _, out = env.step(best["slot"])
            wins.append((reward, out["outcome"]["reason"]))
    finally:
        env.close()
    assert sum(w for w, _ in wins) >= 1, wins
