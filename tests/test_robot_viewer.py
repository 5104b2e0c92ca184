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
