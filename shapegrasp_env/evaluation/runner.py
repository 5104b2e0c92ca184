"""Run many episodes, in worker processes, writing one JSONL record per finished episode.

``DIR/episodes.jsonl`` grows as episodes finish (an interrupted run keeps what it finished);
``DIR/run.json`` holds the run's settings, and ``resume=True`` checks them and runs only the
episodes not yet in the file. Every worker builds its own env and policy once.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm import tqdm

from policies.scripted import DEFAULT_THRESHOLD
from shapegrasp_env.evaluation.episodes import EpisodeSpec, run_episode

ENV_IDS = {
    "tripod": "shapegrasp_env:ShapeGrasp-Tripod-v0",
    "table": "shapegrasp_env:ShapeGrasp-Table-v0",
    "clutter": "shapegrasp_env:ShapeGrasp-Clutter-v0",
}
EPISODES_FILE = "episodes.jsonl"
RUN_FILE = "run.json"


@dataclass(frozen=True)
class RunSpec:
    """What a run evaluates: scenario, env overrides, policy; the episodes come separately."""

    scenario: str
    policy: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    model: str | None = None
    threshold: float = DEFAULT_THRESHOLD
    single_view: bool = False

    def __post_init__(self) -> None:
        if self.scenario not in ENV_IDS:
            raise ValueError(f"scenario must be one of {sorted(ENV_IDS)}, got {self.scenario!r}")

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))  # tuples -> lists, as stored in run.json


def make_env(scenario: str, env_kwargs: dict[str, Any]) -> gym.Env:
    return gym.make(ENV_IDS[scenario], **env_kwargs)


def seeded_specs(episodes: int, seed: int) -> list[EpisodeSpec]:
    """Episode ``i`` of a run with base seed ``seed`` uses seed ``seed + i``, no options."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    return [EpisodeSpec(i, seed + i) for i in range(episodes)]


# --------------------------------------------------------------------------- worker state
_WORKER: dict[str, Any] = {}


def _init_worker(run: RunSpec) -> None:
    from policies import make_policy

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    env = make_env(run.scenario, run.env_kwargs)
    _WORKER.update(
        run=run, env=env, policy=make_policy(run.policy, env, run.model, run.threshold)
    )


def _run_one(spec: EpisodeSpec) -> dict[str, Any]:
    run: RunSpec = _WORKER["run"]
    try:
        record = run_episode(
            _WORKER["env"], _WORKER["policy"], spec, run.scenario, single_view=run.single_view
        )
    except Exception as exc:  # recorded, counted and reported; the run goes on
        record = {**spec.to_dict(), "scenario": run.scenario, "error": f"{type(exc).__name__}: "
                  f"{exc}"}
    record["policy"] = run.policy
    return record


# ------------------------------------------------------------------------------ records
def read_records(path: Path) -> list[dict[str, Any]]:
    """The records of a JSONL file; a torn last line (the run was killed mid-write) is dropped."""
    if not path.exists():
        return []
    records = []
    lines = path.read_text().splitlines()
    for n, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            if n == len(lines) - 1:
                break
            raise ValueError(f"{path}: line {n + 1} is not valid JSON") from None
    return records


def _rewrite(path: Path, records: list[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in records))
    tmp.replace(path)


def _prepare(out: Path, run: RunSpec, specs: Sequence[EpisodeSpec], resume: bool
             ) -> list[dict[str, Any]]:
    """Check/record the run settings; the records already done (resume) or none."""
    out.mkdir(parents=True, exist_ok=True)
    run_file, episodes_file = out / RUN_FILE, out / EPISODES_FILE
    settings = {"run": run.to_dict(), "episodes": [s.to_dict() for s in specs]}
    settings = json.loads(json.dumps(settings))
    if resume and run_file.exists():
        saved = json.loads(run_file.read_text())
        if saved.get("run") != settings["run"]:
            raise ValueError(
                f"--resume: {run_file} was written for other settings {saved.get('run')}, "
                f"not {settings['run']}; use another --out or drop --resume"
            )
        if saved.get("episodes") != settings["episodes"]:
            raise ValueError(f"--resume: {run_file} lists other episodes (count or seeds)")
        records = read_records(episodes_file)
        _rewrite(episodes_file, records)  # drops a torn last line
        return records
    if episodes_file.exists() and episodes_file.stat().st_size and not resume:
        raise FileExistsError(
            f"{episodes_file} already has records; pass --resume to continue or choose "
            "another --out"
        )
    run_file.write_text(json.dumps(settings, indent=1))
    episodes_file.write_text("")
    return []


def run_episodes(
    run: RunSpec,
    specs: Sequence[EpisodeSpec],
    out: str | Path,
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every episode of ``specs`` not yet recorded in ``out``; all records, by index."""
    out = Path(out)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    done = _prepare(out, run, specs, resume)
    done_idx = {r["index"] for r in done}
    todo = [s for s in specs if s.index not in done_idx]
    records = list(done)
    t0 = time.perf_counter()
    bar = tqdm(total=len(specs), initial=len(done), desc=f"{run.scenario}/{run.policy}",
               unit="ep", disable=not progress, dynamic_ncols=True)
    with (out / EPISODES_FILE).open("a") as sink:

        def keep(record: dict[str, Any]) -> None:
            sink.write(json.dumps(record) + "\n")
            sink.flush()
            records.append(record)
            bar.update(1)
            if on_record is not None:
                on_record(record)

        if workers == 1 or len(todo) <= 1:
            if todo:
                _init_worker(run)
                try:
                    for spec in todo:
                        keep(_run_one(spec))
                finally:
                    _WORKER.pop("env").close()
                    _WORKER.clear()
        else:
            _run_parallel(run, todo, workers, keep)
    bar.close()
    _write_timing(out, len(todo), time.perf_counter() - t0, workers)
    return sorted(records, key=lambda r: r["index"])


def _run_parallel(run: RunSpec, todo: Sequence[EpisodeSpec], workers: int,
                  keep: Callable[[dict[str, Any]], None]) -> None:
    """Keep at most 2 episodes per worker in flight so an interrupt loses little work."""
    ctx = mp.get_context("spawn")  # no fork after torch/MuJoCo state exists in the parent
    pending = list(reversed(todo))
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(run,)) as pool:
        in_flight = set()
        try:
            while pending or in_flight:
                while pending and len(in_flight) < 2 * workers:
                    in_flight.add(pool.submit(_run_one, pending.pop()))
                finished, in_flight = wait(in_flight, return_when=FIRST_COMPLETED)
                for fut in finished:
                    keep(fut.result())
        except BaseException:
            for fut in in_flight:
                fut.cancel()
            raise


def _write_timing(out: Path, n: int, seconds: float, workers: int) -> None:
    """Wall time of the last invocation (episodes run now, not resumed ones)."""
    timing = {"episodes_run": n, "wall_s": round(seconds, 2), "workers": workers,
              "episodes_per_s": round(n / seconds, 4) if seconds > 0 and n else None}
    (out / "timing.json").write_text(json.dumps(timing, indent=1))
