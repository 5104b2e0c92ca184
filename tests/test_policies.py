"""Policies: valid actions under the mask on real observations, and each policy's choice rule."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import policies
from policies import POLICY_NAMES, make_policy
from policies.base import SlotLayout
from policies.scripted import (
    DEFAULT_MAX_TILT_DEG,
    DEFAULT_THRESHOLD,
    RandomValidPolicy,
    descriptor_policy,
    strategy_policy,
)
from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, STRATEGIES

QUICK = {"fast": True, "hold_s": 1.0}
OBJECTS = ("tennis_ball", "soda_can", "tea_box", "plate", "mug")
SCRIPTED = [n for n in POLICY_NAMES if n != "learned"]
LAYOUT = SlotLayout(slots_per_strategy=3, features=CANDIDATE_FEATURES)
SCORE = CANDIDATE_FEATURES.index("score")
APPROACH_Z = CANDIDATE_FEATURES.index("approach_z")


@pytest.fixture(scope="module")
def env():
    env = gym.make("ShapeGrasp-Table-v0", **QUICK, objects=OBJECTS)
    yield env
    env.close()


@pytest.fixture(scope="module")
def observations(env):
    """Real observations (first views of seeded episodes), with their masks."""
    out = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        out.append((obs, env.unwrapped.action_masks()))
    return out


def table(scores: dict[int, float], approach_z: dict[int, float] | None = None
          ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """A synthetic observation with the given slot -> score filled, every pre-grasp approached
    straight down unless ``approach_z`` gives its approach's world z."""
    cand = np.zeros((LAYOUT.n_slots, len(CANDIDATE_FEATURES)), np.float32)
    mask = np.zeros(LAYOUT.n_slots + 1, np.int8)
    mask[-1] = 1
    for slot, score in scores.items():
        cand[slot, 0], cand[slot, SCORE] = 1.0, score
        cand[slot, APPROACH_Z] = (approach_z or {}).get(slot, -1.0)
        mask[slot] = 1
    return {"candidates": cand, "action_mask": mask}, mask.astype(bool)


@pytest.mark.parametrize("name", SCRIPTED)
def test_scripted_policies_choose_only_valid_actions_on_real_observations(
    env, observations, name
) -> None:
    policy = make_policy(name, env, rng=np.random.default_rng(0))
    filled = 0
    for obs, mask in observations:
        filled += int(mask[:-1].sum())
        for trial_mask in (mask, _drop_best_slots(mask)):
            action, state = policy.predict(obs, action_masks=trial_mask)
            assert state is None and np.asarray(action).shape == ()
            assert trial_mask[int(action)], f"{name} chose masked action {action}"
        batch = {k: np.stack([v, v]) for k, v in obs.items()}
        actions, _ = policy.predict(batch, action_masks=np.stack([mask, mask]))
        assert actions.shape == (2,) and all(mask[a] for a in actions)
    assert filled > 0, "the real observations had no candidate at all"


def _drop_best_slots(mask: np.ndarray) -> np.ndarray:
    """The mask with every strategy's best slot switched off, as a caller could pass it."""
    out = mask.copy()
    out[[i * LAYOUT.slots_per_strategy for i in range(len(STRATEGIES))]] = False
    return out


def test_descriptor_takes_the_best_descriptor_score_above_the_threshold() -> None:
    policy = descriptor_policy(LAYOUT, threshold=0.5)
    obs, mask = table({0: 0.6, 3: 0.9, 6: 0.7, 12: 1.0})  # 12: centroid, not a descriptor
    assert int(policy.predict(obs)[0]) == 3
    mask[3] = False  # the best cylinder is masked out by the caller: next best is the box
    assert int(policy.predict(obs, action_masks=mask)[0]) == 6
    obs, _ = table({0: 0.4, 9: 0.49, 12: 1.0})
    assert int(policy.predict(obs)[0]) == LAYOUT.next_viewpoint  # nothing passes 0.5
    obs, _ = table({})
    assert int(policy.predict(obs)[0]) == LAYOUT.next_viewpoint


