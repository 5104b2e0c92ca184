"""The Gymnasium environments: spaces, checkers, seeding, masks, viewpoints, memory."""

from __future__ import annotations

import gc
import resource
import warnings

import gymnasium as gym
import numpy as np
import pytest

import shapegrasp_env
from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, STRATEGIES

IDS = list(shapegrasp_env.ENV_IDS)
# Mechanics tests: the fast configuration and a 1 s hold (the physics is the same; the trials
# themselves are tested in tests/test_trial*.py with the full 10 s hold).
QUICK = {"fast": True, "hold_s": 1.0}


def make(env_id: str = "ShapeGrasp-Table-v0", **kwargs) -> gym.Env:
    # On the tripod's small top a box in a random orientation topples off every time (a reset
    # error naming it, not another object in its place): the tripod scenes stand them upright.
    placement = {"placement": "upright"} if "Tripod" in env_id else {}
    return gym.make(
        env_id,
        **{**QUICK, "objects": ("tennis_ball", "soda_can", "tea_box"), **placement, **kwargs},
    )


def test_ids_registered_and_makeable_without_import() -> None:
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", **QUICK)
    assert isinstance(env.unwrapped, shapegrasp_env.envs.TableEnv)
    env.close()
    env.close()  # closing twice is fine


def test_spaces_follow_the_contract() -> None:
    env = make(slots_per_strategy=2)
    k = len(STRATEGIES) * 2
    assert env.action_space == gym.spaces.Discrete(k + 1)
    space = env.observation_space
    assert space["depth"].shape == (240, 320) and space["depth"].dtype == np.float32
    assert space["candidates"].shape == (k, len(CANDIDATE_FEATURES))
    assert (
        np.isfinite(space["candidates"].low).all() and np.isfinite(space["candidates"].high).all()
    )
    assert space["action_mask"].shape == (k + 1,) and space["action_mask"].dtype == np.int8
    assert env.unwrapped.candidate_features == CANDIDATE_FEATURES
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker(env_id: str) -> None:
    from gymnasium.utils.env_checker import check_env

    kwargs = {"clutter_objects": 2, "max_attempts": 2} if "Clutter" in env_id else {}
    env = make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_env_checker(env_id: str) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    kwargs = {"clutter_objects": 2, "max_attempts": 2} if "Clutter" in env_id else {}
    env = make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3 warns that Dict obs with images need a custom policy
        sb3_checker.check_env(env.unwrapped, warn=True)
    env.close()


def _rollout(env: gym.Env, seed: int, actions_from_mask: int = 2):
    obs, info = env.reset(seed=seed)
    trace = [(obs, info)]
    for _ in range(actions_from_mask):
        valid = np.flatnonzero(env.unwrapped.action_masks())
        action = int(valid[0])  # a grasp if any slot is filled, else next viewpoint
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return trace


def _assert_same(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            _assert_same(a[key], b[key])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b  # StageTimings compare by stage names, not by wall-clock milliseconds


def test_same_seed_same_episode_different_seed_differs() -> None:
    env = make()
    first, second = _rollout(env, seed=7), _rollout(env, seed=7)
    _assert_same(first, second)
    other = _rollout(env, seed=8)
    depth_same = np.array_equal(first[0][0]["depth"], other[0][0]["depth"])
    assert not depth_same
    env.close()


def test_reset_options_choose_object_and_viewpoint() -> None:
    env = make()
    _, info = env.reset(
        seed=0, options={"object": "soda_can", "placement": "upright", "viewpoint": 2}
    )
    assert info["objects"] == ["soda_can"] and info["viewpoint"] == 2
    with pytest.raises(ValueError, match="not in this env's object set"):
        env.reset(seed=0, options={"object": "no_such_thing"})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"colour": "red"})
    env.close()


def test_masks_empty_slot_and_out_of_space_actions() -> None:
    env = make(objects=("tennis_ball",))
    obs, _ = env.reset(seed=0, options={"placement": "upright"})
    mask = env.unwrapped.action_masks()
    assert mask.dtype == bool and mask[-1]
    np.testing.assert_array_equal(mask, obs["action_mask"].astype(bool))
    # Rows of empty slots are zeros; filled slots have valid = 1.
    valid_col = CANDIDATE_FEATURES.index("valid")
    np.testing.assert_array_equal(obs["candidates"][:, valid_col], mask[:-1].astype(np.float32))
    assert not obs["candidates"][~mask[:-1]].any()
    for bad in (-1, env.action_space.n, 2.5, "x"):
        with pytest.raises(ValueError):
            env.step(bad)
    empty = int(np.flatnonzero(~mask)[0])
    _, reward, terminated, truncated, info = env.step(empty)
    assert info["invalid_action"] is True and reward == 0.0 and terminated and not truncated
    env.close()


