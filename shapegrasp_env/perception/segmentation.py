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

from shapegrasp_env.perception import jit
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


@dataclass(frozen=True)
class PairTerms:
    """What the predicate compares for every right and down neighbour pair (shared by all
    threshold sets), on the flattened (H * W,) image: entry p of a ``*_right`` array pairs
    pixel p with p + 1 (entries of the last column pair across rows and are never used),
    of a ``*_down`` array pixel p with p + W. Flat, because contiguous 1-D operations are
    several times faster than the column-offset 2-D views of a right neighbour."""

    dz_right: np.ndarray  # |z_o - z_p|
    dz_down: np.ndarray
    cos_right: np.ndarray  # <n_o, n_p>
    cos_down: np.ndarray
    z_scale: np.ndarray  # max(z, depth_floor)^2 per pixel


def pair_terms(surface: SurfaceImage, depth_floor: float) -> PairTerms:
    """The neighbour-pair depth differences and normal cosines of one frame."""
    w = surface.valid.shape[1]
    z = surface.points[..., 2].ravel()
    nx, ny, nz = (surface.normals[..., i].ravel() for i in range(3))
    zf = np.maximum(z, np.float32(depth_floor))
    return PairTerms(
        dz_right=np.abs(z[:-1] - z[1:]), dz_down=np.abs(z[:-w] - z[w:]),
        cos_right=nx[:-1] * nx[1:] + ny[:-1] * ny[1:] + nz[:-1] * nz[1:],
        cos_down=nx[:-w] * nx[w:] + ny[:-w] * ny[w:] + nz[:-w] * nz[w:],
        z_scale=zf * zf)


def _component_labels(surface: SurfaceImage, thresholds: ThresholdSet,
                      terms: PairTerms | tuple,
                      depth_floor: float) -> tuple[np.ndarray, np.ndarray]:
    """(H * W,) component labels of one segmentation, 0 for pixels in no segment, and the
    pixels per label (``np.bincount`` of the labels).

    The depth threshold grows with z^2 (see ``ThresholdSet``). The pixel-pair graph is
    labelled on a (2H, 2W) grid whose (even, even) cells are pixels and whose cells between
    two pixels are set when that pair satisfies the predicate; the 4-connected components of
    that grid (``scipy.ndimage.label``, numbered in raster order) are the flood fill.
    ``terms``: the frame's ``pair_terms``, or with the compiled kernel (which computes the
    pair terms itself) the normals' contiguous x, y, z components.
    """
    h, w = surface.valid.shape
    node = _erode(surface.has_normal & (surface.curvature < thresholds.t_curvature)).ravel()
    if jit.ENABLED:  # the same labels by union-find, compiled (see perception.jit)
        f32 = np.float32
        return jit.segment_labels(node.view(np.uint8), surface.points[..., 2].ravel(), *terms,
                                  f32(thresholds.t_depth),
                                  f32(np.cos(np.radians(thresholds.t_angle_deg))),
                                  f32(depth_floor), h, w)
    cos_t = np.float32(np.cos(np.radians(thresholds.t_angle_deg)))
    t_z = np.float32(thresholds.t_depth) * terms.z_scale
    right = np.zeros(h * w, dtype=bool)
    right[:-1] = (node[:-1] & node[1:] & (terms.dz_right < t_z[:-1])
                  & (terms.cos_right > cos_t))
    right[w - 1::w] = False  # the last column has no right neighbour
    down = np.zeros(h * w, dtype=bool)
    down[:-w] = node[:-w] & node[w:] & (terms.dz_down < t_z[:-w]) & (terms.cos_down > cos_t)
    grid = np.zeros((h, 2, w, 2), dtype=bool)
    grid[:, 0, :, 0] = node.reshape(h, w)
    grid[:, 0, :, 1] = right.reshape(h, w)
    grid[:, 1, :, 0] = down.reshape(h, w)
    labels, _ = label(grid.reshape(2 * h, 2 * w))
    # intp: what bincount and fancy indexing convert to anyway (once here, not per use)
    labels = labels.reshape(h, 2, w, 2)[:, 0, :, 0].astype(np.intp).ravel()
    return labels, np.bincount(labels)


