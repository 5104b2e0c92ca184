"""Property-based fuzzing of perception over depth frames, intrinsics and camera poses.

Every input is either rejected with a ValueError, or gives pre-grasps that are finite rigid
poses with scores in [0, 1]; inputs that are valid by construction must not be rejected, and
the malformed cameras of issue 14 item 13 (fx = 0 / NaN / 1e-9 / negative, mirrored, scaled
or non-finite poses, strings) must be. The first test fuzzes the camera on small frames
(<= 96 x 72, some 160 x 120 and 320 x 240); the second fuzzes frames at the sizes perception is
tuned for (160 x 120, 320 x 240), where pre-grasps come out. Both together run in ~15 s.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from synthetic_depth import Box, Cylinder, Sphere, camera_on_sphere, render_depth, table_scene

from shapegrasp_env.perception import (
    CameraIntrinsics,
    PerceptionPipeline,
    centroid_pregrasp,
    depth_to_world_points,
)

PIPE = PerceptionPipeline()
BAD_FOCALS = [0.0, -300.0, 1e-9, math.nan, math.inf, -math.inf, "288", None, True]
POSE_CORRUPTIONS = {  # name -> still a valid pose?
    "none": True, "list": True, "float16": True, "float32": True, "tiny_noise": True,
    "mirror": False, "scaled": False, "nan": False, "inf": False, "string": False,
    "last_row": False, "shape": False, "shear": False,
}


@st.composite
def cameras(draw):
    """(intrinsics kwargs, valid?) of a small image; the valid ones render the frame."""
    size = draw(st.sampled_from(["sensor", "small_4_3", "any_small"]))
    if size == "sensor":  # the sizes perception is tuned for: pre-grasps come out
        width, height = draw(st.sampled_from([(160, 120), (320, 240)]))
    elif size == "small_4_3":
        width = draw(st.integers(48, 96))
        height = width * 3 // 4
    else:
        width, height = draw(st.integers(8, 96)), draw(st.integers(6, 72))
    fov_x = draw(st.one_of(st.floats(40.0, 75.0), st.floats(5.0, 150.0)))
    fov_y = draw(st.one_of(st.floats(30.0, 60.0), st.floats(5.0, 150.0)))
    kwargs = {
        "fx": (width / 2) / math.tan(math.radians(fov_x) / 2),
        "fy": (height / 2) / math.tan(math.radians(fov_y) / 2),
        "cx": draw(st.one_of(st.just((width - 1) / 2), st.floats(0.0, float(width)))),
        "cy": draw(st.one_of(st.just((height - 1) / 2), st.floats(0.0, float(height)))),
        "width": width,
        "height": height,
    }
    valid = True
    broken = draw(st.sampled_from(["none"] * 6 + ["fx", "fy", "cx", "cy", "size"]))
    if broken in ("fx", "fy"):
        kwargs[broken] = draw(st.sampled_from(BAD_FOCALS))
        valid = False
    elif broken in ("cx", "cy"):
        limit = width if broken == "cx" else height
        kwargs[broken] = draw(st.sampled_from([-5.0, limit + 5.0, math.nan, math.inf]))
        valid = False
    elif broken == "size":
        kwargs[draw(st.sampled_from(["width", "height"]))] = draw(
            st.sampled_from([0, -4, 64.0, "64", None, True]))
        valid = False
    return kwargs, valid


def corrupt_pose(T: np.ndarray, how: str):
    if how == "list":
        return T.tolist()
    if how == "float16":
        return T.astype(np.float16)
    if how == "float32":
        return T.astype(np.float32)
    if how == "tiny_noise":
        return T + 1e-7 * np.eye(4)
    if how == "mirror":
        return T @ np.diag([1.0, 1.0, -1.0, 1.0])
    if how == "scaled":
        return T @ np.diag([1e-3, 1e-3, 1e-3, 1.0])
    if how in ("nan", "inf"):
        bad = T.copy()
        bad[1, 3] = math.nan if how == "nan" else math.inf
        return bad
    if how == "string":
        return "identity"
    if how == "last_row":
        bad = T.copy()
        bad[3] = (0.0, 0.0, 1.0, 1.0)
        return bad
    if how == "shape":
        return T[:3]
    if how == "shear":
        bad = T.copy()
        bad[0, 1] += 0.2
        return bad
    return T


def scene(kind: str, size: float) -> list:
    table = table_scene()
    if kind == "sphere":
        return [table, Sphere((0, 0, size), size)]
    if kind == "cylinder":
        return [table, Cylinder((0, 0, size), (0, 0, 1), size / 2, 2 * size)]
    if kind == "box":
        rotation = tuple(map(tuple, np.eye(3)))
        return [table, Box((0, 0, size / 2), rotation, (size, 1.5 * size, size))]
    return [table]


def render(shapes: list, intrinsics: CameraIntrinsics, T: np.ndarray, rng) -> np.ndarray:
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):  # the test ray caster
        return render_depth(shapes, intrinsics, T, rng)


def corrupt_depth(depth: np.ndarray, rng: np.random.Generator, how: str, share: float):
    depth = depth.astype(np.float64 if how == "float64" else np.float32)
    mask = rng.random(depth.shape) < share
    if how == "holes":
        depth[mask] = rng.choice([0.0, np.nan])
    elif how == "garbage":
        depth[mask] = rng.choice([np.inf, -np.inf, -1.0, 1e6, 1e-9, np.nan])
    elif how == "uniform":
        depth = rng.uniform(0.0, 4.0, depth.shape).astype(np.float32)
    elif how == "constant":
        depth[:] = rng.uniform(0.2, 3.0)
    return depth


def assert_valid_pregrasps(pregrasps) -> None:
    scores = [p.score for p in pregrasps]
    assert scores == sorted(scores, reverse=True)
    for p in pregrasps:
        assert np.isfinite(p.score) and 0.0 <= p.score <= 1.0
        pose = np.asarray(p.pose)
        assert pose.shape == (4, 4) and np.all(np.isfinite(pose))
        R = pose[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-5) and np.linalg.det(R) > 0
        assert np.linalg.norm(pose[:3, 3]) < 20.0  # metres: near the camera, not 1e10 m away


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(camera=cameras(), seed=st.integers(0, 2**31 - 1),
       kind=st.sampled_from(["sphere", "cylinder", "box", "table"]),
       size=st.floats(0.02, 0.12),
       distance=st.one_of(st.floats(0.4, 1.2), st.floats(0.2, 3.0)),
       elevation=st.floats(10.0, 89.0), azimuth=st.floats(-180.0, 180.0),
       pose_how=st.one_of(st.just("none"), st.sampled_from(sorted(POSE_CORRUPTIONS))),
       depth_how=st.sampled_from(["clean", "clean", "holes", "garbage", "uniform", "constant",
                                  "float64"]),
       share=st.one_of(st.floats(0.0, 0.2), st.floats(0.0, 1.0)))
def test_perception_rejects_or_gives_finite_pregrasps(camera, seed, kind, size, distance,
                                                      elevation, azimuth, pose_how, depth_how,
                                                      share) -> None:
    kwargs, intrinsics_valid = camera
    try:
        intrinsics = CameraIntrinsics(**kwargs)
    except ValueError:
        assert not intrinsics_valid, f"valid intrinsics rejected: {kwargs}"
        event("intrinsics rejected")
        return
    assert intrinsics_valid, f"malformed intrinsics accepted: {kwargs}"
    rng = np.random.default_rng(seed)
    T = camera_on_sphere((0, 0, size), distance, elevation, azimuth)
    depth = corrupt_depth(render(scene(kind, size), intrinsics, T, rng), rng, depth_how, share)
    pose = corrupt_pose(T, pose_how)
    valid = POSE_CORRUPTIONS[pose_how]
    try:
        det = PIPE.detect(depth, intrinsics, pose, rng=np.random.default_rng(seed))
        centroid = centroid_pregrasp(depth, intrinsics, pose, rng=np.random.default_rng(seed))
        points = depth_to_world_points(depth, intrinsics, pose)
    except ValueError:
        assert not valid, f"a valid pose ({pose_how}) was rejected"
        event("pose rejected")
        return
    assert valid, f"a malformed pose ({pose_how}) was accepted"
    event(f"detected {min(len(det.pregrasps), 3)}+ pre-grasps" if det.pregrasps
          else "no pre-grasps")
    assert_valid_pregrasps(det.pregrasps)
    if centroid is not None:
        assert_valid_pregrasps([centroid])
    assert np.all(np.isfinite(points))
    assert len(points) == int((np.isfinite(depth) & (depth > 0)).sum())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), size_px=st.sampled_from([(160, 120), (320, 240)]),
       fov_x=st.floats(45.0, 70.0), fov_y=st.floats(35.0, 55.0),
       offset=st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, 8.0)),
       kind=st.sampled_from(["sphere", "cylinder", "box"]), size=st.floats(0.03, 0.1),
       distance=st.floats(0.45, 1.1), elevation=st.floats(20.0, 85.0),
       azimuth=st.floats(-180.0, 180.0),
       pose_how=st.sampled_from(["none", "list", "float16", "float32"]),
       depth_how=st.sampled_from(["clean", "holes", "garbage", "float64"]),
       share=st.floats(0.0, 0.3))
def test_valid_frames_give_finite_pregrasps(seed, size_px, fov_x, fov_y, offset, kind, size,
                                            distance, elevation, azimuth, pose_how,
                                            depth_how, share) -> None:
    width, height = size_px
    base = CameraIntrinsics.from_fov(width, height, fov_x, fov_y)
    intrinsics = CameraIntrinsics(fx=base.fx, fy=base.fy, cx=base.cx + offset[0],
                                  cy=base.cy + offset[1], width=width, height=height)
    rng = np.random.default_rng(seed)
    T = camera_on_sphere((0, 0, size), distance, elevation, azimuth)
    depth = corrupt_depth(render(scene(kind, size), intrinsics, T, rng), rng, depth_how, share)
    pose = corrupt_pose(T, pose_how)
    det = PIPE.detect(depth, intrinsics, pose, rng=np.random.default_rng(seed))
    event("pre-grasps" if det.pregrasps else "no pre-grasps")
    assert_valid_pregrasps(det.pregrasps)
    centroid = centroid_pregrasp(depth, intrinsics, pose, rng=np.random.default_rng(seed))
    if centroid is not None:
        assert_valid_pregrasps([centroid])
