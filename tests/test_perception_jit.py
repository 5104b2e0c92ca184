"""The compiled perception kernels (perception.jit) give bit-identical results to numpy."""

import numpy as np
import pytest

from shapegrasp_env.perception import CameraIntrinsics, PerceptionConfig, PerceptionPipeline, jit
from shapegrasp_env.perception.normals import estimate_surface, point_image
from shapegrasp_env.perception.segmentation import segment_soup
from shapegrasp_env.perception.synthetic import (
    camera_on_sphere,
    render_depth,
    several_objects_scene,
)


@pytest.fixture(autouse=True)
def _numba_installed() -> None:
    """numba comes with the dev extra the test command installs: without it every comparison
    below would hold trivially (numpy against numpy), so its absence fails them."""
    assert jit.AVAILABLE, "numba is not installed: pip install -e '.[dev]' (or '.[fast]')"


@pytest.fixture(params=[(160, 120, 0.7, 30), (320, 240, 0.9, 250)], ids=["160", "320"])
def frame(request):
    w, h, dist, azimuth = request.param
    intrinsics = CameraIntrinsics.from_fov(w, h, 58.0, 45.0)
    T = camera_on_sphere((0.0, 0.0, 0.05), dist, 45.0, azimuth)
    depth = render_depth(several_objects_scene(), intrinsics, T, np.random.default_rng(w))
    return depth, intrinsics, T


def _both(monkeypatch, fn):
    """``fn()`` with the numpy code, then with the kernels."""
    monkeypatch.setattr(jit, "ENABLED", False)
    a = fn()
    monkeypatch.setattr(jit, "ENABLED", True)
    return a, fn()


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    """Same values, same signs of zero, same dtype."""
    return (a.dtype == b.dtype and np.array_equal(a, b)
            and (a.dtype == bool or np.array_equal(np.signbit(a), np.signbit(b))))


@pytest.mark.parametrize("window", [3, 7, 9])
def test_surface_is_bit_identical(monkeypatch, frame, window):
    depth, intrinsics, _ = frame
    points, valid = point_image(depth, intrinsics, 0.2, 3.0)
    valid[40:44, 10:60] = False  # a dropout band: windows with missing readings
    points[~valid] = 0.0
    a, b = _both(monkeypatch, lambda: estimate_surface(points, valid, window, 0.5))
    assert a.has_normal.sum() > 0.5 * valid.size
    for name in ("normals", "curvature", "has_normal"):
        assert _identical(getattr(a, name), getattr(b, name)), name


def test_segments_are_identical(monkeypatch, frame):
    depth, intrinsics, _ = frame
    cfg = PerceptionConfig()
    points, valid = point_image(depth, intrinsics, cfg.min_depth, cfg.max_depth)
    surface = estimate_surface(points, valid, 7, 0.5)
    a, b = _both(monkeypatch, lambda: segment_soup(surface, cfg.segmentation.threshold_sets, 30))
    assert len(a) >= 4
    assert [(s.threshold_set, s.segment_id) for s in a] == [
        (s.threshold_set, s.segment_id) for s in b]
    assert all(np.array_equal(s.pixels, t.pixels) for s, t in zip(a, b, strict=True))


def test_detections_are_identical(monkeypatch, frame):
    depth, intrinsics, T = frame
    pipe = PerceptionPipeline()
    a, b = _both(monkeypatch, lambda: pipe.detect(depth, intrinsics, T))
    assert len(a.pregrasps) > 0
    assert len(a.pregrasps) == len(b.pregrasps)
    for p, q in zip(a.pregrasps, b.pregrasps, strict=True):
        assert (p.strategy, p.score, p.collisions) == (q.strategy, q.score, q.collisions)
        assert np.array_equal(p.pose, q.pose)


def test_kernel_cache_is_on():
    """Compiled once, loaded from disk by later processes (``cache=True``)."""
    for kernel in (jit.surface_normals, jit.segment_labels, jit.plane_inlier_counts):
        assert kernel._cache.__class__.__name__ != "NullCache", kernel


