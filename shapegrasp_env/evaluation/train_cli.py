"""``train.py``: train the learned policy from a YAML config."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from shapegrasp_env.config import ConfigError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Train MaskablePPO (or DQN: algorithm: dqn) over the candidate table "
        "(configs/train_*.yaml). Writes "
        "OUT/model.zip, OUT/config.yaml (resolved), OUT/split.json (train/eval objects), "
        "OUT/checkpoints/, OUT/eval/ and TensorBoard logs in OUT/tb/ (view them with "
        "`tensorboard --logdir OUT/tb`)."
    )
    p.add_argument("--config", required=True, help="YAML preset (keys of TrainConfig)")
    p.add_argument("--timesteps", type=int,
                   help="override the config's timesteps (at least one rollout, ppo.n_steps x "
                   "n_envs; rounded up to whole rollouts, with a warning)")
    p.add_argument("--data", metavar="DIR",
                   help="train on this trial collection (scripts/collect.py) replayed instead of "
                   "simulating (overrides the config's data)")
    p.add_argument("--out", required=True,
                   help="output folder; one that already holds a run is refused unless "
                   "--resume or --force")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true",
                      help="continue OUT's run (same config) from OUT/model.zip up to "
                      "--timesteps in total")
    mode.add_argument("--force", action="store_true",
                      help="overwrite the run in OUT (removes its model, logs, checkpoints)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from shapegrasp_env.evaluation.training import eval_log, load_config, train

    try:
        config = load_config(args.config, args.timesteps, data=args.data)
        path = train(config, args.out, resume=args.resume, force=args.force)
    except (ConfigError, ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    history = eval_log(args.out)
    last = f"; last evaluation: {history[-1]['success_rate']:.2f}" if history else ""
    print(f"saved {path}{last}")
    return 0
