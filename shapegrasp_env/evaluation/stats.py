"""Binomial confidence intervals, a cluster bootstrap over objects, and the exact McNemar test."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054  # two-sided 95 % normal quantile


def wilson(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for ``successes`` out of ``trials`` (``(0, 1)`` when no trials).

    Chosen over the normal approximation because it stays inside [0, 1] and is accurate for
    rates near 0 or 1 and small counts (Brown, Cai, DasGupta 2001, Stat. Sci. 16(2)).
    """
    if trials < 0 or successes < 0 or successes > trials:
        raise ValueError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def rate(successes: int, trials: int) -> float | None:
    """successes / trials, None when there were no trials (not 0: nothing was measured)."""
    return successes / trials if trials else None


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Two-sided exact McNemar p-value for paired binary outcomes.

    ``only_a``: pairs where only A succeeded, ``only_b``: only B. Under the null hypothesis
    (same success probability) the discordant pairs split as Binomial(n, 1/2); the p-value is
    the probability of a split at least as uneven, both tails (capped at 1).
    """
    if only_a < 0 or only_b < 0:
        raise ValueError(f"discordant counts must be >= 0, got {only_a}, {only_b}")
    n = only_a + only_b
    if n == 0:
        return 1.0
    k = min(only_a, only_b)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def bootstrap_over_clusters(
    clusters: Sequence[tuple[int, int]],
    n_boot: int = 4000,
    seed: int = 0,
    level: float = 0.95,
) -> tuple[float, float]:
    """Percentile bootstrap interval of a pooled rate, resampling whole clusters.

    ``clusters``: (successes, trials) per cluster (an object). Episodes of the same object are
    not independent (the same shape succeeds or fails together), so the interval resamples
    objects with replacement and pools their episodes, which widens it where outcomes cluster.
    """
    counts = np.asarray(clusters, dtype=float).reshape(-1, 2)
    if len(counts) == 0 or counts[:, 1].sum() == 0:
        return 0.0, 1.0
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(counts), size=(n_boot, len(counts)))
    wins, trials = counts[picks, 0].sum(axis=1), counts[picks, 1].sum(axis=1)
    rates = wins[trials > 0] / trials[trials > 0]
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(rates, [alpha, 1.0 - alpha])
    return float(lo), float(hi)
