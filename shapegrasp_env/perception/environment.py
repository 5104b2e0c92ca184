"""Shape match with the environment (paper Fig. 4) and accessibility (free approach path).

Both look at the depth points around a pre-grasp, in the camera frame:

- Refinement: the points inside the hand's expected closing volume that do not belong to
  the grasped primitive give ``g_points``, their mean normal ``e_surface``; ``g_maxpoints``
  is the number of pixels a surface filling the volume's footprint would produce at that
  distance, times the cosine between ``e_surface`` and the line of sight (a table seen at a
  grazing angle cannot give more). The pose is chosen in its region by a bounded
  optimization (coarse grid, then Powell within the bounds) of
  ``-w * min(1, g_points / g_maxpoints) * <-g_approach, e_surface> + d(q, 0)``.
  The paper prints the first term without the minus sign but calls it an orientation error
  to be minimised, and its Fig. 4b has the palm turn to face the table: aligning
  ``-g_approach`` with the table normal must lower the cost, hence the sign.
- Accessibility: the hand box swept back along the approach must be free; colliding points
  are counted, the score discounted by ``exp(-n / collision_scale)``, and the pre-grasp
  rejected beyond ``max_collisions`` (this also rejects primitives fitted to the inside of
  concave shapes, where the palm would sit inside the object).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from shapegrasp_env.perception import jit
from shapegrasp_env.perception.config import PerceptionConfig, RefineConfig
from shapegrasp_env.perception.normals import SurfaceImage
from shapegrasp_env.perception.pregrasp import PreGrasp, Region
from shapegrasp_env.perception.primitives import CylinderPrimitive, SpherePrimitive
from shapegrasp_env.perception.vec import norm

_SWEEP_POSES = 8  # poses per product in sweep_collisions (the product stays in the cache)


@dataclass(frozen=True)
class EnvironmentCloud:
    """A strided copy of the frame's points for the volume tests (camera frame)."""

    points: np.ndarray  # (n, 3)
    normals: np.ndarray  # (n, 3), zeros where none
    has_normal: np.ndarray  # (n,)
    pixels: np.ndarray  # (n,) flat pixel index in the full image
    stride: int
    pixel_area_scale: float  # full-res pixels per cloud point, normalised to 320 px width
    f2: float  # fx * fy
    points_t: np.ndarray = field(init=False, repr=False)  # (3, n): contiguous coordinates

    def __post_init__(self) -> None:
        object.__setattr__(self, "points_t", np.ascontiguousarray(self.points.T))


def environment_cloud(surface: SurfaceImage, stride: int, fx: float, fy: float) -> EnvironmentCloud:
    """Every ``stride``-th pixel (both axes) with a valid reading."""
    h, w = surface.valid.shape
    idx = np.arange(h * w).reshape(h, w)[::stride, ::stride]
    keep = surface.valid[::stride, ::stride]
    pix = idx[keep]
    return EnvironmentCloud(
        points=np.take(surface.points.reshape(-1, 3), pix, axis=0).astype(np.float64),
        normals=np.take(surface.normals.reshape(-1, 3), pix, axis=0).astype(np.float64),
        has_normal=surface.has_normal.reshape(-1)[pix],
        pixels=pix, stride=stride,
        pixel_area_scale=stride * stride * (320.0 / w) ** 2, f2=fx * fy)


def _own_surface(primitive, pts: np.ndarray, tol: float) -> np.ndarray:
    """Points on or inside the primitive (they are the object, not the environment)."""
    if isinstance(primitive, SpherePrimitive):
        return _row_norms(pts - primitive.center) < primitive.radius + tol
    v = pts - primitive.center
    h = v @ primitive.axis
    radial = _row_norms(v - h[:, None] * primitive.axis)
    return (radial < primitive.radius + tol) & (np.abs(h) < primitive.height / 2 + tol)


