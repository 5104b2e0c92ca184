"""Premature-breakaway experiment (issue 15): hand-placed ball and cylinder grasps with both
preshapes over a range of TorqueSwitch breakaway torques; writes records, a summary and
the figure. Logic in shapegrasp_env.evaluation.breakaway.

python scripts/breakaway_experiment.py --out DIR [--torques 0.05,0.1,...] [--viewpoints 0,2]
    [--fast] [--figure PATH]
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

import gymnasium as gym

from shapegrasp_env.evaluation import breakaway, reproduce
from shapegrasp_env.sim.arm import ArmConfig


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc
    if not values or any(not v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"torques must be positive numbers, got {text!r}")
    return values


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}") from exc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="folder for the outputs")
    parser.add_argument("--torques", type=_floats, default=breakaway.DEFAULT_TORQUES,
                        help="breakaway torques in N m, comma-separated")
    parser.add_argument("--viewpoints", type=_ints, default=(0, 2))
    parser.add_argument("--fast", action="store_true", help="0.6 s observation at 5 Hz")
    parser.add_argument("--figure", type=Path, default=None,
                        help="figure path (default OUT/premature_breakaway.png)")
    args = parser.parse_args(argv)
    objects = [(name, strategy, reproduce.TABLE_OBJECTS.index(name))  # experiment B's seeds
               for name, strategy in breakaway.DEFAULT_OBJECTS]
    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=args.fast,
                   objects=reproduce.TABLE_OBJECTS)

    def progress(r):
        print(f"{r['object']} v{r['viewpoint']} {r['preshape']} {r['torque']:g}: "
              f"{'success' if r['success'] else r['reason']}, premature fingers "
              f"{r['premature_fingers']}", file=sys.stderr, flush=True)

    try:
        records = breakaway.run_experiment(env, objects, args.torques, args.viewpoints, progress)
    finally:
        env.close()
    summary = breakaway.summarize(records)
    check_hz = ArmConfig().control_hz
    summary.update(check_hz=check_hz, torques=list(args.torques), viewpoints=list(args.viewpoints),
                   fast=args.fast, objects=[list(o) for o in objects])
    args.out.mkdir(parents=True, exist_ok=True)
    payload = "".join(json.dumps(r, sort_keys=True) + "\n" for r in records).encode()
    with open(args.out / "breakaway_records.jsonl.gz", "wb") as raw, \
            gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as f:
        f.write(payload)
    (args.out / "breakaway_summary.json").write_text(json.dumps(summary, indent=1))
    figure = breakaway.plot(summary, args.figure or args.out / "premature_breakaway.png", check_hz)
    print(f"wrote {args.out} and {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
