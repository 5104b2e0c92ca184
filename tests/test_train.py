"""train.py end to end on the fast configuration, and the saved model evaluated by evaluate.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

pytest.importorskip("sb3_contrib")

from shapegrasp_env.config import ConfigError, from_mapping  # noqa: E402
from shapegrasp_env.evaluation import evaluate as evaluate_cli  # noqa: E402
from shapegrasp_env.evaluation.train_cli import main as train_main  # noqa: E402
from shapegrasp_env.evaluation.training import TrainConfig, load_config, object_split  # noqa: E402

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
    assert json.loads((trained / "training.json").read_text())["timesteps"] >= STEPS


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
