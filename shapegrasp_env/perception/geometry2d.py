"""Planar geometry of projected points: convex hull, minimum-area rectangle, enclosing circle."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def convex_hull(xy: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Hull vertices (counter-clockwise) and area of (n, 2) points; None when degenerate."""
    if len(xy) < 3:
        return None
    try:
        hull = ConvexHull(xy)
    except (QhullError, ValueError):
        return None
    return xy[hull.vertices], float(hull.volume)


def min_area_rectangle(hull: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-area enclosing rectangle of a convex polygon (rotating calipers, vectorized).

    Returns centre (2,), axes (2, 2) with the rectangle's unit edge directions as columns,
    and the side lengths (2,) along those axes.
    """
    edges = np.roll(hull, -1, axis=0) - hull
    lengths = np.linalg.norm(edges, axis=1)
    edges = edges[lengths > 1e-12] / lengths[lengths > 1e-12, None]
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
    a = hull @ edges.T  # (V, E) coordinates along each edge direction
    b = hull @ normals.T
    spans_a = a.max(axis=0) - a.min(axis=0)
    spans_b = b.max(axis=0) - b.min(axis=0)
    best = int(np.argmin(spans_a * spans_b))
    e, n = edges[best], normals[best]
    mid_a = (a[:, best].max() + a[:, best].min()) / 2
    mid_b = (b[:, best].max() + b[:, best].min()) / 2
    center = mid_a * e + mid_b * n
    return center, np.stack([e, n], axis=1), np.array([spans_a[best], spans_b[best]])


def min_enclosing_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Smallest circle holding all (n, 2) points (Welzl's incremental algorithm, deterministic
    order; meant for hull vertices, so n is small: plain floats beat numpy here)."""
    pts = [(float(x), float(y)) for x, y in xy]

    def inside(p, c, r):
        return math.hypot(p[0] - c[0], p[1] - c[1]) <= r * (1 + 1e-9) + 1e-15

    c, r = pts[0], 0.0
    for i in range(1, len(pts)):
        if inside(pts[i], c, r):
            continue
        c, r = pts[i], 0.0
        for j in range(i):
            if inside(pts[j], c, r):
                continue
            c = ((pts[i][0] + pts[j][0]) / 2, (pts[i][1] + pts[j][1]) / 2)
            r = math.hypot(pts[i][0] - c[0], pts[i][1] - c[1])
            for k in range(j):
                if inside(pts[k], c, r):
                    continue
                cc = _circumcircle(pts[i], pts[j], pts[k])
                if cc is not None:
                    c, r = cc
    return np.array(c, dtype=float), float(r)


def _circumcircle(a, b, c):
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-18:
        return None
    aa = a[0] ** 2 + a[1] ** 2
    bb = b[0] ** 2 + b[1] ** 2
    cc = c[0] ** 2 + c[1] ** 2
    ux = (aa * (b[1] - c[1]) + bb * (c[1] - a[1]) + cc * (a[1] - b[1])) / d
    uy = (aa * (c[0] - b[0]) + bb * (a[0] - c[0]) + cc * (b[0] - a[0])) / d
    return (ux, uy), math.hypot(a[0] - ux, a[1] - uy)
