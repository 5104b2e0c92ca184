"""Cross products without ``np.cross``'s per-call overhead (it dominates for 3-vectors)."""

from __future__ import annotations

import numpy as np


def cross(a, b) -> np.ndarray:
    """``np.cross`` for (..., 3) arrays (or 3-sequences), broadcasting."""
    a = np.asarray(a, dtype=float) if not isinstance(a, np.ndarray) else a
    b = np.asarray(b, dtype=float) if not isinstance(b, np.ndarray) else b
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
