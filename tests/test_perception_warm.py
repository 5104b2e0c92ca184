"""The opt-in warm start across frames of a still camera (perception/warm.py)."""

import numpy as np
import pytest
from synthetic_depth import INTRINSICS, frame, matches

from shapegrasp_env.config import ConfigError
from shapegrasp_env.perception import CameraIntrinsics, PerceptionConfig, PerceptionPipeline
from shapegrasp_env.perception.config import RansacConfig
from shapegrasp_env.perception.synthetic import Sphere as SphereShape
from shapegrasp_env.perception.synthetic import camera_on_sphere, render_depth, table_scene

WARM = PerceptionPipeline(PerceptionConfig(ransac=RansacConfig(warm_start=True)))
VIEW = (0.75, 50.0, 110.0)


def _ball_frames(n: int, seed: int = 3):
    return [frame("ball", *VIEW, seed=seed + k) for k in range(n)]


def _summary(det):
    return [(p.strategy, p.score, p.pose.tobytes()) for p in det.pregrasps]


def test_off_by_default_and_previous_ignored():
    assert PerceptionConfig().ransac.warm_start is False
    cold = PerceptionPipeline()
    (d0, T, _), (d1, _, _) = _ball_frames(2)
    prev = cold.detect(d0, INTRINSICS, T, rng=np.random.default_rng(1))
    assert prev.warm is None
    a = cold.detect(d1, INTRINSICS, T, rng=np.random.default_rng(2))
    b = cold.detect(d1, INTRINSICS, T, rng=np.random.default_rng(2), previous=prev)
    assert _summary(a) == _summary(b)
    # and a warm detection passed to a cold pipeline changes nothing either
    c = cold.detect(d1, INTRINSICS, T, rng=np.random.default_rng(2),
                    previous=WARM.detect(d0, INTRINSICS, T))
    assert _summary(a) == _summary(c)


def test_config_validated():
    with pytest.raises(ConfigError):
        RansacConfig(warm_iou=1.5)
    with pytest.raises(ConfigError):
        RansacConfig(warm_ratio_drop=-0.1)


def test_sequence_reuses_fits_and_stays_accurate():
    frames = _ball_frames(6)
    prev = None
    reused = []
    for depth, T, truth in frames:
        det = WARM.detect(depth, INTRINSICS, T, rng=np.random.default_rng(0), previous=prev)
        spheres = det.by_strategy("sphere")
        assert spheres and all(matches(spheres[0].primitive, truth).values())
        assert abs(spheres[0].primitive.radius - truth.radius) < 0.006
        reused.append((det.warm.fitted, det.warm.reused))
        prev = det
    assert reused[0][1] == 0 and reused[0][0] > 0  # the first frame is fitted cold
    # later frames: most segments keep their fits, so few are fitted (RANSAC draws)
    for fitted, kept in reused[1:]:
        assert kept > 0 and fitted < reused[0][0]
    assert sum(k for _, k in reused[1:]) >= 3 * sum(f for f, _ in reused[1:])


def test_changed_segment_is_refit():
    depth0, T, truth = frame("ball", *VIEW, seed=3)
    det0 = WARM.detect(depth0, INTRINSICS, T)
    # the ball moved by 4 cm and grew: its segment no longer matches (or its sphere no
    # longer explains it), so it is fitted afresh and finds the new ball
    moved = SphereShape((0.04, 0.0, 0.05), 0.05)
    depth1 = render_depth([table_scene(), moved], INTRINSICS, T, np.random.default_rng(4))
    det1 = WARM.detect(depth1, INTRINSICS, T, previous=det0)
    assert det1.warm.fitted > 0
    best = det1.by_strategy("sphere")[0].primitive
    world_center = best.center
    assert abs(best.radius - 0.05) < 0.0075
    assert np.linalg.norm(world_center - np.array([0.04, 0.0, 0.05])) < 0.015


def test_other_image_size_starts_cold():
    depth, T, _ = _ball_frames(1)[0]
    det0 = WARM.detect(depth, INTRINSICS, T)
    small = CameraIntrinsics.from_fov(160, 120, 58.0, 45.0)
    T2 = camera_on_sphere((0, 0, 0.04), *VIEW)
    d2 = render_depth([table_scene(), SphereShape((0, 0, 0.04), 0.04)], small, T2,
                      np.random.default_rng(0))
    det = WARM.detect(d2, small, T2, previous=det0)
    assert det.warm.reused == 0


def test_bad_input_gets_the_input_check_with_the_warm_start_on():
    """The warm start sets up after the input check, so a bad frame gets its clear error."""
    (d0, T, _), = _ball_frames(1)
    prev = WARM.detect(d0, INTRINSICS, T, rng=np.random.default_rng(1))
    with pytest.raises(ValueError, match="numpy array"):
        WARM.detect(d0.tolist(), INTRINSICS, T, previous=prev)
