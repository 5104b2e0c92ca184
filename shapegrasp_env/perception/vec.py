"""Cross products and norms without ``np.cross``'s / ``np.linalg.norm``'s per-call overhead
(it dominates for 3-vectors)."""

from __future__ import annotations

import math

import numpy as np


def cross(a, b) -> np.ndarray:
    """``np.cross`` for (..., 3) arrays (or 3-sequences), broadcasting."""
    a = np.asarray(a, dtype=float) if not isinstance(a, np.ndarray) else a
    b = np.asarray(b, dtype=float) if not isinstance(b, np.ndarray) else b
    if a.shape == b.shape == (3,) and a.dtype == b.dtype == np.float64:
        # two 3-vectors: Python floats round each product and difference as numpy does
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def clip01(x: float) -> float:
    """``float(np.clip(x, 0.0, 1.0))`` of one number without numpy's per-call overhead; the
    same value, -0.0 and NaN included (numpy's clip keeps its argument on a tie)."""
    if x != x:
        return float(x)
    x = x if x >= 0.0 else 0.0
    return float(x if x <= 1.0 else 1.0)


def norm(v) -> np.floating:
    """``np.linalg.norm`` of one vector, the same value (it is ``sqrt(v.dot(v))`` too)."""
    v = v if isinstance(v, np.ndarray) else np.asarray(v, dtype=float)
    square = v.dot(v)
    return np.float64(math.sqrt(square)) if v.dtype == np.float64 else np.sqrt(square)
