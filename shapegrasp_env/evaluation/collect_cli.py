"""``collect.py`` and ``probe.py``: counterfactual trial data over seeded episodes.

Episode ``i`` of a run with base seed ``S`` is ``reset(seed=S + i)`` (as in ``evaluate.py``, so
the same seed there meets the same tables). At each observed table the trial of every filled
slot runs from the restored state (``evaluation.probe``); ``collect.py`` steps "next viewpoint"
through all viewpoints, ``probe.py`` stops after the first table unless ``--all-viewpoints``.
Each finished episode is one shard (``evaluation.collection``); a rerun with the same settings
resumes (only the missing episodes run; ``--episodes`` may grow).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, STRATEGIES
from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.evaluation import collection
from shapegrasp_env.evaluation.backends import BACKENDS, JobFailure, map_unordered
from shapegrasp_env.evaluation.evaluate import (
    POSITIVE_INT,
    SEED,
    add_env_arguments,
    env_kwargs_from_args,
    number_arg,
)
from shapegrasp_env.evaluation.provenance import run_provenance
from shapegrasp_env.evaluation.runlock import LOCK_FILE, run_lock
from shapegrasp_env.evaluation.runner import ENV_IDS, make_env
from shapegrasp_env.sim.trial import REASONS

SCENARIOS = ("tripod", "table")
"""Single-object scenes: a trial's outcome is the episode's (clutter would also need the
tables after a success, when env.step takes the held object out of the scene)."""


@dataclass(frozen=True)
class CollectSpec:
    """What a collection holds: scenario, env overrides, seeds and how far each episode goes."""

    scenario: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    episodes: int = 1
    viewpoints: str = "all"
    """"all": every table of the "next viewpoint" path; "first": the reset's table only."""

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {', '.join(SCENARIOS)} (single-object "
                             f"scenes), got {self.scenario!r}")
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if self.viewpoints not in ("all", "first"):
            raise ValueError(f"viewpoints must be 'all' or 'first', got {self.viewpoints!r}")

    def settings(self) -> dict[str, Any]:
        """What must match for a resume (everything but the episode count)."""
        out = json.loads(json.dumps(asdict(self)))
        out.pop("episodes")
        return out


# ------------------------------------------------------------------------------ workers
_WORKER: dict[str, Any] = {}


def _init_worker(scenario: str, env_kwargs: dict[str, Any]) -> None:
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _WORKER["env"] = make_env(scenario, env_kwargs)


def _teardown_worker() -> None:
    env = _WORKER.pop("env", None)
    if env is not None:
        env.close()


