"""``evaluate.py``: a policy on a scenario and object set -> results.json, report, figures."""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from policies import POLICY_NAMES, shipped_model
from policies.scripted import DEFAULT_MAX_TILT_DEG, DEFAULT_THRESHOLD
from shapegrasp_env.evaluation.arg_types import POSITIVE_INT, SEED, TILT_DEG, number_arg
from shapegrasp_env.evaluation.backends import BACKENDS, WorkerLost, check_backend
from shapegrasp_env.evaluation.report import console_table, write_run_outputs
from shapegrasp_env.evaluation.runlock import run_lock
from shapegrasp_env.evaluation.runner import (
    ENV_IDS,
    EPISODES_FILE,
    RunSpec,
    read_records,
    require_resumable,
    run_episodes,
    seeded_specs,
)
from shapegrasp_env.evaluation.summary import summarize

EXIT_ERRORS = 1  # the run finished, but more episodes errored than --max-error-share allows
EXIT_USAGE = 2  # bad arguments or a run that could not start
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Evaluate a grasp-selection policy: N seeded episodes (episode i uses seed "
        "S + i), per-episode records in OUT/episodes.jsonl as they finish, then "
        "OUT/results.json, OUT/report.md and OUT/figures/.",
    )
    p.add_argument("--scenario", required=True, choices=sorted(ENV_IDS))
    p.add_argument("--policy", required=True, choices=POLICY_NAMES)
    p.add_argument("--model", help="model .zip of policy 'learned' (default: the selector "
                   "shipped in policies/models/)")
    p.add_argument("--episodes", type=POSITIVE_INT, required=True)
    p.add_argument("--seed", type=SEED, required=True,
                   help="base seed (>= 0); episode i uses seed+i")
    p.add_argument("--workers", type=POSITIVE_INT, default=1,
                   help="worker processes or Ray actors (default 1: in this process)")
    p.add_argument("--backend", choices=BACKENDS, default="process",
                   help="where the workers run: local processes (default) or Ray actors "
                        "(ray.init(); RAY_ADDRESS=... joins a cluster; pip install "
                        "'shapegrasp[ray]')")
    p.add_argument("--max-error-share", type=number_arg(float, 0.0, 1.0), default=0.0,
                   metavar="F", help="exit with code 1 (after writing the results) when more "
                   "than this share of the episodes errored (default 0: any error)")
    p.add_argument("--out", required=True, help="output folder (one live run at a time)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in OUT (needs its run.json; same settings "
                        "required)")
    add_env_arguments(p)
    p.add_argument("--threshold", type=number_arg(float, 0.0, 1.0), default=DEFAULT_THRESHOLD,
                   help=f"confidence threshold of the scripted policies (default "
                        f"{DEFAULT_THRESHOLD})")
    p.add_argument("--max-tilt-deg", type=TILT_DEG, default=None,
                   metavar="DEG",
                   help="descriptor only: on a table it takes the pre-grasps approached within "
                        "DEG of straight down until the last viewpoint (default "
                        f"{DEFAULT_MAX_TILT_DEG:g}; 180: every approach, the paper's rule)")
    p.add_argument("--single-view", action="store_true",
                   help="decide at the starting viewpoint only (the paper's per-view protocol): "
                        "'next viewpoint' there ends the episode as 'no grasp predicted'")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def add_env_arguments(p: argparse.ArgumentParser) -> None:
    """The env's flags (object set, observation, hold, placement, perception switches), shared
    by ``evaluate.py``, ``collect.py`` and ``probe.py`` so that every flag
    ``env_kwargs_from_args`` reads exists in each of them, with the same checks."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("--objects", help="comma-separated named objects (default: all 38)")
    src.add_argument("--objects-dir", help="every .obj/.stl in DIR is one object (metres)")
    src.add_argument("--procedural", type=POSITIVE_INT, metavar="N",
                     help="N generated objects")
    p.add_argument("--procedural-seed", type=SEED, default=0,
                   help="seed of the generated object set (default 0)")
    add_procedural_classes_argument(p)
    p.add_argument("--fast", action="store_true",
                   help="fast env config (0.6 s observation at 5 Hz instead of 3 s at 10 Hz)")
    p.add_argument("--hold-s", type=number_arg(float, 0.0),
                   help="hold time after the lift, s (default: the paper's 10 s)")
    p.add_argument("--placement", choices=("random", "upright", "lying"),
                   help="object placement (default: the scenario's, random)")
    p.add_argument("--no-refine", action="store_true",
                   help="switch off the environment-constraint refinement (ablation)")
    p.add_argument("--warm-start", action="store_true",
                   help="perception warm start across the frames of a viewpoint "
                        "(ransac.warm_start, docs/perception.md)")
    p.add_argument("--admissible-evidence", action=argparse.BooleanOptionalAction,
                   help="the plane competes only with curved fits within the primitives' size "
                        "limits (ransac.admissible_evidence, the default; --no-admissible-"
                        "evidence: every fit competes, as before 2026-12-15; docs/perception.md)")


def add_procedural_classes_argument(p: argparse.ArgumentParser) -> None:
    """``--procedural-classes``: a comma list of generator classes (with ``--procedural``)."""
    from shapegrasp_env.sim.generator import CLASSES

    p.add_argument("--procedural-classes", metavar="CLASS,CLASS",
                   help="only the generated objects of these classes among the N "
                   f"(one or more of {', '.join(CLASSES)}; default: all)")


def procedural_classes_from_args(args: argparse.Namespace) -> tuple[str, ...]:
    """The classes ``--procedural-classes`` names (empty: not given); ValueError for an
    unknown class, an empty list, or the flag without ``--procedural``."""
    from shapegrasp_env.envs.config import check_generated_classes

    text = getattr(args, "procedural_classes", None)
    if text is None:
        return ()
    classes = tuple(c.strip() for c in text.split(",") if c.strip())
    if not classes:
        raise ValueError("--procedural-classes is empty")
    check_generated_classes(classes, "--procedural-classes")
    if not getattr(args, "procedural", None):
        raise ValueError("--procedural-classes selects among generated objects: give "
                         "--procedural N too")
    return classes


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
    if args.procedural is not None:
        if args.procedural < 1:
            raise ValueError(f"--procedural must be >= 1, got {args.procedural}")
        kwargs["procedural"] = args.procedural
        kwargs["procedural_seed"] = args.procedural_seed
    classes = procedural_classes_from_args(args)
    if classes:
        kwargs["procedural_classes"] = classes
    if args.hold_s is not None:
        kwargs["hold_s"] = args.hold_s
    if args.placement:
        kwargs["placement"] = args.placement
    perception: dict[str, Any] = {}
    if args.no_refine:
        perception["refine"] = {"enabled": False}
    if args.warm_start:
        perception.setdefault("ransac", {})["warm_start"] = True
    if args.admissible_evidence is not None:
        perception.setdefault("ransac", {})["admissible_evidence"] = args.admissible_evidence
    if perception:
        kwargs["perception"] = perception
    return kwargs


def evaluate(args: argparse.Namespace, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) the evaluation the parsed arguments describe; the results dict."""
    model = args.model
    if args.max_tilt_deg is not None and args.policy != "descriptor":
        raise ValueError(f"--max-tilt-deg is the descriptor's approach rule; --policy "
                         f"{args.policy} takes none")
    if args.policy == "learned" and not model:
        model = shipped_model()  # the selector the README reports; FileNotFoundError if none
    run = RunSpec(
        scenario=args.scenario,
        policy=args.policy,
        env_kwargs=env_kwargs_from_args(args),
        model=str(Path(model).resolve()) if model else None,
        threshold=args.threshold,
        single_view=args.single_view,
        max_tilt_deg=args.max_tilt_deg,
    )
    out = Path(args.out)
    check_backend(args.backend)  # these two before the lock creates the folder
    if args.resume:
        require_resumable(out)
    with run_lock(out):  # held until the outputs are written, not only while episodes run
        records = run_episodes(run, seeded_specs(args.episodes, args.seed), out, args.workers,
                               resume=args.resume, progress=not args.no_progress,
                               backend=args.backend, command=command)
        results = summarize(records, run.scenario, run.policy)
        results.update(seed=args.seed, env_kwargs=run.env_kwargs, model=run.model,
                       threshold=run.threshold, single_view=run.single_view)
        if run.descriptor_rule is not None:  # also when it is the scene's default
            results["max_tilt_deg"] = run.descriptor_rule
        write_run_outputs(out, results, records, command, run.threshold)
    return results


