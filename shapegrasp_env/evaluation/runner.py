"""Run many episodes, in worker processes or Ray actors, writing one JSONL record per episode.

``DIR/episodes.jsonl`` grows as episodes finish (an interrupted run keeps what it finished);
``DIR/run.json`` holds the run's settings and its provenance (command, git commit, package
versions, resolved configs); ``resume=True`` checks the settings and runs only the episodes not
yet in the file. Every worker builds its own env and policy once. ``DIR/.lock`` keeps a second
live run out of the folder. A worker that dies is replaced and its episodes are run again (once),
then recorded as errors; the run goes on.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
from tqdm import tqdm

from policies.scripted import DEFAULT_THRESHOLD, descriptor_max_tilt_deg
from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.evaluation.backends import JobFailure, check_backend, map_unordered
from shapegrasp_env.evaluation.episodes import EpisodeSpec, run_episode
from shapegrasp_env.evaluation.provenance import jsonable, run_provenance
from shapegrasp_env.evaluation.runlock import run_lock
from shapegrasp_env.sim.trial import TrialConfig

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
    max_tilt_deg: float | None = None  # the descriptor's approach rule; None: the scene's default

    def __post_init__(self) -> None:
        if self.scenario not in ENV_IDS:
            raise ValueError(f"scenario must be one of {sorted(ENV_IDS)}, got {self.scenario!r}")

    @property
    def descriptor_rule(self) -> float | None:
        """The approach rule the run's policy uses: ``max_tilt_deg`` or the scene's default
        for the descriptor; None for other policies and where there is none (the tripod)."""
        if self.policy != "descriptor":
            return None
        return descriptor_max_tilt_deg(self.scenario, self.max_tilt_deg)

    def to_dict(self) -> dict[str, Any]:
        """As stored in run.json (tuples as lists). ``max_tilt_deg``: ``descriptor_rule``,
        also when it is the scene's default, so that a folder written before the rule (or
        with another) is not resumed with it; absent where there is none."""
        out = json.loads(json.dumps(asdict(self)))
        if self.descriptor_rule is None:
            del out["max_tilt_deg"]
        else:
            out["max_tilt_deg"] = self.descriptor_rule
        return out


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
    if "torch" in sys.modules or run.policy == "learned":
        import torch

        torch.set_num_threads(1)
    env = make_env(run.scenario, run.env_kwargs)
    _WORKER.update(
        run=run, env=env, policy=make_policy(run.policy, env, run.model, run.threshold,
                                             max_tilt_deg=run.descriptor_rule)
    )


def _close_worker() -> None:
    env = _WORKER.pop("env", None)
    _WORKER.clear()
    if env is not None:
        env.close()


def _run_one(spec: EpisodeSpec) -> dict[str, Any]:
    run: RunSpec = _WORKER["run"]
    try:
        record = run_episode(
            _WORKER["env"], _WORKER["policy"], spec, run.scenario, single_view=run.single_view
        )
    except Exception as exc:  # recorded, counted and reported; the run goes on
        record = error_record(run, spec, f"{type(exc).__name__}: {exc}")
    record["policy"] = run.policy
    return record


def error_record(run: RunSpec, spec: EpisodeSpec, error: str) -> dict[str, Any]:
    """The record of an episode that could not be run (counted apart from failures)."""
    return {**spec.to_dict(), "scenario": run.scenario, "error": error, "policy": run.policy}


def resolved_configs(run: RunSpec) -> dict[str, Any]:
    """The env, perception and trial configs the run's envs resolve their kwargs to."""
    kwargs = dict(run.env_kwargs)
    env = scenario_config(run.scenario, fast=bool(kwargs.pop("fast", False)), **kwargs)
    # as ShapeGraspEnv._trial_config builds it (tests/test_evaluate.py compares the two)
    trial = TrialConfig(hold_s=env.hold_s, lift_height=env.lift_height)
    env_dict = jsonable(env)
    perception = env_dict.pop("perception")
    return {"env": env_dict, "perception": perception, "trial": jsonable(trial)}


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


Resume = bool | Literal["auto"]


