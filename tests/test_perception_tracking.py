"""HypothesisTracker: association by preshape and pose, the >= 3 Hz filter."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from shapegrasp_env.perception import HypothesisTracker, PreGrasp, SpherePrimitive
from shapegrasp_env.perception.config import TrackingConfig


def _pg(x: float, strategy: str = "sphere", preshape: str = "spherical", score: float = 0.5,
        yaw: float = 0.0) -> PreGrasp:
    pose = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    pose[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    pose[:3, 3] = [x, 0.0, 0.0]
    return PreGrasp(strategy=strategy, score=score, preshape=preshape, pose=pose,
                    primitive=SpherePrimitive(center=np.array([x, 0, 0.05]), radius=0.04))


def test_steady_hypothesis_is_confirmed_and_flicker_is_not():
    tr = HypothesisTracker(TrackingConfig(min_rate_hz=3.0, window_s=1.0))
    rng = np.random.default_rng(0)
    confirmed = []
    for k in range(30):  # 10 Hz for 3 s
        frame = [_pg(0.3 + rng.normal(0, 0.003), score=0.6)]
        if k % 5 == 0:  # a noise hypothesis at 2 Hz
            frame.append(_pg(-0.3, score=0.9))
        confirmed = tr.update(frame, k * 0.1)
    assert len(confirmed) == 1 and abs(confirmed[0].position[0] - 0.3) < 0.02
    assert len(tr.tracks) == 2  # both tracked, only one passes the rate


def test_association_needs_same_preshape_and_close_pose():
    tr = HypothesisTracker()
    a = _pg(0.0)
    assert tr.similar(a, _pg(0.01)) is not None
    assert tr.similar(a, _pg(0.1)) is None  # too far
    assert tr.similar(a, _pg(0.0, strategy="disk")) is None
    cyl = _pg(0.0, "cylinder", "cylindrical")
    assert tr.similar(cyl, _pg(0.0, "cylinder", "cylindrical", yaw=np.pi)) is None  # thumb swap
    assert tr.similar(a, _pg(0.0, yaw=np.pi)) is not None  # spherical: roll does not matter


def test_single_frame_confirms_nothing_and_stale_tracks_expire():
    tr = HypothesisTracker(TrackingConfig(max_age_s=0.5))
    assert tr.update([_pg(0.0)], 0.0) == []
    tr.update([_pg(0.0)], 0.1)
    assert tr.update([], 1.0) == [] and tr.tracks == []


def test_timestamps_must_not_go_back():
    tr = HypothesisTracker()
    tr.update([], 1.0)
    try:
        tr.update([], 0.5)
    except ValueError as exc:
        assert "decrease" in str(exc)
    else:
        raise AssertionError("no error for a decreasing timestamp")


@settings(max_examples=30, deadline=None)
@given(rate=st.floats(0.5, 20.0) | st.sampled_from([2.5, 2.99, 3.01]), n=st.integers(3, 25),
       seed=st.integers(0, 1000))
def test_confirmation_follows_the_observed_rate(rate, n, seed):
    """A hypothesis seen in every frame is confirmed iff the frame rate is >= min_rate."""
    cfg = TrackingConfig(min_rate_hz=3.0, window_s=1.0)
    tr = HypothesisTracker(cfg)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        out = tr.update([_pg(0.2 + rng.normal(0, 0.002))], k / rate)
    # tracks: exactly one, hit every frame
    assert len(tr.tracks) == 1
    if rate >= 3.0 * (1 + 1e-6):
        assert len(out) == 1
    elif rate <= 3.0 * (1 - 1e-6):
        assert out == []
