"""Seeing a scene: MuJoCo's interactive viewer, or a headless PNG snapshot.

Headless rendering needs an OpenGL backend chosen before ``mujoco`` is imported, e.g.
``MUJOCO_GL=egl`` (``scripts/view_scene.py --snapshot`` sets it when unset).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np


def snapshot(scene, path: str | Path, camera: str = "overview", width: int = 960,
             height: int = 720) -> np.ndarray:
    """Render ``camera`` of the scene's current state to a PNG at ``path``; returns the RGB."""
    from PIL import Image

    m = scene.model
    if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = [m.camera(i).name for i in range(m.ncam)]
        raise ValueError(f"no camera {camera!r} in the scene; cameras: {names}")
    width = min(width, m.vis.global_.offwidth)
    height = min(height, m.vis.global_.offheight)
    mujoco.mj_forward(m, scene.data)
    with mujoco.Renderer(m, height=height, width=width) as renderer:
        renderer.update_scene(scene.data, camera=camera)
        rgb = renderer.render()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(rgb).save(path)
    return rgb


def open_viewer(scene) -> None:
    """Open MuJoCo's interactive viewer on the scene (blocks until the window is closed)."""
    import mujoco.viewer

    mujoco.viewer.launch(scene.model, scene.data)
