"""Sensor reset on a large mesh object: seconds and extra memory, with the scene build apart.

A convex ellipsoid mesh of ``--triangles`` triangles (a Fibonacci lattice of vertices and its
hull) stands on the table with the robot; the result times the scene build (MuJoCo compiling
the scene: not the sensor's part), once as the first reset pays it and once as every later one
does (``scene_rebuild_*``: the processed mesh comes from MuJoCo's asset cache; ``reset_cpu_s``
= rebuild + sensor setup, a reset's CPU seconds before settling and the first frame), then the
sensor's setup on it (``DepthSensor(model)``, which every env reset does), with the peak
resident memory the setup added (``sensor_extra_rss_mb``: Linux's high-water mark, reset just
before) and what it keeps (``sensor_retained_rss_mb``), then the wall time of a few noisy
frames with the mesh in view.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--triangles", type=int, default=200_000, help="mesh size (>= 100)")
    parser.add_argument("--frames", type=int, default=3, help="frames timed with it in view")


def ellipsoid_mesh(triangles: int, radii=(0.04, 0.04, 0.06)) -> tuple[np.ndarray, np.ndarray]:
    """A convex mesh with about ``triangles`` triangles (vertices and faces, metres)."""
    from scipy.spatial import ConvexHull

    n = triangles // 2 + 2  # a closed triangulated sphere has 2 V - 4 faces
    i = np.arange(n) + 0.5
    phi, theta = np.arccos(1 - 2 * i / n), np.pi * (1 + 5**0.5) * i
    v = np.c_[np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)] * radii
    return v, ConvexHull(v).simplices


def _rss_mb(field: str) -> float:
    """A memory line of /proc/self/status (VmRSS, VmHWM) in MB."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no {field} in /proc/self/status (this benchmark needs Linux)")


def _reset_peak() -> bool:
    """Reset the process's RSS high-water mark (Linux >= 4.0); False if not allowed."""
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
        return True
    except OSError:
        return False


def run(args: argparse.Namespace) -> dict:
    from shapegrasp_env.sim import scene as scenes
    from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
    from shapegrasp_env.sim.sensor import DepthSensor, SensorConfig
    from shapegrasp_env.sim.viewpoints import look_at

    if args.triangles < 100 or args.frames < 1:
        raise ValueError(f"need --triangles >= 100 and --frames >= 1, got {args.triangles}, "
                         f"{args.frames}")  # fmt: skip
    v, f = ellipsoid_mesh(args.triangles)
    obj = ObjectSpec("big_mesh", (GeomSpec("mesh", vertices=v, faces=f),), mass=0.3)
    x, y = scenes.OBJECT_SITE_XY
    placed = [scenes.PlacedObject(obj, (x, y, scenes.TABLE_TOP_Z + 0.0605))]
    t0, c0 = time.perf_counter(), time.process_time()
    scene = scenes.build_scene("table", placed)
    build_s, build_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    # every later reset builds the scene again: MuJoCo's asset cache has the processed mesh
    t0, c0 = time.perf_counter(), time.process_time()
    scene = scenes.build_scene("table", placed)
    rebuild_s, rebuild_cpu_s = time.perf_counter() - t0, time.process_time() - c0

    rss0 = _rss_mb("VmRSS")
    exact_peak = _reset_peak()
    t0, c0 = time.perf_counter(), time.process_time()
    sensor = DepthSensor(scene.model, SensorConfig())
    setup_s, setup_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    peak = _rss_mb("VmHWM") if exact_peak else _rss_mb("VmRSS")
    retained = _rss_mb("VmRSS") - rss0

    rng = np.random.default_rng(0)
    pose = look_at([x + 0.35, y, scenes.TABLE_TOP_Z + 0.55], [x, y, scenes.TABLE_TOP_Z + 0.06])
    gid = scene.model.geom(f"{scene.object_bodies[0]}/g0").id
    seen = int((sensor.render_ideal(scene.data, pose).geom_id == gid).sum())
    frames = []
    for _ in range(args.frames):
        t0 = time.perf_counter()
        sensor.capture(scene.data, rng, world_T_camera=pose)
        frames.append(time.perf_counter() - t0)
    return {
        "triangles": int(scene.model.mesh_facenum.max()),
        "vertices": int(scene.model.mesh_vertnum.max()),
        "scene_build_s": round(build_s, 3),
        "scene_build_cpu_s": round(build_cpu_s, 3),
        "scene_rebuild_s": round(rebuild_s, 3),
        "scene_rebuild_cpu_s": round(rebuild_cpu_s, 3),
        "reset_cpu_s": round(rebuild_cpu_s + setup_cpu_s, 3),
        "sensor_setup_s": round(setup_s, 3),
        "sensor_setup_cpu_s": round(setup_cpu_s, 3),
        "sensor_extra_rss_mb": round(peak - rss0, 1),
        "sensor_retained_rss_mb": round(retained, 1),
        "peak_is_high_water_mark": exact_peak,
        "mesh_pixels": seen,
        "ms_per_frame": round(1000.0 * float(np.median(frames)), 2),
    }
