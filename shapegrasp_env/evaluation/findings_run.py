"""Runs the measurements of ``findings`` over the paper's experiment seeds and writes records.

``python -m shapegrasp_env.evaluation.findings_run {tripod,table,table_no_refine,friction}
--out FILE.jsonl.gz [--fast] [--limit N]``

- ``tripod``: experiment A's 105 set-ups (``reproduce.specs_a``, seed 0), every strategy's
  best pre-grasp tried from the one first observation (the probe), whatever its score;
- ``table`` / ``table_no_refine``: experiment B's 115 set-ups (``reproduce.specs_b``), the
  four descriptor strategies; ``table_no_refine`` with the refinement off;
- ``friction``: B's set-ups of the globe, the wizard and two balls, each strategy's best
  pre-grasp at several hand-object friction coefficients (the override).

One JSON record per (set-up, strategy[, friction]) in a gzip file (deterministic bytes).
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym

from shapegrasp_env.evaluation import reproduce
from shapegrasp_env.evaluation.findings import probe_strategies

FRICTION_OBJECTS = ("globe", "wizard_figurine", "tennis_ball", "softball")
FRICTIONS: tuple[float | None, ...] = (None, 0.19, 0.1, 0.05, 0.01)
"""None: the scene's own pair friction (geometric mean of hand 0.5 and object); 0.19: PTFE
on aluminium, static (Wypych, Handbook of Surface Improvement and Modification, ChemTec 2018,
Table 11.1), the low end of plastics against the hand's aluminium; below it: toward zero."""


def _specs(kind: str) -> tuple[str, list[tuple[int, dict[str, Any]]], tuple[str, ...]]:
    if kind == "tripod":
        specs = reproduce.specs_a(reproduce.TRIPOD_OBJECTS, reproduce.ORIENTATIONS, 0)
        return "tripod", [(s.seed, s.options) for s in specs], reproduce.STRATEGIES_A
    specs = reproduce.specs_b(reproduce.TABLE_OBJECTS, reproduce.VIEWPOINTS, 0)
    pairs = [(s.seed, s.options) for s in specs]
    if kind == "friction":
        pairs = [p for p in pairs if p[1]["object"] in FRICTION_OBJECTS]
    return "table", pairs, reproduce.STRATEGIES_B


def run(kind: str, out: Path, fast: bool, limit: int | None) -> int:
    if kind not in ("tripod", "table", "table_no_refine", "friction"):
        raise ValueError(f"unknown measurement {kind!r}")
    scenario, specs, strategies = _specs(kind)
    objects = reproduce.TRIPOD_OBJECTS if scenario == "tripod" else reproduce.TABLE_OBJECTS
    kwargs: dict[str, Any] = {"objects": objects, "fast": fast}
    if kind == "table_no_refine":
        kwargs["perception"] = {"refine": {"enabled": False}}
    env_id = {"tripod": "ShapeGrasp-Tripod-v0", "table": "ShapeGrasp-Table-v0"}[scenario]
    env = gym.make(f"shapegrasp_env:{env_id}", **kwargs)
    frictions = FRICTIONS if kind == "friction" else (None,)
    records: list[dict[str, Any]] = []
    t0 = time.time()
    try:
        for n, (seed, options) in enumerate(specs[:limit]):
            try:
                rows = probe_strategies(env, seed, options, strategies, frictions)
            except Exception as exc:  # a set-up the env cannot place: recorded, not fatal
                rows = [{"seed": seed, "options": options, "error": f"{type(exc).__name__}: "
                         f"{exc}"}]
            records.extend(rows)
            print(f"{kind} {n + 1}/{len(specs[:limit])} {options.get('object')} "
                  f"{time.time() - t0:.0f}s", file=sys.stderr, flush=True)
    finally:
        env.close()
        out.parent.mkdir(parents=True, exist_ok=True)
        payload = "".join(json.dumps({"measurement": kind, "fast": fast, **r}, sort_keys=True)
                          + "\n" for r in records).encode()
        with open(out, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as f:
            f.write(payload)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=("tripod", "table", "table_no_refine", "friction"))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--fast", action="store_true", help="0.6 s observation at 5 Hz")
    parser.add_argument("--limit", type=int, default=None, help="first N set-ups only")
    args = parser.parse_args(argv)
    return run(args.kind, args.out, args.fast, args.limit)


if __name__ == "__main__":
    sys.exit(main())
