"""Segment soup: the paper's flood fill, as connected components of a pixel-pair graph.

Neighbouring pixels o, p (4-neighbourhood) are joined when ``|o_depth - p_depth| < t_depth``,
the angle between their normals is below ``t_angle`` and both curvatures are below
``t_curvature`` (the predicate's curvature test on o, applied to both ends so the relation
is symmetric and a flood fill from any seed gives the same region). Pixels passing the
curvature test are eroded by one pixel first (see ``_erode``). Several threshold sets
run side by side; segments smaller than ``min_segment_px`` are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import label

from shapegrasp_env.perception.config import ThresholdSet
from shapegrasp_env.perception.normals import SurfaceImage


@dataclass(frozen=True)
class Segment:
    """One region of one segmentation: flat pixel indices into the (H, W) image."""

    pixels: np.ndarray  # (n,) int64 flat indices, sorted
    threshold_set: int  # which of the config's threshold sets produced it
    segment_id: int  # unique within the frame


def _erode(mask: np.ndarray) -> np.ndarray:
    """3x3 erosion: a pixel stays only if its 8 neighbours pass too. Closes one-pixel
    bridges of low curvature across weak edges (a thin disk's far rim merges with the table
    otherwise)."""
    out = mask.copy()
    out[1:, :] &= mask[:-1, :]
    out[:-1, :] &= mask[1:, :]
    tmp = out.copy()
    out[:, 1:] &= tmp[:, :-1]
    out[:, :-1] &= tmp[:, 1:]
    return out


def segment_image(surface: SurfaceImage, thresholds: ThresholdSet,
                  depth_floor: float = 0.7) -> np.ndarray:
    """(H, W) int labels of one segmentation; -1 for pixels in no segment.

    The depth threshold grows with z^2 (see ``ThresholdSet``). The pixel-pair graph is
    labelled on a (2H-1, 2W-1) grid whose even cells are pixels and whose odd cells between
    two pixels are set when that pair satisfies the predicate; the 4-connected components
    of that grid (``scipy.ndimage.label``) are the flood fill.
    """
    h, w = surface.valid.shape
    z = surface.points[..., 2]
    n = surface.normals
    node = _erode(surface.has_normal & (surface.curvature < thresholds.t_curvature))
    cos_t = np.float32(np.cos(np.radians(thresholds.t_angle_deg)))
    zf = np.maximum(z, np.float32(depth_floor))
    t_z = np.float32(thresholds.t_depth) * zf * zf
    right = (node[:, :-1] & node[:, 1:]
             & (np.abs(z[:, :-1] - z[:, 1:]) < t_z[:, :-1])
             & (np.einsum("ijk,ijk->ij", n[:, :-1], n[:, 1:]) > cos_t))
    down = (node[:-1, :] & node[1:, :]
            & (np.abs(z[:-1, :] - z[1:, :]) < t_z[:-1, :])
            & (np.einsum("ijk,ijk->ij", n[:-1, :], n[1:, :]) > cos_t))
    grid = np.zeros((2 * h - 1, 2 * w - 1), dtype=bool)
    grid[::2, ::2] = node
    grid[::2, 1::2] = right
    grid[1::2, ::2] = down
    labels, _ = label(grid)
    return labels[::2, ::2].astype(np.int64) - 1


def segment_soup(surface: SurfaceImage, threshold_sets: tuple[ThresholdSet, ...],
                 min_segment_px: int, depth_floor: float = 0.7,
                 max_segments: int = 40) -> list[Segment]:
    """Segments of all threshold sets with at least ``min_segment_px`` pixels (at most
    ``max_segments`` per set, the largest)."""
    segments: list[Segment] = []
    seen: set[tuple[int, int, int, int]] = set()
    for k, thresholds in enumerate(threshold_sets):
        labels = segment_image(surface, thresholds, depth_floor).ravel()
        counts = np.bincount(labels + 1)[1:]
        keep = np.flatnonzero(counts >= min_segment_px)
        if len(keep) > max_segments:
            keep = np.sort(keep[np.argsort(-counts[keep], kind="stable")[:max_segments]])
        if len(keep) == 0:
            continue
        inside = np.flatnonzero(np.isin(labels, keep))
        lab = labels[inside]
        order = np.argsort(lab, kind="stable")
        lab_sorted = lab[order]
        pix_sorted = inside[order]
        starts = np.flatnonzero(np.r_[True, lab_sorted[1:] != lab_sorted[:-1]])
        ends = np.r_[starts[1:], len(lab_sorted)]
        for s, e in zip(starts, ends, strict=True):
            pixels = pix_sorted[s:e]
            key = (len(pixels), int(pixels[0]), int(pixels[-1]), int(pixels[len(pixels) // 2]))
            if key in seen:  # the same region again from a looser threshold set
                continue
            seen.add(key)
            segments.append(Segment(pixels=pixels, threshold_set=k, segment_id=len(segments)))
    return segments
