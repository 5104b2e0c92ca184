"""The paper's four shape descriptors on the segment soup (camera frame).

Sphere and cylinder: RANSAC fit with bounded radius; goodness = inlier ratio x visibility
(segment size / expected image size of the hypothesised primitive). Box and disk: RANSAC
plane, the inliers (grown back over the rim the curvature test ate) projected onto it,
minimum-area rectangle / minimum enclosing circle; goodness = inlier ratio x rectangularity
/ circularity (convex-hull area over rectangle / circle area).

One addition to the paper, the ``evidence`` term: with the paper's deliberately large inlier
threshold a flat face also fits a large sphere or cylinder, and a gently curved surface a
plane. Each descriptor therefore also compares its robust residual with that of the
competing geometry (a plane for sphere and cylinder, the better curved fit for box and disk)
and is discounted when the other explains the points as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter

from shapegrasp_env.perception import jit
from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.perception.fitting import BatchFit, fit_cylinders, fit_planes, fit_spheres
from shapegrasp_env.perception.geometry2d import (
    convex_hull,
    min_area_rectangle,
    min_enclosing_circle,
)
from shapegrasp_env.perception.normals import SurfaceImage
from shapegrasp_env.perception.primitives import (
    BoxPrimitive,
    CylinderPrimitive,
    DiskPrimitive,
    FitQuality,
    Primitive,
    SpherePrimitive,
)
from shapegrasp_env.perception.segmentation import Segment
from shapegrasp_env.perception.vec import clip01, cross, norm
from shapegrasp_env.perception.warm import WarmStart


@dataclass(frozen=True)
class Hypothesis:
    """A fitted primitive (camera frame) with its goodness and the segment it came from."""

    primitive: Primitive
    quality: FitQuality
    segment: Segment


def _ramp(x: np.ndarray, zero: float, one: float) -> np.ndarray:
    return np.clip((x - zero) / (one - zero), 0.0, 1.0)


def describe(surface: SurfaceImage, segments: list[Segment], intrinsics: CameraIntrinsics,
             config: PerceptionConfig, rng: np.random.Generator,
             window_px: int, warm: WarmStart | None = None) -> list[Hypothesis]:
    """All descriptor hypotheses of all segments of one frame. ``warm``: reuse the fits of
    segments seen unchanged last frame (``perception.warm``) and record this frame's."""
    if not segments:
        return []
    flat_pts = surface.points.reshape(-1, 3)
    flat_n = surface.normals.reshape(-1, 3)
    # drop segments too large for any descriptor (cheap bounding-box test on a subsample)
    kept = []
    for seg in segments:
        probe = flat_pts[seg.pixels[:: max(1, len(seg.pixels) // 64)]]
        if norm(probe.max(axis=0) - probe.min(axis=0)) <= config.segmentation.max_extent:
            kept.append(seg)
    if warm is None:
        return _fit_segments(surface, kept, intrinsics, config, rng, window_px)[0]
    reused, todo = warm.reuse(kept, flat_pts, flat_n)
    hyps, fits = _fit_segments(surface, [kept[i] for i in todo], intrinsics, config, rng,
                               window_px)
    warm.record(kept, todo, fits, hyps)
    return reused + hyps


def _fit_segments(surface: SurfaceImage, kept: list[Segment], intrinsics: CameraIntrinsics,
                  config: PerceptionConfig, rng: np.random.Generator,
                  window_px: int) -> tuple[list[Hypothesis], dict[str, BatchFit | None]]:
    """The hypotheses of the segments ``kept`` and the fits they came from (per family:
    plane, sphere, cylinder; None where not fitted)."""
    if not kept:
        return [], {}
    flat_pts = surface.points.reshape(-1, 3)
    flat_n = surface.normals.reshape(-1, 3)
    M = config.segmentation.max_points
    sizes = np.array([len(s.pixels) for s in kept])
    pick = (rng.random((len(kept), M)) * sizes[:, None]).astype(np.int64)
    idx = np.stack([kept[i].pixels[pick[i]] for i in range(len(kept))])
    # np.take: the same rows as fancy indexing, several times faster
    P = np.take(flat_pts, idx, axis=0).astype(np.float64)
    N = np.take(flat_n, idx, axis=0).astype(np.float64)

    rc = config.ransac
    tau, cos_t = rc.inlier_distance, float(np.cos(np.radians(rc.inlier_angle_deg)))
    pla = fit_planes(P, N, rng, rc.plane_iterations, tau, cos_t)
    # segments a plane explains within the noise need no curved model (saves ~half the fits)
    flat = (pla.ok & (pla.inlier_ratio >= rc.flat_inlier_ratio)
            & (np.sqrt(pla.cost) < rc.flat_rms_fraction * tau))
    curved_idx = np.flatnonzero(~flat)
    sph = cyl = None
    if config.sphere.enabled and len(curved_idx):
        sph = _scatter(fit_spheres(P[curved_idx], N[curved_idx], rng, rc.iterations, tau, cos_t,
                                   config.sphere.min_radius, config.sphere.max_radius),
                       curved_idx, len(kept))
    if config.cylinder.enabled and len(curved_idx):
        cyl = _scatter(fit_cylinders(P[curved_idx], N[curved_idx], rng, rc.iterations, tau,
                                     cos_t, config.cylinder.min_radius,
                                     config.cylinder.max_radius), curved_idx, len(kept))

    big = np.full(len(kept), np.inf)
    plane_cost = np.where(pla.ok, pla.cost, tau * tau)
    sph_cost = np.where(sph.ok, sph.cost, np.inf) if sph is not None else big
    cyl_cost = np.where(cyl.ok, cyl.cost, np.inf) if cyl is not None else big
    # fits within the primitives' size limits: only these can become hypotheses (below)
    sph_in_limits = cyl_in_limits = np.zeros(len(kept), dtype=bool)
    if sph is not None:
        r, sc = sph.params["radius"], config.sphere
        sph_in_limits = (r >= sc.min_radius) & (r <= sc.max_radius)
    if cyl is not None:
        r, h, cc = cyl.params["radius"], cyl.params["height"], config.cylinder
        cyl_in_limits = ((r >= cc.min_radius) & (r <= cc.max_radius)
                         & (h >= cc.min_height) & (h <= cc.max_height))
    if rc.admissible_evidence:  # only fits within the primitives' limits compete
        sph_cost = np.where(sph_in_limits, sph_cost, np.inf)
        cyl_cost = np.where(cyl_in_limits, cyl_cost, np.inf)
    curved_cost = np.minimum(sph_cost, cyl_cost)
    zero, one = rc.evidence_ratio_none, rc.evidence_ratio_full

    def curved_evidence(cost: np.ndarray) -> np.ndarray:
        return _ramp(cost / np.maximum(plane_cost, 1e-18), zero, one)

    # a cylinder (5 parameters) must also explain the points clearly better than a sphere
    # (4): a ball's band fits a short cylinder within the large inlier threshold
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.isfinite(sph_cost), sph_cost / np.maximum(cyl_cost, 1e-18), np.inf)
    cyl_vs_sphere = _ramp(ratio, rc.cylinder_sphere_ratio_none, rc.cylinder_sphere_ratio_full)
    plane_evidence = _ramp(np.where(np.isfinite(curved_cost), curved_cost, plane_cost)
                           / np.maximum(plane_cost, 1e-18), one, zero)
    sphere_evidence = curved_evidence(sph_cost)
    cylinder_evidence = curved_evidence(cyl_cost) * cyl_vs_sphere
    f2 = intrinsics.fx * intrinsics.fy
    rim_px = window_px / 2
    out: list[Hypothesis] = []
    for i, seg in enumerate(kept):
        n_px = len(seg.pixels)

        def quality(fit: BatchFit, vis: float, shape: float, ev: float, i: int = i,
                    seg: Segment = seg, n_px: int = n_px) -> FitQuality:
            v = clip01(vis / rc.visibility_full)
            v *= min(1.0, rc.visibility_max / max(vis, 1e-9))
            score = float(fit.inlier_ratio[i]) * v * shape * ev
            return FitQuality(inlier_ratio=float(fit.inlier_ratio[i]), visibility=float(vis),
                              shape_ratio=shape, evidence=ev, score=score,
                              segment_id=seg.segment_id, threshold_set=seg.threshold_set,
                              n_pixels=n_px)

        if sph is not None and sph.ok[i] and sph.inlier_ratio[i] >= rc.min_inlier_ratio:
            c, r = sph.params["center"][i], float(sph.params["radius"][i])
            if sph_in_limits[i] and c[2] > 0:
                # the curvature test eats about half a normal window along the silhouette
                # (curved segments are not grown back like planar ones): a near ball's
                # segment covers ~60 % of its disc, a far one's less
                r_px = r * np.sqrt(f2) / c[2]
                expected = np.pi * max(r_px - rim_px, 1.0) ** 2
                q = quality(sph, n_px / expected, 1.0, float(sphere_evidence[i]))
                out.append(Hypothesis(SpherePrimitive(center=c.copy(), radius=r), q, seg))
        if cyl is not None and cyl.ok[i] and cyl.inlier_ratio[i] >= rc.min_inlier_ratio:
            c, u = cyl.params["center"][i], cyl.params["axis"][i]
            r, h = float(cyl.params["radius"][i]), float(cyl.params["height"][i])
            view = c / max(norm(c), 1e-9)
            sin_a = float(np.sqrt(max(0.0, 1.0 - (view @ u) ** 2)))
            if (cyl_in_limits[i] and c[2] > 0
                    and sin_a >= np.sin(np.radians(config.cylinder.min_view_angle_deg))):
                expected = 2 * r * h * sin_a * f2 / (c[2] * c[2])  # side's image area (px)
                q = quality(cyl, n_px / expected, 1.0, float(cylinder_evidence[i]))
                out.append(Hypothesis(CylinderPrimitive(center=c.copy(), axis=u.copy(), radius=r,
                                                        height=h), q, seg))
        planar_base = pla.inlier_ratio[i] * plane_evidence[i]
        if (config.box.enabled or config.disk.enabled) and pla.ok[i] \
                and pla.inlier_ratio[i] >= rc.min_inlier_ratio \
                and planar_base >= config.pregrasp.min_score:
            out.extend(_planar(surface, seg, pla.params["point"][i], pla.params["normal"][i],
                               quality(pla, rc.visibility_full, 1.0, float(plane_evidence[i])),
                               config, window_px, f2))
    return out, {"plane": pla, "sphere": sph, "cylinder": cyl}


def _scatter(fit: BatchFit, idx: np.ndarray, n: int) -> BatchFit:
    """A fit of a subset of segments spread back to all ``n`` (missing ones not ok)."""
    def spread(a: np.ndarray, fill) -> np.ndarray:
        out = np.full((n,) + a.shape[1:], fill, dtype=a.dtype)
        out[idx] = a
        return out

    return BatchFit(params={k: spread(v, 0) for k, v in fit.params.items()},
                    inliers=spread(fit.inliers, False), inlier_ratio=spread(fit.inlier_ratio, 0.0),
                    cost=spread(fit.cost, np.inf), ok=spread(fit.ok, False))


def _grow(surface: SurfaceImage, seg: Segment, point: np.ndarray, normal: np.ndarray,
          tau: float, grow_px: int, edge_curvature: float) -> np.ndarray:
    """Segment points plus the rim pixels within ``grow_px`` of it that lie on the plane.

    The curvature test removes about half a normal window at every edge of a face, which
    would shrink rectangles and circles. Growing back into the pixels near an edge (within
    ``grow_px`` of an edge pixel, curvature above ``edge_curvature`` or no normal: their own
    normals are blurred by the window) by distance to the plane restores the face's extent
    without swallowing a neighbouring smooth surface, such as the rest of a cylinder whose
    near-flat strip the segment is.
    """
    h, w = surface.valid.shape
    rows, cols = np.divmod(seg.pixels, w)
    r0, r1 = max(rows.min() - grow_px, 0), min(rows.max() + grow_px + 1, h)
    c0, c1 = max(cols.min() - grow_px, 0), min(cols.max() + grow_px + 1, w)
    mask = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    mask[rows - r0, cols - c0] = True
    size = 2 * grow_px + 1
    smooth = surface.has_normal[r0:r1, c0:c1] & (surface.curvature[r0:r1, c0:c1] < edge_curvature)
    if jit.ENABLED:  # the same dilations, compiled
        grown = jit.dilate_square(mask.view(np.uint8), grow_px)
        near_edge = jit.dilate_square((~smooth).view(np.uint8), grow_px)
    else:
        grown = maximum_filter(mask, size=size)
        near_edge = maximum_filter(~smooth, size=size)
    grown &= surface.valid[r0:r1, c0:c1] & (near_edge | mask)
    # the grown pixels' points in raster order (as boolean indexing gives them, ~4x faster)
    inside = np.flatnonzero(grown)
    block = surface.points[r0:r1, c0:c1].reshape(-1, 3)
    pts = np.take(block, inside, axis=0).astype(np.float64)
    on_plane = np.abs((pts - point) @ normal) < tau
    return np.take(pts, np.flatnonzero(on_plane | mask.reshape(-1)[inside]), axis=0)


def _planar(surface: SurfaceImage, seg: Segment, point: np.ndarray, normal: np.ndarray,
            base: FitQuality, config: PerceptionConfig, window_px: int,
            f2: float) -> list[Hypothesis]:
    """Box and disk hypotheses from one plane fit."""
    pts = _grow(surface, seg, point, normal, 0.5 * config.ransac.inlier_distance,
                window_px // 2 + 1, config.segmentation.edge_curvature)
    helper = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = cross(normal, helper)
    e1 /= norm(e1)
    e2 = cross(normal, e1)
    rel = pts - point
    xy = np.stack([rel @ e1, rel @ e2], axis=1)
    hull = convex_hull(xy)
    if hull is None:
        return []
    verts, area = hull
    out: list[Hypothesis] = []

    def lift(c2: np.ndarray) -> np.ndarray:
        return point + c2[0] * e1 + c2[1] * e2

    def with_shape(shape: float, exponent: float, center: np.ndarray,
                   face_area: float) -> FitQuality:
        # visibility as for the curved descriptors: the (grown) segment must cover the face
        # it claims, seen from the camera; rejects thin strips grown into wide rectangles
        view = center / max(norm(center), 1e-9)
        expected = face_area * abs(float(view @ normal)) * f2 / max(center[2], 1e-6) ** 2
        vis = len(pts) / max(expected, 1e-9)
        v = clip01(vis / config.ransac.visibility_full)
        s = clip01(shape) ** exponent
        return FitQuality(inlier_ratio=base.inlier_ratio, visibility=float(vis),
                          shape_ratio=clip01(shape), evidence=base.evidence,
                          score=base.score * s * v, segment_id=base.segment_id,
                          threshold_set=base.threshold_set, n_pixels=base.n_pixels)

    bc = config.box
    if bc.enabled:
        center2, axes2, sides = min_area_rectangle(verts)
        lo, hi = float(sides.min()), float(sides.max())
        if bc.min_width <= lo <= bc.max_width and hi <= bc.max_length:
            a1 = axes2[0, 0] * e1 + axes2[1, 0] * e2
            a2 = cross(normal, a1)
            rot = np.stack([a1, a2, normal], axis=1)
            prim = BoxPrimitive(center=lift(center2), rotation=rot,
                                size=np.array([sides[0], sides[1], 0.0]))
            rect_area = max(float(sides[0] * sides[1]), 1e-12)
            out.append(Hypothesis(prim, with_shape(area / rect_area, bc.rectangularity_exponent,
                                                   prim.center, rect_area), seg))
    dc = config.disk
    if dc.enabled:
        center2, radius = min_enclosing_circle(verts)
        if dc.min_radius <= radius <= dc.max_radius:
            prim = DiskPrimitive(center=lift(center2), normal=normal.copy(), radius=radius)
            circle_area = np.pi * radius * radius
            out.append(Hypothesis(prim, with_shape(area / circle_area, dc.circularity_exponent,
                                                   prim.center, circle_area), seg))
    return out
