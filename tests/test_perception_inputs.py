"""Malformed, empty and random frames: clear errors or no pre-grasps, never a crash."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from synthetic_depth import INTRINSICS, frame, look_at

from shapegrasp_env.config import ConfigError, from_mapping, from_yaml
from shapegrasp_env.perception import (
    CameraIntrinsics,
    PerceptionConfig,
    PerceptionPipeline,
    as_pose,
    centroid_pregrasp,
    depth_to_world_points,
)

PIPE = PerceptionPipeline()
T = look_at(eye=(0.0, -0.6, 0.5), target=(0, 0, 0))
SMALL = CameraIntrinsics.from_fov(64, 48, 58.0, 45.0)


@pytest.mark.parametrize("fill", [0.0, np.nan, 1.0], ids=["zeros", "nan", "constant"])
def test_degenerate_frames_give_no_pregrasps(fill):
    depth = np.full((240, 320), fill, dtype=np.float32)
    det = PIPE.detect(depth, INTRINSICS, T)
    assert det.pregrasps == []
    if fill != 1.0:
        assert det.centroid is None and centroid_pregrasp(depth, INTRINSICS, T) is None


def test_out_of_range_and_inf_readings_are_missing():
    depth = np.full((240, 320), np.inf, dtype=np.float32)
    depth[:, :100] = -1.0
    depth[:, 100:200] = 50.0
    assert PIPE.detect(depth, INTRINSICS, T).pregrasps == []


@pytest.mark.parametrize("shape", [(320, 240), (240, 320, 1), (240,), (120, 160)])
def test_wrong_shape_is_a_value_error_naming_the_expected_shape(shape):
    with pytest.raises(ValueError, match=r"\(240, 320\)"):
        PIPE.detect(np.zeros(shape, np.float32), INTRINSICS, T)


@pytest.mark.parametrize("dtype", [np.uint16, np.int32, np.float16, bool])
def test_wrong_dtype_is_a_value_error_naming_float32(dtype):
    with pytest.raises(ValueError, match="float32"):
        PIPE.detect(np.zeros((240, 320), dtype), INTRINSICS, T)


def test_bad_pose_and_non_array_are_value_errors():
    depth = np.zeros((240, 320), np.float32)
    with pytest.raises(ValueError, match="4x4"):
        PIPE.detect(depth, INTRINSICS, np.eye(3))
    with pytest.raises(ValueError, match="rotation"):
        PIPE.detect(depth, INTRINSICS, np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="numpy array"):
        PIPE.detect(depth.tolist(), INTRINSICS, T)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), missing=st.floats(0.0, 1.0),
       kind=st.sampled_from(["uniform", "steps", "spikes"]))
def test_random_frames_never_crash_and_give_valid_pregrasps(seed, missing, kind):
    rng = np.random.default_rng(seed)
    h, w = SMALL.height, SMALL.width
    if kind == "uniform":
        depth = rng.uniform(0.0, 4.0, (h, w))
    elif kind == "steps":  # piecewise-constant blocks: planes and depth jumps
        depth = np.kron(rng.uniform(0.3, 2.0, (6, 8)), np.ones((8, 8)))
        depth += rng.normal(0, 0.002, depth.shape)
    else:
        depth = np.full((h, w), 0.8) + rng.normal(0, 0.001, (h, w))
        depth[rng.random((h, w)) < 0.05] = rng.uniform(0.2, 3.0)
    depth[rng.random((h, w)) < missing] = rng.choice([0.0, np.nan])
    depth = depth.astype(np.float32)
    det = PIPE.detect(depth, SMALL, T, rng=np.random.default_rng(seed))
    scores = [p.score for p in det.pregrasps]
    assert scores == sorted(scores, reverse=True)
    for p in det.pregrasps:
        assert 0.0 <= p.score <= 1.0 and np.isfinite(p.score)
        R = p.pose[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0
        assert np.all(np.isfinite(p.pose)) and p.preshape in ("spherical", "cylindrical")
        assert 0 <= p.g_points <= p.g_maxpoints or p.g_maxpoints == 0


def test_config_rejects_nonsense_and_loads_the_preset():
    with pytest.raises(ConfigError, match="ransac.iterations"):
        from_mapping(PerceptionConfig, {"ransac": {"iterations": 0}})
    with pytest.raises(ConfigError, match="unknown"):
        from_mapping(PerceptionConfig, {"sphere": {"max_radus": 0.1}})
    with pytest.raises(ConfigError, match="sphere.min_radius"):
        from_mapping(PerceptionConfig, {"sphere": {"min_radius": 0.2}})
    preset = from_yaml(PerceptionConfig, "configs/perception.yaml")
    assert preset == PerceptionConfig()  # the preset documents the defaults


def test_high_resolution_frame_works():
    from synthetic_depth import Sphere, camera_on_sphere, render_depth, table_scene
    big = CameraIntrinsics.from_fov(640, 480, 58.0, 45.0)
    Tc = camera_on_sphere((0, 0, 0.04), 0.7, 45.0, 0.0)
    depth = render_depth([table_scene(), Sphere((0, 0, 0.04), 0.04)], big, Tc,
                         np.random.default_rng(0))
    det = PIPE.detect(depth, big, Tc)
    assert det.pregrasps and det.pregrasps[0].strategy == "sphere"
    assert abs(det.pregrasps[0].primitive.radius - 0.04) < 0.006


def test_float64_depth_is_accepted():
    depth, Tc, _ = frame("ball", 0.7, 45.0, 0.0)
    a = PIPE.detect(depth, INTRINSICS, Tc)
    b = PIPE.detect(depth.astype(np.float64), INTRINSICS, Tc)
    assert [p.strategy for p in a.pregrasps] == [p.strategy for p in b.pregrasps]


def test_perception_imports_neither_sim_nor_envs():
    import subprocess
    import sys
    code = ("import sys, shapegrasp_env.perception; "
            "bad = [m for m in sys.modules if m.startswith(('shapegrasp_env.sim', "
            "'shapegrasp_env.envs', 'mujoco'))]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


# ------------------------------------------- camera validation (issue 14 item 13) and clouds
@pytest.mark.parametrize(
    ("field", "value"),
    [("fx", 0.0), ("fx", -288.0), ("fx", np.nan), ("fx", np.inf), ("fx", 1e-9), ("fy", 0.0),
     ("fy", np.nan), ("fx", "288"), ("fx", None), ("fx", True), ("fx", 1e9),
     ("cx", -3.0), ("cx", 400.0), ("cy", np.nan), ("width", 0), ("width", 320.0),
     ("height", "240"), ("height", True)],
)
def test_malformed_intrinsics_are_value_errors(field, value):
    good = INTRINSICS.as_dict()
    with pytest.raises(ValueError, match=field):
        CameraIntrinsics(**{**good, field: value})


def test_intrinsics_take_numpy_scalars_as_python_numbers():
    k = CameraIntrinsics(fx=np.float32(288.0), fy=np.float64(289.0), cx=np.float16(159.5),
                         cy=np.int64(119), width=np.int32(320), height=np.uint16(240))
    assert type(k.fx) is float and type(k.width) is int and k.height == 240
    assert CameraIntrinsics(**k.as_dict()) == k


@pytest.mark.parametrize(
    "pose",
    [T @ np.diag([1.0, 1.0, -1.0, 1.0]), T @ np.diag([2.0, 2.0, 2.0, 1.0]),
     np.where(np.eye(4) > 0, np.nan, T), "eye(4)", np.vstack([T[:3], [0.0, 0.0, 0.5, 1.0]]),
     np.array([[object()] * 4] * 4), T.astype(bool)],
    ids=["mirror", "scaled", "nan", "string", "last-row", "object", "bool"],
)
def test_malformed_poses_are_value_errors(pose):
    depth = np.zeros((240, 320), np.float32)
    for call in (PIPE.detect, centroid_pregrasp, depth_to_world_points):
        with pytest.raises(ValueError, match="world_T_camera"):
            call(depth, INTRINSICS, pose)


def test_list_and_float16_poses_are_converted():
    depth, Tc, _ = frame("ball", 0.7, 45.0, 0.0)
    reference = PIPE.detect(depth, INTRINSICS, Tc)
    as_list = PIPE.detect(depth, INTRINSICS, Tc.tolist())
    assert [p.score for p in as_list.pregrasps] == [p.score for p in reference.pregrasps]
    half = PIPE.detect(depth, INTRINSICS, Tc.astype(np.float16))
    assert half.pregrasps and half.pregrasps[0].strategy == "sphere"
    R = half.pregrasps[0].pose[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)  # a rounded pose is made rigid
    np.testing.assert_array_equal(as_pose(Tc), Tc)  # an exact pose passes unchanged


def test_depth_to_world_points_maps_a_plane_back_exactly():
    k = CameraIntrinsics(fx=300.0, fy=280.0, cx=150.25, cy=130.5, width=320, height=240)
    Tc = look_at(eye=(0.3, -0.5, 0.9), target=(0.05, 0.1, 0.12))
    height = 0.12
    rays = k.pixel_rays() @ Tc[:3, :3].T  # world directions with camera z = 1
    t = (height - Tc[2, 3]) / rays[..., 2]  # the z-depth of the plane z = height
    depth = np.where(t > 0, t, 0.0)
    depth[::7, ::5] = 0.0  # no readings
    depth[3, :] = np.nan
    points = depth_to_world_points(depth, k, Tc)
    valid = np.isfinite(depth) & (depth > 0)
    assert points.shape == (int(valid.sum()), 3)
    np.testing.assert_allclose(points[:, 2], height, atol=1e-12)
    expected = Tc[:3, 3] + rays[valid] * depth[valid][:, None]
    np.testing.assert_allclose(points, expected, atol=1e-12)


def test_depth_to_world_points_of_a_rendered_table_lies_on_it():
    from synthetic_depth import SensorNoise, render_depth, table_scene

    Tc = look_at(eye=(0.0, -0.6, 0.9), target=(0, 0, 0.3))
    depth = render_depth([table_scene(0.3)], INTRINSICS, Tc,
                         noise=SensorNoise(enabled=False))
    points = depth_to_world_points(depth, INTRINSICS, Tc)
    assert len(points) > 0.9 * depth.size
    np.testing.assert_allclose(points[:, 2], 0.3, atol=1e-5)  # float32 depth rounding only