def test_descriptor_on_a_table_takes_only_approaches_from_above() -> None:
    tilt = np.radians(DEFAULT_MAX_TILT_DEG)
    steep, oblique = -np.cos(tilt - 0.01), -np.cos(tilt + 0.01)  # just inside / outside
    obs, _ = table({0: 0.9, 3: 0.6, 6: 0.4}, approach_z={0: oblique, 3: steep, 6: -1.0})
    assert int(descriptor_policy(LAYOUT).predict(obs)[0]) == 3
    assert int(descriptor_policy(LAYOUT, max_tilt_deg=None).predict(obs)[0]) == 0  # the paper's
    obs, _ = table({0: 0.9, 4: 0.8, 12: 1.0}, approach_z={0: oblique, 4: 0.0, 12: 0.0})
    assert int(descriptor_policy(LAYOUT).predict(obs)[0]) == LAYOUT.next_viewpoint
    last_view = {k: v.copy() for k, v in obs.items()}
    last_view["candidates"][:, CANDIDATE_FEATURES.index("viewpoint")] = 1.0
    assert int(descriptor_policy(LAYOUT).predict(last_view)[0]) == 0  # any grasp beats none
    # single strategies and the centroid baseline keep every approach
    assert int(strategy_policy(LAYOUT, "sphere").predict(obs)[0]) == 0
    assert int(strategy_policy(LAYOUT, "centroid").predict(obs)[0]) == 12
    with pytest.raises(ValueError, match="max_tilt_deg"):
        descriptor_policy(LAYOUT, max_tilt_deg=-5.0)


def test_descriptor_keeps_every_approach_where_there_is_no_table() -> None:
    table_env = gym.make("ShapeGrasp-Table-v0", **QUICK, objects=OBJECTS[:1])
    tripod_env = gym.make("ShapeGrasp-Tripod-v0", **QUICK, objects=OBJECTS[:1])
    try:
        assert make_policy("descriptor", table_env).max_tilt_deg == DEFAULT_MAX_TILT_DEG
        assert make_policy("descriptor", tripod_env).max_tilt_deg is None
        assert make_policy("descriptor", table_env, max_tilt_deg=180).max_tilt_deg == 180
        with pytest.raises(ValueError, match="max_tilt_deg is the descriptor's"):
            make_policy("centroid", table_env, max_tilt_deg=18)
    finally:
        table_env.close()
        tripod_env.close()


def test_single_strategy_and_centroid_policies_stay_in_their_slots() -> None:
    obs, _ = table({0: 0.95, 4: 0.8, 5: 0.85, 9: 0.3, 12: 1.0})
    assert int(strategy_policy(LAYOUT, "sphere").predict(obs)[0]) == 0
    assert int(strategy_policy(LAYOUT, "cylinder").predict(obs)[0]) == 5
    assert int(strategy_policy(LAYOUT, "box").predict(obs)[0]) == LAYOUT.next_viewpoint
    assert int(strategy_policy(LAYOUT, "disk", threshold=0.5).predict(obs)[0]) == (
        LAYOUT.next_viewpoint)
    assert int(strategy_policy(LAYOUT, "disk", threshold=0.2).predict(obs)[0]) == 9
    assert int(strategy_policy(LAYOUT, "disk").predict(obs)[0]) == 9  # 0.3 passes 0.05
    assert int(strategy_policy(LAYOUT, "centroid").predict(obs)[0]) == 12


def test_random_policy_is_uniform_over_filled_slots() -> None:
    policy = RandomValidPolicy(LAYOUT, np.random.default_rng(1))
    obs, mask = table({0: 0.9, 4: 0.1, 7: 0.5, 12: 1.0})
    draws = np.array([int(policy.predict(obs)[0]) for _ in range(4000)])
    assert set(draws) == {0, 4, 7, 12}
    freq = np.bincount(draws, minlength=LAYOUT.n_slots + 1)[[0, 4, 7, 12]] / draws.size
    assert np.all(np.abs(freq - 0.25) < 0.03)  # 4 sigma of a binomial(4000, 1/4) share
    empty, _ = table({})
    assert int(policy.predict(empty)[0]) == LAYOUT.next_viewpoint
    policy.reset_episode(7)
    a = [int(policy.predict(obs)[0]) for _ in range(20)]
    policy.reset_episode(7)
    assert a == [int(policy.predict(obs)[0]) for _ in range(20)]


