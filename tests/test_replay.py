"""The replay env: recorded outcomes and paths, the real env's spaces, determinism."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from synthetic_collection import write_collection

from policies import make_policy
from shapegrasp_env.envs.replay import ReplayEnv, split_by_object
from shapegrasp_env.evaluation.collection import load_collection


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return load_collection(write_collection(tmp_path_factory.mktemp("collection")))


def test_slots_pay_their_recorded_outcome_and_next_viewpoint_follows_the_path(data) -> None:
    env = ReplayEnv(data)
    for position in env.episodes[:10]:
        start = int(data["episode_table_start"][position])
        n = int(data["episode_n_tables"][position])
        # every recorded slot of the first table pays exactly what its trial gave
        rows = np.flatnonzero(data["table"] == start)
        for r in rows:
            obs, _ = env.reset(options={"episode": int(position)})
            assert np.array_equal(obs["candidates"], data["table_features"][start])
            _, reward, terminated, truncated, info = env.step(int(data["slot"][r]))
            assert reward == float(data["success"][r]) and terminated and not truncated
            assert info["outcome"]["success"] == bool(data["success"][r])
        # "next viewpoint" walks the recorded tables in order, truncating after the last
        obs, _ = env.reset(options={"episode": int(position)})
        for step in range(1, n + 1):
            obs, reward, terminated, truncated, _ = env.step(env.next_viewpoint_action)
            assert reward == 0.0 and not terminated
            if step < n:
                assert not truncated
                assert np.array_equal(obs["candidates"], data["table_features"][start + step])
                assert np.array_equal(env.action_masks(), data["table_mask"][start + step] == 1)
            else:
                assert truncated
        # an empty slot is a failed attempt, as in the real env
        obs, _ = env.reset(options={"episode": int(position)})
        empty = int(np.flatnonzero(obs["action_mask"] == 0)[0])
        _, reward, terminated, _, info = env.step(empty)
        assert reward == 0.0 and terminated and info["invalid_action"]


def test_observation_space_is_the_real_envs_and_passes_the_env_checker(data) -> None:
    real = gym.make("ShapeGrasp-Table-v0", fast=True)
    env = ReplayEnv(data)
    assert env.observation_space == real.observation_space
    assert env.action_space == real.action_space
    assert env.candidate_features == real.unwrapped.candidate_features
    real.close()
    check_env(env, skip_render_check=True)


def test_the_same_seed_replays_the_same_episodes(data) -> None:
    def run(seed: int) -> list:
        env = ReplayEnv(data)
        rng = np.random.default_rng(0)
        trace = []
        obs, info = env.reset(seed=seed)
        for _ in range(200):
            valid = np.flatnonzero(env.action_masks())
            action = int(rng.choice(valid))
            obs, reward, terminated, truncated, info = env.step(action)
            trace.append((info["replay_episode"], action, reward))
            if terminated or truncated:
                obs, info = env.reset()
        return trace

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_validation_split_holds_out_whole_objects(data) -> None:
    train, val = split_by_object(data, 0.25, seed=0)
    objects = data["episode_object"]
    assert set(objects[train]) and set(objects[val])
    assert not set(objects[train]) & set(objects[val])
    assert len(train) + len(val) == len(data["episode_index"])
    assert len(set(objects[val])) == 2  # 25 % of 8 objects
    assert np.array_equal(split_by_object(data, 0.25, seed=0)[1], val)


def test_random_valid_steps_pay_only_recorded_outcomes(data) -> None:
    # (the speed is scripts/benchmark.py replay's: no timing here)
    env = ReplayEnv(data)
    _, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    recorded = {(int(t), int(s)): bool(ok) for t, s, ok in
                zip(data["table"], data["slot"], data["success"], strict=True)}
    episodes = 0
    for _ in range(3000):
        table = info["table"]
        action = int(rng.choice(np.flatnonzero(env.action_masks())))
        _, reward, terminated, truncated, info = env.step(action)
        if action < env.next_viewpoint_action:
            assert terminated and reward == float(recorded[(table, action)])
        else:
            assert reward == 0.0 and not terminated
        if terminated or truncated:
            episodes += 1
            _, info = env.reset()
    assert episodes > 500


def test_a_collection_of_other_features_is_refused(data) -> None:
    other = dict(data)
    other["candidate_features"] = data["candidate_features"][:-1]
    with pytest.raises(ValueError, match="candidate features differ"):
        ReplayEnv(other)
    with pytest.raises(ValueError, match="not one this env replays"):
        ReplayEnv(data, episodes=[0, 1]).reset(options={"episode": 5})


def test_the_vectorized_replay_pays_the_same_outcomes_and_is_seeded(data) -> None:
    from shapegrasp_env.evaluation.replay_vec_env import ReplayVecEnv

    source = ReplayEnv(data)
    k = source.n_slots

    def run(seed: int) -> list:
        vec = ReplayVecEnv(source, 4)
        vec.seed(seed)
        obs = vec.reset()
        rng = np.random.default_rng(1)
        trace = []
        for _ in range(300):
            tables = vec.current_tables
            assert np.array_equal(obs["candidates"], source.features[tables])
            masks = np.stack(vec.env_method("action_masks"))
            assert np.array_equal(masks, source.masks[tables] == 1)
            actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
            obs, rewards, dones, infos = vec.step(actions)
            for i, (t, a) in enumerate(zip(tables, actions, strict=True)):
                if a < k:  # a grasp: the recorded outcome, the episode ends
                    assert rewards[i] == float(source.outcomes[t, a] == 1) and dones[i]
                    assert infos[i]["outcome"]["success"] == bool(rewards[i])
                else:  # next viewpoint: the recorded next table, or the end after the last
                    assert rewards[i] == 0.0 and dones[i] == (source.next_tables[t] < 0)
                if dones[i]:
                    assert np.array_equal(infos[i]["terminal_observation"]["candidates"],
                                          source.features[t])
                    assert not infos[i]["TimeLimit.truncated"]  # nothing to bootstrap after
            trace.append((tables.tolist(), actions.tolist()))
        return trace

    assert run(5) == run(5)
    assert run(5) != run(6)


def test_a_policy_that_knows_the_outcomes_reaches_the_ceiling(data, capsys) -> None:
    from shapegrasp_env.evaluation.replay_eval import main, oracle_success, replay_success

    env = ReplayEnv(data)

    class Knows:
        """Grasps a slot that held at this table if there is one, else moves on."""

        def predict(self, obs, action_masks=None, deterministic=True):
            table = int(np.flatnonzero((env.features == obs["candidates"]).all(axis=(1, 2)))[0])
            held = np.flatnonzero(env.outcomes[table] == 1)
            return (int(held[0]) if held.size else env.next_viewpoint_action), None

    ceiling = oracle_success(env)
    assert 0.5 < ceiling < 1.0
    result = replay_success(Knows(), env)
    assert result["success_rate"] == ceiling and result["episodes"] == len(env.episodes)
    assert result["grasps"] == result["successes"]  # it never grasps a slot that failed
    descriptor = replay_success(make_policy("descriptor", env), env)
    assert descriptor["success_rate"] <= ceiling
    assert main(["--data", "/nonexistent/collection"]) == 2
    assert "no run.json" in capsys.readouterr().err


def test_collection_replay_takes_the_scripted_policies_settings(data) -> None:
    from shapegrasp_env.evaluation.replay_eval import compare_on_collection, replay_success

    env = ReplayEnv(data)
    rule = compare_on_collection(data)["descriptor"]
    paper = compare_on_collection(data, max_tilt_deg=180.0)["descriptor"]
    strict = compare_on_collection(data, threshold=1.0)["descriptor"]
    assert rule == replay_success(make_policy("descriptor", env), env)
    assert paper == replay_success(make_policy("descriptor", env, max_tilt_deg=180.0), env)
    assert strict["grasps"] == 0  # no score reaches 1 (uniform in [0, 1))
    # the synthetic approaches are uniform: the rule keeps fewer, so it moves on more often
    assert rule["next_viewpoint_steps"] > paper["next_viewpoint_steps"]
