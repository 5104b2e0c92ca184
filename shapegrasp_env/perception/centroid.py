"""The paper's centroid baseline (its Experiment A): no shape descriptor at all.

Segment out the dominant support plane (RANSAC on a sample of the frame's points, or the
plane given), take the largest connected cluster of the points above it (split at depth
jumps), and approach its centroid along the camera ray through it with the spherical
preshape; the palm stops ``standoff`` before the cluster's nearest point along that ray.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import label

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.perception.inputs import check_inputs
from shapegrasp_env.perception.normals import point_image
from shapegrasp_env.perception.pregrasp import PreGrasp, _horizontal_x
from shapegrasp_env.perception.primitives import ClusterPrimitive
from shapegrasp_env.perception.vec import cross


def support_plane(points: np.ndarray, rng: np.random.Generator, iterations: int,
                  distance: float) -> tuple[np.ndarray, float] | None:
    """Dominant plane (unit normal facing the camera at the origin, offset d: n.p + d = 0)
    of (n, 3) camera-frame points, by RANSAC over three-point hypotheses (vectorized)."""
    if len(points) < 3:
        return None
    idx = rng.integers(0, len(points), size=(iterations, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    n = cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    ok = norm > 1e-9
    if not ok.any():
        return None
    n = n[ok] / norm[ok, None]
    d = -np.einsum("ij,ij->i", n, a[ok])
    inl = np.abs(points @ n.T + d) < distance
    best = int(np.argmax(inl.sum(axis=0)))
    mask = inl[:, best]
    if mask.sum() < 3:
        return None
    sel = points[mask]
    mean = sel.mean(axis=0)
    _, _, vt = np.linalg.svd(sel - mean, full_matrices=False)
    normal = vt[-1]
    if normal @ mean > 0:
        normal = -normal
    return normal, float(-normal @ mean)


def estimate_support(points: np.ndarray, valid: np.ndarray, config: PerceptionConfig,
                     rng: np.random.Generator) -> tuple[np.ndarray, float] | None:
    """The dominant plane of a point image (camera frame, camera side positive), or None
    when no plane holds ``centroid.min_support_fraction`` of a sample of the points."""
    cc = config.centroid
    step = max(1, points.shape[1] // 160)  # a strided view first: cheap at any resolution
    coarse = valid[::step, ::step]
    candidates = np.flatnonzero(coarse)  # the valid points of the strided view, in order
    if len(candidates) < 3:
        return None
    pick = candidates[rng.integers(0, len(candidates),
                                   size=min(len(candidates), cc.sample_points))]
    rows, cols = np.divmod(pick, coarse.shape[1])
    sample = points[rows * step, cols * step].astype(np.float64)
    plane = support_plane(sample, rng, cc.plane_iterations, cc.plane_distance)
    if plane is None:
        return None
    n, d = plane
    if np.mean(np.abs(sample @ n + d) < cc.plane_distance) < cc.min_support_fraction:
        return None
    return n, d


def plane_to_camera(table_plane: np.ndarray,
                    world_T_camera: np.ndarray) -> tuple[np.ndarray, float]:
    """A world plane (a, b, c, d) as a camera-frame (unit normal, offset), camera side > 0."""
    R, t = world_T_camera[:3, :3], world_T_camera[:3, 3]
    plane = np.asarray(table_plane, float)
    if plane.shape != (4,) or np.linalg.norm(plane[:3]) < 1e-12:
        raise ValueError(f"table_plane must be (a, b, c, d) with a nonzero normal, got {plane}")
    n_c = R.T @ plane[:3]
    scale = np.linalg.norm(n_c)
    n_c = n_c / scale
    d_c = (plane[3] + plane[:3] @ t) / scale
    if d_c < 0:  # make the camera side positive: n . p + d > 0 at the camera (origin)
        n_c, d_c = -n_c, -d_c
    return n_c, float(d_c)


def centroid_pregrasp(depth: np.ndarray, intrinsics: CameraIntrinsics, world_T_camera: np.ndarray,
                      table_plane: np.ndarray | None = None,
                      config: PerceptionConfig | None = None,
                      rng: np.random.Generator | None = None) -> PreGrasp | None:
    """The centroid candidate of one frame (world frame), or None without an object.

    ``table_plane``: optional world-frame plane (a, b, c, d) with a x + b y + c z + d = 0;
    estimated from the frame when None. The input is checked like ``detect``'s.
    """
    config = config or PerceptionConfig()
    world_T_camera = check_inputs(depth, intrinsics, world_T_camera)
    rng = rng if rng is not None else np.random.default_rng(config.ransac.seed)
    points, valid = point_image(depth, intrinsics, config.min_depth, config.max_depth)
    if table_plane is not None:
        plane = plane_to_camera(table_plane, world_T_camera)
    else:
        plane = estimate_support(points, valid, config, rng)
    return centroid_from_points(points, valid, world_T_camera, plane, config)


def centroid_from_points(points: np.ndarray, valid: np.ndarray, world_T_camera: np.ndarray,
                         plane_c: tuple[np.ndarray, float] | None,
                         config: PerceptionConfig) -> PreGrasp | None:
    """:func:`centroid_pregrasp` on a point image and a camera-frame support plane (or None:
    every valid point is a candidate object point)."""
    cc = config.centroid
    if not valid.any():
        return None
    stride = max(1, int(round(cc.stride * valid.shape[1] / 320)))
    points, valid = points[::stride, ::stride], valid[::stride, ::stride]
    R, t = world_T_camera[:3, :3], world_T_camera[:3, 3]
    if plane_c is None:
        above = valid
    else:
        n_c, d_c = plane_c
        signed = points @ n_c.astype(np.float32) + np.float32(d_c)
        above = valid & (signed > cc.plane_distance)
    z = points[..., 2]
    jump = np.zeros_like(above)
    dz_h = np.abs(np.diff(z, axis=1)) > cc.depth_jump
    dz_v = np.abs(np.diff(z, axis=0)) > cc.depth_jump
    jump[:, 1:] |= dz_h
    jump[:, :-1] |= dz_h
    jump[1:, :] |= dz_v
    jump[:-1, :] |= dz_v
    labels, n = label(above & ~jump)
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())[1:]
    best = int(np.argmax(sizes))
    # min_cluster_px counts full-resolution pixels of a 320x240 image
    min_px = max(1, int(round(cc.min_cluster_px * valid.size / (320 * 240))))
    if sizes[best] < min_px:
        return None
    cluster = points[labels == best + 1].astype(np.float64)
    centroid = cluster.mean(axis=0)
    a = centroid / np.linalg.norm(centroid)  # camera ray through the centroid
    t_near = float((cluster @ a).min())
    up_c = R.T @ np.array([0.0, 0.0, 1.0])
    pose_c = np.eye(4)
    pose_c[:3, :3] = _horizontal_x(a, up_c)
    pose_c[:3, 3] = a * (t_near - config.pregrasp.standoff)
    cluster_w = cluster @ R.T + t
    prim = ClusterPrimitive(center=cluster_w.mean(axis=0), n_points=int(sizes[best]) * stride**2,
                            extent=cluster_w.max(axis=0) - cluster_w.min(axis=0))
    # the baseline has no goodness of fit: its one candidate always scores 1
    return PreGrasp(strategy="centroid", score=1.0, preshape="spherical",
                    pose=world_T_camera @ pose_c, primitive=prim)