def _prepare(out: Path, run: RunSpec, specs: Sequence[EpisodeSpec], resume: Resume,
             provenance: dict[str, Any]) -> list[dict[str, Any]]:
    """Check/record the run settings; the records already done (resume) or none.

    ``resume=True`` needs the folder's ``run.json``; ``"auto"`` resumes when there is one and
    starts afresh when the folder holds no records.
    """
    run_file, episodes_file = out / RUN_FILE, out / EPISODES_FILE
    settings = json.loads(json.dumps({"run": run.to_dict(),
                                      "episodes": [s.to_dict() for s in specs]}))
    has_records = episodes_file.exists() and episodes_file.stat().st_size > 0
    if resume and run_file.exists():
        try:
            saved = json.loads(run_file.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"--resume: {run_file} is not valid JSON ({exc})") from None
        if saved.get("run") != settings["run"]:
            raise ValueError(
                f"--resume: {run_file} was written for other settings {saved.get('run')}, "
                f"not {settings['run']}; use another --out or drop --resume"
            )
        if saved.get("episodes") != settings["episodes"]:
            raise ValueError(f"--resume: {run_file} lists other episodes (count or seeds)")
        _warn_if_configs_changed(run_file, saved, provenance)
        saved.setdefault("resumed", []).append(provenance)
        _write_json(run_file, saved)
        records = read_records(episodes_file)
        _rewrite(episodes_file, records)  # drops a torn last line
        return records
    if resume is True and not run_file.exists():
        require_resumable(out)
    if has_records:
        raise FileExistsError(
            f"{episodes_file} already has records"
            + ("" if run_file.exists() else f" but no {RUN_FILE} (the settings they were run "
               "with)")
            + "; pass --resume to continue or choose another --out"
        )
    _write_json(run_file, {**settings, "provenance": provenance})
    episodes_file.write_text("")
    return []


def require_resumable(out: Path) -> None:
    """``FileNotFoundError`` when ``out`` holds records but no ``run.json`` (the settings they
    were run with): they can be neither continued nor overwritten (they stay as they are). A
    folder with neither, new or empty, has nothing to lose: a resume there starts the run."""
    run_file, episodes_file = out / RUN_FILE, out / EPISODES_FILE
    has_records = episodes_file.exists() and episodes_file.stat().st_size > 0
    if has_records and not run_file.exists():
        raise FileNotFoundError(
            f"--resume: {run_file} not found, so the records in {episodes_file} cannot be "
            "matched to the settings they were run with (they are left as they are); move "
            "them away or choose another --out"
        )


def _write_json(path: Path, value: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=1))
    tmp.replace(path)


def _warn_if_configs_changed(run_file: Path, saved: dict[str, Any],
                             provenance: dict[str, Any]) -> None:
    """The same settings can resolve differently after a code change: say so, go on."""
    before = saved.get("provenance", {}).get("configs")
    if before is not None and before != provenance["configs"]:
        changed = sorted(k for k in provenance["configs"]
                         if before.get(k) != provenance["configs"][k])
        print(f"warning: {run_file}: the same settings now resolve to other {', '.join(changed)} "
              "config values than when the run started (code changed?); records of both are "
              "mixed in this run", file=sys.stderr)


def run_episodes(
    run: RunSpec,
    specs: Sequence[EpisodeSpec],
    out: str | Path,
    workers: int = 1,
    resume: Resume = False,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "process",
    command: str | None = None,
    retries: int = 1,
) -> list[dict[str, Any]]:
    """Run every episode of ``specs`` not yet recorded in ``out``; all records, by index.

    ``backend``: "process" (local worker processes) or "ray" (Ray actors; ``RAY_ADDRESS``
    names a cluster). ``retries``: how often the episodes of a worker that died are run
    again before they are recorded as errors. ``command``: the command line for run.json.
    Raises ``RunLocked`` while another live run uses ``out``.
    """
    out = Path(out)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    check_backend(backend)
    if resume is True:
        require_resumable(out)  # before the lock creates the folder
    provenance = run_provenance(resolved_configs(run), command)
    provenance.update(backend=backend, workers=workers)
    with run_lock(out):
        done = _prepare(out, run, specs, resume, provenance)
        done_idx = {r["index"] for r in done}
        todo = [s for s in specs if s.index not in done_idx]
        records = list(done)
        t0 = time.perf_counter()
        bar = tqdm(total=len(specs), initial=len(done), desc=f"{run.scenario}/{run.policy}",
                   unit="ep", disable=not progress, dynamic_ncols=True)
        try:
            with (out / EPISODES_FILE).open("a") as sink:
                results = map_unordered(_init_worker, (run,), _run_one, todo, workers=workers,
                                        backend=backend, retries=retries,
                                        teardown=_close_worker)
                for spec, record in results:
                    if isinstance(record, JobFailure):
                        record = error_record(run, spec, record.error)
                    sink.write(json.dumps(record) + "\n")
                    sink.flush()
                    records.append(record)
                    bar.update(1)
                    if on_record is not None:
                        on_record(record)
        finally:
            bar.close()
        _write_timing(out, len(todo), time.perf_counter() - t0, workers, backend)
    return sorted(records, key=lambda r: r["index"])


def _write_timing(out: Path, n: int, seconds: float, workers: int, backend: str) -> None:
    """Wall time of the last invocation (episodes run now, not resumed ones)."""
    timing = {"episodes_run": n, "wall_s": round(seconds, 2), "workers": workers,
              "backend": backend,
              "episodes_per_s": round(n / seconds, 4) if seconds > 0 and n else None}
    (out / "timing.json").write_text(json.dumps(timing, indent=1))