def _row_norms(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=1)`` (the same sum) without its per-call overhead."""
    return np.sqrt(np.add.reduce(v * v, axis=1))


def refine_pregrasp(pg: PreGrasp, cloud: EnvironmentCloud, segment_pixels: np.ndarray,
                    config: PerceptionConfig, start: tuple[float, ...] | None = None) -> PreGrasp:
    """Move ``pg`` (sphere or cylinder, camera frame) within its region to match the
    environment; returns ``pg`` updated in place (pose, coordinates, g_points, e_surface).
    ``segment_pixels``: the sorted flat pixel indices of its segment. ``start``: region
    coordinates to search from instead of the coarse grid (a warm start, ``perception.warm``)."""
    rc = config.refine
    prim = pg.primitive
    region = pg.region
    if region is None or not isinstance(prim, (SpherePrimitive, CylinderPrimitive)):
        return pg
    # palm -> beyond the far side, as far as the open fingertips reach
    reach = min(region.offset + prim.radius + rc.volume_z_extra, rc.volume_z_max)
    radius = np.sqrt(rc.volume_half_x**2 + rc.volume_half_y**2 + reach**2)
    if isinstance(prim, CylinderPrimitive):
        radius += prim.height / 2
    x, y, z = (cloud.points_t[i] - region.origin[i] for i in range(3))
    near = np.flatnonzero((x ** 2 + y ** 2 + z ** 2) < radius * radius)
    if not near.size:
        return pg
    # np.take: the same rows as fancy or boolean row indexing, several times faster
    pts, nrm = np.take(cloud.points, near, axis=0), np.take(cloud.normals, near, axis=0)
    pix = cloud.pixels[near]
    at = np.minimum(np.searchsorted(segment_pixels, pix), len(segment_pixels) - 1)
    env = segment_pixels[at] != pix  # not in the (sorted) segment
    env &= ~_own_surface(prim, pts, config.ransac.inlier_distance)
    env &= cloud.has_normal[near]
    env = np.flatnonzero(env)
    pts, nrm = np.take(pts, env, axis=0), np.take(nrm, env, axis=0)
    z_mid = max(float(region.origin[2]), 0.05)
    g_max = (4 * rc.volume_half_x * rc.volume_half_y) * cloud.f2 / (z_mid * z_mid)
    g_max /= cloud.stride * cloud.stride
    view = region.origin / max(norm(region.origin), 1e-9)

    evaluate = _VolumeObjective(region, pts, nrm, reach, g_max, view, rc)
    bounds = region.bounds
    if start is not None and len(start) == len(bounds):
        grid = np.array([np.zeros(len(bounds)),
                         [min(max(q, lo), hi) for q, (lo, hi) in zip(start, bounds, strict=True)]])
    else:
        axes = [np.linspace(lo, hi, rc.grid_steps) if hi > lo else np.array([0.0])
                for lo, hi in bounds]
        if len(axes) > 1 and isinstance(prim, CylinderPrimitive):
            axes[1] = np.unique(np.r_[axes[1][:: max(1, len(axes[1]) // 3)], 0.0])
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(bounds))
        grid = np.vstack([np.zeros(len(bounds)), grid])
    costs = evaluate(grid)[0]
    q0 = grid[int(np.argmin(costs))]
    if len(pts) and costs.min() < costs[0]:
        # bounded local search within one grid cell of the best grid point
        cell = [(hi - lo) / (rc.grid_steps - 1) if hi > lo else 0.0 for lo, hi in bounds]
        local = [(max(lo, q - c), min(hi, q + c))
                 for (lo, hi), q, c in zip(bounds, q0, cell, strict=True)]
        res = minimize(evaluate.single_cost, q0, method="Powell",
                       bounds=local, options={"maxfev": rc.local_evaluations, "xtol": 1e-2})
        q_best = res.x if res.fun <= costs.min() else q0
    else:
        q_best = np.zeros(len(bounds))
    _, count, e, g_max_eff = evaluate.single(q_best)
    pg.pose = region.pose(q_best)
    pg.region_coords = tuple(float(v) for v in q_best)
    pg.g_points = int(count[0])
    # the most this volume could hold as seen: at least what it does hold
    pg.g_maxpoints = float(max(g_max_eff[0], count[0]))
    pg.e_surface = e[0] if count[0] > 0 else None
    pg.refined = bool(np.any(np.abs(q_best) > 1e-6))
    return pg


class _VolumeObjective:
    """The refinement objective over region coordinates (see the module docstring).

    ``__call__`` scores a (G, dim) batch; ``single`` one point, remembered, because Powell
    starts at the best grid point and the final pose is one it evaluated already.
    """

    def __init__(self, region: Region, pts: np.ndarray, nrm: np.ndarray, reach: float,
                 g_max: float, view: np.ndarray, rc: RefineConfig) -> None:
        self.region, self.pts, self.nrm = region, pts, nrm
        self.pts_t = np.ascontiguousarray(pts.T)
        self.reach, self.g_max, self.view, self.rc = reach, g_max, view, rc
        self._memo: dict[bytes, tuple] = {}

    def __call__(self, qs: np.ndarray):
        """Cost, g_points, e_surface and effective g_maxpoints for (G, dim) coordinates."""
        rc, region = self.rc, self.region
        poses = region.poses(qs)
        R, t = poses[:, :3, :3], poses[:, :3, 3]
        # (G, 3, n) coordinates in the hand frames, one 2-D product per pose: numpy's stacked
        # matmul does not call BLAS for these shapes (5x slower, same values)
        local = np.empty((len(qs), 3, len(self.pts)))
        offsets = self.pts_t[None] - t[:, :, None]  # (G, 3, n), one subtraction for all
        for g in range(len(qs)):
            np.matmul(R[g].T, offsets[g], out=local[g])
        if jit.ENABLED:  # the same mask and counts, compiled
            inside, count = jit.inside_volume(local, rc.volume_half_x, rc.volume_half_y,
                                              rc.volume_z_behind, self.reach)
        else:
            x, y, z = local[:, 0], local[:, 1], local[:, 2]
            mask = ((np.abs(x) < rc.volume_half_x) & (np.abs(y) < rc.volume_half_y)
                    & (z > -rc.volume_z_behind) & (z < self.reach))
            count = mask.sum(axis=1)
            inside = mask.astype(float)
        mean_n = inside @ self.nrm
        length = _row_norms(mean_n)
        e = mean_n / np.maximum(length, 1e-12)[:, None]
        align = np.einsum("gi,gi->g", -R[:, :, 2], e) * (count > 0)
        # a surface seen obliquely yields fewer points: the most it can give is g_max
        # times the cosine between its normal and the line of sight
        facing = np.maximum(np.abs(e @ self.view), 0.2)
        frac = np.minimum(1.0, count / max(self.g_max, 1e-9) / facing)
        dist = region.distances(qs)
        cost = -rc.weight * frac * align + rc.angle_cost * dist[:, 0] + rc.shift_cost * dist[:, 1]
        return cost, count, e, self.g_max * facing

    def single(self, q: np.ndarray) -> tuple:
        """``self(q[None])``, remembered by the value of ``q``."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        if key not in self._memo:
            self._memo[key] = self(q[None])
        return self._memo[key]

    def single_cost(self, q: np.ndarray) -> float:
        """The cost alone at one point (what the local search minimises)."""
        return float(self.single(q)[0][0])


