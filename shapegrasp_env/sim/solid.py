"""Which points lie inside an object's geoms, and the volume of their union.

An object's mass is density x the volume of its solid, which for a compound of overlapping
parts is the volume of the union, not the sum of the parts, and for a non-convex compound
(a cup, a ring) not its convex hull's. ``solid_volume`` counts grid cells whose centres lie in
some geom (within about 1 % at the default resolution, exact in the limit).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.objects import geom_points, object_points, quat_to_mat


def inside_geom(geom: GeomSpec, points: np.ndarray) -> np.ndarray:
    """Boolean mask of ``points`` (N, 3, object body frame) inside ``geom`` (mesh: its hull)."""
    local = (np.asarray(points, dtype=np.float64) - np.asarray(geom.pos)) @ quat_to_mat(geom.quat)
    s = geom.size
    if geom.kind == "sphere":
        return np.einsum("ij,ij->i", local, local) <= s[0] ** 2
    if geom.kind == "ellipsoid":
        q = local / np.asarray(s[:3])
        return np.einsum("ij,ij->i", q, q) <= 1.0
    if geom.kind == "box":
        return np.all(np.abs(local) <= np.asarray(s[:3]), axis=1)
    if geom.kind == "cylinder":
        return (local[:, 0] ** 2 + local[:, 1] ** 2 <= s[0] ** 2) & (np.abs(local[:, 2]) <= s[1])
    if geom.kind == "capsule":
        z = np.clip(local[:, 2], -s[1], s[1])
        d = local - np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        return np.einsum("ij,ij->i", d, d) <= s[0] ** 2
    eq = ConvexHull(np.asarray(geom.vertices, dtype=np.float64)).equations
    return np.all(local @ eq[:, :3].T + eq[:, 3] <= 1e-12, axis=1)


def solid_volume(obj: ObjectSpec, cells_per_axis: int = 40) -> float:
    """Volume (m^3) of the union of ``obj``'s geoms, by counting cells of a grid over it.

    A single geom's volume is exact (``GeomSpec.volume``).
    """
    if len(obj.geoms) == 1:
        return obj.geoms[0].volume()
    pts = object_points(obj)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    step = (hi - lo) / cells_per_axis
    filled = np.zeros((cells_per_axis,) * 3, dtype=bool)
    for geom in obj.geoms:
        # Only the cells whose centres lie in the geom's bounding box can be inside it.
        g = geom_points(geom)
        first = np.clip(np.ceil((g.min(axis=0) - lo) / step - 0.5), 0, cells_per_axis).astype(int)
        last = np.clip(np.floor((g.max(axis=0) - lo) / step - 0.5), -1, cells_per_axis - 1)
        ranges = [np.arange(first[k], int(last[k]) + 1) for k in range(3)]
        if any(len(r) == 0 for r in ranges):
            continue
        idx = np.stack(np.meshgrid(*ranges, indexing="ij"), axis=-1).reshape(-1, 3)
        centres = lo + step * (idx + 0.5)
        hit = idx[inside_geom(geom, centres)]
        filled[hit[:, 0], hit[:, 1], hit[:, 2]] = True
    return float(filled.sum() * np.prod(step))
