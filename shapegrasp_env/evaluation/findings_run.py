"""Runs the measurements of ``findings`` over the paper's experiment seeds and writes records.

``python -m shapegrasp_env.evaluation.findings_run
{tripod,table,table_no_refine,friction,clutter_paper,tape} --out FILE.jsonl.gz [--fast]
[--limit N]``

- ``tripod``: experiment A's 105 set-ups (``reproduce.specs_a``, seed 0), every strategy's
  best pre-grasp tried from the one first observation (the probe), whatever its score;
- ``table`` / ``table_no_refine``: experiment B's 115 set-ups (``reproduce.specs_b``), the
  four descriptor strategies; ``table_no_refine`` with the refinement off, sphere and
  cylinder only (box and disk pre-grasps are not refined);
- ``friction``: B's set-ups of the globe, the wizard and the tennis ball, each strategy's best
  pre-grasp at several hand-object friction coefficients (the override);
- ``clutter_paper``: the descriptor policy on the paper's clutter layout (reset option
  ``layout="paper"``), one episode per seed 0..N-1 (``--limit``, default 3), decisions as in
  ``evaluate.py``'s records;
- ``tape``: the flat tape roll from B's five viewpoints, every pre-grasp the perception finds
  with the accessibility veto off, its sweep's colliding points and where they lie.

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

FRICTION_OBJECTS = ("globe", "wizard_figurine", "tennis_ball")
FRICTIONS: tuple[float | None, ...] = (None, 0.19, 0.05, 0.01)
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


KINDS = ("tripod", "table", "table_no_refine", "friction", "clutter_paper", "tape")


def _clutter_paper(fast: bool, episodes: int) -> list[dict[str, Any]]:
    from policies import make_policy
    from shapegrasp_env.evaluation.episodes import EpisodeSpec, run_episode

    env = gym.make("shapegrasp_env:ShapeGrasp-Clutter-v0", fast=fast)
    try:
        policy = make_policy("descriptor", env)
        return [run_episode(env, policy, EpisodeSpec(i, i, {"layout": "paper"}), "clutter")
                for i in range(episodes)]
    finally:
        env.close()


def _tape(fast: bool) -> list[dict[str, Any]]:
    from shapegrasp_env.evaluation.findings import accessibility_hits
    from shapegrasp_env.sim.scene import TABLE_TOP_Z

    env = gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=fast,
                   objects=reproduce.TABLE_OBJECTS)
    seed = reproduce.TABLE_OBJECTS.index("tape_roll_flat")  # experiment B's seed (base 0)
    try:
        return [row for v in range(reproduce.VIEWPOINTS) for row in accessibility_hits(
            env, seed, {"object": "tape_roll_flat", "placement": "upright", "viewpoint": v},
            TABLE_TOP_Z)]
    finally:
        env.close()


def _write(out: Path, kind: str, fast: bool, records: list[dict[str, Any]]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = "".join(json.dumps({"measurement": kind, "fast": fast, **r}, sort_keys=True)
                      + "\n" for r in records).encode()
    with open(out, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as f:
        f.write(payload)


def run(kind: str, out: Path, fast: bool, limit: int | None) -> int:
    if kind not in KINDS:
        raise ValueError(f"unknown measurement {kind!r}; choose from {KINDS}")
    if kind == "clutter_paper":
        _write(out, kind, fast, _clutter_paper(fast, limit or 3))
        return 0
    if kind == "tape":
        _write(out, kind, fast, _tape(fast))
        return 0
    scenario, specs, strategies = _specs(kind)
    objects = reproduce.TRIPOD_OBJECTS if scenario == "tripod" else reproduce.TABLE_OBJECTS
    kwargs: dict[str, Any] = {"objects": objects, "fast": fast}
    if kind == "table_no_refine":
        kwargs["perception"] = {"refine": {"enabled": False}}
        strategies = ("sphere", "cylinder")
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
        _write(out, kind, fast, records)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=KINDS)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--fast", action="store_true", help="0.6 s observation at 5 Hz")
    parser.add_argument("--limit", type=int, default=None, help="first N set-ups only")
    args = parser.parse_args(argv)
    return run(args.kind, args.out, args.fast, args.limit)


if __name__ == "__main__":
    sys.exit(main())
