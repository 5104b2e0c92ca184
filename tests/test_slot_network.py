"""The slot-shared network: one scorer for every slot, masks respected, it learns from replay,
and its model loads with plain sb3-contrib on the env's own observation."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml

pytest.importorskip("sb3_contrib")

from synthetic_collection import K, random_table, write_collection  # noqa: E402

from policies.slot_network import SlotSharedHead, TableExtractor  # noqa: E402
from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES  # noqa: E402
from shapegrasp_env.envs.replay import ReplayEnv  # noqa: E402
from shapegrasp_env.evaluation.collection import load_collection  # noqa: E402
from shapegrasp_env.evaluation.replay_eval import replay_success  # noqa: E402
from shapegrasp_env.evaluation.train_cli import main as train_main  # noqa: E402

F = len(CANDIDATE_FEATURES)
ROOT = Path(__file__).resolve().parents[1]


def _features(tables: list[tuple[np.ndarray, np.ndarray]]) -> th.Tensor:
    rows = [np.concatenate([t.reshape(-1), m.astype(np.float32)]) for t, m in tables]
    return th.as_tensor(np.stack(rows))


def test_permuting_slots_permutes_their_logits_and_leaves_the_rest() -> None:
    th.manual_seed(0)
    head = SlotSharedHead(K, F, hidden=16)
    rng = np.random.default_rng(0)
    table, mask, _ = random_table(rng, 5, 1)
    perm = rng.permutation(K)
    logits = head.forward_actor(_features([(table, mask)]))[0]
    permuted_mask = np.concatenate([mask[:K][perm], mask[K:]])
    permuted = head.forward_actor(_features([(table[perm], permuted_mask)]))[0]
    th.testing.assert_close(permuted[:K], logits[:K][perm])
    th.testing.assert_close(permuted[K], logits[K])  # next viewpoint: from the pooled context


def test_empty_slots_do_not_change_the_valid_slots_scores() -> None:
    th.manual_seed(0)
    head = SlotSharedHead(K, F, hidden=16)
    table, mask, _ = random_table(np.random.default_rng(1), 4, 1)
    noisy = table.copy()
    empty = np.flatnonzero(mask[:K] == 0)
    noisy[empty] = np.random.default_rng(2).uniform(0, 1, (len(empty), F))
    a = head.forward_actor(_features([(table, mask)]))[0]
    b = head.forward_actor(_features([(noisy, mask)]))[0]
    valid = np.flatnonzero(mask)
    th.testing.assert_close(a[valid], b[valid])
    va = head.forward_critic(_features([(table, mask)]))
    vb = head.forward_critic(_features([(noisy, mask)]))
    th.testing.assert_close(va, vb)


def test_the_extractor_ignores_depth() -> None:
    from gymnasium import spaces

    space = spaces.Dict({"depth": spaces.Box(0, 4, (24, 32), np.float32),
                         "candidates": spaces.Box(-1, 1, (K, F), np.float32),
                         "action_mask": spaces.Box(0, 1, (K + 1,), np.int8)})
    extractor = TableExtractor(space)
    obs = {k: th.as_tensor(v[None]) for k, v in space.sample().items()}
    other = {**obs, "depth": obs["depth"] * 0 + 1}
    th.testing.assert_close(extractor(obs), extractor(other))
    assert extractor.features_dim == K * F + K + 1


def _train_on_synthetic(root: Path, preset: str, top: dict, section: str,
                        algorithm: dict) -> tuple[Path, Path]:
    """``train.py`` with ``configs/PRESET`` shortened by the overrides (``top`` keys, and
    ``algorithm`` in its ``section``) on the synthetic collection: (run folder, data)."""
    data = write_collection(root / "data", n_episodes=240, n_objects=12, seed=0)
    config = yaml.safe_load((ROOT / "configs" / preset).read_text())
    config.update(data=str(data), **top)
    config[section].update(algorithm)
    path = root / "config.yaml"
    path.write_text(yaml.safe_dump(config))
    out = root / "run"
    assert train_main(["--config", str(path), "--out", str(out)]) == 0
    return out, data


def _run_fresh(script: str, cwd: Path) -> str:
    """``script`` in a fresh Python process (nothing of this one imported); its stdout, which
    starts with the loaded policy's module."""
    result = subprocess.run([sys.executable, "-c", script], cwd=cwd, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.startswith("policies.slot_network ")
    return result.stdout


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    """A short replay training run on the synthetic collection (success iff inlier_ratio > 0.5,
    the descriptor score independent of it)."""
    return _train_on_synthetic(
        tmp_path_factory.mktemp("replay"), "train_replay.yaml",
        dict(timesteps=1536, n_envs=2, eval_freq=512, checkpoint_freq=1536),
        "ppo", dict(n_steps=128, batch_size=64))


def test_replay_training_learns_to_pick_the_slot_that_held(trained) -> None:
    out, data = trained
    record = json.loads((out / "training.json").read_text())
    validation = record["validation"]
    final = validation["learned"][-1]["success_rate"]
    # the descriptor chooses by a score that carries no information here: near chance
    assert validation["descriptor_success_rate"] < 0.6
    assert final > validation["descriptor_success_rate"] + 0.2, validation
    # held-out tables drawn fresh: the trained model prefers the slot whose outcome is 1
    from sb3_contrib import MaskablePPO

    model = MaskablePPO.load(str(out / "model.zip"), device="cpu")
    test = load_collection(write_collection(out.parent / "test", n_episodes=60, n_objects=4,
                                            seed=99))
    result = replay_success(model, ReplayEnv(test))
    assert result["success_rate"] > 0.6, result
    # replay: no physics; per CPU second, so a busy machine does not fail it
    assert record["steps_per_cpu_s"] > 200


def test_plain_sb3_contrib_loads_the_model_in_a_fresh_process(trained, tmp_path) -> None:
    out, _ = trained
    script = (
        "import gymnasium as gym, numpy as np\n"
        "from sb3_contrib import MaskablePPO\n"
        f"model = MaskablePPO.load({str(out / 'model.zip')!r}, device='cpu')\n"
        "env = gym.make('shapegrasp_env:ShapeGrasp-Table-v0', fast=True, hold_s=1.0,\n"
        "               objects=('tea_box',))\n"
        "obs, _ = env.reset(seed=0)\n"
        "mask = env.unwrapped.action_masks()\n"
        "action, _ = model.predict(obs, action_masks=mask, deterministic=True)\n"
        "assert mask[int(action)]\n"
        "print(type(model.policy).__module__, int(action))\n"
    )
    _run_fresh(script, tmp_path)


def test_dqn_q_values_of_ruled_out_actions_are_constant_and_lowest() -> None:
    """The masked Q head: empty slots get EMPTY_SLOT_Q (no gradient) whatever the weights."""
    from policies.slot_network import EMPTY_SLOT_Q, SlotSharedQ

    rng = np.random.default_rng(3)
    net = SlotSharedQ(K, F, 16, th.nn.ReLU)
    features = _features([random_table(rng, 3, 1)[:2] for _ in range(4)])
    q = net(features)
    empty = features[:, K * F:] < 0.5
    assert empty.any() and th.all(q[empty] == EMPTY_SLOT_Q)
    assert th.all(q[~empty] > EMPTY_SLOT_Q)  # a fresh net's Q-values are near 0
    q[empty].sum().backward()
    assert all(p.grad is None or th.all(p.grad == 0) for p in net.parameters())


@pytest.fixture(scope="module")
def trained_dqn(tmp_path_factory) -> tuple[Path, Path]:
    """The DQN preset, shortened, on the same synthetic collection as ``trained``."""
    return _train_on_synthetic(
        tmp_path_factory.mktemp("replay_dqn"), "train_replay_dqn.yaml",
        dict(timesteps=3072, n_envs=4, eval_freq=1024, checkpoint_freq=3072),
        "dqn", dict(learning_starts=256, target_update_interval=256, buffer_size=4096,
                    batch_size=64, exploration_fraction=0.2))


def test_dqn_replay_training_learns_to_pick_the_slot_that_held(trained_dqn) -> None:
    out, _ = trained_dqn
    validation = json.loads((out / "training.json").read_text())["validation"]
    assert validation["descriptor_success_rate"] < 0.6
    assert validation["learned"][-1]["success_rate"] > validation["descriptor_success_rate"] + 0.2
    from stable_baselines3 import DQN

    from policies.learned import MaskedPredictor

    model = DQN.load(str(out / "model.zip"), device="cpu")
    test = load_collection(write_collection(out.parent / "test", n_episodes=60, n_objects=4,
                                            seed=99))
    result = replay_success(MaskedPredictor(model), ReplayEnv(test))
    assert result["success_rate"] > 0.6, result
    assert result["grasps"] == sum(s["grasps"] for s in result["per_strategy"].values())


def test_a_dqn_loads_without_its_training_replay_buffer(trained_dqn, tmp_path) -> None:
    """``DQN.load`` builds an empty replay buffer of the saved size over the saved observation
    space (the 240x320 depth image: ~300 kB a transition; the preset's 100,000 are ~29 GiB,
    refused on a 24 GB machine). Saved models carry a one-transition buffer, and
    ``make_policy`` loads a zip saved the old way (training size kept) with one too."""
    import gymnasium as gym
    from stable_baselines3 import DQN

    from policies import make_policy

    out, _ = trained_dqn
    model = DQN.load(str(out / "model.zip"), device="cpu")
    assert model.replay_buffer.buffer_size == 1
    old_style = tmp_path / "old_style.zip"
    model.buffer_size = 10**6  # ~600 GiB of depth images, had it been allocated
    model.save(str(old_style))
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True)
    policy = make_policy("learned", env.unwrapped, model=str(old_style))
    assert policy.model.replay_buffer.buffer_size == 1
    env.close()


