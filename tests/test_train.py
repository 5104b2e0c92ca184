"""train.py end to end on the fast configuration, and the saved model evaluated by evaluate.py."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("sb3_contrib")

from shapegrasp_env.config import ConfigError, from_mapping  # noqa: E402
from shapegrasp_env.evaluation import evaluate as evaluate_cli  # noqa: E402
from shapegrasp_env.evaluation.train_cli import main as train_main  # noqa: E402
from shapegrasp_env.evaluation.training import (  # noqa: E402
    TrainConfig,
    load_config,
    object_split,
    prepare_out,
)

SMOKE = Path(__file__).resolve().parents[1] / "configs" / "train_smoke.yaml"
STEPS = 128


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("train")
    assert train_main(["--config", str(SMOKE), "--timesteps", str(STEPS), "--out", str(out)]) == 0
    return out


def test_training_writes_model_config_split_checkpoints_logs(trained: Path) -> None:
    assert (trained / "model.zip").stat().st_size > 10_000
    resolved = yaml.safe_load((trained / "config.yaml").read_text())
    config = from_mapping(TrainConfig, resolved)
    assert config == load_config(SMOKE, STEPS)  # the resolved config rebuilds the same run
    split = json.loads((trained / "split.json").read_text())
    assert split["train"]["source"].startswith("procedural:")
    assert split["eval"]["objects"] == ["tennis_ball", "soda_can", "tea_box"]
    assert not set(split["train"]["objects"]) & set(split["eval"]["objects"])
    assert list((trained / "checkpoints").glob("model_*_steps.zip"))
    assert list((trained / "tb").rglob("events.out.tfevents.*"))
    assert (trained / "eval" / "evaluations.npz").exists()
    assert json.loads((trained / "training.json").read_text())["timesteps"] == STEPS


def test_plain_sb3_contrib_predicts_on_the_envs_own_observation(trained: Path) -> None:
    """MaskablePPO.load + predict on what gym.make returns: no wrapper, no KeyError 'depth'."""
    import gymnasium as gym
    from sb3_contrib import MaskablePPO

    model = MaskablePPO.load(str(trained / "model.zip"), device="cpu")
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, hold_s=1.0,
                   objects=("tea_box",))
    obs, _ = env.reset(seed=0)
    assert set(model.observation_space.spaces) == set(obs)
    mask = env.unwrapped.action_masks()
    action, _ = model.predict(obs, action_masks=mask, deterministic=True)
    assert mask[int(action)]
    # the networks ignore depth: the same action whatever the depth image holds
    noisy = {**obs, "depth": np.random.default_rng(0).uniform(0, 2, obs["depth"].shape)
             .astype(np.float32)}
    assert int(model.predict(noisy, action_masks=mask, deterministic=True)[0]) == int(action)
    env.close()


def test_an_existing_run_folder_is_refused_unless_resume_or_force(trained: Path,
                                                                   tmp_path: Path,
                                                                   capsys) -> None:
    before = (trained / "model.zip").stat().st_mtime_ns
    rc = train_main(["--config", str(SMOKE), "--timesteps", str(STEPS), "--out", str(trained)])
    assert rc == 2 and "--resume" in capsys.readouterr().err
    assert (trained / "model.zip").stat().st_mtime_ns == before  # untouched
    config = load_config(SMOKE, STEPS)
    with pytest.raises(ValueError, match="already trained"):
        prepare_out(config, trained, resume=True)  # resumed to the steps it has: nothing to do
    assert prepare_out(load_config(SMOKE, 2 * STEPS), trained, resume=True) == trained
    with pytest.raises(ValueError, match="config differs"):
        prepare_out(dataclasses.replace(config, seed=5), trained, resume=True)
    with pytest.raises(FileNotFoundError, match="no model.zip"):
        prepare_out(config, tmp_path / "empty", resume=True)
    # --force removes the run's own files and nothing else
    run = tmp_path / "old"
    (run / "tb").mkdir(parents=True)
    (run / "model.zip").write_text("x")
    (run / "notes.txt").write_text("mine")
    prepare_out(config, run, force=True)
    assert sorted(p.name for p in run.iterdir()) == ["notes.txt"]


def test_evaluate_loads_and_runs_the_trained_model(trained: Path, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    rc = evaluate_cli.main(["--scenario", "table", "--policy", "learned", "--model",
                            str(trained / "model.zip"), "--objects", "tennis_ball,tea_box",
                            "--episodes", "2", "--seed", "0", "--fast", "--hold-s", "1",
                            "--out", str(out), "--no-progress"])
    assert rc == 0
    results = json.loads((out / "results.json").read_text())
    assert results["policy"] == "learned" and results["episodes"] == 2
    assert results["errors"] == 0 and results["invalid_actions"] == 0


def test_a_second_live_run_into_the_same_folder_is_refused(tmp_path: Path, capsys) -> None:
    import subprocess
    import sys

    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\n"
         "from shapegrasp_env.evaluation.runlock import run_lock\n"
         f"with run_lock({str(tmp_path / 'run')!r}):\n"
         "    print('held', flush=True); time.sleep(60)\n"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        rc = train_main(["--config", str(SMOKE), "--out", str(tmp_path / "run")])
        assert rc == 2 and str(holder.pid) in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()


def test_timesteps_below_one_rollout_are_an_error_and_partial_rollouts_round_up(
    tmp_path: Path, capsys
) -> None:
    rc = train_main(["--config", str(SMOKE), "--timesteps", "2", "--out", str(tmp_path / "t")])
    assert rc == 2 and "less than one rollout" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
    config = load_config(SMOKE, 130)  # rollouts of 64 x 2 steps
    assert config.trained_timesteps == 256 and load_config(SMOKE, 256).trained_timesteps == 256


@pytest.mark.parametrize(("override", "key"), [
    ({"ppo": {"batch_size": 0}}, "ppo.batch_size"),
    ({"ppo": {"learning_rate": -1e-4}}, "ppo.learning_rate"),
    ({"ppo": {"learning_rate": float("nan")}}, "ppo.learning_rate"),
    ({"ppo": {"gamma": 1.5}}, "ppo.gamma"),
    ({"ppo": {"batch_size": 512}}, "ppo.batch_size"),  # more than a 64 x 2 rollout
    ({"train_objects": {"procedural": 0}}, "train_objects.procedural"),
])
def test_bad_numbers_are_rejected_at_load_naming_the_key(tmp_path: Path, override, key) -> None:
    data = yaml.safe_load(SMOKE.read_text())
    for section, values in override.items():
        data[section] = {**data.get(section, {}), **values}
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(bad)


def test_bad_training_configs_are_rejected(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario: table\nlearning_rate: 0.1\n")
    with pytest.raises(ConfigError, match="learning_rate"):
        load_config(bad)
    overlap = from_mapping(TrainConfig, {"train_objects": {"objects": ["mug", "plate"]},
                                         "eval_objects": {"objects": ["plate"]}})
    with pytest.raises(ConfigError, match="overlap"):
        object_split(overlap)
    with pytest.raises(ConfigError, match="choose objects"):
        from_mapping(TrainConfig, {"train_objects": {"hold_s": 1.0}})


def test_training_objects_can_be_one_generated_class() -> None:
    from shapegrasp_env.envs.view import pool_names
    from shapegrasp_env.sim.generator import generate_objects, generated_class

    config = from_mapping(TrainConfig, {"train_objects": {
        "procedural": 40, "procedural_seed": 21, "procedural_classes": ["blob"]}})
    kwargs = config.env_kwargs("train")
    assert kwargs["procedural_classes"] == ("blob",)
    blobs = [o.name for o in generate_objects(40, 21) if generated_class(o) == "blob"]
    assert pool_names("table", **{k: kwargs[k] for k in ("procedural", "procedural_seed",
                                                          "procedural_classes")}) == blobs


def test_train_fraction_trains_on_nested_object_subsets_and_keeps_validation(
        tmp_path: Path) -> None:
    """Learning curves: a smaller share's training objects are inside every larger share's,
    about that share of them, and the validation episodes do not move."""
    from synthetic_collection import write_collection

    from shapegrasp_env.evaluation.training import replay_split

    data = write_collection(tmp_path / "collection", n_episodes=60, n_objects=20)
    splits = {f: replay_split(from_mapping(TrainConfig, {"data": str(data), "val_fraction": 0.2,
                                                        "train_fraction": f}))
              for f in (0.25, 0.5, 1.0)}
    objects = {f: set(split[0]["train"]["objects"]) for f, split in splits.items()}
    assert [len(objects[f]) for f in (0.25, 0.5, 1.0)] == [4, 8, 16]
    assert objects[0.25] < objects[0.5] < objects[1.0]
    for f in (0.25, 0.5):
        assert np.array_equal(splits[f][3], splits[1.0][3])  # validation episodes
        assert splits[f][0]["eval"] == splits[1.0][0]["eval"]
    for bad in (0.0, 1.5):
        with pytest.raises(ConfigError, match="train_fraction"):
            from_mapping(TrainConfig, {"train_fraction": bad})


def test_dqn_configs_are_checked_naming_the_key(tmp_path: Path) -> None:
    """DQN trains the slot network on a collection only; its numbers are range-checked."""
    from shapegrasp_env.evaluation.training import train

    with pytest.raises(ConfigError, match="policy: slot"):
        from_mapping(TrainConfig, {"algorithm": "dqn", "policy": "flat"})
    with pytest.raises(ConfigError, match=r"dqn\.batch_size"):
        from_mapping(TrainConfig, {"algorithm": "dqn", "dqn": {"batch_size": 0}})
    with pytest.raises(ConfigError, match=r"dqn\.exploration_final_eps"):
        from_mapping(TrainConfig, {"algorithm": "dqn", "dqn": {"exploration_final_eps": 1.5}})
    with pytest.raises(ConfigError, match="trial collection only"):
        train(from_mapping(TrainConfig, {"algorithm": "dqn"}), tmp_path / "run")
    assert not (tmp_path / "run").exists()
