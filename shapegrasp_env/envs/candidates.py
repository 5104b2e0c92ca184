"""The candidate table: tracked pre-grasps sorted into the action space's fixed slots.

Slots are grouped by strategy in the order of ``STRATEGIES`` with ``slots_per_strategy``
slots each, best score first within a strategy (design.md, "Spaces"). Each slot has one row of
``CANDIDATE_FEATURES`` in the observation; an empty slot is a row of zeros.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shapegrasp_env.perception import PreGrasp

STRATEGIES: tuple[str, ...] = ("sphere", "cylinder", "box", "disk", "centroid")

# name, low, high: every feature has finite bounds so the observation space is a proper Box.
_FEATURES: tuple[tuple[str, float, float], ...] = (
    ("valid", 0.0, 1.0),
    ("score", 0.0, 1.0),
    ("preshape_spherical", 0.0, 1.0),
    ("approach_x", -1.0, 1.0),  # approach direction (hand +z) in the world frame
    ("approach_y", -1.0, 1.0),
    ("approach_z", -1.0, 1.0),
    ("rel_x", -1.0, 1.0),  # palm position minus the scene's object site, metres, clipped
    ("rel_y", -1.0, 1.0),
    ("rel_z", -1.0, 1.0),
    ("size_major", 0.0, 0.5),  # radius (sphere, cylinder, disk) or longer box edge, metres
    ("size_minor", 0.0, 0.5),  # cylinder height, shorter box edge; else 0
    ("camera_distance", 0.0, 4.0),  # palm to sensor, metres
    ("accessibility", 0.0, 1.0),  # score factor from sweeping the hand along the approach
    ("env_match", 0.0, 1.0),  # g_points / g_maxpoints: environment inside the closing volume
    ("refined", 0.0, 1.0),  # the environment refinement moved the pose
    ("viewpoint", 0.0, 1.0),  # index of the viewpoint it was seen from / (n_viewpoints - 1)
)
CANDIDATE_FEATURES: tuple[str, ...] = tuple(name for name, _, _ in _FEATURES)
FEATURE_LOW = np.array([lo for _, lo, _ in _FEATURES], dtype=np.float32)
FEATURE_HIGH = np.array([hi for _, _, hi in _FEATURES], dtype=np.float32)


@dataclass(frozen=True)
class CandidateTable:
    """The pre-grasp behind each slot (None = empty) and the observation rows."""

    slots: tuple[PreGrasp | None, ...]
    features: np.ndarray  # (K, F) float32
    mask: np.ndarray  # (K + 1,) int8, the last entry ("next viewpoint") always 1

    def describe(self) -> list[dict | None]:
        """JSON-friendly description of every slot, for ``info``."""
        out: list[dict | None] = []
        for index, pg in enumerate(self.slots):
            if pg is None:
                out.append(None)
                continue
            out.append(
                {
                    "slot": index,
                    "strategy": pg.strategy,
                    "score": float(pg.score),
                    "preshape": pg.preshape,
                    "pose": np.asarray(pg.pose).round(5).tolist(),
                    "primitive": primitive_summary(pg.primitive),
                }
            )
        return out


def primitive_summary(primitive: object) -> dict:
    """Plain dict of a primitive dataclass (arrays as lists)."""
    if primitive is None:
        return {}
    out: dict = {}
    for key, value in vars(primitive).items():
        if isinstance(value, np.ndarray):
            out[key] = value.round(5).tolist()
        elif isinstance(value, (float, np.floating)):
            out[key] = round(float(value), 5)
        elif isinstance(value, (int, str, bool)):
            out[key] = value
    return out


def primitive_sizes(primitive: object) -> tuple[float, float]:
    """(major, minor) size features of a primitive, in metres."""
    kind = getattr(primitive, "kind", "")
    if kind == "cylinder":
        return float(primitive.radius), float(primitive.height)
    if kind in ("sphere", "disk"):
        return float(primitive.radius), 0.0
    if kind == "box":
        edges = sorted(np.asarray(primitive.size, dtype=float)[:2], reverse=True)
        return float(edges[0]), float(edges[1])
    radius = getattr(primitive, "radius", 0.0)
    return float(radius or 0.0), 0.0


def build_table(
    pregrasps: Sequence[PreGrasp],
    slots_per_strategy: int,
    object_site: np.ndarray,
    camera_position: np.ndarray,
    viewpoint_fraction: float,
) -> CandidateTable:
    """Fill each strategy's slots with its best pre-grasps (by score)."""
    k = len(STRATEGIES) * slots_per_strategy
    slots: list[PreGrasp | None] = [None] * k
    features = np.zeros((k, len(CANDIDATE_FEATURES)), dtype=np.float32)
    for s_index, strategy in enumerate(STRATEGIES):
        ranked = sorted((pg for pg in pregrasps if pg.strategy == strategy), key=lambda p: -p.score)
        for rank, pg in enumerate(ranked[:slots_per_strategy]):
            slot = s_index * slots_per_strategy + rank
            slots[slot] = pg
            features[slot] = _features(pg, object_site, camera_position, viewpoint_fraction)
    mask = np.ones(k + 1, dtype=np.int8)
    mask[:k] = [pg is not None for pg in slots]
    return CandidateTable(slots=tuple(slots), features=features, mask=mask)


def _features(
    pg: PreGrasp, object_site: np.ndarray, camera_position: np.ndarray, viewpoint_fraction: float
) -> np.ndarray:
    pose = np.asarray(pg.pose, dtype=float)
    major, minor = primitive_sizes(pg.primitive)
    row = np.array(
        [
            1.0,
            pg.score,
            1.0 if pg.preshape == "spherical" else 0.0,
            *pose[:3, 2],
            *(pose[:3, 3] - object_site),
            major,
            minor,
            np.linalg.norm(pose[:3, 3] - camera_position),
            pg.accessibility,
            pg.g_points / pg.g_maxpoints if pg.g_maxpoints > 0 else 0.0,
            1.0 if pg.refined else 0.0,
            viewpoint_fraction,
        ],
        dtype=np.float32,
    )
    return np.clip(row, FEATURE_LOW, FEATURE_HIGH)
