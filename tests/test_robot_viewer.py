"""Headless snapshot of a scene (needs an OpenGL context: MUJOCO_GL=egl or a display)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # effective only if mujoco is not imported yet

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from shapegrasp_env.sim import viewer  # noqa: E402
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec  # noqa: E402
from shapegrasp_env.sim.scene import OBJECT_SITE_XY, TABLE_TOP_Z, PlacedObject, build_scene  # noqa: E402


@pytest.mark.gl
def test_snapshot_writes_the_scene_as_png(tmp_path, no_gl_context):
    red = ObjectSpec("red", (GeomSpec("box", (0.05, 0.05, 0.05)),), mass=0.3, rgba=(1, 0, 0, 1))
    scene = build_scene("table", [PlacedObject(red, (*OBJECT_SITE_XY, TABLE_TOP_Z + 0.05))])
    path = tmp_path / "table.png"
    try:
        rgb = viewer.snapshot(scene, path, "wrist_depth", width=320, height=240)
    except Exception as exc:  # no GL context on this machine
        no_gl_context(exc)
    img = np.asarray(Image.open(path))
    assert img.shape == (240, 320, 3) and np.array_equal(img, rgb)
    # the home pose looks down at the table: the red box is in the wrist camera's view
    red_px = (img[..., 0] > 150) & (img[..., 1] < 60) & (img[..., 2] < 60)
    assert red_px.sum() > 200
    with pytest.raises(ValueError, match="no camera"):
        viewer.snapshot(scene, path, "nope")


def _view_scene_main():
    from script_module import load_script

    return load_script("view_scene").main


@pytest.mark.parametrize("argv, listed", [
    (["--object", "unicorn"], ("unknown object 'unicorn'", "cylinder", "ball", "soda_can")),
    (["--kind", "clutter", "--object", "soda_can,unicorn"], ("'unicorn'", "tennis_ball")),
    (["--camera", "bogus"], ("no camera 'bogus'", "overview", "wrist_depth")),
])
def test_view_scene_bad_choice_is_one_line_listing_the_valid_ones(tmp_path, capsys, argv,
                                                                   listed):
    out = tmp_path / "x.png"
    assert _view_scene_main()([*argv, "--snapshot", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("view_scene.py: error:") and err.count("\n") == 1, err
    assert all(word in err for word in listed), err
    assert not out.exists()


@pytest.mark.parametrize("argv, says", [
    (["--object", "soda_can", "--seed", "-1"], "--seed: must be in [0,"),
    (["--kind", "clutter", "--count", "0"], "--count: must be >= 1"),
    (["--procedural", "-3"], "--procedural: must be >= 0"),
    (["--width", "0"], "--width: must be >= 1"),
])
def test_view_scene_bad_number_is_a_usage_error_before_any_scene(tmp_path, capsys, argv, says):
    """A seed gymnasium would refuse with a traceback, an empty image or clutter of no objects
    is argparse's one-line usage error, before a scene is built or a file written."""
    out = tmp_path / "x.png"
    with pytest.raises(SystemExit) as stop:
        _view_scene_main()([*argv, "--snapshot", str(out)])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err, err
    assert not out.exists()


def test_clutter_view_places_all_five_objects_in_the_overview_camera():
    """The clutter scene is the episode's: 5 objects (not the demo's 2), all on the table
    and inside the overview camera's image."""
    import mujoco

    from shapegrasp_env.envs.view import episode_env
    from shapegrasp_env.sim.camera_frames import camera_pose_opencv
    from shapegrasp_env.sim.scene import TABLE_TOP_Z

    env, info = episode_env("clutter", None, seed=3)
    try:
        scene = env.unwrapped._scene
        assert len(info["objects"]) == len(scene.object_bodies) == 5
        cam = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, "overview")
        T = camera_pose_opencv(scene.data, cam)
        width, height = 960, 720
        f = (height / 2) / np.tan(np.radians(scene.model.cam_fovy[cam]) / 2)
        for body in scene.object_bodies:
            p = scene.object_pos(body)
            assert p[2] > TABLE_TOP_Z, (body, p)
            c = T[:3, :3].T @ (p - T[:3, 3])
            u, v = f * c[0] / c[2] + width / 2, f * c[1] / c[2] + height / 2
            assert c[2] > 0 and 0 < u < width and 0 < v < height, (body, u, v)
    finally:
        env.close()


@pytest.mark.gl
def test_view_scene_snapshot_of_a_named_object(tmp_path, capsys, no_gl_context):
    out = tmp_path / "can.png"
    try:
        rc = _view_scene_main()(["--object", "soda_can", "--snapshot", str(out),
                                 "--width", "320", "--height", "240"])
    except Exception as exc:  # no GL context on this machine
        no_gl_context(exc)
    assert rc == 0 and "table: soda_can" in capsys.readouterr().out
    img = np.asarray(Image.open(out))
    # the red can stands on the table in the overview camera's view
    red_px = (img[..., 0] > 120) & (img[..., 1] < 50) & (img[..., 2] < 50)
    assert img.shape == (240, 320, 3) and red_px.sum() > 20
