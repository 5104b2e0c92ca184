"""Counterfactual trial data on disk: one compressed shard per episode, and its loader.

A collection folder ``DIR`` (written by ``scripts/collect.py`` and ``scripts/probe.py``)::

    DIR/run.json               settings + provenance (schema below, ``SCHEMA_VERSION``)
    DIR/shards/ep_000123.npz   episode 123 (seed = base seed + 123), np.savez_compressed,
                               written to a temporary name and renamed: a shard is whole or absent

A killed run resumes by running the episodes that have no shard; nothing is lost or doubled.

``load_collection(DIR)`` returns a ``dict[str, np.ndarray]`` (schema version 1; K slots, F
features):

Episodes (E), sorted by index:

- ``episode_index`` (E,) int64: episode index i of the run (seed = ``run.json`` seed + i);
- ``episode_seed`` (E,) int64: its ``reset(seed=...)``;
- ``episode_object`` (E,) str: the object's name ("" if the episode failed);
- ``episode_error`` (E,) str: "" or "Type: message" when reset/probe raised (then no tables);
- ``episode_table_start``, ``episode_n_tables`` (E,) int64: its tables (global indices).

Tables (T), episode by episode in step order:

- ``table_episode``, ``table_seed`` (T,) int64: episode index and seed of the table;
- ``table_step`` (T,) int64: 0 = the reset's observation, +1 per "next viewpoint";
- ``table_viewpoint`` (T,) int64: ``info["viewpoint"]`` (unreachable viewpoints are skipped);
- ``table_unreachable`` (T,) bool: ``info["unreachable_viewpoint"]``;
- ``table_features`` (T, K, F) float32: ``obs["candidates"]`` (zeros where a slot is empty);
- ``table_mask`` (T, K + 1) int8: ``obs["action_mask"]`` (last = next viewpoint, always 1);
- ``table_next`` (T,) int64: global index of the table "next viewpoint" leads to; ``-1``
  (``END_OF_EPISODE``): it ends the episode (truncated); ``-2`` (``NOT_RECORDED``): the run did
  not record it (first-view probes stop after table 0);
- ``table_row_start``, ``table_n_rows`` (T,) int64: the table's rows (n = filled slots);
- ``table_state`` (T, S) float64: ``mj_getState(..., mjSTATE_INTEGRATION)`` at the observation,
  NaN-padded to the longest; ``table_state_size`` (T,) int64 its valid length.

Rows (R), one per filled slot, table by table in slot order:

- ``table`` (R,) int64: global table index; ``episode``, ``seed``, ``step``, ``viewpoint``
  (R,) int64 and ``object`` (R,) str: copied from the table and episode;
- ``slot`` (R,) int64: the action index; ``strategy`` (R,) str ("sphere" .. "centroid");
  ``preshape`` (R,) str ("spherical" / "cylindrical"); ``score`` (R,) float32;
- ``features`` (R, F) float32: the slot's observation row (= ``table_features[table, slot]``);
- ``success`` (R,) bool: the trial held the object (env.step's reward 1); ``reason`` (R,) str:
  "" on success, else one of ``sim.trial.REASONS``;
- ``lift_height``, ``sim_time`` (R,) float64: as in env.step's ``info["outcome"]``;
- ``approach_pos_error`` (m), ``approach_rot_error`` (rad) (R,) float64: palm to pre-grasp
  after the approach (NaN where the trial stopped before it);
- ``touching``, ``arm_touching`` (R,) bool: the robot (an arm link) touched something during
  the approach; ``contacts_closed`` (R,) int64: hand-object contacts after closing (0: none or
  it never closed);
- ``diagnosis`` (R,) str: JSON of every diagnosis field of the trial (``probe.SlotTrial``).

Also ``candidate_features`` (F,) str (the column names) and ``strategies`` (5,) str.

Everything except ``run.json``'s provenance is a function of the settings and the seeds: two
collections of the same seeds give identical arrays (wall times are not stored).
"""

from __future__ import annotations

import json
import os
import re
import zipfile
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, STRATEGIES
from shapegrasp_env.evaluation.probe import ProbedEpisode

SCHEMA_VERSION = 1
RUN_FILE = "run.json"
SHARD_DIR = "shards"
_SHARD_NAME = re.compile(r"^ep_(\d{6,})\.npz$")

NOT_RECORDED = -2
"""``table_next`` of a table whose successor the run did not record (first-view probes)."""
END_OF_EPISODE = -1
"""``table_next`` where "next viewpoint" ends the episode."""

_ROW_FLOATS = ("lift_height", "sim_time", "approach_pos_error", "approach_rot_error")


def shard_path(directory: str | Path, index: int) -> Path:
    return Path(directory) / SHARD_DIR / f"ep_{index:06d}.npz"


