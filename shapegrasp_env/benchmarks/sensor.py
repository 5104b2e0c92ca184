"""Depth sensor speed: ms per noisy frame with the robot and an object in the table scene.

The arm takes each of the paper's five viewpoints of one object on the table (after it has
settled), and ``--frames`` frames are captured at each; the result is the mean wall time of
one ``DepthSensor.capture`` (ray casting + noise), single thread; ``cpu_ms_per_frame`` is the
thread's CPU time, less sensitive to other processes on a shared machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shapegrasp_env.config import from_yaml
from shapegrasp_env.sim.sensor import DepthSensor, SensorConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--object", default="soda_can", help="named object on the table")
    parser.add_argument(
        "--generated", type=int, default=None, metavar="SEED",
        help="use generated object 0 of this seed instead (a superquadric mesh)",
    )  # fmt: skip
    parser.add_argument("--frames", type=int, default=40, help="frames per viewpoint")
    parser.add_argument("--config", default=None, help="sensor YAML preset (configs/sensor.yaml)")
    parser.add_argument("--seed", type=int, default=0, help="placement and sensor-noise seed")


def run(args: argparse.Namespace) -> dict:
    from shapegrasp_env.sim import scene as scenes
    from shapegrasp_env.sim.objects import get_object
    from shapegrasp_env.sim.placement import sample_pose, settle
    from shapegrasp_env.sim.viewpoints import UnreachableViewpoint, observe_from, paper_viewpoints

    if args.frames < 1:
        raise ValueError(f"--frames must be >= 1, got {args.frames}")
    config = from_yaml(SensorConfig, args.config) if args.config else SensorConfig()
    rng = np.random.default_rng(args.seed)
    if args.generated is not None:
        from shapegrasp_env.sim.generator import generate_object

        obj = generate_object(args.generated, 0)
    else:
        obj = get_object(args.object)
    pos, quat = sample_pose(obj, rng, scenes.TABLE_TOP_Z, scenes.OBJECT_SITE_XY, mode="upright")
    scene = scenes.build_scene("table", [scenes.PlacedObject(obj, tuple(pos), tuple(quat))])
    settle(scene.model, scene.data, scene.object_bodies)
    sensor = DepthSensor(scene.model, config)

    capture_s, cpu_s, ideal_s, rays, views = [], [], [], [], 0
    for pose in paper_viewpoints(scene.object_pos(scene.object_bodies[0])):
        try:
            frame = observe_from(scene, sensor, pose, rng)
        except UnreachableViewpoint:
            continue
        views += 1
        sensor.capture(scene.data, rng)  # warm caches
        for _ in range(args.frames):
            t0, c0 = time.perf_counter(), time.thread_time()
            sensor.capture(scene.data, rng)
            capture_s.append(time.perf_counter() - t0)
            cpu_s.append(time.thread_time() - c0)
        for _ in range(max(1, args.frames // 4)):
            t0 = time.perf_counter()
            ideal = sensor.render_ideal(scene.data, frame.world_T_camera)
            ideal_s.append(time.perf_counter() - t0)
            rays.append(ideal.rays_cast)
    if not capture_s:
        raise RuntimeError("no viewpoint of the object was reachable")
    ms = 1000.0 * float(np.mean(capture_s))
    ms_ideal = 1000.0 * float(np.mean(ideal_s))
    return {
        "ms_per_frame": round(ms, 3),
        "width": config.width,
        "height": config.height,
        "ms_raycast": round(ms_ideal, 3),
        "ms_noise": round(ms - ms_ideal, 3),
        "ms_per_frame_median": round(1000.0 * float(np.median(capture_s)), 3),
        "cpu_ms_per_frame": round(1000.0 * float(np.mean(cpu_s)), 3),
        "ms_per_frame_p90": round(1000.0 * float(np.percentile(capture_s, 90)), 3),
        "rays_per_frame": int(np.mean(rays)),
        "viewpoints": views,
        "frames": len(capture_s),
    }
