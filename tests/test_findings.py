"""Measurements of docs/evaluation.md's "The paper's findings side by side": MuJoCo's friction
combination, the hand-object friction override, the per-strategy best slot and primitive
summary, and the paper's clutter layout (five objects, stacked and touching)."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES
from shapegrasp_env.envs.clutter_layouts import PAPER_OBJECTS, TABLE_LEFT_EDGE_Y, layout_objects
from shapegrasp_env.evaluation import findings
from shapegrasp_env.perception.primitives import BoxPrimitive
from shapegrasp_env.sim.objects import get_object
from shapegrasp_env.sim.scene import TABLE_TOP_Z, PlacedObject, SceneConfig, build_scene


def test_mujoco_contact_friction_is_the_larger_geom_value_unless_a_pair_or_priority() -> None:
    cases = {c["case"]: c for c in findings.friction_combination()}
    assert cases["both low"]["slides"]
    for name in ("plane low, block high", "plane high, block low"):
        assert cases[name]["contact_friction"] == pytest.approx(1.0)
        assert not cases[name]["slides"]
    assert cases["hand 0.5 vs globe 0.25 (geoms)"]["contact_friction"] == pytest.approx(0.5)
    assert cases["explicit pair 0.1 over geoms 1.0/1.0"]["slides"]
    assert cases["plane low with priority 1, block high"]["slides"]


def test_hand_object_friction_override_sets_every_pair_and_restores() -> None:
    scene = build_scene("table", [PlacedObject(get_object("globe"), (0.62, 0.15, 0.48))],
                        SceneConfig())
    m = scene.model
    before = m.pair_friction.copy()
    assert m.npair > 0
    assert before[:, 0] == pytest.approx(np.sqrt(0.5 * 0.25))  # geometric mean (scene.py)
    with findings.set_hand_object_friction(scene, 0.19):
        assert np.all(m.pair_friction[:, :2] == 0.19)
        assert np.array_equal(m.pair_friction[:, 2:], before[:, 2:])
    assert np.array_equal(m.pair_friction, before)
    with pytest.raises(ValueError, match="friction"):
        with findings.set_hand_object_friction(scene, -1.0):
            pass


def test_best_slot_takes_the_highest_scoring_filled_slot_of_the_strategy() -> None:
    feats = np.zeros((15, len(CANDIDATE_FEATURES)), dtype=np.float32)
    valid, score = CANDIDATE_FEATURES.index("valid"), CANDIDATE_FEATURES.index("score")
    feats[[6, 7], valid] = 1.0  # box slots 6..8 (3 per strategy)
    feats[6, score], feats[7, score] = 0.4, 0.7
    feats[8, score] = 0.99  # empty slot: ignored
    assert findings.best_slot(feats, "box", 3) == 7
    assert findings.best_slot(feats, "sphere", 3) is None


def test_box_primitive_summary_gives_its_lowest_corner() -> None:
    R = np.eye(3)[:, [0, 2, 1]] * np.array([1, 1, -1])  # edges along x and z: a vertical face
    box = BoxPrimitive(center=np.array([0.6, 0.1, 0.3]), rotation=R,
                       size=np.array([0.04, 0.4, 0.0]))
    s = findings.primitive_summary(box)
    assert s["kind"] == "box" and s["lowest_z"] == pytest.approx(0.1)


def test_paper_clutter_layout_five_objects_stacked_and_touching() -> None:
    assert layout_objects("paper") == PAPER_OBJECTS
    with pytest.raises(ValueError, match="unknown clutter layout"):
        layout_objects("nope")
    env = gym.make("shapegrasp_env:ShapeGrasp-Clutter-v0", fast=True)
    try:
        _, info = env.reset(seed=0, options={"layout": "paper"})
        scene = env.unwrapped._scene
        names = info["objects"]
        assert [n.rsplit("_", 1)[0] for n in names] == list(PAPER_OBJECTS)
        m, d = scene.model, scene.data
        pos = {n.rsplit("_", 1)[0]: scene.object_pos(n) for n in names}

        def distance(a: str, b: str) -> float:
            ga, gb = scene.object_geoms[f"{a}_{PAPER_OBJECTS.index(a)}"], \
                scene.object_geoms[f"{b}_{PAPER_OBJECTS.index(b)}"]
            return min(mujoco.mj_geomDistance(m, d, int(x), int(y), 0.2, np.zeros(6))
                       for x in ga for y in gb)

        assert distance("sponge", "tea_box") < 1e-3  # stacked: resting on the box
        assert pos["sponge"][2] > TABLE_TOP_Z + 0.08
        assert distance("tennis_ball", "tea_box") < 1e-3  # touching
        assert distance("soda_can", "tea_box") < 1e-3
        assert distance("water_bottle", "tea_box") > 0.05  # apart, near the table's edge
        assert TABLE_LEFT_EDGE_Y - pos["water_bottle"][1] < 0.08
        with pytest.raises(ValueError, match="layout"):
            env.reset(seed=0, options={"layout": "paper", "object": ["apple"]})
    finally:
        env.close()
    table = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True)
    try:
        with pytest.raises(ValueError, match="clutter scenario"):
            table.reset(seed=0, options={"layout": "paper"})
    finally:
        table.close()


def test_probe_strategies_tries_each_best_slot_at_each_friction_from_one_observation() -> None:
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, hold_s=0.5)
    try:
        rows = findings.probe_strategies(env, 0, {"object": "tennis_ball",
                                                  "placement": "upright"},
                                         ("sphere", "disk"), frictions=(None, 0.05))
        pair_friction = env.unwrapped._scene.model.pair_friction[:, 0].copy()
    finally:
        env.close()
    sphere = [r for r in rows if r["strategy"] == "sphere"]
    assert [r["friction"] for r in sphere] == [None, 0.05]
    assert sphere[0]["best_score"] >= 0.5 and sphere[0]["preshape"] == "spherical"
    assert sphere[0]["success"]  # the default ball grasp holds (tests/test_sphere_grasp.py)
    assert any("|tennis_ball" in pair for pair in sphere[0]["contacts"]["close"])
    assert pair_friction == pytest.approx(np.sqrt(0.5 * 0.9))  # override undone