def test_ransac_fits_are_identical(monkeypatch, frame):
    """Batched sphere, cylinder and plane RANSAC (inliers counted compiled) on the segments
    of a frame: the same winners, refinements and generator state."""
    from shapegrasp_env.perception.fitting import fit_cylinders, fit_planes, fit_spheres

    depth, intrinsics, _ = frame
    cfg = PerceptionConfig()
    points, valid = point_image(depth, intrinsics, cfg.min_depth, cfg.max_depth)
    surface = estimate_surface(points, valid, 7, 0.5)
    segments = segment_soup(surface, cfg.segmentation.threshold_sets, 30)
    rng = np.random.default_rng(3)
    idx = np.stack([s.pixels[rng.integers(0, len(s.pixels), 200)] for s in segments])
    P = surface.points.reshape(-1, 3)[idx].astype(float)
    N = surface.normals.reshape(-1, 3)[idx].astype(float)
    cos_t = float(np.cos(np.radians(30.0)))

    def fits():
        g = np.random.default_rng(11)
        out = [fit_planes(P, N, g, 40, 0.005, cos_t),
               fit_spheres(P, N, g, 60, 0.005, cos_t, 0.02, 0.1),
               fit_cylinders(P, N, g, 60, 0.005, cos_t, 0.02, 0.1)]
        return out, g.bit_generator.state["state"]["state"]

    (a, state_a), (b, state_b) = _both(monkeypatch, fits)
    assert state_a == state_b
    assert any(f.ok.any() for f in a)
    for fa, fb in zip(a, b, strict=True):
        for name in ("inliers", "inlier_ratio", "cost", "ok"):
            assert np.array_equal(getattr(fa, name), getattr(fb, name)), name
        for k in fa.params:
            assert np.array_equal(fa.params[k], fb.params[k]), k


def test_dilation_matches_maximum_filter():
    from scipy.ndimage import maximum_filter

    rng = np.random.default_rng(0)
    for _ in range(100):
        h, w = rng.integers(1, 40, 2)
        mask = rng.random((h, w)) < 0.2 * rng.random()
        half = int(rng.integers(0, 6))
        got = jit.dilate_square(mask.view(np.uint8), half)
        assert _identical(maximum_filter(mask, size=2 * half + 1), got), (h, w, half)


def test_segment_overlap_and_pixel_lists_match_numpy(monkeypatch):
    """IoU (ties: the first label, as np.argmax) and per-label pixel lists, both paths."""
    from shapegrasp_env.perception.segmentation import _best_iou, _pixels_by_label

    rng = np.random.default_rng(1)
    labels = rng.integers(0, 6, 5000).astype(np.intp)
    labels[labels == 3] = 0
    counts = np.bincount(labels)
    counts[0] = 0
    keep = np.array([5, 1, 4])
    a, b = _both(monkeypatch, lambda: _pixels_by_label(labels, counts, keep))
    assert a.keys() == b.keys() == {1, 4, 5}
    assert all(np.array_equal(a[k], b[k]) and np.all(labels[b[k]] == k) for k in a)
    tie = np.array([0, 1, 2, 3, 4, 5, 6, 7])
    tied_labels = np.array([1, 1, 2, 2, 0, 0, 0, 0] + [0] * 10, dtype=np.intp)
    tied_counts = np.bincount(tied_labels)
    tied_counts[0] = 0
    for pixels, lab, cnt in [(np.sort(rng.choice(5000, 300, replace=False)), labels, counts),
                             (tie, tied_labels, tied_counts),
                             (np.array([4, 5]), tied_labels, tied_counts)]:
        x, y = _both(monkeypatch, lambda p=pixels, la=lab, c=cnt: _best_iou(p, la, c))
        assert x == y
    assert x == 0.0


def test_volume_mask_matches_numpy():
    """The refinement objective's hand-volume test, points on the bounds included."""
    rng = np.random.default_rng(2)
    local = rng.uniform(-0.15, 0.15, (6, 3, 400))
    local[0, 0, :5] = 0.1  # exactly on |x| = half_x: outside
    local[1, 2, :5] = 0.0  # exactly on z = -z_behind: outside
    inside, count = jit.inside_volume(local, 0.1, 0.04, 0.0, 0.12)
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    mask = (np.abs(x) < 0.1) & (np.abs(y) < 0.04) & (z > -0.0) & (z < 0.12)
    assert count.sum() > 0
    assert np.array_equal(inside, mask.astype(float))
    assert np.array_equal(count, mask.sum(axis=1))


