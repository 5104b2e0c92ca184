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
    centroid_pregrasp,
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
