"""A small synthetic trial collection on disk, in the collector's own format.

Episodes, tables and slot outcomes are made up (no physics), written with
``evaluation.collection``'s shard writer and a ``run.json`` like ``collect.py``'s, so the
replay env and replay training read it exactly as they read a real collection. Success is a
known function of one feature: a slot holds iff its ``inlier_ratio`` is above 0.5, while its
descriptor ``score`` is drawn independently (so the descriptor policy is at chance here and a
learner must find the deciding feature).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES, FEATURE_HIGH, FEATURE_LOW
from shapegrasp_env.evaluation import collection
from shapegrasp_env.evaluation.probe import ProbedEpisode, ProbedTable, SlotTrial

K = 15
COL = {name: i for i, name in enumerate(CANDIDATE_FEATURES)}
STRATEGY_NAMES = ("sphere", "cylinder", "box", "disk", "centroid")


def random_table(rng: np.random.Generator, n_filled: int, n_good: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(features (K, F), mask (K + 1,), success (K,)) with ``n_good`` of the filled slots
    holding: those have inlier_ratio in (0.6, 1], the others in [0, 0.4)."""
    features = np.zeros((K, len(CANDIDATE_FEATURES)), np.float32)
    mask = np.zeros(K + 1, np.int8)
    mask[-1] = 1
    success = np.zeros(K, bool)
    slots = rng.choice(K, size=n_filled, replace=False)
    good = set(rng.choice(slots, size=n_good, replace=False).tolist())
    for slot in slots:
        row = rng.uniform(FEATURE_LOW, FEATURE_HIGH).astype(np.float32)
        row[COL["valid"]] = 1.0
        row[[COL[f"strategy_{s}"] for s in STRATEGY_NAMES]] = 0.0
        row[COL[f"strategy_{STRATEGY_NAMES[slot // 3]}"]] = 1.0
        row[COL["rank"]] = (slot % 3) / 2
        row[COL["score"]] = rng.uniform(0.0, 1.0)
        row[COL["inlier_ratio"]] = (rng.uniform(0.6, 1.0) if slot in good
                                    else rng.uniform(0.0, 0.4))
        features[slot] = row
        mask[slot] = 1
        success[slot] = slot in good
    return features, mask, success


def write_collection(folder: Path, n_episodes: int = 40, n_objects: int = 8,
                     tables_per_episode: tuple[int, int] = (1, 3), seed: int = 0) -> Path:
    """A collection of ``n_episodes`` over ``n_objects`` objects; every table has 2-4 filled
    slots of which one (with probability 0.8; else none) holds."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for index in range(n_episodes):
        tables = []
        for step in range(int(rng.integers(tables_per_episode[0], tables_per_episode[1] + 1))):
            n_filled = int(rng.integers(2, 5))
            features, mask, success = random_table(rng, n_filled, int(rng.random() < 0.8))
            trials = tuple(
                SlotTrial(slot=int(s), strategy=STRATEGY_NAMES[s // 3],
                          score=float(features[s, COL["score"]]),
                          preshape="spherical" if s // 3 in (0, 3, 4) else "cylindrical",
                          features=features[s], success=bool(success[s]),
                          reason=None if success[s] else "slipped", lift_height=0.3,
                          sim_time=5.0, wall_time=0.0, object=f"obj_{index % n_objects}")
                for s in np.flatnonzero(mask[:K]))
            tables.append(ProbedTable(step=step, viewpoint=step, features=features, mask=mask,
                                      state=np.zeros(4), trials=trials))
        episode = ProbedEpisode(seed=1000 + index, objects=(f"obj_{index % n_objects}",),
                                tables=tuple(tables), truncated_after_last=True)
        collection.write_shard(folder, index, collection.episode_arrays(index, 1000 + index, K,
                                                                         episode))
    run = {"kind": "collection", "schema_version": collection.SCHEMA_VERSION,
           "settings": {"scenario": "table", "env_kwargs": {}, "seed": 1000,
                        "episodes": n_episodes, "viewpoints": "all"},
           "episodes": n_episodes, "candidate_features": list(CANDIDATE_FEATURES),
           "strategies": list(STRATEGY_NAMES)}
    (folder / collection.RUN_FILE).write_text(json.dumps(run))
    return folder
