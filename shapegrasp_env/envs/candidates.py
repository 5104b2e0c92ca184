"""The candidate table: tracked pre-grasps sorted into the action space's fixed slots.

Slots are grouped by strategy in the order of ``STRATEGIES`` with ``slots_per_strategy``
slots each, best score first within a strategy (docs/env.md, "Observation"). Each slot has
one row of ``CANDIDATE_FEATURES`` in the observation; an empty slot is a row of zeros.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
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
    # which strategy's slot and its rank there: a network shared over slots needs them
    *((f"strategy_{name}", 0.0, 1.0) for name in STRATEGIES),
    ("rank", 0.0, 1.0),  # rank within the strategy / (slots_per_strategy - 1), 0 = best
    ("closing_x", -1.0, 1.0),  # closing direction (hand +x, finger 3 -> fingers 1/2), world
    ("closing_y", -1.0, 1.0),  # (the hand's roll: thumb-left and thumb-right twins differ)
    ("closing_z", -1.0, 1.0),
    ("closing_width", 0.0, 1.0),  # the primitive's extent along the closing direction, m
    ("approach_depth", 0.0, 1.0),  # its extent along the approach direction, m
    ("width_ratio", 0.0, 1.0),  # closing_width / the primitive's largest extent
    ("inlier_ratio", 0.0, 1.0),  # fit quality terms (perception.primitives.FitQuality);
    ("visibility", 0.0, 1.0),  # 0 for the centroid baseline, which fits nothing
    ("shape_ratio", 0.0, 1.0),
    ("evidence", 0.0, 1.0),
    ("track_seen", 0.0, 1.0),  # share of the observation's frames its track was seen in
    ("reach_pregrasp", 0.0, 1.0),  # the trial's IK solves the pre-grasp pose
    ("reach_intermediate", 0.0, 1.0),  # ... and the intermediate pose 10 cm behind it
    ("palm_clearance", -0.5, 1.5),  # palm height above the table top, m
    ("fingertip_clearance", -0.5, 1.5),  # lowest open fingertip above the table top, m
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


def primitive_extent(primitive: object, direction: np.ndarray) -> float:
    """Width of the fitted primitive along the unit ``direction`` (world frame), metres."""
    u = np.asarray(direction, dtype=float)
    kind = getattr(primitive, "kind", "")
    if kind == "sphere":
        return 2.0 * float(primitive.radius)
    if kind == "cylinder":
        along = abs(float(np.dot(primitive.axis, u)))
        return (float(primitive.height) * along
                + 2.0 * float(primitive.radius) * np.sqrt(max(0.0, 1.0 - along**2)))
    if kind == "disk":
        along = abs(float(np.dot(primitive.normal, u)))
        return 2.0 * float(primitive.radius) * np.sqrt(max(0.0, 1.0 - along**2))
    if kind == "box":  # the visible face: edges 1, 2 (depth 0, unobserved)
        return float(np.abs(np.asarray(primitive.rotation).T @ u) @ np.asarray(primitive.size))
    if kind == "cluster":  # world-axis-aligned extent of the centroid baseline's points
        return float(np.abs(u) @ np.asarray(primitive.extent))
    return 0.0


def primitive_largest_extent(primitive: object) -> float:
    """The primitive's largest width, metres (the object's size as perception sees it)."""
    kind = getattr(primitive, "kind", "")
    if kind == "sphere":
        return 2.0 * float(primitive.radius)
    if kind == "cylinder":
        return max(float(primitive.height), 2.0 * float(primitive.radius))
    if kind == "disk":
        return 2.0 * float(primitive.radius)
    if kind == "box":
        return float(np.max(primitive.size))
    if kind == "cluster":
        return float(np.max(primitive.extent))
    return 0.0


@dataclass(frozen=True)
class SlotContext:
    """What the env knows about a pre-grasp beyond perception (``slot_context``)."""

    track_seen: float = 1.0
    reach_pregrasp: bool = True
    reach_intermediate: bool = True
    fingertips_in_palm: np.ndarray | None = None  # (3, 3) open fingertips in the hand frame


def slot_context(
    scene, tracker, approach_offset: float, timestamps: Sequence[float]
) -> Callable[[PreGrasp], SlotContext]:
    """The per-slot context of an observation: track age, IK reachability, fingertips.

    ``tracker`` is the observation's ``HypothesisTracker`` after its last frame and
    ``timestamps`` the frames' times. Reachability runs the trial's own IK calls
    (``sim.trial``: the pre-grasp, then the intermediate pose ``approach_offset`` behind it
    from the pre-grasp's solution) from the scene's current state, so a 0 here is exactly a
    trial that would end ``unreachable``. The IK works on scratch data: the scene, the RNG and
    the episode are untouched (~2 ms per candidate, measured on the table scene).
    """
    from shapegrasp_env.sim.arm import solve_ik  # the sim only where an env observes

    horizon = max(tracker.config.max_age_s, tracker.config.window_s)
    last = timestamps[-1] if len(timestamps) else 0.0
    window = max(1, sum(1 for t in timestamps if t > last - horizon - 1e-9))
    tips = _fingertips_in_palm(scene)

    def context(pg: PreGrasp) -> SlotContext:
        track = tracker.track_of(pg)
        seen = 1.0 if track is None else min(1.0, len(track.hits) / window)
        pose = np.asarray(pg.pose, dtype=float)
        q_pg = solve_ik(scene, pose)
        q_int = None
        if q_pg is not None:
            back = pose.copy()
            back[:3, 3] -= approach_offset * pose[:3, 2] / np.linalg.norm(pose[:3, 2])
            q_int = solve_ik(scene, back, q_ref=q_pg)
        return SlotContext(track_seen=seen, reach_pregrasp=q_pg is not None,
                           reach_intermediate=q_int is not None, fingertips_in_palm=tips)

    return context


def _fingertips_in_palm(scene) -> np.ndarray | None:
    """The fingertip sites in the palm frame, the hand as it is (open) during observation."""
    model, data = scene.model, scene.data
    try:
        palm = model.site("palm").id
        tips = [model.site(f"f{i}_tip").id for i in (1, 2, 3)]
    except KeyError:
        return None
    R = data.site_xmat[palm].reshape(3, 3)
    return (data.site_xpos[tips] - data.site_xpos[palm]) @ R


def build_table(
    pregrasps: Sequence[PreGrasp],
    slots_per_strategy: int,
    object_site: np.ndarray,
    camera_position: np.ndarray,
    viewpoint_fraction: float,
    context: Callable[[PreGrasp], SlotContext] | None = None,
) -> CandidateTable:
    """Fill each strategy's slots with its best pre-grasps (by score).

    ``object_site`` is on the table top (its z is the clearance features' zero); ``context``
    gives what perception does not know (``slot_context``; default: seen in every frame,
    reachable, no fingertip geometry).
    """
    k = len(STRATEGIES) * slots_per_strategy
    slots: list[PreGrasp | None] = [None] * k
    features = np.zeros((k, len(CANDIDATE_FEATURES)), dtype=np.float32)
    for s_index, strategy in enumerate(STRATEGIES):
        ranked = sorted((pg for pg in pregrasps if pg.strategy == strategy), key=lambda p: -p.score)
        for rank, pg in enumerate(ranked[:slots_per_strategy]):
            slot = s_index * slots_per_strategy + rank
            slots[slot] = pg
            extra = context(pg) if context is not None else SlotContext()
            features[slot] = _features(pg, object_site, camera_position, viewpoint_fraction,
                                       s_index, rank / max(1, slots_per_strategy - 1), extra)
    mask = np.ones(k + 1, dtype=np.int8)
    mask[:k] = [pg is not None for pg in slots]
    return CandidateTable(slots=tuple(slots), features=features, mask=mask)


def _features(
    pg: PreGrasp, object_site: np.ndarray, camera_position: np.ndarray, viewpoint_fraction: float,
    strategy_index: int, rank: float, extra: SlotContext,
) -> np.ndarray:
    pose = np.asarray(pg.pose, dtype=float)
    major, minor = primitive_sizes(pg.primitive)
    closing, approach = pose[:3, 0], pose[:3, 2]
    width = primitive_extent(pg.primitive, closing)
    largest = primitive_largest_extent(pg.primitive)
    quality = pg.quality
    terms = ((quality.inlier_ratio, quality.visibility, quality.shape_ratio, quality.evidence)
             if quality is not None else (0.0, 0.0, 0.0, 0.0))
    table_z = float(object_site[2])
    palm_z = float(pose[2, 3])
    if extra.fingertips_in_palm is not None:
        tip_z = float((pose[:3, :3] @ extra.fingertips_in_palm.T)[2].min()) + palm_z
    else:
        tip_z = palm_z
    strategy = np.zeros(len(STRATEGIES))
    strategy[strategy_index] = 1.0
    row = np.array(
        [
            1.0,
            pg.score,
            1.0 if pg.preshape == "spherical" else 0.0,
            *approach,
            *(pose[:3, 3] - object_site),
            major,
            minor,
            np.linalg.norm(pose[:3, 3] - camera_position),
            pg.accessibility,
            pg.g_points / pg.g_maxpoints if pg.g_maxpoints > 0 else 0.0,
            1.0 if pg.refined else 0.0,
            viewpoint_fraction,
            *strategy,
            rank,
            *closing,
            width,
            primitive_extent(pg.primitive, approach),
            width / largest if largest > 0 else 0.0,
            *terms,
            extra.track_seen,
            float(extra.reach_pregrasp),
            float(extra.reach_intermediate),
            palm_z - table_z,
            tip_z - table_z,
        ],
        dtype=np.float32,
    )
    return np.clip(np.nan_to_num(row, nan=0.0), FEATURE_LOW, FEATURE_HIGH)
