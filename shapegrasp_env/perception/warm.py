"""Warm start across the frames of a still camera (opt-in: ``ransac.warm_start``).

Between two frames of one viewpoint only the sensor noise changes, so most segments of the
soup come back with (nearly) the same pixels. A segment that overlaps a segment of the
previous frame by ``ransac.warm_iou`` (IoU), and whose previous primitives (plane, sphere,
cylinder, whichever were fitted) still explain its points (their inlier ratio on this
frame's points at most ``ransac.warm_ratio_drop`` below the ratio of the fit), keeps the
previous frame's hypotheses: no RANSAC draws, no least squares, no box/disk outline. Only
the other segments (new, changed, or no longer explained) are fitted, by RANSAC as without a
warm start. The ratio compared with is that of the fit itself, so a primitive reused over
many frames is held to the evidence it was fitted on, not to a slowly drifting one.

The environment refinement of a pre-grasp whose segment matched starts its local search
from the region coordinates the previous frame chose instead of the coarse grid.

``WarmState`` is what a ``Detection`` carries for the next frame (``Detection.warm``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.perception.fitting import BatchFit, inlier_ratios
from shapegrasp_env.perception.segmentation import Segment

if TYPE_CHECKING:
    from shapegrasp_env.perception.descriptors import Hypothesis

FAMILIES = ("plane", "sphere", "cylinder")

# family -> (parameters, inlier ratio of the fit) of one segment
SegmentFits = dict[str, tuple[dict[str, np.ndarray], float]]


@dataclass
class WarmState:
    """The fitted segments of one frame, their fits and hypotheses (camera frame)."""

    n_pixels: int  # image size (another size matches nothing)
    labels: list[np.ndarray]  # per threshold set: (H * W,) recorded segment index or -1
    sizes: np.ndarray  # (n,) pixels per recorded segment
    fits: list[SegmentFits]  # per recorded segment
    hypotheses: list[list[Hypothesis]]  # per recorded segment
    # (recorded segment index, strategy) -> region coordinates the refinement chose
    refined: dict[tuple[int, str], tuple[float, ...]] = field(default_factory=dict)
    fitted: int = 0  # segments fitted (RANSAC) in the frame that made this state
    reused: int = 0  # segments whose previous fits were kept


class WarmStart:
    """One frame's warm start: matches its segments to ``previous`` and records its own."""

    def __init__(self, previous: WarmState | None, n_pixels: int,
                 config: PerceptionConfig) -> None:
        ok = previous is not None and previous.n_pixels == n_pixels
        self.previous = previous if ok else None
        self.n_pixels = n_pixels
        self.config = config
        self.matched = np.zeros(0, dtype=np.intp)
        self.state: WarmState | None = None
        self._index_of_id: dict[int, int] = {}
        self._reused: set[int] = set()  # this frame's segments that kept their previous fits

    def match(self, segments: list[Segment]) -> np.ndarray:
        """Per segment the index of the previous frame's segment it overlaps by at least
        ``warm_iou``, or -1. Within one threshold set segments are disjoint, so the one
        sharing most pixels is the only candidate."""
        self._index_of_id = {s.segment_id: i for i, s in enumerate(segments)}
        out = np.full(len(segments), -1, dtype=np.intp)
        prev = self.previous
        if prev is not None:
            for i, seg in enumerate(segments):
                best = 0.0
                for labels in prev.labels:
                    hit = labels[seg.pixels]
                    hit = hit[hit >= 0]
                    if not len(hit):
                        continue
                    counts = np.bincount(hit)
                    j = int(np.argmax(counts))
                    inter = int(counts[j])
                    iou = inter / (len(seg.pixels) + int(prev.sizes[j]) - inter)
                    if iou >= self.config.ransac.warm_iou and iou > best:
                        best, out[i] = iou, j
        self.matched = out
        return out

    def reuse(self, segments: list[Segment], flat_pts: np.ndarray,
              flat_n: np.ndarray) -> tuple[list[Hypothesis], np.ndarray]:
        """The previous hypotheses of the segments whose previous fits still explain them
        (moved onto this frame's segments), and the indices of the segments to fit."""
        self.match(segments)
        prev = self.previous
        rows = np.flatnonzero(self.matched >= 0)
        rows = rows[[bool(prev.fits[self.matched[i]]) for i in rows]] if len(rows) else rows
        good = np.ones(len(rows), dtype=bool)
        if len(rows):
            rc = self.config.ransac
            M = self.config.segmentation.max_points
            # an even subsample of each segment (no random draws: the generator's stream is
            # left to the segments that are fitted)
            pick = np.stack([segments[i].pixels[(np.arange(M) * len(segments[i].pixels)) // M]
                             for i in rows])
            P = np.take(flat_pts, pick, axis=0).astype(np.float64)
            N = np.take(flat_n, pick, axis=0).astype(np.float64)
            cos_t = float(np.cos(np.radians(rc.inlier_angle_deg)))
            for family in FAMILIES:
                has = [k for k, i in enumerate(rows) if family in prev.fits[self.matched[i]]]
                if not has:
                    continue
                entries = [prev.fits[self.matched[rows[k]]][family] for k in has]
                params = {name: np.stack([e[0][name] for e in entries]) for name in entries[0][0]}
                ratio = inlier_ratios(family, P[has], N[has], params, rc.inlier_distance, cos_t)
                before = np.array([e[1] for e in entries])
                good[has] &= ratio >= before - rc.warm_ratio_drop
        reused: list[Hypothesis] = []
        for i in rows[good]:
            seg = segments[i]
            for h in prev.hypotheses[self.matched[i]]:
                q = dataclasses.replace(h.quality, segment_id=seg.segment_id,
                                        threshold_set=seg.threshold_set, n_pixels=len(seg.pixels))
                reused.append(dataclasses.replace(h, quality=q, segment=seg))
        self._reused = set(rows[good].tolist())
        todo = np.array([i for i in range(len(segments)) if i not in self._reused],
                        dtype=np.intp)
        return reused, todo

    def record(self, segments: list[Segment], todo: np.ndarray,
               fits: dict[str, BatchFit | None], hypotheses: list[Hypothesis]) -> WarmState:
        """The state the next frame starts from: all ``segments`` (those ``reuse`` was given),
        the reused ones with their previous fits, the fitted ones (``todo``) with ``fits``
        (over ``todo``) and ``hypotheses``."""
        n_sets = max((s.threshold_set for s in segments), default=-1) + 1
        labels = [np.full(self.n_pixels, -1, dtype=np.intp) for _ in range(n_sets)]
        for i, s in enumerate(segments):
            labels[s.threshold_set][s.pixels] = i
        seg_fits: list[SegmentFits] = [{} for _ in segments]
        seg_hyps: list[list[Hypothesis]] = [[] for _ in segments]
        for i in self._reused:
            j = self.matched[i]
            seg_fits[i] = self.previous.fits[j]
            seg_hyps[i] = list(self.previous.hypotheses[j])
        for k, i in enumerate(todo):
            for family, fit in fits.items():
                if fit is not None and fit.ok[k]:
                    params = {n: v[k] for n, v in fit.params.items() if n != "height"}
                    seg_fits[i][family] = (params, float(fit.inlier_ratio[k]))
        for h in hypotheses:  # match() indexed these same segments
            seg_hyps[self._index_of_id[h.segment.segment_id]].append(h)
        self.state = WarmState(n_pixels=self.n_pixels, labels=labels,
                               sizes=np.array([len(s.pixels) for s in segments]),
                               fits=seg_fits, hypotheses=seg_hyps, fitted=len(todo),
                               reused=len(self._reused))
        return self.state

    def previous_coords(self, segment_id: int, strategy: str) -> tuple[float, ...] | None:
        """Region coordinates the previous frame's refinement chose for this segment's
        ``strategy`` pre-grasp (of its matched segment), or None."""
        i = self._index_of_id.get(segment_id)
        if self.previous is None or i is None or self.matched[i] < 0:
            return None
        return self.previous.refined.get((int(self.matched[i]), strategy))

    def remember_coords(self, segment_id: int, strategy: str, coords: tuple[float, ...]) -> None:
        """What the refinement chose for this segment's ``strategy`` pre-grasp."""
        i = self._index_of_id.get(segment_id)
        if self.state is not None and i is not None:
            self.state.refined[(i, strategy)] = coords