def segment_soup(surface: SurfaceImage, threshold_sets: tuple[ThresholdSet, ...],
                 min_segment_px: int, depth_floor: float = 0.7,
                 max_segments: int = 40, duplicate_iou: float = 0.8) -> list[Segment]:
    """Segments of all threshold sets with at least ``min_segment_px`` pixels (at most
    ``max_segments`` per set, the largest). A segment overlapping one of an earlier set with
    intersection-over-union >= ``duplicate_iou`` is the same region again and is skipped."""
    segments: list[Segment] = []
    previous: list[tuple[np.ndarray, np.ndarray]] = []  # (labels, counts) of earlier sets
    terms = (tuple(np.ascontiguousarray(surface.normals[..., i]).ravel() for i in range(3))
             if jit.ENABLED else pair_terms(surface, depth_floor))
    for k, thresholds in enumerate(threshold_sets):
        labels, counts = _component_labels(surface, thresholds, terms, depth_floor)  # 0: none
        counts[0] = 0
        keep = np.flatnonzero(counts >= min_segment_px)  # labels, not indices
        if len(keep) > max_segments:
            keep = np.sort(keep[np.argsort(-counts[keep], kind="stable")[:max_segments]])
        if len(keep) == 0:
            previous.append((labels, counts))
            continue
        pixels_of = _pixels_by_label(labels, counts, keep)
        for lab in keep:
            pixels = pixels_of[int(lab)]
            if any(_best_iou(pixels, pl, pc) >= duplicate_iou for pl, pc in previous):
                continue
            segments.append(Segment(pixels=pixels, threshold_set=k, segment_id=len(segments)))
        previous.append((labels, counts))
    return segments


def _pixels_by_label(labels: np.ndarray, counts: np.ndarray,
                     keep: np.ndarray) -> dict[int, np.ndarray]:
    """The sorted flat pixel indices of every label in ``keep``: a scan of the image each for
    the few labels covering more than an eighth of it (a table top), one stable sort for the
    pixels of all others (compiled: one scan for all)."""
    if jit.ENABLED:
        flat, starts = jit.pixels_of_labels(labels, counts, keep)
        return {int(lab): flat[starts[i]:starts[i + 1]] for i, lab in enumerate(keep)}
    large = counts[keep] > len(labels) // 8
    out = {int(lab): np.flatnonzero(labels == lab) for lab in keep[large]}
    small = keep[~large]
    if len(small):
        wanted = np.zeros(len(counts), dtype=bool)
        wanted[small] = True
        inside = np.flatnonzero(wanted[labels])
        lab = labels[inside]
        if len(counts) <= np.iinfo(np.int16).max:  # stable sort of small ints is a radix sort
            lab = lab.astype(np.int16)
        order = np.argsort(lab, kind="stable")
        pix_sorted = inside[order]
        ends = np.cumsum(counts[small])
        for lab, e, n in zip(small, ends, counts[small], strict=True):
            out[int(lab)] = pix_sorted[e - n:e]
    return out


def _best_iou(pixels: np.ndarray, labels: np.ndarray, counts: np.ndarray) -> float:
    """Largest intersection-over-union of a pixel set with the regions of a label image
    (``labels``: 0 for no region; ``counts``: pixels per label)."""
    if jit.ENABLED:
        return jit.best_iou(pixels, labels, counts)
    other = labels[pixels]
    other = other[other > 0]
    if len(other) == 0:
        return 0.0
    inter = np.bincount(other)
    best = int(np.argmax(inter))
    i = int(inter[best])
    return i / (len(pixels) + int(counts[best]) - i)
