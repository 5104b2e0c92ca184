"""A training env that replays collected candidate tables instead of simulating them.

A collection (``scripts/collect.py``, ``evaluation.collection``) holds, for seeded episodes,
every candidate table the real env observed along its "next viewpoint" path and the physical
trial outcome of every filled slot, each run from the restored MuJoCo state. ``ReplayEnv``
plays those episodes back with the real env's spaces and episode rules:

- ``reset`` starts a recorded episode at its first table (drawn with ``self.np_random``, or
  ``options={"episode": i}`` for episode index ``i``);
- a filled slot ends the episode (terminated) with reward = its recorded outcome (1 held,
  0 failed), ``info["outcome"]`` as the real env's; an empty slot is a failed attempt;
- "next viewpoint" moves to the episode's recorded next table (reward 0); at the last table
  it truncates the episode, as the real env does at its last viewpoint (a run that recorded
  only first views truncates there too).

The observation space is the real env's (``depth`` included) so a model trained here predicts
on ``gym.make("ShapeGrasp-Table-v0")``'s observations; the depth image is not recorded and is
zeros (the learner's networks ignore it). Deterministic for a seed; thousands of steps per
second (no physics, no rendering, no perception).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, FEATURE_HIGH, FEATURE_LOW, STRATEGIES
from shapegrasp_env.envs.config import ScenarioConfig, scenario_config

END_OF_EPISODE = -1
NOT_RECORDED = -2
_REQUIRED = ("candidate_features", "episode_index", "episode_object", "episode_error",
             "episode_table_start", "episode_n_tables", "table_features", "table_mask",
             "table_next", "table", "slot", "success", "reason")


def usable_episodes(data: Mapping[str, np.ndarray]) -> np.ndarray:
    """Positions (into the ``episode_*`` arrays) of episodes with at least one table."""
    ok = (np.asarray(data["episode_error"]) == "") & (np.asarray(data["episode_n_tables"]) > 0)
    return np.flatnonzero(ok)


def split_by_object(data: Mapping[str, np.ndarray], val_fraction: float, seed: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) episode positions; no object is in both. ``val_fraction`` of the
    objects (at least one when there are two or more), drawn with ``seed``, validate."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    usable = usable_episodes(data)
    objects = np.asarray(data["episode_object"])[usable]
    names = np.unique(objects)
    n_val = int(round(val_fraction * len(names)))
    if val_fraction > 0 and len(names) >= 2:
        n_val = min(max(1, n_val), len(names) - 1)
    chosen = set(np.random.default_rng(seed).choice(names, size=n_val, replace=False).tolist())
    is_val = np.array([o in chosen for o in objects], dtype=bool)
    return usable[~is_val], usable[is_val]


class ReplayEnv(gym.Env):
    """Replays a collection's episodes (module docstring) with the real env's spaces.

    ``data``: ``load_collection(DIR)``'s arrays or the folder itself; ``episodes``: positions
    of the episodes to play (default: every usable one); ``scenario``, ``sensor``: only for the
    observation space's depth shape and range (the collection's scenario's defaults).
    """

    metadata = {"render_modes": []}

    def __init__(self, data: Mapping[str, np.ndarray] | str | Path,
                 episodes: Sequence[int] | np.ndarray | None = None,
                 scenario: str = "table", **config_overrides: Any) -> None:
        if isinstance(data, (str, Path)):
            from shapegrasp_env.evaluation.collection import load_collection

            data = load_collection(data)
        missing = [k for k in _REQUIRED if k not in data]
        if missing:
            raise ValueError(f"not a collection's arrays: missing {missing}")
        features = tuple(str(f) for f in data["candidate_features"])
        if features != CANDIDATE_FEATURES:
            raise ValueError("the collection's candidate features differ from this code's "
                             f"({len(features)} vs {len(CANDIDATE_FEATURES)} columns): collect "
                             "it again with the current env")
        table_features = np.asarray(data["table_features"], dtype=np.float32)
        n_tables, k, _ = table_features.shape
        if k % len(STRATEGIES):
            raise ValueError(f"{k} slots is not a whole number per strategy")
        self.config: ScenarioConfig = scenario_config(
            scenario, slots_per_strategy=k // len(STRATEGIES), **config_overrides)
        self.n_slots = k
        self.candidate_features = CANDIDATE_FEATURES
        self.next_viewpoint_action = k
        self.action_space = spaces.Discrete(k + 1)
        sensor = self.config.sensor
        self.observation_space = spaces.Dict({
            "depth": spaces.Box(0.0, sensor.max_range, (sensor.height, sensor.width),
                                np.float32),
            "candidates": spaces.Box(np.tile(FEATURE_LOW, (k, 1)), np.tile(FEATURE_HIGH, (k, 1)),
                                     dtype=np.float32),
            "action_mask": spaces.Box(0, 1, (k + 1,), np.int8),
        })
        self._depth_shape = (sensor.height, sensor.width)
        self._features = np.clip(table_features, FEATURE_LOW, FEATURE_HIGH)
        self._mask = np.asarray(data["table_mask"], dtype=np.int8)
        self._next = np.asarray(data["table_next"], dtype=np.int64)
        # outcome of (table, slot): 1 held, 0 failed, -1 empty slot
        self._outcome = np.full((n_tables, k), -1, dtype=np.int8)
        rows_table = np.asarray(data["table"], dtype=np.int64)
        rows_slot = np.asarray(data["slot"], dtype=np.int64)
        self._outcome[rows_table, rows_slot] = np.asarray(data["success"], dtype=np.int8)
        self._reason = {(int(t), int(s)): str(r) for t, s, r in
                        zip(rows_table, rows_slot, data["reason"], strict=True)}
        starts = np.asarray(data["episode_table_start"], dtype=np.int64)
        self._episode_start = starts
        self._episode_index = np.asarray(data["episode_index"], dtype=np.int64)
        self._episode_object = np.asarray(data["episode_object"])
        usable = set(usable_episodes(data).tolist())
        chosen = sorted(usable) if episodes is None else [int(e) for e in episodes]
        bad = [e for e in chosen if e not in usable]
        if bad:
            raise ValueError(f"episodes {bad[:5]} have no tables (errors) or do not exist")
        if not chosen:
            raise ValueError("no episode to replay: the collection (or split) is empty")
        self.episodes = np.array(chosen, dtype=np.int64)
        self._table = -1
        self._position = -1

    # read-only views of the recorded tables (global table indices), for vectorized replay
    @property
    def features(self) -> np.ndarray:
        """(T, K, F) candidate rows of every recorded table."""
        return self._features

    @property
    def masks(self) -> np.ndarray:
        """(T, K + 1) action masks."""
        return self._mask

    @property
    def next_tables(self) -> np.ndarray:
        """(T,) the table "next viewpoint" leads to; < 0: it ends the episode."""
        return self._next

    @property
    def outcomes(self) -> np.ndarray:
        """(T, K) recorded outcome of each slot: 1 held, 0 failed, -1 empty."""
        return self._outcome

    @property
    def episode_starts(self) -> np.ndarray:
        """First table of each episode position."""
        return self._episode_start

    def reason(self, table: int, slot: int) -> str:
        """The recorded failure reason of a filled slot ("" when it held)."""
        return self._reason[(table, slot)]

    @property
    def episode_objects(self) -> list[str]:
        """The object of each replayed episode (in ``self.episodes`` order)."""
        return [str(o) for o in self._episode_object[self.episodes]]

    def episode_tables(self, position: int) -> list[int]:
        """The tables of episode ``position``'s "next viewpoint" path, first to last."""
        table, tables = int(self._episode_start[position]), []
        while table >= 0:
            tables.append(table)
            table = int(self._next[table])
        return tables

    def could_succeed(self, position: int) -> bool:
        """Whether some recorded slot held at some table of episode ``position``'s path."""
        return any(np.any(self._outcome[t] == 1) for t in self.episode_tables(position))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"episode"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; valid: episode")
        if "episode" in options:
            position = int(options["episode"])
            if position not in set(self.episodes.tolist()):
                raise ValueError(f"episode {position} is not one this env replays")
        else:
            position = int(self.episodes[self.np_random.integers(len(self.episodes))])
        self._position = position
        self._table = int(self._episode_start[position])
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        if self._table < 0:
            raise RuntimeError("call reset() before step()")
        a = int(np.asarray(action).item())
        if not 0 <= a <= self.n_slots:
            raise ValueError(f"action {action!r} is outside Discrete({self.n_slots + 1})")
        if a == self.next_viewpoint_action:
            nxt = int(self._next[self._table])
            if nxt < 0:  # the last recorded table: the real env truncates here too
                obs, info = self._obs(), self._info()
                self._table = -1
                return obs, 0.0, False, True, info
            self._table = nxt
            return self._obs(), 0.0, False, False, self._info()
        outcome = int(self._outcome[self._table, a])
        if outcome < 0:
            info = {"invalid_action": True, "success": False, "reason": "empty_slot"}
        else:
            info = {"invalid_action": False, "success": bool(outcome),
                    "reason": self._reason[(self._table, a)] or None,
                    "strategy": STRATEGIES[a // self.config.slots_per_strategy], "slot": a}
        obs, full = self._obs(), self._info(info)
        self._table = -1
        return obs, float(outcome > 0), True, False, full

    def action_masks(self) -> np.ndarray:
        if self._table < 0:
            mask = np.zeros(self.n_slots + 1, dtype=bool)
            mask[-1] = True
            return mask
        return self._mask[self._table].astype(bool)

    def _obs(self) -> dict[str, np.ndarray]:
        return {"depth": np.zeros(self._depth_shape, np.float32),  # not recorded
                "candidates": self._features[self._table].copy(),
                "action_mask": self._mask[self._table].copy()}

    def _info(self, outcome: dict[str, Any] | None = None) -> dict[str, Any]:
        info: dict[str, Any] = {"replay_episode": int(self._episode_index[self._position]),
                                "objects": [str(self._episode_object[self._position])],
                                "table": self._table}
        if outcome is not None:
            info["outcome"] = outcome
            info["invalid_action"] = outcome["invalid_action"]
        return info

