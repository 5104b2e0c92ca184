"""``train.py``: train the learned policy from a YAML config."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from shapegrasp_env.config import ConfigError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Train MaskablePPO over the candidate table (configs/train_*.yaml). Writes "
        "OUT/model.zip, OUT/config.yaml (resolved), OUT/split.json (train/eval objects), "
        "OUT/checkpoints/, OUT/eval/ and TensorBoard logs in OUT/tb/."
    )
    p.add_argument("--config", required=True, help="YAML preset (keys of TrainConfig)")
    p.add_argument("--timesteps", type=int, help="override the config's timesteps")
    p.add_argument("--out", required=True, help="output folder")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from shapegrasp_env.evaluation.training import eval_log, load_config, train

    try:
        config = load_config(args.config, args.timesteps)
        path = train(config, args.out)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    history = eval_log(args.out)
    last = f"; last evaluation: {history[-1]['success_rate']:.2f}" if history else ""
    print(f"saved {path}{last}")
    return 0
