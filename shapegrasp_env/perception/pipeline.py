"""``PerceptionPipeline.detect``: one depth frame in, ranked pre-grasps out (stateless).

Stages (each timed in ``Detection.timings_ms``): points, support (the dominant plane),
normals, segmentation, fitting, pregrasps, refinement, accessibility, centroid. Everything
is computed in the camera frame and mapped to the world frame at the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.perception.centroid import centroid_from_points, estimate_support
from shapegrasp_env.perception.config import PerceptionConfig, scaled_area_px, scaled_px
from shapegrasp_env.perception.descriptors import Hypothesis, describe
from shapegrasp_env.perception.environment import (
    environment_cloud,
    refine_pregrasp,
    sweep_collisions,
)
from shapegrasp_env.perception.inputs import check_inputs
from shapegrasp_env.perception.normals import estimate_surface, point_image
from shapegrasp_env.perception.pregrasp import PreGrasp, Region, pregrasps_for
from shapegrasp_env.perception.segmentation import Segment, segment_soup
from shapegrasp_env.perception.vec import clip01, norm
from shapegrasp_env.perception.warm import WarmStart, WarmState


@dataclass
class Detection:
    """Result of one frame (world frame)."""

    pregrasps: list[PreGrasp]  # best score first
    timings_ms: dict[str, float]
    centroid: PreGrasp | None = None  # the centroid baseline's candidate
    n_segments: int = 0
    n_hypotheses: int = 0
    hypotheses: list[Hypothesis] = field(default_factory=list)  # camera frame, all descriptors
    segments: list[Segment] = field(default_factory=list)  # the soup, all threshold sets
    warm: WarmState | None = None  # with ransac.warm_start: what the next frame starts from

    def by_strategy(self, strategy: str) -> list[PreGrasp]:
        """Pre-grasps of one strategy, best first."""
        return [p for p in self.pregrasps if p.strategy == strategy]


class PerceptionPipeline:
    """The paper's perception; ``detect`` is stateless (same input and seed, same output) unless
    ``ransac.warm_start`` is on and a ``previous`` detection is passed."""

    def __init__(self, config: PerceptionConfig | None = None) -> None:
        self.config = config or PerceptionConfig()

    def detect(self, depth: np.ndarray, intrinsics: CameraIntrinsics, world_T_camera: np.ndarray,
               rng: np.random.Generator | None = None,
               previous: Detection | None = None, centroid: bool | None = None) -> Detection:
        """Pre-grasps of one frame. ``rng`` drives RANSAC; default: seeded from the config.
        ``previous``: the last frame's detection from the same still camera, used only with
        ``ransac.warm_start`` (``perception.warm``; ignored otherwise). ``centroid``: whether
        to compute the centroid baseline's candidate (default ``centroid.enabled``); it draws
        nothing from ``rng``, so leaving it out changes nothing else."""
        cfg = self.config
        T = check_inputs(depth, intrinsics, world_T_camera)  # float64, rigid
        warm = None
        if cfg.ransac.warm_start:
            warm = WarmStart(previous.warm if previous is not None else None, depth.size, cfg)
        rng = rng if rng is not None else np.random.default_rng(cfg.ransac.seed)
        timings: dict[str, float] = {}
        clock = time.perf_counter
        t_start = t0 = clock()

        def lap(name: str) -> None:
            nonlocal t0
            t1 = clock()
            timings[name] = (t1 - t0) * 1e3
            t0 = t1

        points, valid = point_image(depth, intrinsics, cfg.min_depth, cfg.max_depth)
        lap("points")
        if not valid.any():
            timings["total"] = (clock() - t_start) * 1e3
            return Detection(pregrasps=[], timings_ms=timings)
        support = estimate_support(points, valid, cfg, rng)
        lap("support")
        w = intrinsics.width
        ref = cfg.normals.reference_width
        window = max(3, scaled_px(cfg.normals.window_px, w, ref, odd=True))
        surface = estimate_surface(points, valid, window, cfg.normals.min_valid_fraction)
        lap("normals")
        segments = segment_soup(surface, cfg.segmentation.threshold_sets,
                                scaled_area_px(cfg.segmentation.min_segment_px, w, ref),
                                cfg.segmentation.depth_floor, cfg.segmentation.max_segments,
                                cfg.segmentation.duplicate_iou)
        lap("segmentation")
        hyps = describe(surface, segments, intrinsics, cfg, rng, window, warm)
        if support is not None:
            hyps = [h for h in hyps if not _part_of_support(h.primitive, support, cfg)]
        hyps = _suppress_duplicate_primitives(hyps)
        lap("fitting")
        up = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # world up in the camera frame
        candidates: list[PreGrasp] = []
        for h in hyps:
            if h.quality.score >= cfg.pregrasp.min_score:
                candidates.extend(pregrasps_for(h.primitive, h.quality, up, cfg))
        candidates = [p for p in candidates if p.score >= cfg.pregrasp.min_score]
        candidates.sort(key=lambda p: -p.score)
        candidates = _suppress_duplicates(candidates)
        lap("pregrasps")
        stride = scaled_px(cfg.refine.crop_stride, w, ref)
        cloud = environment_cloud(surface, stride, intrinsics.fx, intrinsics.fy)
        if cfg.refine.enabled:
            seg_pixels = {s.segment_id: s.pixels for s in segments}
            refined: dict[tuple[int, str], tuple] = {}
            budget = cfg.refine.max_refined
            for pg in candidates:
                if pg.strategy not in ("sphere", "cylinder"):
                    continue
                key = (pg.segment_id, pg.strategy)
                if key in refined:  # the thumb-left/right twin: same region coordinates
                    q, g, gmax, e = refined[key]
                    pg.pose = pg.region.pose(np.asarray(q))
                    pg.region_coords, pg.g_points, pg.g_maxpoints, pg.e_surface = q, g, gmax, e
                    pg.refined = bool(np.any(np.abs(q) > 1e-6))
                    continue
                if budget <= 0:
                    continue
                budget -= 1
                start = None if warm is None else warm.previous_coords(*key)
                refine_pregrasp(pg, cloud, seg_pixels[pg.segment_id], cfg, start)
                if warm is not None:
                    warm.remember_coords(*key, pg.region_coords)
                refined[key] = (pg.region_coords, pg.g_points, pg.g_maxpoints, pg.e_surface)
        lap("refinement")
        if cfg.accessibility.enabled and candidates:
            acc_stride = scaled_px(cfg.accessibility.stride, w, ref)
            acc_cloud = cloud if acc_stride == stride else environment_cloud(
                surface, acc_stride, intrinsics.fx, intrinsics.fy)
            hits = sweep_collisions(np.stack([p.pose for p in candidates]), acc_cloud, cfg)
            kept = []
            for pg, n in zip(candidates, hits, strict=True):
                pg.collisions = int(round(n))
                if n > cfg.accessibility.max_collisions:
                    continue
                pg.accessibility = float(np.exp(-n / cfg.accessibility.collision_scale))
                pg.score = clip01(pg.score * pg.accessibility)
                kept.append(pg)
            candidates = kept
        lap("accessibility")
        candidates.sort(key=lambda p: -p.score)
        candidates = _suppress_duplicates(candidates)[: cfg.pregrasp.max_pregrasps]
        world = [_to_world(p, T) for p in candidates]
        centroid_candidate = None
        if cfg.centroid.enabled if centroid is None else centroid:
            centroid_candidate = centroid_from_points(points, valid, T, support, cfg)
        lap("centroid")
        timings["total"] = (clock() - t_start) * 1e3
        return Detection(pregrasps=world, timings_ms=timings, centroid=centroid_candidate,
                         n_segments=len(segments), n_hypotheses=len(hyps), hypotheses=hyps,
                         segments=segments, warm=None if warm is None else warm.state)


def _part_of_support(primitive, support: tuple[np.ndarray, float],
                     config: PerceptionConfig) -> bool:
    """A primitive that is the support surface itself (a box/disk face lying in the support
    plane: a sliver of table cut off by a dropout band) or lies behind it."""
    n, d = support
    margin = config.centroid.plane_distance
    if float(primitive.center @ n + d) < -margin:
        return True  # behind the table (seen through nothing: a fit to noise)
    normal = getattr(primitive, "normal", None)
    if normal is None:
        return False
    return (abs(float(normal @ n)) > np.cos(np.radians(config.centroid.coplanar_angle_deg))
            and abs(float(primitive.center @ n + d)) < margin)


def _primitive_direction(p) -> np.ndarray | None:
    for name in ("axis", "normal"):
        if hasattr(p, name):
            return getattr(p, name)
    if hasattr(p, "rotation"):
        return p.rotation[:, 2]
    return None


def _suppress_duplicate_primitives(hyps: list[Hypothesis], dist: float = 0.02,
                                   angle_deg: float = 20.0) -> list[Hypothesis]:
    """Best of the near-identical primitives that overlapping segments of the soup give
    (same kind, centres within ``dist``, axes/normals within ``angle_deg``)."""
    cos_t = np.cos(np.radians(angle_deg))
    kept: list[Hypothesis] = []
    for h in sorted(hyps, key=lambda h: -h.quality.score):
        p = h.primitive
        d = _primitive_direction(p)
        dup = False
        for k in kept:
            q = k.primitive
            if q.kind != p.kind or norm(q.center - p.center) >= dist:
                continue
            e = _primitive_direction(q)
            if d is None or e is None or abs(float(d @ e)) > cos_t:
                dup = True
                break
        if not dup:
            kept.append(h)
    return kept


def _suppress_duplicates(pgs: list[PreGrasp], dist: float = 0.015,
                         angle_deg: float = 15.0) -> list[PreGrasp]:
    """Keep the best of near-identical pre-grasps (the soup's threshold sets overlap): a
    pre-grasp is dropped when an earlier kept one has its strategy, a palm within ``dist``
    and approach (and, unless spherical, closing axis) within ``angle_deg``."""
    if len(pgs) < 2:
        return list(pgs)
    cos_t = np.cos(np.radians(angle_deg))
    pos = np.array([p.position for p in pgs])
    zs = np.array([p.pose[:3, 2] for p in pgs])
    ys = np.array([p.pose[:3, 1] for p in pgs])
    strategy = np.array([p.strategy for p in pgs])
    spherical = np.array([p.preshape == "spherical" for p in pgs])
    # duplicate[i, j]: pre-grasp i repeats pre-grasp j
    duplicate = ((strategy[:, None] == strategy[None])
                 & (np.linalg.norm(pos[:, None] - pos[None], axis=2) < dist)
                 & (zs @ zs.T > cos_t) & ((ys @ ys.T > cos_t) | spherical[:, None]))
    kept: list[int] = []
    for i, row in enumerate(duplicate.tolist()):  # Python lists: a few dozen short tests
        if not any(row[j] for j in kept):
            kept.append(i)
    return [pgs[i] for i in kept]


def _to_world(p: PreGrasp, T: np.ndarray) -> PreGrasp:
    """The camera-frame pre-grasp mapped to the world frame."""
    R = T[:3, :3]
    region = None
    if p.region is not None:
        r = p.region
        region = Region(kind=r.kind, origin=R @ r.origin + T[:3, 3],
                        base_rotation=R @ r.base_rotation, offset=r.offset, bounds=r.bounds,
                        axis=None if r.axis is None else R @ r.axis, x_offset=r.x_offset)
    return PreGrasp(strategy=p.strategy, score=clip01(p.score),
                    preshape=p.preshape, pose=T @ p.pose, primitive=p.primitive.transformed(T),
                    quality=p.quality, region=region, region_coords=p.region_coords,
                    g_points=p.g_points, g_maxpoints=p.g_maxpoints,
                    e_surface=None if p.e_surface is None else R @ p.e_surface,
                    refined=p.refined, collisions=p.collisions, accessibility=p.accessibility,
                    segment_id=p.segment_id, extras=dict(p.extras))
