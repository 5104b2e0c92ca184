"""The state-restore probe gives exactly what env.step gives, and leaves the episode untouched."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from policies import make_policy
from shapegrasp_env.evaluation.episodes import EpisodeSpec, run_episode
from shapegrasp_env.evaluation.probe import (
    STATE_SPEC,
    filled_slots,
    policy_choice,
    probe_episode,
    probe_table,
    run_slot_trial,
)

ENV_ID = "shapegrasp_env:ShapeGrasp-Table-v0"
# the fast observation and a 1 s hold: the same physics and trial, quicker
QUICK = {"fast": True, "hold_s": 1.0}


@pytest.fixture(scope="module")
def envs():
    probe_env, step_env = gym.make(ENV_ID, **QUICK), gym.make(ENV_ID, **QUICK)
    yield probe_env, step_env
    probe_env.close()
    step_env.close()


def _state(env) -> np.ndarray:
    base = env.unwrapped
    m, d = base._scene.model, base._scene.data
    out = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, out, STATE_SPEC)
    return out


def test_every_probed_slot_matches_env_step_on_a_fresh_reset(envs) -> None:
    probe_env, step_env = envs
    outcomes = []
    for seed in (0, 1, 3):
        obs, _ = probe_env.reset(seed=seed)
        trials = probe_table(probe_env)
        assert [t.slot for t in trials] == list(np.flatnonzero(obs["action_mask"][:-1]))
        for trial in trials:
            np.testing.assert_array_equal(trial.features, obs["candidates"][trial.slot])
            step_env.reset(seed=seed)
            _, reward, terminated, _, info = step_env.step(trial.slot)
            out = info["outcome"]
            assert (trial.success, trial.reason) == (out["success"], out["reason"]), (seed, trial)
            assert reward == float(trial.success)
            # bit-identical: the restored state is the observation's, derived quantities included
            assert trial.lift_height == out["lift_height"]
            assert trial.sim_time == out["sim_time"]
            assert trial.strategy == out["strategy"] and trial.score == out["score"]
            outcomes.append(trial.success)
    assert any(outcomes) and not all(outcomes), "the seeds should give holds and failures"


def test_probing_leaves_the_state_and_the_rest_of_the_episode_unchanged(envs) -> None:
    probe_env, step_env = envs
    probe_env.reset(seed=1)
    before = _state(probe_env)
    rng_before = probe_env.unwrapped.np_random.bit_generator.state
    trials = probe_table(probe_env)
    assert len(trials) >= 3
    np.testing.assert_array_equal(_state(probe_env), before)
    assert probe_env.unwrapped.np_random.bit_generator.state == rng_before
    probed_next = probe_env.step(probe_env.unwrapped.next_viewpoint_action)
    step_env.reset(seed=1)
    plain_next = step_env.step(step_env.unwrapped.next_viewpoint_action)
    for key in ("candidates", "action_mask", "depth"):
        np.testing.assert_array_equal(probed_next[0][key], plain_next[0][key])
    assert probed_next[4]["sim_time"] == plain_next[4]["sim_time"]


def test_policy_choice_on_probed_tables_is_what_the_evaluation_loop_executes() -> None:
    env_a = gym.make(ENV_ID, n_viewpoints=3, **QUICK)
    env_b = gym.make(ENV_ID, n_viewpoints=3, **QUICK)
    policy = make_policy("descriptor", env_a, threshold=0.5)
    try:
        # seed 22: at threshold 0.5, with the approach rule, the descriptor moves on twice and
        # grasps at the last viewpoint
        for seed in (11, 22):
            episode = probe_episode(env_a, seed)
            assert len(episode.tables) == 3 and episode.truncated_after_last
            choice = policy_choice(policy, episode)
            record = run_episode(env_b, policy, EpisodeSpec(0, seed), "table")
            grasps = [d for d in record["decisions"] if d["kind"] == "grasp"]
            assert choice is not None and len(grasps) == 1
            table, trial = choice
            assert (table.viewpoint, trial.slot) == (grasps[0]["viewpoint"], grasps[0]["action"])
            assert (trial.success, trial.reason) == (grasps[0]["success"], grasps[0]["reason"])
            assert trial.lift_height == grasps[0]["lift_height"]
            if seed == 22:
                assert table.step == 2
    finally:
        env_a.close()
        env_b.close()


def test_bad_slots_and_unreset_envs_are_errors(envs) -> None:
    probe_env, _ = envs
    with gym.make(ENV_ID, **QUICK) as fresh, pytest.raises(RuntimeError, match="reset"):
        probe_table(fresh)
    obs, _ = probe_env.reset(seed=0)
    empty = int(np.flatnonzero(obs["action_mask"][:-1] == 0)[0])
    with pytest.raises(ValueError, match=f"slot {empty} is empty"):
        run_slot_trial(probe_env, empty)
    with pytest.raises(ValueError, match="slot must be in"):
        run_slot_trial(probe_env, 99)
    assert filled_slots(probe_env) == list(np.flatnonzero(obs["action_mask"][:-1]))