def sweep_collisions(poses: np.ndarray, cloud: EnvironmentCloud,
                     config: PerceptionConfig) -> np.ndarray:
    """Colliding points (in 320x240 full-resolution pixel units) of the hand box swept
    ``sweep_length`` back from each (P, 4, 4) camera-frame pose."""
    ac = config.accessibility
    if len(poses) == 0 or len(cloud.points) == 0:
        return np.zeros(len(poses))
    counts = np.empty(len(poses))
    # a few hand frames at a time (see _SWEEP_POSES): one (3p, 3) x (3, n)
    # product, minus each origin's coordinates; rows: the x axes of the p poses, then their
    # y axes, then their z axes (contiguous (p, n) blocks)
    for start in range(0, len(poses), _SWEEP_POSES):
        chunk = poses[start:start + _SWEEP_POSES]
        R, t = chunk[:, :3, :3], chunk[:, :3, 3]
        p = len(chunk)
        axes = R.transpose(2, 0, 1).reshape(3 * p, 3)
        offset = np.einsum("pi,pij->jp", t, R).reshape(3 * p, 1)
        product = axes @ cloud.points_t
        if jit.ENABLED:  # the same difference and test, counted compiled
            hits = jit.box_hit_counts(product, offset[:, 0], ac.half_x, ac.half_y,
                                      -ac.sweep_length, ac.front_margin)
        else:
            local = product - offset
            x, y, z = local[:p], local[p:2 * p], local[2 * p:]
            hits = ((np.abs(x) < ac.half_x) & (np.abs(y) < ac.half_y)
                    & (z > -ac.sweep_length) & (z < ac.front_margin)).sum(axis=1)
        counts[start:start + p] = hits * cloud.pixel_area_scale
    return counts