def test_next_viewpoint_moves_the_sensor_and_truncates_after_the_last() -> None:
    env = make(n_viewpoints=3)
    obs, info = env.reset(seed=3)
    nxt = env.action_space.n - 1
    depths = [obs["depth"]]
    for expected_viewpoint in (1, 2):
        obs, reward, terminated, truncated, info = env.step(nxt)
        assert info["viewpoint"] == expected_viewpoint and not (terminated or truncated)
        assert reward == 0.0
        depths.append(obs["depth"])
    both = (depths[0] > 0) & (depths[1] > 0)
    assert np.abs(depths[0][both] - depths[1][both]).mean() > 0.02  # a different view, not noise
    _, _, terminated, truncated, _ = env.step(nxt)
    assert truncated and not terminated
    env.close()


def test_depth_render_mode_returns_the_sensor_image() -> None:
    env = make(render_mode="depth_array")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(env.render(), obs["depth"])
    env.close()


def test_bad_kwargs_are_named() -> None:
    from shapegrasp_env.config import ConfigError

    with pytest.raises(ConfigError, match="observe_seconds"):
        gym.make("ShapeGrasp-Table-v0", observe_seconds=1.0)
    with pytest.raises(ConfigError, match=r"perception\.refine\.enable\b"):
        gym.make("ShapeGrasp-Table-v0", perception={"refine": {"enable": False}})


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def test_200_resets_keep_memory_flat() -> None:
    env = make()
    for seed in range(20):
        env.reset(seed=seed)
    gc.collect()
    before = _rss_mb()
    for seed in range(20, 200):
        env.reset(seed=seed)
    gc.collect()
    assert _rss_mb() - before < 10.0
    env.close()


@pytest.mark.gl
def test_rgb_array_renders_the_scene_camera(no_gl_context) -> None:
    env = make(render_mode="rgb_array", render_width=160, render_height=120)
    env.reset(seed=0)
    try:
        image = env.render()
    except RuntimeError as exc:  # no OpenGL context here: the error must say how to get one
        assert "MUJOCO_GL" in str(exc)
        no_gl_context(exc)
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 5  # a scene, not a blank frame
    env.close()


def test_async_vector_env_runs_episodes_in_worker_processes() -> None:
    from gymnasium.vector import AsyncVectorEnv

    def factory():
        return make()

    envs = AsyncVectorEnv([factory, factory], context="spawn")
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs["depth"].shape == (2, 240, 320)
        assert not np.array_equal(obs["depth"][0], obs["depth"][1])
        nxt = envs.single_action_space.n - 1
        obs, reward, terminated, truncated, _ = envs.step(np.array([nxt, nxt]))
        np.testing.assert_array_equal(reward, [0.0, 0.0])
    finally:
        envs.close()


def test_sb3_subproc_vec_env_steps() -> None:
    vec_env = pytest.importorskip("stable_baselines3.common.vec_env")
    envs = vec_env.SubprocVecEnv([make, make], start_method="spawn")
    try:
        obs = envs.reset()
        assert obs["candidates"].shape[0] == 2
        nxt = envs.action_space.n - 1
        envs.step(np.array([nxt, nxt]))
    finally:
        envs.close()


def test_unreachable_viewpoints_are_skipped_and_reported() -> None:
    """On the tripod a softball's first two viewpoints are out of the arm's reach: the env
    says so and observes from the first one it reaches, from exactly that pose."""
    env = gym.make("ShapeGrasp-Tripod-v0", **QUICK, objects=("softball",))
    _, info = env.reset(seed=0, options={"placement": "upright"})
    assert info["skipped_viewpoints"] == [0, 1] and info["viewpoint"] == 2
    assert not info["unreachable_viewpoint"]
    env_u = env.unwrapped
    asked = env_u._viewpoints[2][:3, 3]
    taken = env_u._frame.world_T_camera[:3, 3]
    assert np.linalg.norm(asked - taken) < 0.01
    env.close()


def test_clutter_lays_out_five_objects_apart_on_the_table() -> None:
    """Every seed lays out five objects that come to rest on the table, apart from each other
    (objects may tip against a neighbour while settling: the paper's clutter touches too)."""
    env = gym.make("ShapeGrasp-Clutter-v0", **QUICK)
    (x_lo, x_hi), (y_lo, y_hi) = shapegrasp_env.sim.scene.TABLE_EXTENT_XY
    for seed in range(8):
        _, info = env.reset(seed=seed)
        scene = env.unwrapped._scene
        assert len(info["objects"]) == 5 and info["objects_remaining"] == 5
        centres = np.array([scene.object_pos(body) for body in scene.object_bodies])
        assert (centres[:, 2] > shapegrasp_env.sim.scene.TABLE_TOP_Z).all(), (seed, centres)
        assert ((centres[:, 0] > x_lo) & (centres[:, 0] < x_hi)).all()
        assert ((centres[:, 1] > y_lo) & (centres[:, 1] < y_hi)).all()
        gaps = np.linalg.norm(centres[:, None, :2] - centres[None, :, :2], axis=-1)
        assert gaps[np.triu_indices(5, 1)].min() > 0.03, (seed, gaps)
    env.close()