def test_bad_names_thresholds_and_shapes_are_rejected(env, monkeypatch, tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("grasp_everything", env)
    with monkeypatch.context() as patch:  # a checkout without a shipped selector
        patch.setattr(policies, "SHIPPED_MODEL", tmp_path / "none.zip")
        with pytest.raises(FileNotFoundError, match="needs a model file.*--model"):
            make_policy("learned", env)
    with pytest.raises(ValueError, match="threshold"):
        make_policy("descriptor", env, threshold=1.5)
    with pytest.raises(ValueError, match="candidate rows"):
        descriptor_policy(SlotLayout(2, CANDIDATE_FEATURES)).predict(table({})[0])
    assert DEFAULT_THRESHOLD == make_policy("descriptor", env).threshold


def _untrained_model(env, path):
    sb3_contrib = pytest.importorskip("sb3_contrib")
    from policies.learned import CandidateObservation, with_observation_space
    from policies.slot_network import SlotSharedPolicy

    model = sb3_contrib.MaskablePPO(SlotSharedPolicy, CandidateObservation(env), n_steps=16,
                                    batch_size=16, seed=0, device="cpu")
    with_observation_space(model, env.observation_space)  # as train.py saves it
    model.save(str(path))
    return path


def test_learned_policy_acts_validly_and_rejects_a_model_of_other_spaces(
    env, observations, tmp_path, monkeypatch
) -> None:
    path = _untrained_model(env, tmp_path / "model.zip")
    policy = make_policy("learned", env, model=path)  # the CLI's --model
    assert make_policy("learned", env, model_path=path).name == "learned"  # the older name
    with pytest.raises(ValueError, match="give the model once"):
        make_policy("learned", env, model=path, model_path=tmp_path / "other.zip")
    for obs, mask in observations:
        for trial_mask in (mask, _drop_best_slots(mask)):
            action, _ = policy.predict(obs, action_masks=trial_mask)
            assert trial_mask[int(action)]
    other = gym.make("ShapeGrasp-Table-v0", **QUICK, objects=OBJECTS, slots_per_strategy=2)
    with pytest.raises(ValueError, match="does not fit this env"):
        make_policy("learned", other, model_path=path)
    other.close()
    with pytest.raises(FileNotFoundError):
        make_policy("learned", env, model_path=tmp_path / "missing.zip")
    monkeypatch.setattr(policies, "SHIPPED_MODEL", path)  # without --model: the shipped one
    assert make_policy("learned", env).model.num_timesteps == policy.model.num_timesteps


@pytest.mark.slow
def test_descriptor_beats_a_uniformly_random_valid_slot(tmp_path) -> None:
    """The paper's premise: choosing by descriptor score beats picking any candidate.

    Same 150 seeded episodes (same objects, poses and first views) for both policies, full
    trial (10 s hold); one-sided Fisher exact test at 1 %, so chance alone passes it at most
    once in a hundred runs.
    """
    stats = pytest.importorskip("scipy.stats")
    from shapegrasp_env.evaluation.runner import RunSpec, run_episodes, seeded_specs

    env_kwargs = {"fast": True, "objects": ("soda_can", "tea_box", "tennis_ball", "chips_can",
                                            "sugar_box", "wooden_cube")}
    specs = seeded_specs(150, seed=100)
    wins = {}
    for name in ("descriptor", "random"):
        records = run_episodes(RunSpec("table", name, env_kwargs), specs, tmp_path / name,
                               workers=2, progress=False)
        assert not [r for r in records if "error" in r]
        wins[name] = sum(r["success"] for r in records)
    n = len(specs)
    table = [[wins["descriptor"], n - wins["descriptor"]], [wins["random"], n - wins["random"]]]
    p = stats.fisher_exact(table, alternative="greater").pvalue
    assert wins["descriptor"] > wins["random"] and p < 0.01, (wins, p)


def test_the_shipped_selector_fits_the_env_and_acts_validly(env, observations) -> None:
    """policies/models/table_selector.zip: what --policy learned uses without --model. It must
    fit the env's spaces (retrain it when the candidate features change)."""
    pytest.importorskip("sb3_contrib")
    assert policies.SHIPPED_MODEL.is_file(), "--policy learned's default selector is missing"
    from sb3_contrib import MaskablePPO

    policy = make_policy("learned", env)
    plain = MaskablePPO.load(str(policies.SHIPPED_MODEL), device="cpu")
    for obs, mask in observations:
        action, _ = policy.predict(obs, action_masks=mask)
        assert mask[int(action)]
        assert int(plain.predict(obs, action_masks=mask, deterministic=True)[0]) == int(action)
