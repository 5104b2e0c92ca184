"""``evaluate.py``: a policy on a scenario and object set -> results.json, report, figures."""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from policies import POLICY_NAMES
from policies.scripted import DEFAULT_THRESHOLD
from shapegrasp_env.evaluation.report import console_table, write_run_outputs
from shapegrasp_env.evaluation.runner import (
    ENV_IDS,
    RunSpec,
    read_records,
    run_episodes,
    seeded_specs,
)
from shapegrasp_env.evaluation.summary import summarize


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Evaluate a grasp-selection policy: N seeded episodes (episode i uses seed "
        "S + i), per-episode records in OUT/episodes.jsonl as they finish, then "
        "OUT/results.json, OUT/report.md and OUT/figures/.",
    )
    p.add_argument("--scenario", required=True, choices=sorted(ENV_IDS))
    p.add_argument("--policy", required=True, choices=POLICY_NAMES)
    p.add_argument("--model", help="model .zip (policy 'learned')")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--objects", help="comma-separated named objects (default: all 38)")
    src.add_argument("--objects-dir", help="every .obj/.stl in DIR is one object (metres)")
    src.add_argument("--procedural", type=int, metavar="N", help="N generated objects")
    p.add_argument("--procedural-seed", type=int, default=0,
                   help="seed of the generated object set (default 0)")
    p.add_argument("--episodes", type=int, required=True)
    p.add_argument("--seed", type=int, required=True, help="base seed; episode i uses seed+i")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in OUT (same settings required)")
    p.add_argument("--fast", action="store_true",
                   help="fast env config (0.6 s observation at 5 Hz instead of 3 s at 10 Hz)")
    p.add_argument("--hold-s", type=float,
                   help="hold time after the lift, s (default: the paper's 10 s)")
    p.add_argument("--placement", choices=("random", "upright", "lying"),
                   help="object placement (default: the scenario's, random)")
    p.add_argument("--no-refine", action="store_true",
                   help="switch off the environment-constraint refinement (ablation)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                   help=f"confidence threshold of the scripted policies (default "
                        f"{DEFAULT_THRESHOLD})")
    p.add_argument("--single-view", action="store_true",
                   help="decide at the starting viewpoint only (the paper's per-view protocol): "
                        "'next viewpoint' there ends the episode as 'no grasp predicted'")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def env_kwargs_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The env overrides a command line asks for (only those given, so defaults stay visible)."""
    kwargs: dict[str, Any] = {}
    if args.fast:
        kwargs["fast"] = True
    if args.objects:
        names = tuple(n.strip() for n in args.objects.split(",") if n.strip())
        if not names:
            raise ValueError("--objects is empty")
        kwargs["objects"] = names
    if args.objects_dir:
        if not Path(args.objects_dir).is_dir():
            raise ValueError(f"--objects-dir {args.objects_dir!r} is not a folder")
        kwargs["objects_dir"] = str(Path(args.objects_dir).resolve())
    if args.procedural:
        if args.procedural < 1:
            raise ValueError(f"--procedural must be >= 1, got {args.procedural}")
        kwargs["procedural"] = args.procedural
        kwargs["procedural_seed"] = args.procedural_seed
    if args.hold_s is not None:
        kwargs["hold_s"] = args.hold_s
    if args.placement:
        kwargs["placement"] = args.placement
    if args.no_refine:
        kwargs["perception"] = {"refine": {"enabled": False}}
    return kwargs


def evaluate(args: argparse.Namespace, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) the evaluation the parsed arguments describe; the results dict."""
    if args.policy == "learned" and not args.model:
        raise ValueError("--policy learned needs --model PATH.zip")
    run = RunSpec(
        scenario=args.scenario,
        policy=args.policy,
        env_kwargs=env_kwargs_from_args(args),
        model=str(Path(args.model).resolve()) if args.model else None,
        threshold=args.threshold,
        single_view=args.single_view,
    )
    out = Path(args.out)
    records = run_episodes(run, seeded_specs(args.episodes, args.seed), out, args.workers,
                           resume=args.resume, progress=not args.no_progress)
    results = summarize(records, run.scenario, run.policy)
    results.update(seed=args.seed, env_kwargs=run.env_kwargs, model=run.model,
                   threshold=run.threshold, single_view=run.single_view)
    write_run_outputs(out, results, records, command, run.threshold)
    return results


def recount(out: str | Path) -> dict[str, Any]:
    """results of a run folder recomputed from its episodes.jsonl (for checks)."""
    import json

    saved = json.loads((Path(out) / "run.json").read_text())["run"]
    return summarize(read_records(Path(out) / "episodes.jsonl"), saved["scenario"],
                     saved["policy"])


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        results = evaluate(args, command="python scripts/evaluate.py " + shlex.join(argv))
    except (ValueError, FileExistsError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(console_table(results))
    lo, hi = results["ci95"]
    print(f"{results['policy']} on {results['scenario']}: {results['successes']}/"
          f"{results['episodes']} = {100 * (results['success_rate'] or 0):.1f} % "
          f"(95 % Wilson [{100 * lo:.1f}, {100 * hi:.1f}] %), errors {results['errors']}; "
          f"wrote {args.out}/results.json, report.md, figures/")
    return 0
