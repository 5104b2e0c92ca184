"""Normals and curvature of synthetic depth images against their analytic truth."""

import numpy as np
import pytest
from synthetic_depth import INTRINSICS, Box, Plane, SensorNoise, Sphere, look_at, render_depth

from shapegrasp_env.perception.normals import estimate_surface, point_image, symmetric_eig_min

EXACT = SensorNoise(enabled=False)


def _surface(shapes, T, noise=None, seed=0):
    depth = render_depth(shapes, INTRINSICS, T, np.random.default_rng(seed), noise)
    points, valid = point_image(depth, INTRINSICS, 0.2, 3.5)
    return estimate_surface(points, valid, 7, 0.5), depth


def _angles_deg(n_est, n_true):
    c = np.clip(np.abs(np.einsum("ij,ij->i", n_est, n_true)), 0, 1)
    return np.degrees(np.arccos(c))


@pytest.mark.parametrize("noise", [EXACT, None], ids=["exact", "noisy"])
def test_plane_normals_match_the_plane(noise):
    normal_w = np.array([0.0, 0.3, 1.0]) / np.linalg.norm([0.0, 0.3, 1.0])
    T = look_at(eye=(0.3, -0.6, 0.6), target=(0, 0, 0))
    surf, _ = _surface([Plane((0, 0, 0), tuple(normal_w))], T, noise)
    n_cam = T[:3, :3].T @ normal_w
    est = surf.normals[surf.has_normal]
    assert surf.has_normal.mean() > 0.8
    ang = _angles_deg(est, np.broadcast_to(n_cam, est.shape))
    assert np.median(ang) < 2.0 and np.percentile(ang, 95) < 5.0
    # normals face the camera
    assert np.all(np.einsum("ij,ij->i", est, surf.points[surf.has_normal]) < 0)


@pytest.mark.parametrize("noise", [EXACT, None], ids=["exact", "noisy"])
def test_sphere_normals_are_radial(noise):
    centre = np.array([0.0, 0.0, 0.0])
    T = look_at(eye=(0.0, -0.7, 0.2), target=centre)
    surf, _ = _surface([Sphere(tuple(centre), 0.08)], T, noise)
    # interior of the ball's image only (a normal window straddling the silhouette is not
    # a sphere normal)
    pts_w = surf.points @ T[:3, :3].T + T[:3, 3]
    radial = pts_w - centre
    radial /= np.maximum(np.linalg.norm(radial, axis=-1, keepdims=True), 1e-9)
    view = pts_w - T[:3, 3]
    view /= np.maximum(np.linalg.norm(view, axis=-1, keepdims=True), 1e-9)
    inner = surf.has_normal & (np.einsum("...i,...i->...", -view, radial) > 0.5)
    assert inner.sum() > 500
    n_w = surf.normals[inner] @ T[:3, :3].T
    ang = _angles_deg(n_w, radial[inner])
    assert np.median(ang) < 3.0 and np.percentile(ang, 90) < 6.0


def test_curvature_higher_on_a_ball_than_on_a_box_face():
    T = look_at(eye=(0.0, -0.7, 0.3), target=(0, 0, 0))
    ball, _ = _surface([Sphere((0, 0, 0), 0.04)], T, None, seed=1)
    box, _ = _surface([Box((0, 0, 0), tuple(map(tuple, np.eye(3))), (0.15, 0.15, 0.15))], T,
                      None, seed=1)
    # the middle of each object's image, away from its silhouette and edges
    h, w = ball.valid.shape
    win = (slice(h // 2 - 6, h // 2 + 6), slice(w // 2 - 6, w // 2 + 6))
    ball_c = np.median(ball.curvature[win][ball.has_normal[win]])
    box_c = np.median(box.curvature[win][box.has_normal[win]])
    # with Kinect-class noise both sit near the noise floor of a 7 px window, the ball
    # still above the face
    assert ball_c > box_c
    # noise-free: a box face is flat (curvature ~ 0), a ball is not
    exact_box, _ = _surface([Box((0, 0, 0), tuple(map(tuple, np.eye(3))), (0.15,) * 3)], T, EXACT)
    exact_ball, _ = _surface([Sphere((0, 0, 0), 0.04)], T, EXACT)
    assert np.median(exact_box.curvature[win]) < 1e-3 < np.median(exact_ball.curvature[win])


def test_closed_form_eigen_matches_numpy():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(200, 3, 3))
    A = A @ A.transpose(0, 2, 1)
    lam, vec, trace = symmetric_eig_min(A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 1, 1],
                                        A[:, 1, 2], A[:, 2, 2])
    w, v = np.linalg.eigh(A)
    assert np.allclose(lam, w[:, 0], atol=1e-8 * np.abs(w).max())
    assert np.allclose(np.abs(np.einsum("ij,ij->i", vec, v[:, :, 0])), 1.0, atol=1e-6)
    assert np.allclose(trace, np.trace(A, axis1=1, axis2=2))


def test_missing_readings_get_no_normal():
    T = look_at(eye=(0.0, -0.7, 0.3), target=(0, 0, 0))
    depth = render_depth([Plane((0, 0, 0), (0, 0, 1))], INTRINSICS, T, None, EXACT)
    depth[100:140, 100:140] = 0.0
    depth[10:20, 10:20] = np.nan
    points, valid = point_image(depth, INTRINSICS, 0.2, 3.5)
    surf = estimate_surface(points, valid, 7, 0.5)
    assert not surf.has_normal[100:140, 100:140].any()
    assert not surf.has_normal[10:20, 10:20].any()
    assert np.all(np.isfinite(surf.normals)) and surf.has_normal.mean() > 0.8


@pytest.mark.parametrize("window", [3, 7, 9, 15])
def test_box_mean_equals_uniform_filter(window):
    from scipy.ndimage import uniform_filter

    from shapegrasp_env.perception.normals import box_mean
    a = np.random.default_rng(window).random((2, 30, 41)).astype(np.float32)
    ref = np.stack([uniform_filter(x, window, mode="constant") for x in a])
    assert np.allclose(box_mean(a, window), ref, atol=1e-6)
