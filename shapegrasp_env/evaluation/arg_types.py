"""Checked argparse types shared by the command lines (no heavy imports: a script may need
them before it sets ``MUJOCO_GL``)."""

from __future__ import annotations

import argparse
import math


def number_arg(kind: type, low: float | None = None, high: float | None = None):
    """An argparse type: a finite ``kind`` in [low, high], else a one-line usage error."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a{'n integer' if kind is int else ' number'}"
                                             f": {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            bounds = (f">= {low}" if high is None else f"<= {high}" if low is None
                      else f"in [{low}, {high}]")
            raise argparse.ArgumentTypeError(f"must be {bounds}, got {text!r}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


POSITIVE_INT = number_arg(int, 1)
SEED = number_arg(int, 0, 2**32 - 1)  # numpy seeds are non-negative
TILT_DEG = number_arg(float, 0.0, 180.0)  # the descriptor's approach rule, --max-tilt-deg
