"""The paper's scripted policies: descriptor, single strategies, centroid, random valid slot.

``descriptor`` is the policy of the paper's experiments: "During that time it chose the most
promising pre-grasp strategy. If no pre-grasp confidence exceeded a pre-defined threshold, no
grasp was executed and the next view point was considered" (Sec. V). The paper does not give
the threshold; ``DEFAULT_THRESHOLD`` is calibrated on generated objects (see docs/evaluation.md)
and every scripted policy takes ``threshold=...``.
"""

from __future__ import annotations

import numpy as np

from policies.base import DESCRIPTOR_STRATEGIES, Policy, SlotLayout

# Pre-grasp scores are in [0, 1] (fit quality x accessibility x environment match). Calibrated
# with scripts/calibrate_threshold.py on 600 collected episodes of 189 generated objects
# (procedural_seed 1; docs/evaluation_results/calibration/): the replayed descriptor policy's
# episode success falls monotonically with the threshold (59.0 % at 0 and 0.05, 52.2 % at the
# earlier guess 0.5), because the best candidate of a view holds about as often at score 0.2 as
# at 0.7 and moving on costs more than it gains. 0.05 (tied with 0) still skips the degenerate
# fits that score ~0. Not from the paper, which omits the value.
DEFAULT_THRESHOLD = 0.05

# On a table the descriptor takes only pre-grasps approached from above, within this angle of
# straight down (world -z), except at the last viewpoint, where any grasp beats none. Oblique
# and side approaches meet the table with the lower fingers before they surround the object,
# the guarded approach stops short and the hand closes on little or nothing (docs/robot.md:
# 80 % of sphere pre-grasps from above held, 29 % oblique ones). Chosen like the threshold, by
# replaying the descriptor on the generated collections (runs/collect_v3, collect_val2,
# collect_v2; docs/evaluation.md, "The approach rule"): 67.0 / 66 / 59.0 % without the rule,
# 71.0 / 71 / 62.8 % at 18 deg everywhere (15 and 20 deg: no better), 74.0 / 70 / 66.7 % with
# every approach allowed at the last view. Not from the paper; ``max_tilt_deg=None`` is the
# paper's policy, and scenes without a table (tripod) use that.
DEFAULT_MAX_TILT_DEG = 18.0
_LAST_VIEWPOINT = 1.0 - 1e-6  # the candidate feature viewpoint at the last one (float32)


class ThresholdPolicy(Policy):
    """Best-scoring valid slot among ``strategies`` if it passes ``threshold``, else next view.

    ``max_tilt_deg``: only slots whose approach is within that angle of straight down count,
    but at the last viewpoint (candidate feature ``viewpoint`` = 1) every one does (None:
    every approach, at every viewpoint).
    """

    def __init__(
        self,
        layout: SlotLayout,
        strategies: tuple[str, ...],
        threshold: float = DEFAULT_THRESHOLD,
        name: str | None = None,
        max_tilt_deg: float | None = None,
    ) -> None:
        super().__init__(layout)
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"threshold must be in [0, 1], got {threshold}")
        if max_tilt_deg is not None and not 0.0 <= max_tilt_deg <= 180.0:
            raise ValueError(f"max_tilt_deg must be in [0, 180] or None, got {max_tilt_deg}")
        self.threshold = float(threshold)
        self.max_tilt_deg = None if max_tilt_deg is None else float(max_tilt_deg)
        # approach_z (world z of the unit approach) at most -cos(tilt): from above enough
        self._max_approach_z = (None if max_tilt_deg is None
                                else -float(np.cos(np.radians(max_tilt_deg))))
        self._approach_z = layout.column("approach_z")
        self._viewpoint = layout.column("viewpoint")
        self.strategies = tuple(strategies)
        self.slots = np.concatenate([layout.strategy_slots(s) for s in self.strategies])
        self.name = name or "+".join(self.strategies)
        self._score = layout.column("score")

    def _act(self, candidates: np.ndarray, mask: np.ndarray, deterministic: bool) -> int:
        slots = self.slots[mask[self.slots]]
        if self._max_approach_z is not None:
            rows = candidates[slots]
            # the viewpoint column is index / (n - 1): 1 at the last
            from_above = (rows[:, self._approach_z] <= self._max_approach_z) | (
                rows[:, self._viewpoint] >= _LAST_VIEWPOINT)
            slots = slots[from_above]
        if slots.size == 0:
            return self.layout.next_viewpoint
        scores = candidates[slots, self._score]
        best = int(np.argmax(scores))  # first maximum: lower slot (better rank) on ties
        if scores[best] < self.threshold:
            return self.layout.next_viewpoint
        return int(slots[best])


def descriptor_max_tilt_deg(scene: str, max_tilt_deg: float | None = None) -> float | None:
    """The approach rule the descriptor uses in ``scene``: ``max_tilt_deg`` when given, else
    ``DEFAULT_MAX_TILT_DEG`` where objects stand on a table (every scene but the tripod), else
    None (the paper's rule)."""
    if max_tilt_deg is not None:
        return float(max_tilt_deg)
    return None if scene == "tripod" else DEFAULT_MAX_TILT_DEG


def descriptor_policy(layout: SlotLayout, threshold: float = DEFAULT_THRESHOLD,
                      max_tilt_deg: float | None = DEFAULT_MAX_TILT_DEG) -> ThresholdPolicy:
    """The paper's policy: the most promising pre-grasp of the four descriptors (on a table,
    of those approached from above; ``max_tilt_deg=None``: any approach, as in the paper)."""
    return ThresholdPolicy(layout, DESCRIPTOR_STRATEGIES, threshold, name="descriptor",
                           max_tilt_deg=max_tilt_deg)


def strategy_policy(
    layout: SlotLayout, strategy: str, threshold: float = DEFAULT_THRESHOLD
) -> ThresholdPolicy:
    """One strategy alone (a row of the paper's Fig. 6/8); ``centroid`` is the baseline."""
    return ThresholdPolicy(layout, (strategy,), threshold, name=strategy)


class RandomValidPolicy(Policy):
    """A uniformly random filled slot (any strategy, centroid included), else next viewpoint.

    The chance baseline against which the descriptor's choice is tested.
    """

    name = "random"

    def __init__(self, layout: SlotLayout, rng: np.random.Generator | None = None) -> None:
        super().__init__(layout)
        self.rng = rng if rng is not None else np.random.default_rng(0)

    def reset_episode(self, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng([seed, 0x5EED])

    def _act(self, candidates: np.ndarray, mask: np.ndarray, deterministic: bool) -> int:
        slots = np.flatnonzero(mask[: self.layout.n_slots])
        if slots.size == 0:
            return self.layout.next_viewpoint
        return int(self.rng.choice(slots))
