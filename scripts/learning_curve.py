#!/usr/bin/env python
"""How the learner's validation success grows with its training data: ``python
scripts/learning_curve.py --config configs/train_replay.yaml --data DIR --out CURVE
[--fractions 0.25 0.5 1.0] [--seeds 0 1]``.

Each (fraction, seed) is one ``train.py`` run in ``CURVE/f{fraction}_s{seed}`` on that share of
the training objects (``train_fraction``; smaller shares are subsets of larger ones) with the
validation split unchanged. ``CURVE/curve.json`` lists per run the training objects and
episodes, the best validation success (the model that ships is chosen so: optimistic, being a
maximum over validations) and the plateau (mean of the last ``--plateau`` validations);
``CURVE/curve.png`` plots both against the number of training objects, with the descriptor
policy and the ceiling (some recorded slot held) on the same validation episodes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from shapegrasp_env.config import ConfigError, replace

if TYPE_CHECKING:
    from shapegrasp_env.evaluation.training import TrainConfig


def run_curve(config: TrainConfig, out: Path, fractions: list[float], seeds: list[int],
              plateau: int) -> list[dict]:
    """Train every (fraction, seed) and collect its validation figures."""
    from shapegrasp_env.evaluation.training import train

    rows = []
    for fraction in fractions:
        for seed in seeds:
            run = out / f"f{fraction:g}_s{seed}"
            train(replace(config, {"train_fraction": fraction, "seed": seed}), run, force=True)
            record = json.loads((run / "training.json").read_text())
            split = json.loads((run / "split.json").read_text())
            validation = record["validation"]
            tail = [v["success_rate"] for v in validation["learned"][-plateau:]]
            rows.append({"run": run.name, "train_fraction": fraction, "seed": seed,
                         "train_objects": len(split["train"]["objects"]),
                         "train_episodes": split["train"]["episodes"],
                         "val_episodes": validation["episodes"],
                         "best": validation["best"]["success_rate"],
                         "plateau": float(np.mean(tail)),
                         "descriptor": validation["descriptor_success_rate"],
                         "ceiling": validation["oracle_success_rate"],
                         "cpu_s": record["cpu_s"]})
            print(f"{run.name}: {rows[-1]['train_objects']} objects, best "
                  f"{rows[-1]['best']:.3f}, plateau {rows[-1]['plateau']:.3f}", flush=True)
    return rows


def plot_curve(rows: list[dict], path: Path) -> None:
    """Best and plateau validation success against training objects, per seed and mean."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for key, marker in (("best", "o"), ("plateau", "s")):
        x = np.array([r["train_objects"] for r in rows])
        y = np.array([r[key] for r in rows])
        ax.scatter(x, y, marker=marker, alpha=0.4, color="C0" if key == "best" else "C1")
        xs = np.unique(x)
        ax.plot(xs, [y[x == v].mean() for v in xs], marker=marker,
                color="C0" if key == "best" else "C1",
                label=f"learned, {key} validation (mean over seeds)")
    ax.axhline(rows[0]["descriptor"], color="gray", ls="--", label="descriptor policy")
    ax.axhline(rows[0]["ceiling"], color="k", ls=":", label="ceiling (some slot held)")
    ax.set_xlabel("generated training objects")
    ax.set_ylabel(f"validation success ({rows[0]['val_episodes']} episodes)")
    ax.set_ylim(0.4, 1.0)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, help="replay training preset (YAML)")
    p.add_argument("--data", required=True, help="trial collection folder (scripts/collect.py)")
    p.add_argument("--out", required=True, help="curve folder (one run folder per point)")
    p.add_argument("--fractions", type=float, nargs="+", default=[0.25, 0.5, 1.0],
                   help="shares of the training objects (default: %(default)s)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1],
                   help="training seeds per share (default: %(default)s)")
    p.add_argument("--timesteps", type=int, help="override the config's timesteps")
    p.add_argument("--plateau", type=int, default=10,
                   help="validations averaged for the plateau figure (default: %(default)s)")
    args = p.parse_args(argv)
    from shapegrasp_env.evaluation.training import load_config

    out = Path(args.out)
    try:
        if args.plateau < 1:
            raise ValueError(f"--plateau must be >= 1, got {args.plateau}")
        config = load_config(args.config, args.timesteps, data=args.data)
        out.mkdir(parents=True, exist_ok=True)
        rows = run_curve(config, out, args.fractions, args.seeds, args.plateau)
    except (ConfigError, ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    (out / "curve.json").write_text(json.dumps(rows, indent=1))
    plot_curve(rows, out / "curve.png")
    print(f"wrote {out / 'curve.json'} and {out / 'curve.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
