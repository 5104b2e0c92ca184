"""Candidate-table features: finite bounds, no twin rows, and each feature's physical meaning."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from shapegrasp_env.envs.candidates import (
    CANDIDATE_FEATURES,
    FEATURE_HIGH,
    FEATURE_LOW,
    SlotContext,
    build_table,
    primitive_extent,
    slot_context,
)
from shapegrasp_env.perception import HypothesisTracker, PreGrasp
from shapegrasp_env.perception.primitives import BoxPrimitive, CylinderPrimitive
from shapegrasp_env.sim import trial as trial_mod

COL = {name: i for i, name in enumerate(CANDIDATE_FEATURES)}
SITE = np.array([0.0, 0.0, 0.5])  # a table top at z = 0.5


@pytest.fixture(scope="module")
def env():
    env = gym.make("ShapeGrasp-Table-v0", fast=True, hold_s=1.0,
                   objects=("soda_can", "tea_box", "tennis_ball", "mug"))
    yield env
    env.close()


def _down_pose(position, closing=(1.0, 0.0, 0.0)) -> np.ndarray:
    """Approach straight down (hand +z = world -z), closing along ``closing``."""
    x = np.asarray(closing, float)
    z = np.array([0.0, 0.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = position
    return T


def _cylinder_pg(pose: np.ndarray, score: float = 0.8) -> PreGrasp:
    prim = CylinderPrimitive(center=pose[:3, 3] - [0, 0, 0.1], axis=np.array([0.0, 1.0, 0.0]),
                             radius=0.03, height=0.2)
    return PreGrasp(strategy="cylinder", score=score, preshape="cylindrical", pose=pose,
                    primitive=prim)


def test_real_tables_are_in_bounds_and_have_no_twin_rows(env) -> None:
    assert len(FEATURE_LOW) == len(CANDIDATE_FEATURES) == len(set(CANDIDATE_FEATURES))
    assert np.isfinite(FEATURE_LOW).all() and np.isfinite(FEATURE_HIGH).all()
    rows = 0
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space["candidates"].contains(obs["candidates"])
        valid = obs["candidates"][obs["action_mask"][:-1].astype(bool)]
        rows += len(valid)
        assert len(np.unique(valid, axis=0)) == len(valid), "two slots with identical features"
        # the slot's strategy one-hot agrees with where the slot is
        k = env.unwrapped.config.slots_per_strategy
        for slot in np.flatnonzero(obs["action_mask"][:-1]):
            strategy = ("sphere", "cylinder", "box", "disk", "centroid")[slot // k]
            assert obs["candidates"][slot, COL[f"strategy_{strategy}"]] == 1.0
    assert rows > 0


def test_closing_direction_tells_thumb_left_from_thumb_right() -> None:
    left = _cylinder_pg(_down_pose([0, 0, 0.7], closing=(1, 0, 0)))
    right = _cylinder_pg(_down_pose([0, 0, 0.7], closing=(-1, 0, 0)), score=0.8)
    table = build_table([left, right], 3, SITE, np.array([0, 0, 1.5]), 0.0)
    a, b = table.features[3], table.features[4]
    assert a[COL["closing_x"]] == 1.0 and b[COL["closing_x"]] == -1.0
    # everything about the fit is shared; the roll (and the rank) is what differs
    same = [COL[n] for n in ("score", "closing_width", "approach_depth", "palm_clearance")]
    assert np.array_equal(a[same], b[same])


def test_closing_width_is_the_primitive_extent_across_the_fingers() -> None:
    cyl = CylinderPrimitive(center=np.zeros(3), axis=np.array([0.0, 1.0, 0.0]), radius=0.03,
                            height=0.2)
    assert primitive_extent(cyl, np.array([1.0, 0, 0])) == pytest.approx(0.06)  # across
    assert primitive_extent(cyl, np.array([0, 1.0, 0])) == pytest.approx(0.2)  # along the axis
    box = BoxPrimitive(center=np.zeros(3), rotation=np.eye(3), size=np.array([0.1, 0.04, 0.0]))
    assert primitive_extent(box, np.array([0, 1.0, 0])) == pytest.approx(0.04)
    diag = np.array([1.0, 1.0, 0]) / np.sqrt(2)
    assert primitive_extent(box, diag) == pytest.approx(0.14 / np.sqrt(2))
    pg = _cylinder_pg(_down_pose([0, 0, 0.7], closing=(1, 0, 0)))
    row = build_table([pg], 3, SITE, np.array([0, 0, 1.5]), 0.0).features[3]
    assert row[COL["closing_width"]] == pytest.approx(0.06)
    assert row[COL["width_ratio"]] == pytest.approx(0.06 / 0.2)


def test_reachability_is_the_trials_own_unreachable_verdict(env) -> None:
    env.reset(seed=1)
    base = env.unwrapped
    scene = base._scene
    reachable = next(pg for pg in base._table.slots if pg is not None)
    far = _cylinder_pg(_down_pose(reachable.pose[:3, 3] + [2.5, 0.0, 0.0]))
    tracker = HypothesisTracker()
    context = slot_context(scene, tracker, trial_mod.TrialConfig().approach_offset, [0.0])
    assert context(far).reach_pregrasp is False and context(far).reach_intermediate is False
    outcome = trial_mod.run_grasp_trial(scene, far.pose, far.preshape,
                                        trial_mod.TrialConfig(hold_s=0.0))
    assert outcome.reason == "unreachable"
    near = context(reachable)
    assert near.reach_pregrasp and near.reach_intermediate
    assert base._table.features[base._table.slots.index(reachable), COL["reach_pregrasp"]] == 1


def test_fingertip_clearance_is_the_open_fingers_reach_below_the_palm(env) -> None:
    env.reset(seed=0)
    context = slot_context(env.unwrapped._scene, HypothesisTracker(), 0.1, [0.0])
    pg = _cylinder_pg(_down_pose([0.5, 0.0, 0.5 + 0.20]))
    extra = context(pg)
    row = build_table([pg], 3, SITE, np.array([0, 0, 1.5]), 0.0, context=lambda _: extra)
    palm = row.features[3, COL["palm_clearance"]]
    tips = row.features[3, COL["fingertip_clearance"]]
    assert palm == pytest.approx(0.20, abs=1e-6)
    # docs/robot.md: the open fingertips reach 12.4 cm in front of the palm
    assert 0.20 - 0.135 < tips < 0.20 - 0.10


def test_track_seen_counts_the_frames_a_hypothesis_was_seen_in(env) -> None:
    pg = _cylinder_pg(_down_pose([0, 0, 0.7]))
    tracker = HypothesisTracker()
    for t in (0.0, 0.1, 0.2):
        tracker.update([pg], timestamp=t)
    stable = tracker.update([], timestamp=0.3)
    assert stable, "a hypothesis seen in 3 of 4 frames at 10 Hz is confirmed"
    env.reset(seed=0)
    context = slot_context(env.unwrapped._scene, tracker, 0.1, [0.0, 0.1, 0.2, 0.3])
    assert context(stable[0]).track_seen == pytest.approx(3 / 4)
    assert SlotContext().track_seen == 1.0  # the centroid baseline is not tracked