def _sweep_cloud(rng: np.random.Generator):
    """A strided environment cloud of a synthetic frame (the accessibility sweep's input)."""
    from shapegrasp_env.perception.environment import environment_cloud

    intrinsics = CameraIntrinsics.from_fov(320, 240, 58.0, 45.0)
    T = camera_on_sphere((0.0, 0.0, 0.05), 0.8, 50.0, 120.0)
    depth = render_depth(several_objects_scene(), intrinsics, T, rng)
    points, valid = point_image(depth, intrinsics, 0.2, 3.0)
    surface = estimate_surface(points, valid, 7, 0.5)
    return environment_cloud(surface, 4, intrinsics.fx, intrinsics.fy)


def test_sweep_counts_match_numpy(monkeypatch):
    """The accessibility sweep's hit counts (compiled box test) on poses aimed at the frame's
    points, some of them with an origin exactly on the box faces' planes: both paths."""
    from shapegrasp_env.perception.environment import sweep_collisions

    rng = np.random.default_rng(4)
    cloud = _sweep_cloud(rng)
    poses = np.tile(np.eye(4), (19, 1, 1))
    for P in poses:
        target = cloud.points[rng.integers(len(cloud.points))]
        z = target + rng.normal(0.0, 0.05, 3)
        z /= np.linalg.norm(z)
        x = np.cross(z, rng.normal(size=3))
        x /= np.linalg.norm(x)
        P[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        P[:3, 3] = target - rng.uniform(-0.02, 0.1) * z
    poses[3, :3, :3] = np.eye(3)
    poses[3, :3, 3] = cloud.points[7] - [0.06, 0.0, 0.005]  # a point on two faces' planes
    cfg = PerceptionConfig()
    a, b = _both(monkeypatch, lambda: sweep_collisions(poses, cloud, cfg))
    assert (a > 0).sum() >= 10 and len(np.unique(a)) >= 8
    assert _identical(a, b)


def test_component_labels_match_numpy_on_random_images(monkeypatch):
    """The union-find labelling against scipy's on small random images (components that
    touch the first and last columns and rows, pairs across row ends, single pixels)."""
    from shapegrasp_env.perception.config import ThresholdSet
    from shapegrasp_env.perception.normals import SurfaceImage
    from shapegrasp_env.perception.segmentation import _component_labels, pair_terms

    rng = np.random.default_rng(7)
    thresholds = ThresholdSet(t_depth=0.02, t_angle_deg=25.0, t_curvature=0.05)
    sizes: list[int] = []
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(2, 30, 2))
        z = (0.8 + 0.015 * rng.random((h, w))).astype(np.float32)
        normals = rng.normal([0.0, 0.0, -1.0], 0.25, (h, w, 3)).astype(np.float32)
        normals /= np.linalg.norm(normals, axis=2, keepdims=True)
        points = np.zeros((h, w, 3), np.float32)
        points[..., 2] = z
        surface = SurfaceImage(points=points, valid=np.ones((h, w), bool), normals=normals,
                               curvature=np.where(rng.random((h, w)) < 0.97, 0.01,
                                                  0.08).astype(np.float32),
                               has_normal=rng.random((h, w)) < 0.99)

        def labels(surface=surface):
            terms = (tuple(np.ascontiguousarray(surface.normals[..., i]).ravel()
                           for i in range(3)) if jit.ENABLED else pair_terms(surface, 0.7))
            return _component_labels(surface, thresholds, terms, 0.7)

        (la, ca), (lb, cb) = _both(monkeypatch, labels)
        assert np.array_equal(la, lb) and np.array_equal(ca, cb), (h, w)
        sizes.extend(ca[1:])
    assert len(sizes) > 200 and max(sizes) > 50  # many components, some large
