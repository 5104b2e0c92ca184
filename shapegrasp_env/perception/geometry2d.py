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
    edges = np.concatenate((hull[1:], hull[:1])) - hull
    lengths = np.linalg.norm(edges, axis=1)
    proper = lengths > 1e-12
    edges = edges[proper] / lengths[proper, None]
    normals = np.empty_like(edges)
    normals[:, 0], normals[:, 1] = -edges[:, 1], edges[:, 0]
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
    order; meant for hull vertices, so n is small: plain floats beat numpy here, and the
    containment test is inlined because a function call per test doubled the time)."""
    xs = [float(x) for x in xy[:, 0]]
    ys = [float(y) for y in xy[:, 1]]
    hypot = math.hypot
    cx, cy, r = xs[0], ys[0], 0.0
    lim = r * (1 + 1e-9) + 1e-15  # the containment tolerance, updated with r
    for i in range(1, len(xs)):
        xi, yi = xs[i], ys[i]
        if hypot(xi - cx, yi - cy) <= lim:
            continue
        cx, cy, r = xi, yi, 0.0
        lim = 1e-15
        for j in range(i):
            xj, yj = xs[j], ys[j]
            if hypot(xj - cx, yj - cy) <= lim:
                continue
            cx, cy = (xi + xj) / 2, (yi + yj) / 2
            r = hypot(xi - cx, yi - cy)
            lim = r * (1 + 1e-9) + 1e-15
            for k in range(j):
                if hypot(xs[k] - cx, ys[k] - cy) <= lim:
                    continue
                cc = _circumcircle((xi, yi), (xj, yj), (xs[k], ys[k]))
                if cc is not None:
                    (cx, cy), r = cc
                    lim = r * (1 + 1e-9) + 1e-15
    return np.array((cx, cy), dtype=float), float(r)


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
