"""Choose replay-training hyper-parameters on the validation split: ``python
scripts/sweep_replay.py --config configs/train_replay.yaml --data DIR --out SWEEP
[--grid learning_rate=3e-4,1e-3 ent_coef=0,0.01 ...] [--timesteps N]``.

Every combination of the grid (keys of the config's ``ppo`` section) is one ``train.py`` run in
``SWEEP/run_NN``; ``SWEEP/sweep.json`` lists each run's settings and its best validation
success rate (the descriptor policy's and the ceiling on the same episodes beside it), best
first. The validation split is the config's (``val_fraction`` of the collection's objects).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

from shapegrasp_env.config import ConfigError, replace


def _grid(items: list[str]) -> dict[str, list[float]]:
    grid: dict[str, list[float]] = {}
    for item in items:
        key, _, values = item.partition("=")
        if not values:
            raise ValueError(f"--grid {item!r}: expected KEY=V1,V2,...")
        grid[key] = [float(v) if any(c in v for c in ".e") else int(v)
                     for v in values.split(",")]
    return grid


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, help="replay training preset (YAML)")
    p.add_argument("--data", required=True, help="trial collection folder (scripts/collect.py)")
    p.add_argument("--out", required=True, help="sweep folder (one run folder per setting)")
    p.add_argument("--timesteps", type=int, help="override the config's timesteps")
    p.add_argument("--grid", nargs="+", default=["learning_rate=3e-4,1e-3", "ent_coef=0.0,0.01"],
                   help="KEY=V1,V2 ... over the config's ppo section (default: %(default)s)")
    args = p.parse_args(argv)
    from shapegrasp_env.evaluation.training import load_config, train

    try:
        base = load_config(args.config, args.timesteps, data=args.data)
        grid = _grid(args.grid)
        results = []
        for n, values in enumerate(itertools.product(*grid.values())):
            setting = dict(zip(grid, values, strict=True))
            config = replace(base, {"ppo": setting})
            run = Path(args.out) / f"run_{n:02d}"
            train(config, run, force=True)
            record = json.loads((run / "training.json").read_text())
            validation = record.get("validation", {})
            results.append({"run": run.name, "ppo": setting,
                            "val_success_rate": validation.get("best", {}).get("success_rate"),
                            "val_episodes": validation.get("episodes"),
                            "descriptor_success_rate": validation.get("descriptor_success_rate"),
                            "oracle_success_rate": validation.get("oracle_success_rate"),
                            "steps_per_cpu_s": record.get("steps_per_cpu_s")})
    except (ConfigError, ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    results.sort(key=lambda r: -(r["val_success_rate"] or 0.0))
    (Path(args.out) / "sweep.json").write_text(json.dumps(results, indent=1))
    for r in results:
        print(f"{r['run']}  {r['ppo']}  validation {r['val_success_rate']:.3f} "
              f"(descriptor {r['descriptor_success_rate']:.3f}, ceiling "
              f"{r['oracle_success_rate']:.3f}, {r['val_episodes']} episodes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
