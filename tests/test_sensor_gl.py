"""Ray-cast depth agrees with MuJoCo's OpenGL depth renderer (needs MUJOCO_GL=egl or a display)."""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # effective only if mujoco is not imported yet

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from shapegrasp_env.sim import noise  # noqa: E402
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec, add_object  # noqa: E402
from shapegrasp_env.sim.sensor import DepthSensor, SensorConfig  # noqa: E402


@pytest.mark.gl
def test_raycast_matches_mujoco_depth_renderer(no_gl_context) -> None:
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    objs = [
        (ObjectSpec("ball", (GeomSpec("sphere", (0.06,)),), 0.2), (0.05, 0.1, 0.06)),
        (ObjectSpec("can", (GeomSpec("cylinder", (0.033, 0.06)),), 0.3), (-0.1, -0.05, 0.06)),
        (ObjectSpec("box", (GeomSpec("box", (0.05, 0.08, 0.03)),), 0.3), (0.12, -0.12, 0.03)),
        (ObjectSpec("pill", (GeomSpec("capsule", (0.03, 0.05), quat=(0.707, 0.707, 0, 0)),), 0.1),
         (-0.1, 0.15, 0.03)),
    ]  # fmt: skip
    for i, (o, pos) in enumerate(objs):
        add_object(spec, o, pos, body_name=f"o{i}")
    cam_body = spec.worldbody.add_body(name="cam", pos=[0.55, 0.35, 0.6])
    # MuJoCo camera looking at the origin (its -z towards the target), fovy 45 deg.
    cam_body.add_camera(name="wrist_depth", mode=mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY,
                        targetbody="world", fovy=45.0)  # fmt: skip
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    height, width = 240, 320
    fy = (height / 2) / math.tan(math.radians(22.5))
    fov_x = math.degrees(2 * math.atan((width / 2) / fy))  # MuJoCo renders square pixels
    sensor = DepthSensor(model, SensorConfig(fov_x_deg=fov_x, fov_y_deg=45.0, noise=False))
    frame = sensor.capture(data, np.random.default_rng(0))

    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # no GL context on this machine
        no_gl_context(exc)
    renderer.enable_depth_rendering()
    renderer.update_scene(data, camera="wrist_depth")
    gl = renderer.render().astype(np.float64)
    renderer.close()

    both = (frame.depth > 0) & (gl > 0) & (gl < 5.0)
    interior = both & ~noise.edge_band(frame.depth.astype(np.float64), 0.01)
    assert interior.mean() > 0.8
    diff = np.abs(frame.depth[interior] - gl[interior])
    assert np.median(diff) < 1e-3
    assert np.percentile(diff, 99) < 3e-3
    # Silhouettes agree too: pixels on objects in one image are on objects in the other.
    assert (np.abs(frame.depth - gl)[both] > 0.02).mean() < 0.01
