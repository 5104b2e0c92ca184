"""Binomial confidence intervals."""

from __future__ import annotations

import math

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