def test_a_dqn_run_resumes_with_its_configured_replay_buffer(trained_dqn, tmp_path,
                                                              monkeypatch) -> None:
    """``--resume`` of a DQN run loads the one-transition zip with the config's buffer size
    again (4096 here), and trains on to the new total."""
    import shutil

    from stable_baselines3 import DQN

    out, _ = trained_dqn
    run = tmp_path / "run"
    shutil.copytree(out, run)
    sizes = []
    learn = DQN.learn

    def spy(self, *args, **kwargs):
        sizes.append(self.replay_buffer.buffer_size * self.replay_buffer.n_envs)
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(DQN, "learn", spy)
    config = out.parent / "config.yaml"
    assert train_main(["--config", str(config), "--out", str(run), "--resume",
                       "--timesteps", "4096"]) == 0
    assert sizes == [4096]
    assert json.loads((run / "training.json").read_text())["timesteps"] >= 4096


def test_plain_sb3_dqn_loads_and_never_picks_an_empty_slot(trained_dqn, tmp_path) -> None:
    """``DQN.load(path).predict(obs, deterministic=True)`` on gym.make's own observation, and
    evaluate's ``--policy learned --model`` loads the DQN zip by itself."""
    out, _ = trained_dqn
    script = (
        "import gymnasium as gym, numpy as np\n"
        "from stable_baselines3 import DQN\n"
        "from policies import make_policy\n"
        f"model = DQN.load({str(out / 'model.zip')!r}, device='cpu')\n"
        "env = gym.make('shapegrasp_env:ShapeGrasp-Table-v0', fast=True, hold_s=1.0,\n"
        "               objects=('tea_box',))\n"
        "obs, _ = env.reset(seed=0)\n"
        "mask = env.unwrapped.action_masks()\n"
        "action, _ = model.predict(obs, deterministic=True)\n"
        "assert mask[int(action)]\n"
        f"policy = make_policy('learned', env.unwrapped, model={str(out / 'model.zip')!r})\n"
        "same, _ = policy.predict(obs, action_masks=mask)\n"
        "assert int(same) == int(action)\n"
        "print(type(model.policy).__module__, int(action))\n"
    )
    _run_fresh(script, tmp_path)
