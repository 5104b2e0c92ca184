"""``scripts/learning_curve.py``: one short replay training per share of the training objects,
the shares' objects nested, the validation episodes the same for every point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

pytest.importorskip("sb3_contrib")

from script_module import load_script  # noqa: E402
from synthetic_collection import write_collection  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _module():
    return load_script("learning_curve")


def test_curve_points_train_on_growing_object_sets_against_one_validation(tmp_path) -> None:
    data = write_collection(tmp_path / "data", n_episodes=80, n_objects=20, seed=0)
    config = yaml.safe_load((ROOT / "configs" / "train_replay.yaml").read_text())
    config.update(timesteps=256, n_envs=2, eval_freq=128, checkpoint_freq=256)
    config["ppo"].update(n_steps=128, batch_size=64)
    preset = tmp_path / "preset.yaml"
    preset.write_text(yaml.safe_dump(config))
    out = tmp_path / "curve"
    assert _module().main(["--config", str(preset), "--data", str(data), "--out", str(out),
                           "--fractions", "0.5", "1.0", "--seeds", "0", "--plateau", "2"]) == 0
    rows = json.loads((out / "curve.json").read_text())
    assert [r["train_fraction"] for r in rows] == [0.5, 1.0]
    assert [r["train_objects"] for r in rows] == [7, 14]  # 14 of 20 objects train (val 0.3)
    assert rows[0]["val_episodes"] == rows[1]["val_episodes"]
    half = json.loads((out / "f0.5_s0" / "split.json").read_text())["train"]["objects"]
    full = json.loads((out / "f1_s0" / "split.json").read_text())["train"]["objects"]
    assert set(half) < set(full)
    assert all(0.0 <= r["best"] <= 1.0 and 0.0 <= r["plateau"] <= r["best"] for r in rows)
    assert (out / "curve.png").stat().st_size > 10_000


def test_a_bad_plateau_is_a_one_line_error(tmp_path, capsys) -> None:
    assert _module().main(["--config", str(ROOT / "configs" / "train_replay.yaml"),
                           "--data", str(tmp_path), "--out", str(tmp_path / "c"),
                           "--plateau", "0"]) == 2
    assert capsys.readouterr().err.startswith("error: --plateau")