def done_episodes(directory: str | Path) -> set[int]:
    """Episode indices that have a (complete) shard in ``directory``."""
    shards = Path(directory) / SHARD_DIR
    if not shards.is_dir():
        return set()
    return {int(m.group(1)) for p in shards.iterdir() if (m := _SHARD_NAME.match(p.name))}


def episode_arrays(index: int, seed: int, n_slots: int, episode: ProbedEpisode | None = None,
                   error: str = "") -> dict[str, np.ndarray]:
    """The shard content of one episode (local table indices; ``error`` when it failed)."""
    n_features = len(CANDIDATE_FEATURES)
    tables = episode.tables if episode is not None else ()
    rows = [(t, trial) for t in tables for trial in t.trials]
    n_last = len(tables) - 1
    nxt = [i + 1 if i < n_last else
           (END_OF_EPISODE if episode.truncated_after_last else NOT_RECORDED)
           for i in range(len(tables))]
    k = n_slots
    state_len = max((t.state.size for t in tables), default=0)
    states = np.full((len(tables), state_len), np.nan)
    for i, t in enumerate(tables):
        states[i, : t.state.size] = t.state
    diag = [trial.diagnosis for _, trial in rows]
    return {
        "index": np.int64(index),
        "seed": np.int64(seed),
        "object": np.str_(episode.objects[0] if episode is not None else ""),
        "error": np.str_(error),
        "table_step": np.array([t.step for t in tables], dtype=np.int64),
        "table_viewpoint": np.array([t.viewpoint for t in tables], dtype=np.int64),
        "table_unreachable": np.array([t.unreachable_viewpoint for t in tables], dtype=bool),
        "table_features": np.array([t.features for t in tables], dtype=np.float32).reshape(
            len(tables), k, n_features),
        "table_mask": np.array([t.mask for t in tables], dtype=np.int8).reshape(
            len(tables), k + 1),
        "table_next_local": np.array(nxt, dtype=np.int64),
        "table_state": states,
        "table_state_size": np.array([t.state.size for t in tables], dtype=np.int64),
        "row_table_local": np.array([t.step for t, _ in rows], dtype=np.int64),
        "slot": np.array([tr.slot for _, tr in rows], dtype=np.int64),
        "strategy": np.array([tr.strategy for _, tr in rows], dtype="<U8"),
        "preshape": np.array([tr.preshape for _, tr in rows], dtype="<U11"),
        "score": np.array([tr.score for _, tr in rows], dtype=np.float32),
        "features": np.array([tr.features for _, tr in rows], dtype=np.float32).reshape(
            len(rows), n_features),
        "success": np.array([tr.success for _, tr in rows], dtype=bool),
        "reason": np.array([tr.reason or "" for _, tr in rows], dtype="<U12"),
        "lift_height": np.array([tr.lift_height for _, tr in rows], dtype=np.float64),
        "sim_time": np.array([tr.sim_time for _, tr in rows], dtype=np.float64),
        "approach_pos_error": np.array([d.get("approach_pos_error", np.nan) for d in diag],
                                       dtype=np.float64),
        "approach_rot_error": np.array([d.get("approach_rot_error", np.nan) for d in diag],
                                       dtype=np.float64),
        "touching": np.array([bool(d.get("touching", False)) for d in diag], dtype=bool),
        "arm_touching": np.array([bool(d.get("arm_touching", False)) for d in diag],
                                 dtype=bool),
        "contacts_closed": np.array([int(d.get("contacts_closed", 0)) for d in diag],
                                    dtype=np.int64),
        "diagnosis": np.array([json.dumps(d, sort_keys=True) for d in diag], dtype=np.str_),
    }


