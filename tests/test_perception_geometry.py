"""Planar geometry (rectangles, circles) and the centroid baseline."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic_depth import (
    INTRINSICS,
    Sphere,
    camera_on_sphere,
    frame,
    ray_miss,
    render_depth,
    table_scene,
)

from shapegrasp_env.perception import centroid_pregrasp
from shapegrasp_env.perception.geometry2d import (
    convex_hull,
    min_area_rectangle,
    min_enclosing_circle,
)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 60))
def test_min_area_rectangle_contains_points_and_beats_rotations(seed, n):
    rng = np.random.default_rng(seed)
    xy = rng.normal(size=(n, 2)) * rng.uniform(0.01, 0.2, 2)
    hull = convex_hull(xy)
    if hull is None:
        return
    verts, area = hull
    c, axes, sides = min_area_rectangle(verts)
    local = (xy - c) @ axes
    assert np.all(np.abs(local) <= sides / 2 + 1e-9)
    assert sides[0] * sides[1] >= area - 1e-12
    for a in np.linspace(0, np.pi / 2, 37):  # no rotation does better
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        p = xy @ R
        assert sides[0] * sides[1] <= np.prod(p.max(0) - p.min(0)) + 1e-12


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 40))
def test_min_enclosing_circle_contains_and_is_tight(seed, n):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1, 1, (n, 2))
    c, r = min_enclosing_circle(xy)
    d = np.linalg.norm(xy - c, axis=1)
    assert np.all(d <= r * (1 + 1e-7) + 1e-12)
    # tight: the farthest point is on the circle, and the centre cannot move closer to all
    assert np.isclose(d.max(), r)
    assert r <= np.linalg.norm(xy - xy.mean(0), axis=1).max() + 1e-12


def test_rectangle_of_a_known_rectangle():
    g = np.stack(np.meshgrid(np.linspace(0, 0.1, 11), np.linspace(0, 0.04, 5)), -1).reshape(-1, 2)
    a = np.radians(30)
    xy = g @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    verts, area = convex_hull(xy)
    _, _, sides = min_area_rectangle(verts)
    assert np.allclose(sorted(sides), [0.04, 0.1], atol=1e-9) and np.isclose(area, 0.004)


def test_centroid_baseline_aims_at_the_object():
    depth, T, truth = frame("box", 0.8, 45.0, 30.0, seed=3)
    pg = centroid_pregrasp(depth, INTRINSICS, T)
    assert pg is not None and pg.strategy == "centroid" and pg.preshape == "spherical"
    box_centre = np.array([0.0, 0.0, 0.05])
    assert np.linalg.norm(pg.primitive.center - box_centre) < 0.04  # visible-surface centroid
    # approach along the camera ray through the centroid, palm in front of the object
    assert ray_miss(pg.primitive.center, T[:3, 3], pg.approach) < 1e-6
    assert ray_miss(pg.primitive.center, pg.position, pg.approach) < 1e-6
    assert np.linalg.norm(pg.position - T[:3, 3]) < np.linalg.norm(pg.primitive.center - T[:3, 3])
    # the given table plane gives the same object
    pg2 = centroid_pregrasp(depth, INTRINSICS, T, table_plane=np.array([0, 0, 1.0, 0]))
    assert np.linalg.norm(pg2.primitive.center - pg.primitive.center) < 0.01



def test_detect_without_the_centroid_changes_nothing_else():
    """``detect(..., centroid=False)`` (the env's per-frame call: its centroid candidate comes
    from the last frame) leaves out only the centroid: the same pre-grasps, the same draws."""
    from shapegrasp_env.perception import PerceptionPipeline

    depth, T, _ = frame("box", 0.8, 45.0, 30.0, seed=3)
    pipe = PerceptionPipeline()
    rng_with, rng_without = np.random.default_rng(7), np.random.default_rng(7)
    with_centroid = pipe.detect(depth, INTRINSICS, T, rng_with)
    without = pipe.detect(depth, INTRINSICS, T, rng_without, centroid=False)
    assert with_centroid.centroid is not None and without.centroid is None
    assert with_centroid.pregrasps and len(without.pregrasps) == len(with_centroid.pregrasps)
    for a, b in zip(with_centroid.pregrasps, without.pregrasps, strict=True):
        assert a.strategy == b.strategy and a.score == b.score
        np.testing.assert_array_equal(a.pose, b.pose)
    assert rng_with.bit_generator.state == rng_without.bit_generator.state

def test_centroid_baseline_picks_the_largest_cluster():
    T = camera_on_sphere((0, 0, 0.05), 0.8, 50.0, 0.0)
    shapes = [table_scene(), Sphere((0.1, 0.1, 0.06), 0.06), Sphere((-0.1, -0.1, 0.02), 0.02)]
    depth = render_depth(shapes, INTRINSICS, T, np.random.default_rng(1))
    pg = centroid_pregrasp(depth, INTRINSICS, T)
    assert np.linalg.norm(pg.primitive.center[:2] - [0.1, 0.1]) < 0.03


def test_sweep_counts_points_behind_the_palm_only():
    from shapegrasp_env.perception import PerceptionConfig
    from shapegrasp_env.perception.environment import EnvironmentCloud, sweep_collisions
    pts = np.array([[0.0, 0.0, -0.1],   # behind the palm on the axis: hit
                    [0.0, 0.0, 0.05],   # in front (the object): free
                    [0.2, 0.0, -0.1],   # beside the swept box: free
                    [0.0, 0.03, -0.2]])  # inside, near the end of the sweep: hit
    cloud = EnvironmentCloud(points=pts, normals=np.zeros_like(pts), has_normal=np.ones(4, bool),
                             pixels=np.arange(4), stride=1, pixel_area_scale=1.0, f2=1.0)
    eye = np.eye(4)
    turned = np.eye(4)
    turned[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # approach along -z: swept toward +z
    counts = sweep_collisions(np.stack([eye, turned]), cloud, PerceptionConfig())
    assert counts.tolist() == [2.0, 1.0]  # turned: only the point at +5 cm is behind the palm
