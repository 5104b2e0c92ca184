"""Episode video: frames on a grid of simulated time, the same physics with and without them,
the pre-grasp marker, Gymnasium's rgb_array_list convention and the record_episode CLI."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # effective only if mujoco is not imported yet

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import shapegrasp_env  # noqa: E402,F401
from policies import make_policy  # noqa: E402
from shapegrasp_env.envs.recording import (  # noqa: E402
    FrameRecorder,
    caption,
    draw_pregrasp,
    write_video,
)
from shapegrasp_env.sim.arm import ArmController, announce_phase, run_control  # noqa: E402
from shapegrasp_env.sim.scene import build_scene  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import record_episode  # noqa: E402

# a fast episode: 0.6 s observation, 0.5 s hold, small frames at a low rate
FAST = {"fast": True, "hold_s": 0.5, "render_width": 160, "render_height": 120}
EPISODE = {"object": "soda_can", "placement": "upright"}


def _counting_render(calls: list[float], scene):
    def render(decorate) -> np.ndarray:
        calls.append(float(scene.data.time))
        return np.zeros((4, 4, 3), np.uint8)

    return render


def test_frames_fall_on_the_grid_of_simulated_time_across_control_loops() -> None:
    scene = build_scene("table")
    calls: list[float] = []
    recorder = FrameRecorder(_counting_render(calls, scene), fps=5.0)
    recorder.attach(scene)
    arm = ArmController(scene)
    arm.hold_joints(scene.arm_q)
    announce_phase(scene, "first")
    run_control(scene, arm, 0.55)
    announce_phase(scene, "second")
    run_control(scene, arm, 0.5)
    frames = recorder.pop()
    times = [f.sim_time for f in frames]
    # one frame at attach, then one per 0.2 s of simulated time: 0, 0.2, ..., 1.0
    assert times == pytest.approx([0.0, 0.2, 0.4, 0.6, 0.8, 1.0], abs=arm.dt)
    assert len(calls) == len(frames)  # nothing rendered between grid points
    assert [f.phase for f in frames] == ["", "first", "first", "second", "second", "second"]
    assert recorder.pop() == []  # pop hands the frames over
    recorder.detach(scene)
    run_control(scene, arm, 0.5)
    assert recorder.pop() == [] and len(calls) == len(frames)


def test_a_scene_without_observer_runs_the_loop_as_before() -> None:
    """The hook changes nothing without an observer: the same states as a plain loop."""
    a, b = build_scene("table"), build_scene("table")
    recorder = FrameRecorder(_counting_render([], b), fps=50.0)
    recorder.attach(b)
    for scene in (a, b):
        arm = ArmController(scene)
        arm.hold_pose(scene.palm_pose() @ _shift(0.05), 1.0)
        run_control(scene, arm, 0.3)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    np.testing.assert_array_equal(a.data.qvel, b.data.qvel)
    assert len(recorder.pop()) == 16


def _shift(dz: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = dz
    return T


def test_bad_fps_and_camera_are_errors() -> None:
    with pytest.raises(ValueError, match="fps"):
        FrameRecorder(lambda d: np.zeros((2, 2, 3), np.uint8), fps=0.0)
    with pytest.raises(ValueError, match="render_fps"):
        gym.make("ShapeGrasp-Table-v0", render_mode="rgb_array_list", render_fps=-1, **FAST)
    with pytest.raises(ValueError, match="render_camera"):
        gym.make("ShapeGrasp-Table-v0", render_camera="bogus", **FAST)


def test_caption_writes_text_on_a_band_and_keeps_the_size() -> None:
    image = np.full((120, 160, 3), 200, np.uint8)
    out = caption(image, ["soda_can: cylinder 0.98", "success"])
    assert out.shape == image.shape and out.dtype == np.uint8
    assert (out[:2] < 200).all()  # the dark band at the top (text starts below)
    top = out[: 120 // 3]
    assert (top > 230).any()  # white text on it
    np.testing.assert_array_equal(out[-20:], image[-20:])  # the rest untouched


def test_video_writer_refuses_what_it_cannot_write(tmp_path) -> None:
    frame = np.zeros((16, 16, 3), np.uint8)
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        write_video(tmp_path / "x.avi", [frame], 5)
    with pytest.raises(ValueError, match="no frames"):
        write_video(tmp_path / "x.mp4", [], 5)
    with pytest.raises(ValueError, match="even"):
        write_video(tmp_path / "x.mp4", [np.zeros((15, 16, 3), np.uint8)], 5)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--object", "unicorn"], "unknown object 'unicorn'"),
        (["--policy", "bogus"], "unknown policy 'bogus'"),
        (["--scenario", "moon"], "unknown scenario 'moon'"),
        (["--camera", "top"], "unknown camera 'top'"),
        (["--policy", "descriptor", "--model", "m.zip"], "only for the learned policy"),
        (["--object", "soda_can,mug"], "one name"),
    ],
)
def test_cli_usage_errors_are_one_line_with_exit_2(argv, message, tmp_path, capsys) -> None:
    out = tmp_path / "x.mp4"
    assert record_episode.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_learned_policy_without_model_uses_the_shipped_selector() -> None:
    args = record_episode.build_parser().parse_args(["--policy", "learned", "--out", "x.mp4"])
    assert record_episode.check_args(args) is None


# ---------------------------------------------------------------------------- with OpenGL
def _episode(render_mode: str | None, **kwargs):
    """One seeded table episode (descriptor policy); its result and final physics state, or
    the RuntimeError of a missing OpenGL context."""
    env = gym.make("ShapeGrasp-Table-v0", render_mode=render_mode, **FAST, **kwargs)
    try:
        obs, info = env.reset(seed=3, options=EPISODE)
    except RuntimeError as exc:
        assert "MUJOCO_GL" in str(exc)
        env.close()
        return exc
    frames = env.unwrapped.recorded_frames() if render_mode == "rgb_array_list" else []
    policy = make_policy("descriptor", env)
    action, _ = policy.predict(obs, action_masks=env.unwrapped.action_masks())
    obs, reward, terminated, truncated, info = env.step(action)
    if render_mode == "rgb_array_list":
        frames += env.unwrapped.recorded_frames()
    data = env.unwrapped._scene.data
    state = (data.time, data.qpos.copy(), data.qvel.copy(), data.act.copy())
    result = {"env": env, "obs": obs, "reward": reward, "info": info, "state": state,
              "frames": frames}
    if render_mode == "rgb_array_list":
        result.update(metadata=env.metadata, render_mode=env.unwrapped.render_mode,
                      render_after=env.render(), t0=env.unwrapped._recorder._t0)
    env.close()
    return result


@pytest.fixture(scope="module")
def recorded():
    return _episode("rgb_array_list", render_fps=4)


@pytest.mark.gl
def test_recording_does_not_change_the_episode(recorded, no_gl_context) -> None:
    if isinstance(recorded, Exception):
        no_gl_context(recorded)
    plain = _episode(None)
    assert len(recorded["frames"]) > 20  # it did render all along
    assert plain["reward"] == recorded["reward"]
    assert plain["info"]["outcome"] == recorded["info"]["outcome"]
    assert repr(plain["info"]["candidates"]) == repr(recorded["info"]["candidates"])
    for key in plain["obs"]:
        np.testing.assert_array_equal(plain["obs"][key], recorded["obs"][key])
    assert plain["state"][0] == recorded["state"][0]
    for a, b in zip(plain["state"][1:], recorded["state"][1:], strict=True):
        np.testing.assert_array_equal(a, b)  # bit for bit


@pytest.mark.gl
def test_rgb_array_list_covers_the_episode_at_the_chosen_fps(recorded, no_gl_context) -> None:
    if isinstance(recorded, Exception):
        no_gl_context(recorded)
    assert recorded["metadata"]["render_fps"] == 4.0  # what RecordVideo / save_video read
    assert recorded["render_mode"] == "rgb_array_list"  # native, not gym's RenderCollection
    assert recorded["render_after"] == []  # Gymnasium: frames since the last render()/reset()
    frames = recorded["frames"]
    assert all(f.image.shape == (120, 160, 3) and f.image.dtype == np.uint8 for f in frames)
    times = np.array([f.sim_time for f in frames])
    np.testing.assert_allclose(np.diff(times), 0.25, atol=0.011)  # every 1/fps s, no gaps
    episode_s = recorded["state"][0] - recorded["t0"]  # from the settled scene to the end
    assert 0.0 <= episode_s - times[-1] < 0.25
    phases = [f.phase for f in frames]
    order = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert recorded["info"]["outcome"]["success"]
    assert order == ["", "moving to viewpoint 0", "observing from viewpoint 0",
                     "transit", "approach", "close", "lift", "hold"]
    # the arm moves: frames of the trial differ from the first frame
    assert np.abs(frames[-1].image.astype(int) - frames[0].image.astype(int)).mean() > 1.0


@pytest.mark.gl
def test_render_returns_the_frames_and_reset_starts_afresh(no_gl_context) -> None:
    env = gym.make("ShapeGrasp-Table-v0", render_mode="rgb_array_list", render_fps=2, **FAST)
    try:
        env.reset(seed=0, options=EPISODE)
    except RuntimeError as exc:
        env.close()
        no_gl_context(exc)
    first = env.render()
    assert isinstance(first, list) and len(first) >= 5
    assert all(isinstance(f, np.ndarray) for f in first)
    env.step(env.action_space.n - 1)  # next viewpoint: the arm moves and observes again
    env.reset(seed=0, options=EPISODE)
    again = env.render()
    assert len(again) == len(first)  # the reset dropped the viewpoint step's frames
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    env.close()


@pytest.mark.gl
def test_pregrasp_marker_is_drawn_where_the_pose_projects(no_gl_context) -> None:
    scene = build_scene("table")
    try:
        renderer = mujoco.Renderer(scene.model, 240, 320)
    except Exception as exc:
        no_gl_context(exc)
    pose = np.eye(4)
    pose[:3, 3] = (0.62, 0.15, 0.75)  # in free space above the object site, approach +z
    renderer.update_scene(scene.data, camera="overview")
    plain = renderer.render().copy()
    renderer.update_scene(scene.data, camera="overview")
    draw_pregrasp(renderer.scene, pose, approach_offset=0.10)
    marked = renderer.render().copy()
    renderer.close()
    changed = np.abs(marked.astype(int) - plain.astype(int)).sum(axis=2) > 30
    assert changed.sum() > 20
    # project the palm position through the overview camera
    cam = scene.model.camera("overview").id
    R = scene.data.cam_xmat[cam].reshape(3, 3)
    p_cam = R.T @ (pose[:3, 3] - scene.data.cam_xpos[cam])  # MuJoCo camera: looks along -z
    f = 0.5 * 240 / math.tan(math.radians(scene.model.cam_fovy[cam]) / 2)
    u, v = 160 + f * p_cam[0] / -p_cam[2], 120 - f * p_cam[1] / -p_cam[2]
    rows, cols = np.nonzero(changed)
    assert cols.min() - 3 <= u <= cols.max() + 3 and rows.min() - 3 <= v <= rows.max() + 3
    assert abs(np.median(cols) - u) < 25 and abs(np.median(rows) - v) < 25
    yellow = (marked[..., 0] > 150) & (marked[..., 1] > 120) & (marked[..., 2] < 100)
    assert (yellow & changed).sum() > 5  # the approach arrow's colour


@pytest.mark.gl
def test_cli_writes_a_playable_mp4_of_the_episode(tmp_path, no_gl_context, capsys) -> None:
    imageio = pytest.importorskip("imageio.v2")
    out = tmp_path / "grasp.mp4"
    argv = ["--object", "soda_can", "--placement", "upright", "--seed", "3", "--fast",
            "--hold-s", "0.5", "--fps", "3", "--width", "160", "--height", "120",
            "--out", str(out)]
    rc = record_episode.main(argv)
    captured = capsys.readouterr()
    if rc != 0 and "MUJOCO_GL" in captured.err:
        no_gl_context(RuntimeError(captured.err))
    assert rc == 0, captured.err
    assert "soda_can: success" in captured.out
    reader = imageio.get_reader(out)
    frames = [frame for frame in reader]
    reader.close()
    assert frames[0].shape == (120, 160, 3)
    # ~9 s of simulated time at 3 fps, plus the last frame held for 1 s
    assert 20 <= len(frames) <= 40
    assert frames[0][:4].mean() < frames[0][-10:].mean()  # the caption band on top