def recount(out: str | Path) -> dict[str, Any]:
    """results of a run folder recomputed from its episodes.jsonl (for checks)."""
    import json

    saved = json.loads((Path(out) / "run.json").read_text())["run"]
    return summarize(read_records(Path(out) / "episodes.jsonl"), saved["scenario"],
                     saved["policy"])


def main(argv: Sequence[str] | None = None) -> int:
    """Exit codes: 0 done; 1 done, but more episodes errored than ``--max-error-share``; 2 bad
    arguments or the run could not start; 130 interrupted (``--resume`` continues)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        results = evaluate(args, command="python scripts/evaluate.py " + shlex.join(argv))
    except (ValueError, OSError, ImportError, WorkerLost) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"interrupted: the finished episodes are in {Path(args.out) / EPISODES_FILE}; "
              "run the same command with --resume to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(console_table(results))
    print(summary_line(results, args.out))
    total = results["episodes"] + results["errors"]
    if results["errors"] > args.max_error_share * total:
        first = next(iter(results["error_messages"]), "?")
        print(f"error: {results['errors']} of {total} episodes errored "
              f"({100 * results['errors'] / total:.1f} % > --max-error-share "
              f"{100 * args.max_error_share:g} %); most common: {first}", file=sys.stderr)
        return EXIT_ERRORS
    return 0


def summary_line(results: dict[str, Any], out: str) -> str:
    """The run's one-line result (no rate at all when no episode completed)."""
    written = f"wrote {out}/results.json, report.md, figures/"
    if not results["episodes"]:
        return (f"{results['policy']} on {results['scenario']}: no episode completed, all "
                f"{results['errors']} errored; {written}")
    lo, hi = results["ci95"]
    return (f"{results['policy']} on {results['scenario']}: {results['successes']}/"
            f"{results['episodes']} = {100 * results['success_rate']:.1f} % "
            f"(95 % Wilson [{100 * lo:.1f}, {100 * hi:.1f}] %), errors {results['errors']}; "
            f"{written}")
