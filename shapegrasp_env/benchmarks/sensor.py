"""Depth sensor speed: ms per noisy frame with the robot and an object in the table scene.

The arm takes each of the paper's five viewpoints of one object on the table (after it has
settled), and ``--frames`` frames are captured at each; the result is the mean wall time of
one ``DepthSensor.capture`` (ray casting + noise), single thread; ``cpu_ms_per_frame`` is the
thread's CPU time, less sensitive to other processes on a shared machine.

The floor, measured in the same run after each timed frame: the frame's rays alone. The
``mj_multiRay`` calls of a capture from the same pose are recorded (``RayModel.log``; the
same image, so the same rays) and cast again with nothing around them:
``floor_ms_per_frame`` (thread CPU time of those calls), ``floor_ratio`` =
``cpu_ms_per_frame / floor_ms_per_frame`` (what the Python and numpy around MuJoCo, the
noise included, cost on top of its ray casting). ``mesh`` holds the same figures with a mesh
object instead (``--mesh``, default the example pear, a 2,000-triangle OBJ).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from shapegrasp_env.config import from_yaml
from shapegrasp_env.sim.sensor import DepthSensor, SensorConfig

EXAMPLE_MESHES = Path(__file__).resolve().parent.parent / "assets" / "objects" / "example"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--object", default="soda_can", help="named object on the table")
    parser.add_argument(
        "--generated", type=int, default=None, metavar="SEED",
        help="use generated object 0 of this seed instead (a superquadric mesh)",
    )  # fmt: skip
    parser.add_argument(
        "--mesh", default="pear.obj",
        help="example mesh (assets/objects/example) measured too, as 'mesh'; 'none': skip",
    )  # fmt: skip
    parser.add_argument("--frames", type=int, default=40, help="frames per viewpoint")
    parser.add_argument("--config", default=None, help="sensor YAML preset (configs/sensor.yaml)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise RNG (default 0)")


def measure(obj, config: SensorConfig, frames: int, seed: int) -> dict:
    """Time ``frames`` captures at each reachable paper viewpoint of ``obj`` on the table."""
    from shapegrasp_env.sim import scene as scenes
    from shapegrasp_env.sim.placement import sample_pose, settle
    from shapegrasp_env.sim.viewpoints import UnreachableViewpoint, observe_from, paper_viewpoints

    rng = np.random.default_rng(seed)
    pos, quat = sample_pose(obj, rng, scenes.TABLE_TOP_Z, scenes.OBJECT_SITE_XY, mode="upright")
    scene = scenes.build_scene("table", [scenes.PlacedObject(obj, tuple(pos), tuple(quat))])
    settle(scene.model, scene.data, scene.object_bodies)
    sensor = DepthSensor(scene.model, config)

    capture_s, cpu_s, floor_s, ideal_s, rays, views = [], [], [], [], [], 0
    for pose in paper_viewpoints(scene.object_pos(scene.object_bodies[0])):
        try:
            frame = observe_from(scene, sensor, pose, rng)
        except UnreachableViewpoint:
            continue
        views += 1
        sensor.capture(scene.data, rng)  # warm caches
        for _ in range(frames):
            t0, c0 = time.perf_counter(), time.thread_time()
            sensor.capture(scene.data, rng)
            capture_s.append(time.perf_counter() - t0)
            cpu_s.append(time.thread_time() - c0)
            sensor.rays.log = []
            sensor.capture(scene.data, rng)  # the same rays again, recorded
            calls, sensor.rays.log = sensor.rays.log, None
            floor_s.append(sum(call.replay() for call in calls))
        for _ in range(max(1, frames // 4)):
            t0 = time.perf_counter()
            ideal = sensor.render_ideal(scene.data, frame.world_T_camera)
            ideal_s.append(time.perf_counter() - t0)
            rays.append(ideal.rays_cast)
    if not capture_s:
        raise RuntimeError(f"no viewpoint of {obj.name!r} was reachable")
    ms = 1000.0 * float(np.mean(capture_s))
    ms_ideal = 1000.0 * float(np.mean(ideal_s))
    cpu_ms, floor_ms = 1000.0 * float(np.mean(cpu_s)), 1000.0 * float(np.mean(floor_s))
    return {
        "object": obj.name,
        "ms_per_frame": round(ms, 3),
        "ms_raycast": round(ms_ideal, 3),
        "ms_noise": round(ms - ms_ideal, 3),
        "ms_per_frame_median": round(1000.0 * float(np.median(capture_s)), 3),
        "cpu_ms_per_frame": round(cpu_ms, 3),
        "ms_per_frame_p90": round(1000.0 * float(np.percentile(capture_s, 90)), 3),
        "floor_ms_per_frame": round(floor_ms, 3),
        "floor_ratio": round(cpu_ms / floor_ms, 3),
        "rays_per_frame": int(np.mean(rays)),
        "viewpoints": views,
        "frames": len(capture_s),
    }


def run(args: argparse.Namespace) -> dict:
    from shapegrasp_env.sim.mesh_loader import load_objects_dir
    from shapegrasp_env.sim.objects import get_object

    if args.frames < 1:
        raise ValueError(f"--frames must be >= 1, got {args.frames}")
    config = from_yaml(SensorConfig, args.config) if args.config else SensorConfig()
    if args.generated is not None:
        from shapegrasp_env.sim.generator import generate_object

        obj = generate_object(args.generated, 0)
    else:
        obj = get_object(args.object)
    result = measure(obj, config, args.frames, args.seed)
    result.update(width=config.width, height=config.height)
    if args.mesh != "none":
        meshes = {o.name: o for o in load_objects_dir(EXAMPLE_MESHES)}
        name = Path(args.mesh).stem
        if name not in meshes:
            raise ValueError(f"--mesh {args.mesh!r}: not an example mesh; have {sorted(meshes)}")
        result["mesh"] = measure(meshes[name], config, args.frames, args.seed)
    return result
