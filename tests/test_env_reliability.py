"""The env under misuse: failed resets, steps after the end, bad actions and options, objects
that cannot be placed, and the camera of each observation (issue 14 items 1, 4, 10, 13;
issue 13 item 6)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import trimesh
from gymnasium.utils import seeding

from shapegrasp_env.envs.checker import ShapeGraspEnvChecker
from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.envs.object_pool import ObjectPool
from shapegrasp_env.perception import CameraIntrinsics, depth_to_world_points
from shapegrasp_env.sim import scene as scene_mod
from shapegrasp_env.sim.placement import SettleError

QUICK = {"fast": True, "hold_s": 1.0}


def make(env_id: str = "ShapeGrasp-Table-v0", **kwargs) -> gym.Env:
    return gym.make(env_id, **{**QUICK, "objects": ("tennis_ball",), **kwargs})


def next_viewpoint(env: gym.Env) -> int:
    return int(env.action_space.n) - 1


# ------------------------------------------------------------------- 1: failed first reset
@pytest.mark.parametrize(
    ("seed", "options"),
    [(0, {"object": "unicorn"}), (-1, None)],
    ids=["unknown-object", "negative-seed"],
)
def test_failed_first_reset_through_gym_make_does_not_poison_the_env(seed, options) -> None:
    env = make(n_viewpoints=2)
    assert isinstance(env, ShapeGraspEnvChecker)  # the passive checker is on (gym.make default)
    with pytest.raises(Exception):  # noqa: B017  (ValueError / gymnasium.error.Error)
        env.reset(seed=seed, options=options)
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(next_viewpoint(env))
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = env.step(next_viewpoint(env))
    assert info["viewpoint"] == 1 and not (terminated or truncated)
    env.close()


def test_first_step_after_a_recovered_reset_is_checked() -> None:
    """The checker still checks: the first successful reset and step, not the failed ones."""
    env = make(n_viewpoints=2)
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"object": "unicorn"})
    assert env.checked_reset is False
    env.reset(seed=0)
    assert env.checked_reset is True
    env.step(next_viewpoint(env))
    assert env.checked_step is True
    env.close()


def test_reset_that_fails_after_building_the_scene_leaves_no_stale_episode(monkeypatch) -> None:
    env = make(n_viewpoints=2)
    env.reset(seed=0)
    base = env.unwrapped

    def broken_observe():
        raise RuntimeError("sensor exploded")

    monkeypatch.setattr(base, "_observe", broken_observe)
    with pytest.raises(RuntimeError, match="sensor exploded"):
        env.reset(seed=1)
    monkeypatch.undo()
    with pytest.raises(RuntimeError, match=r"call reset\(\)"):
        env.step(next_viewpoint(env))  # not a step of the half-built episode
    env.reset(seed=1)
    env.step(next_viewpoint(env))
    env.close()


def test_remade_from_its_spec_the_env_keeps_the_robust_checker() -> None:
    env = make()
    again = gym.make(env.spec)
    assert isinstance(again, ShapeGraspEnvChecker)
    assert not any(type(w).__name__ == "PassiveEnvChecker" for w in _wrappers(again))
    env.close()
    again.close()


def _wrappers(env: gym.Env) -> list[gym.Env]:
    out = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out


# ------------------------------------------------------------------ 4: step after the end
def test_step_after_termination_or_truncation_is_an_error() -> None:
    env = make(n_viewpoints=1)
    obs, _ = env.reset(seed=0)
    empty = int(np.flatnonzero(obs["action_mask"] == 0)[0])
    _, reward, terminated, truncated, info = env.step(empty)
    assert terminated and not truncated and info["invalid_action"]
    for action in (empty, next_viewpoint(env)):
        with pytest.raises(RuntimeError, match=r"episode has ended \(terminated\); call reset"):
            env.step(action)
    assert env.unwrapped._attempts == 1  # no second attempt ran
    env.reset(seed=0)
    _, _, terminated, truncated, _ = env.step(next_viewpoint(env))  # last viewpoint
    assert truncated and not terminated
    with pytest.raises(RuntimeError, match=r"episode has ended \(truncated\)"):
        env.step(0)
    env.reset(seed=0)  # a new episode steps again
    env.step(next_viewpoint(env))
    env.close()


def test_clutter_episode_goes_on_until_it_ends() -> None:
    env = make("ShapeGrasp-Clutter-v0", objects=("tennis_ball", "soda_can"), clutter_objects=2,
               max_attempts=2, n_viewpoints=1)
    obs, _ = env.reset(seed=0)
    empty = int(np.flatnonzero(obs["action_mask"] == 0)[0])
    _, _, terminated, truncated, _ = env.step(empty)
    assert not (terminated or truncated)
    obs, _, terminated, truncated, _ = env.step(empty)  # second attempt: truncated
    assert truncated and not terminated
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(empty)
    env.close()


# ------------------------------------------------------------- 13: actions and the options
BAD_ACTIONS = [True, False, np.True_, np.array([True]), float("inf"), float("-inf"),
               float("nan"), np.float32("inf"), 2.5, "1", None, 1 + 0j, [0, 1]]


def test_bad_actions_are_value_errors() -> None:
    env = make()
    env.reset(seed=0)
    for action in BAD_ACTIONS:
        with pytest.raises(ValueError, match="action"):
            env.step(action)
    env.step(np.int64(next_viewpoint(env)))  # still in the episode: valid actions work
    env.close()


def test_integer_valued_actions_are_accepted() -> None:
    env = make(n_viewpoints=3)
    env.reset(seed=0)
    k = next_viewpoint(env)
    for action in (np.int64(k), np.array([k]), float(k)):
        _, _, _, truncated, _ = env.step(action)
        if truncated:
            break
    env.close()


@pytest.mark.parametrize("viewpoint", [2.7, 1.0, "1", True, None, [1], 5, -1])
def test_bad_viewpoint_option_is_a_value_error(viewpoint) -> None:
    env = make()
    with pytest.raises(ValueError, match="viewpoint"):
        env.reset(seed=0, options={"viewpoint": viewpoint})
    env.close()


def test_numpy_integer_viewpoint_option_is_accepted() -> None:
    env = make()
    _, info = env.reset(seed=0, options={"viewpoint": np.int64(2)})
    assert info["viewpoint"] == 2
    env.close()


# --------------------------------------------------- 10: objects that cannot be placed
def _sliver(folder: Path) -> None:
    # 0.1 mm thick: thinner than the contacts' penetration, it sinks into the table top.
    folder.mkdir(exist_ok=True)
    trimesh.creation.box(extents=(0.05, 0.05, 0.0001)).export(folder / "sliver.stl")


def test_object_that_never_rests_is_an_error_naming_it(tmp_path: Path) -> None:
    _sliver(tmp_path)
    env = make(objects_dir=str(tmp_path))
    with pytest.raises(SettleError) as err:
        env.reset(seed=0)
    message = str(err.value)
    assert "'sliver' did not come to rest on the table in 20 placements" in message
    assert "sank into the table top" in message and "off the table" not in message
    env.close()


def test_object_that_never_rests_is_not_replaced_by_another(tmp_path: Path) -> None:
    _sliver(tmp_path)
    trimesh.creation.box(extents=(0.06, 0.08, 0.12)).export(tmp_path / "box.stl")
    env = make(objects_dir=str(tmp_path))
    names = env.unwrapped.pool.names
    assert names == ["box", "sliver"]
    drawn_sliver = 0
    for seed in range(4):
        rng, _ = seeding.np_random(seed)
        drawn = names[int(rng.integers(len(names)))]  # the env's first draw for this seed
        if drawn == "sliver":
            drawn_sliver += 1
            with pytest.raises(SettleError, match="'sliver' did not come to rest"):
                env.reset(seed=seed)
        else:
            _, info = env.reset(seed=seed)
            assert info["objects"] == ["box"]
    assert drawn_sliver >= 1  # the seeds do draw the sliver
    env.close()


def test_clutter_arrangement_keeps_the_drawn_objects() -> None:
    config = scenario_config("clutter", objects=("plate", "tennis_ball"))
    pool = ObjectPool.from_config(config)
    for seed in range(12):
        rng = np.random.default_rng(seed)
        drawn = [o.name for o in pool.choose("clutter", np.random.default_rng(seed), {}, config)]
        try:
            placed = pool.place("clutter", rng, {}, config)
        except ValueError as exc:
            assert "did not fit" in str(exc) and str(drawn) in str(exc)
            continue
        assert [p.spec.name.rsplit("_", 1)[0] for p in placed] == drawn


# ------------------------------------------------------ issue 13.6: camera and point cloud
def test_info_camera_gives_the_table_as_a_plane_at_its_height() -> None:
    env = make()
    obs, info = env.reset(seed=0, options={"viewpoint": 1})
    camera = info["camera"]
    assert set(camera["intrinsics"]) == {"fx", "fy", "cx", "cy", "width", "height"}
    intrinsics = CameraIntrinsics(**camera["intrinsics"])
    frame = env.unwrapped._frame
    assert intrinsics == frame.intrinsics
    np.testing.assert_array_equal(np.array(camera["world_T_camera"]), frame.world_T_camera)
    points = depth_to_world_points(obs["depth"], intrinsics, camera["world_T_camera"])
    assert points.shape == (int((obs["depth"] > 0).sum()), 3)
    near_table = np.abs(points[:, 2] - scene_mod.TABLE_TOP_Z) < 0.01
    assert near_table.mean() > 0.5  # the sensor sees mostly table top
    # the table points lie on the plane z = 0.40 m within the sensor's noise (mm at ~1 m)
    assert abs(np.median(points[near_table, 2]) - scene_mod.TABLE_TOP_Z) < 0.002
    # the object stands above it at the object site
    above = points[(points[:, 2] > scene_mod.TABLE_TOP_Z + 0.02)]
    site = np.array(scene_mod.OBJECT_SITE_XY)
    assert len(above) > 50
    assert np.linalg.norm(np.median(above[:, :2], axis=0) - site) < 0.1
    _, _, _, _, info2 = env.step(next_viewpoint(env))  # a new viewpoint, a new camera pose
    assert info2["camera"]["world_T_camera"] != camera["world_T_camera"]
    env.close()


class _RestingScene:
    """The two things ``_check_on_support`` reads of a scene: its kind and object positions."""

    def __init__(self, kind: str, pos: tuple[float, float, float]) -> None:
        self.kind, self.object_bodies, self._pos = kind, ["thing"], np.array(pos)

    def object_pos(self, body: str) -> np.ndarray:
        return self._pos


@pytest.mark.parametrize(
    ("kind", "pos", "says"),
    [("table", (0.62, 0.15, 0.3995), "thing sank into the table top"),
     ("table", (0.95, 0.15, 0.43), "thing rolled off the table"),
     ("clutter", (0.62, 0.15, 0.05), "thing fell off the table top"),
     ("tripod", (0.70, 0.30, 0.42), "thing fell off the tripod top"),
     ("tripod", (0.62, 0.15, 0.4998), "thing sank into the tripod top")],
)
def test_resting_off_the_support_says_what_happened(kind, pos, says) -> None:
    from shapegrasp_env.envs.shapegrasp import _check_on_support

    with pytest.raises(SettleError, match=f"^{says}"):
        _check_on_support(_RestingScene(kind, pos))
    _check_on_support(_RestingScene(kind, (0.62, 0.15, 0.55)))  # resting on it: no error


def test_tripod_places_a_box_upright_by_default_and_random_only_when_asked() -> None:
    # a box in a random orientation finds no rest on the tripod's small pad; the default env
    # must still reset on it (upright), and "random" stays available (experiment A uses it)
    assert scenario_config("tripod").placement == "upright"
    assert scenario_config("table").placement == "random"
    assert scenario_config("tripod", placement="random").placement == "random"
    env = gym.make("shapegrasp_env:ShapeGrasp-Tripod-v0", fast=True, objects=("tea_box",))
    try:
        _, info = env.reset(seed=0)
        assert info["objects"] == ["tea_box"]
    finally:
        env.close()