def write_shard(directory: str | Path, index: int, arrays: dict[str, np.ndarray]) -> Path:
    """Write one episode's shard atomically (temporary file, fsync, rename)."""
    path = shard_path(directory, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load_collection(directory: str | Path,
                    episodes: Sequence[int] | None = None) -> dict[str, np.ndarray]:
    """Every shard of ``directory`` (or only ``episodes``) as one set of arrays (module doc).

    FileNotFoundError when ``directory`` has no ``run.json`` or a requested shard is missing;
    ValueError when a shard is unreadable or from another schema.
    """
    directory = Path(directory)
    run_file = directory / RUN_FILE
    if not run_file.is_file():
        raise FileNotFoundError(f"{directory} is not a collection: no {RUN_FILE}")
    run = json.loads(run_file.read_text())
    if run.get("schema_version") != SCHEMA_VERSION:
        raise ValueError(f"{run_file}: schema_version {run.get('schema_version')!r}, this code "
                         f"reads {SCHEMA_VERSION}")
    features = tuple(run["candidate_features"])
    indices = sorted(done_episodes(directory)) if episodes is None else list(episodes)
    shards = []
    for index in indices:
        path = shard_path(directory, index)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: episode {index} was not collected")
        try:
            with np.load(path, allow_pickle=False) as z:
                shards.append({key: z[key] for key in z.files})
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise ValueError(f"{path} is not a readable shard ({type(exc).__name__}: {exc}); "
                             f"delete it and rerun the collection (it resumes) to collect "
                             f"episode {index} again") from exc
    return _concatenate(shards, features)


def _concatenate(shards: list[dict[str, np.ndarray]], features: tuple[str, ...]
                 ) -> dict[str, np.ndarray]:
    n_f = len(features)
    k = next((s["table_features"].shape[1] for s in shards), 0)
    state_len = max((s["table_state"].shape[1] for s in shards), default=0)
    out: dict[str, list] = {key: [] for key in (
        "episode_table_start", "episode_n_tables", "table_episode", "table_seed", "table_next",
        "table_row_start", "table_n_rows", "table_state", "table", "episode", "seed", "step",
        "viewpoint", "object")}
    n_tables = n_rows = 0
    for s in shards:
        t = len(s["table_step"])
        r = len(s["slot"])
        out["episode_table_start"].append(n_tables)
        out["episode_n_tables"].append(t)
        out["table_episode"].append(np.full(t, s["index"], dtype=np.int64))
        out["table_seed"].append(np.full(t, s["seed"], dtype=np.int64))
        local_next = s["table_next_local"]
        out["table_next"].append(np.where(local_next >= 0, local_next + n_tables, local_next))
        local = s["row_table_local"]
        counts = np.bincount(local, minlength=t) if r else np.zeros(t, dtype=np.int64)
        out["table_n_rows"].append(counts.astype(np.int64))
        out["table_row_start"].append(n_rows + np.concatenate([[0], np.cumsum(counts)[:-1]])
                                      .astype(np.int64) if t else np.zeros(0, np.int64))
        states = np.full((t, state_len), np.nan)
        states[:, : s["table_state"].shape[1]] = s["table_state"]
        out["table_state"].append(states)
        out["table"].append(local + n_tables)
        out["episode"].append(np.full(r, s["index"], dtype=np.int64))
        out["seed"].append(np.full(r, s["seed"], dtype=np.int64))
        out["step"].append(s["table_step"][local])
        out["viewpoint"].append(s["table_viewpoint"][local])
        out["object"].append(np.full(r, str(s["object"])))  # dtype=np.str_ would keep 1 char
        n_tables += t
        n_rows += r

    def cat(key: str, empty: np.ndarray) -> np.ndarray:
        parts = [s[key] for s in shards]
        return np.concatenate(parts) if parts else empty

    result: dict[str, np.ndarray] = {
        "candidate_features": np.array(features, dtype=np.str_),
        "strategies": np.array(STRATEGIES, dtype=np.str_),
        "episode_index": np.array([s["index"] for s in shards], dtype=np.int64),
        "episode_seed": np.array([s["seed"] for s in shards], dtype=np.int64),
        "episode_object": np.array([str(s["object"]) for s in shards], dtype=np.str_),
        "episode_error": np.array([str(s["error"]) for s in shards], dtype=np.str_),
        "episode_table_start": np.array(out["episode_table_start"], dtype=np.int64),
        "episode_n_tables": np.array(out["episode_n_tables"], dtype=np.int64),
    }
    for key in ("table_episode", "table_seed", "table_next", "table_row_start", "table_n_rows",
                "table", "episode", "seed", "step", "viewpoint"):
        result[key] = np.concatenate(out[key]) if out[key] else np.zeros(0, np.int64)
    result["object"] = (np.concatenate(out["object"]) if out["object"]
                        else np.zeros(0, dtype=np.str_))
    result["table_state"] = (np.concatenate(out["table_state"]) if out["table_state"]
                             else np.zeros((0, 0)))
    result.update(
        table_step=cat("table_step", np.zeros(0, np.int64)),
        table_viewpoint=cat("table_viewpoint", np.zeros(0, np.int64)),
        table_unreachable=cat("table_unreachable", np.zeros(0, bool)),
        table_features=cat("table_features", np.zeros((0, k, n_f), np.float32)),
        table_mask=cat("table_mask", np.zeros((0, k + 1), np.int8)),
        table_state_size=cat("table_state_size", np.zeros(0, np.int64)),
        slot=cat("slot", np.zeros(0, np.int64)),
        strategy=cat("strategy", np.zeros(0, "<U8")),
        preshape=cat("preshape", np.zeros(0, "<U11")),
        score=cat("score", np.zeros(0, np.float32)),
        features=cat("features", np.zeros((0, n_f), np.float32)),
        success=cat("success", np.zeros(0, bool)),
        reason=cat("reason", np.zeros(0, "<U12")),
        touching=cat("touching", np.zeros(0, bool)),
        arm_touching=cat("arm_touching", np.zeros(0, bool)),
        contacts_closed=cat("contacts_closed", np.zeros(0, np.int64)),
        diagnosis=cat("diagnosis", np.zeros(0, np.str_)),
    )
    for key in _ROW_FLOATS:
        result[key] = cat(key, np.zeros(0, np.float64))
    return result
