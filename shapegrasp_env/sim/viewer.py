"""Seeing a scene: MuJoCo's interactive viewer, or a headless PNG snapshot.

Headless rendering needs an OpenGL backend chosen before ``mujoco`` is imported, e.g.
``MUJOCO_GL=egl`` (``scripts/view_scene.py --snapshot`` sets it when unset).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

DEMO_OBJECTS = ("cylinder", "ball")  # primitives with a scripted demo grasp (no perception)


def camera_names(model: mujoco.MjModel) -> list[str]:
    """The named cameras of a model."""
    return [model.camera(i).name for i in range(model.ncam) if model.camera(i).name]


def check_camera(model: mujoco.MjModel, camera: str) -> None:
    """ValueError listing the cameras when the model has no camera ``camera``."""
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        raise ValueError(f"no camera {camera!r} in the scene; cameras: "
                         f"{', '.join(camera_names(model))}")


def demo_scene(kind: str, name: str | None):
    """A scene with one demo primitive at the object site and its scripted grasp:
    ``(scene, hand_pose or None, preshape)``. ``name``: "cylinder", "ball" or None (empty)."""
    from shapegrasp_env.sim.hand_frame import hand_pose
    from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
    from shapegrasp_env.sim.scene import (
        OBJECT_SITE_XY,
        TABLE_TOP_Z,
        TRIPOD_TOP_Z,
        PlacedObject,
        build_scene,
    )

    if name not in (*DEMO_OBJECTS, None):
        raise ValueError(f"no demo object {name!r}; demo objects: {', '.join(DEMO_OBJECTS)}")
    x, y = OBJECT_SITE_XY
    top = TRIPOD_TOP_Z if kind == "tripod" else TABLE_TOP_Z
    objects, pose, preshape = [], None, "cylindrical"
    if name == "cylinder":
        spec = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)
        objects.append(PlacedObject(spec, (x, y, top + 0.08)))
        pose = hand_pose((x - 0.05, y, top + 0.08), approach=(1, 0, 0), y_axis=(0, 0, 1))
    elif name == "ball":
        spec = ObjectSpec("ball", (GeomSpec("sphere", (0.06,)),), mass=0.2)
        objects.append(PlacedObject(spec, (x, y, top + 0.06)))
        pose = hand_pose((x, y, top + 0.125), approach=(0, 0, -1), y_axis=(0, -1, 0))
        preshape = "spherical"
    return build_scene(kind, objects), pose, preshape


def snapshot(scene, path: str | Path, camera: str = "overview", width: int = 960,
             height: int = 720) -> np.ndarray:
    """Render ``camera`` of the scene's current state to a PNG at ``path``; returns the RGB."""
    from PIL import Image

    m = scene.model
    check_camera(m, camera)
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