def _collect_episode(item: tuple[int, int, str]) -> dict[str, Any]:
    """One episode's shard arrays; an episode whose reset or probe raises is recorded as such
    (the same seed fails the same way, so a resume does not retry it)."""
    from shapegrasp_env.evaluation.probe import probe_episode

    index, seed, viewpoints = item
    env = _WORKER["env"]
    n_slots = env.unwrapped.n_slots
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        episode = probe_episode(env, seed, max_tables=1 if viewpoints == "first" else None)
        arrays = collection.episode_arrays(index, seed, n_slots, episode)
    except Exception as exc:
        arrays = collection.episode_arrays(index, seed, n_slots,
                                           error=f"{type(exc).__name__}: {exc}")
    return {"arrays": arrays, "wall_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0}


# -------------------------------------------------------------------------------- runs
def run_collection(spec: CollectSpec, out: str | Path, workers: int = 1,
                   backend: str = "process", progress: bool = True,
                   command: str | None = None) -> dict[str, Any]:
    """Collect (or resume) ``spec`` into ``out``; this invocation's timing record."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    with run_lock(out):
        return _run_locked(spec, out, workers, backend, progress, command)


def _run_locked(spec: CollectSpec, out: Path, workers: int, backend: str, progress: bool,
                command: str | None) -> dict[str, Any]:
    run = _prepare(spec, out, command)
    done = collection.done_episodes(out)
    todo = [(i, spec.seed + i, spec.viewpoints) for i in range(spec.episodes) if i not in done]
    bar = tqdm(total=spec.episodes, initial=spec.episodes - len(todo), unit="ep",
               desc=f"collect {spec.scenario}", disable=not progress, dynamic_ncols=True)
    t0 = time.perf_counter()
    rows = episode_s = episode_cpu_s = 0.0
    lost: list[str] = []
    for item, result in map_unordered(_init_worker, (spec.scenario, spec.env_kwargs),
                                      _collect_episode, todo, workers=workers, backend=backend,
                                      teardown=_teardown_worker):
        if isinstance(result, JobFailure):  # a worker died: no shard, a resume runs it again
            lost.append(f"episode {item[0]}: {result.error}")
        else:
            collection.write_shard(out, item[0], result["arrays"])
            rows += len(result["arrays"]["slot"])
            episode_s += result["wall_s"]
            episode_cpu_s += result["cpu_s"]
        bar.update(1)
    bar.close()
    ran = len(todo) - len(lost)
    timing = {"episodes_run": ran, "rows": int(rows), "wall_s": round(time.perf_counter() - t0, 2),
              "episode_s_mean": round(episode_s / ran, 3) if ran else None,
              "episode_cpu_s_mean": round(episode_cpu_s / ran, 3) if ran else None,
              "workers": workers, "backend": backend, "lost": lost}
    run.setdefault("timing", []).append(timing)
    _write_json(out / collection.RUN_FILE, run)
    return timing


def _prepare(spec: CollectSpec, out: Path, command: str | None) -> dict[str, Any]:
    """run.json for a new collection, or the existing one checked against ``spec`` (resume)."""
    run_file = out / collection.RUN_FILE
    if run_file.is_file():
        run = json.loads(run_file.read_text())
        if run.get("kind") != "collection" or run.get("settings") != spec.settings():
            raise ValueError(f"{run_file} holds a collection with other settings "
                             f"({run.get('settings')}); use another --out")
        run["episodes"] = max(int(run.get("episodes", 0)), spec.episodes)
        if command:
            run.setdefault("commands", []).append(command)
        return run
    if out.is_dir() and any(p.name != LOCK_FILE for p in out.iterdir()):
        raise ValueError(f"--out {str(out)!r} is not empty and holds no collection")
    config = scenario_config(spec.scenario, **spec.env_kwargs)  # rejects bad kwargs early
    run = {
        "kind": "collection",
        "schema_version": collection.SCHEMA_VERSION,
        "settings": spec.settings(),
        "episodes": spec.episodes,
        "env_id": ENV_IDS[spec.scenario],
        "candidate_features": list(CANDIDATE_FEATURES),
        "strategies": list(STRATEGIES),
        "reasons": list(REASONS),
        "resolved_config": json.loads(json.dumps(asdict(config))),
        "commands": [command] if command else [],
        "provenance": run_provenance({"env": config}, command),
    }
    out.mkdir(parents=True, exist_ok=True)
    _write_json(run_file, run)
    return run


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1))
    tmp.replace(path)


# --------------------------------------------------------------------------------- CLIs
def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, choices=SCENARIOS)
    add_env_arguments(p)
    p.add_argument("--episodes", type=POSITIVE_INT, required=True)
    p.add_argument("--seed", type=SEED, required=True,
                   help="base seed (>= 0); episode i uses seed+i")
    p.add_argument("--workers", type=POSITIVE_INT, default=1,
                   help="worker processes (default 1)")
    p.add_argument("--backend", choices=BACKENDS, default="process")
    p.add_argument("--out", required=True, help="output folder (a rerun resumes it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_collect_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Counterfactual trial data: for each seeded episode, the trial of every "
        "filled slot of the table at every viewpoint, run from the restored MuJoCo state. "
        "Writes OUT/run.json and OUT/shards/ep_NNNNNN.npz (read them with "
        "shapegrasp_env.evaluation.collection.load_collection); a rerun resumes.")
    _add_common(p)
    return p


def collect_main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_collect_parser().parse_args(argv)
    try:
        spec = CollectSpec(args.scenario, env_kwargs_from_args(args), args.seed, args.episodes)
        timing = run_collection(spec, args.out, args.workers, args.backend,
                                progress=not args.no_progress,
                                command="python scripts/collect.py " + shlex.join(argv))
    except (ValueError, FileNotFoundError, ImportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"collected {timing['episodes_run']} episodes ({timing['rows']} rows) in "
          f"{timing['wall_s']} s with {args.workers} worker(s); {args.out} now holds "
          f"{len(collection.done_episodes(args.out))} episodes")
    if timing["lost"]:
        print(f"error: {len(timing['lost'])} episode(s) lost with their worker (rerun to "
              f"resume): {timing['lost'][0]}", file=sys.stderr)
        return 1
    return 0


def build_probe_parser() -> argparse.ArgumentParser:
    from policies.scripted import DEFAULT_THRESHOLD

    p = argparse.ArgumentParser(
        description="State-restore probe: run every candidate of each seeded episode's first "
        "table (or of every table) from the restored MuJoCo state and report the oracle rate "
        "(some candidate holds), the descriptor's rate, the best score without threshold, the "
        "failure reasons and the score calibration. Writes the collection (resumable) plus "
        "OUT/probe_summary.json, OUT/probe_report.md and OUT/probe_trials.csv.gz (one row per "
        "trial).")
    _add_common(p)
    p.add_argument("--all-viewpoints", action="store_true",
                   help="probe the table at every viewpoint (default: the first one only)")
    p.add_argument("--threshold", type=number_arg(float, 0.0, 1.0), default=DEFAULT_THRESHOLD,
                   help=f"descriptor threshold (default {DEFAULT_THRESHOLD})")
    p.add_argument("--label", help="name of the object set in the report (default: from flags)")
    return p


def probe_main(argv: Sequence[str] | None = None) -> int:
    from shapegrasp_env.evaluation.probe_summary import (
        console_table,
        export_trials,
        summarize,
        write_report,
    )

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_probe_parser().parse_args(argv)
    try:
        spec = CollectSpec(args.scenario, env_kwargs_from_args(args), args.seed, args.episodes,
                           viewpoints="all" if args.all_viewpoints else "first")
        timing = run_collection(spec, args.out, args.workers, args.backend,
                                progress=not args.no_progress,
                                command="python scripts/probe.py " + shlex.join(argv))
        label = args.label or _label(args)
        summary = summarize(args.out, threshold=args.threshold, label=label,
                            episodes=range(args.episodes))
        write_report(args.out, summary)
        export_trials(args.out)
    except (ValueError, FileNotFoundError, ImportError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(console_table(summary))
    print(f"wrote {args.out}/probe_summary.json, probe_report.md and probe_trials.csv.gz "
          f"({timing['episodes_run']} episodes run now, {timing['wall_s']} s)")
    return 1 if timing["lost"] else 0


def _label(args: argparse.Namespace) -> str:
    if args.objects_dir:
        return Path(args.objects_dir).name
    if args.procedural:
        classes = f", {args.procedural_classes} only" if args.procedural_classes else ""
        return (f"generated ({args.procedural} objects, set seed {args.procedural_seed}"
                f"{classes})")
    return "named" if not args.objects else args.objects
