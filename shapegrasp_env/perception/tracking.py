"""Tracking pre-grasps across frames (paper III-C, last paragraph).

Each frame's pre-grasps are associated with existing tracks of the same strategy and
preshape whose palm position and hand axes (approach and closing axis) are close; the
association is greedy, most similar pairs first, one pre-grasp per track. A track is
*confirmed* while it was seen at ``min_rate_hz`` or more over the last ``window_s`` (see
``Track.rate``: a hypothesis seen in every frame of a >= 3 Hz stream passes from its
second frame on). Unconfirmed hypotheses are the noise the paper filters out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from shapegrasp_env.perception.config import TrackingConfig
from shapegrasp_env.perception.pregrasp import PreGrasp
from shapegrasp_env.perception.vec import norm


@dataclass
class Track:
    """One hypothesis followed over time."""

    track_id: int
    latest: PreGrasp
    hits: list[float] = field(default_factory=list)  # timestamps it was seen at

    @property
    def last_seen(self) -> float:
        return self.hits[-1]

    def rate(self, now: float, window_s: float) -> float:
        """Sightings per second over the last ``window_s``: (n - 1) intervals between the n
        sightings in the window, over the time from the first of them to ``now`` (so a
        hypothesis that stopped appearing decays, and one seen once has rate 0)."""
        inside = [t for t in self.hits if t > now - window_s - 1e-9]
        if len(inside) < 2 or now <= inside[0]:
            return 0.0
        return (len(inside) - 1) / (now - inside[0])


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


class HypothesisTracker:
    """Stateful filter over successive :class:`Detection` results (or pre-grasp lists)."""

    def __init__(self, config: TrackingConfig | None = None) -> None:
        self.config = config or TrackingConfig()
        self.tracks: list[Track] = []
        self._next_id = 0
        self._last_time: float | None = None

    def reset(self) -> None:
        """Forget everything (new viewpoint or scene)."""
        self.__init__(self.config)

    def similar(self, a: PreGrasp, b: PreGrasp) -> float | None:
        """Dissimilarity (lower is closer) of two pre-grasps, None if not the same one."""
        c = self.config
        if a.strategy != b.strategy or a.preshape != b.preshape:
            return None
        dp = float(norm(a.position - b.position))
        da = _angle(a.pose[:3, 2], b.pose[:3, 2])
        dy = _angle(a.pose[:3, 1], b.pose[:3, 1])
        if a.preshape == "spherical":
            dy = 0.0  # three fingers ~120 deg apart: the roll about the approach hardly matters
        if dp > c.max_position_distance or da > c.max_angle_deg or dy > c.max_angle_deg:
            return None
        return dp / c.max_position_distance + da / c.max_angle_deg + dy / c.max_angle_deg

    def update(self, pregrasps, timestamp: float) -> list[PreGrasp]:
        """Add one frame (a Detection or a list of PreGrasp) seen at ``timestamp`` seconds;
        return the confirmed hypotheses' latest pre-grasps, best score first."""
        pgs: Sequence[PreGrasp] = getattr(pregrasps, "pregrasps", pregrasps)
        timestamp = float(timestamp)
        if not np.isfinite(timestamp):
            raise ValueError(f"timestamp must be finite, got {timestamp}")
        if self._last_time is not None and timestamp < self._last_time:
            raise ValueError(f"timestamps must not decrease: {timestamp} < {self._last_time}")
        self._last_time = timestamp

        pairs = []
        for i, pg in enumerate(pgs):
            for j, tr in enumerate(self.tracks):
                cost = self.similar(pg, tr.latest)
                if cost is not None:
                    pairs.append((cost, i, j))
        pairs.sort()
        used_pg: set[int] = set()
        used_tr: set[int] = set()
        for _, i, j in pairs:
            if i in used_pg or j in used_tr:
                continue
            used_pg.add(i)
            used_tr.add(j)
            tr = self.tracks[j]
            tr.latest = pgs[i]
            if not tr.hits or tr.hits[-1] != timestamp:
                tr.hits.append(timestamp)
        for i, pg in enumerate(pgs):
            if i not in used_pg:
                self.tracks.append(Track(track_id=self._next_id, latest=pg, hits=[timestamp]))
                self._next_id += 1
        horizon = max(self.config.max_age_s, self.config.window_s)
        for tr in self.tracks:
            tr.hits = [t for t in tr.hits if t > timestamp - horizon - 1e-9]
        self.tracks = [tr for tr in self.tracks
                       if tr.hits and timestamp - tr.last_seen <= self.config.max_age_s]
        return self.confirmed(timestamp)

    def confirmed(self, now: float | None = None) -> list[PreGrasp]:
        """Latest pre-grasps of the tracks seen at >= ``min_rate_hz`` (best score first)."""
        if self._last_time is None:
            return []
        now = self._last_time if now is None else now
        out = [tr.latest for tr in self.tracks
               if tr.rate(now, self.config.window_s) >= self.config.min_rate_hz * (1 - 1e-9)]
        return sorted(out, key=lambda p: -p.score)

    def track_of(self, pregrasp: PreGrasp) -> Track | None:
        """The track whose latest pre-grasp is ``pregrasp`` (identity)."""
        return next((tr for tr in self.tracks if tr.latest is pregrasp), None)
