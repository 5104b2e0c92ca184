"""Perception speed: the whole pipeline on a synthetic table scene with several objects.

Reports wall-clock ``hz`` / ``ms_per_frame`` / per-stage ``stages`` (medians) and the
process CPU time per frame (``cpu_ms_per_frame``, ``cpu_hz``), which is what one core
achieves even when other jobs share the machine.

Renders one noisy depth frame of a table with a ball, an upright and a lying cylinder, a
box and a flat disk (``perception.synthetic.several_objects_scene``), then times
``PerceptionPipeline.detect`` on it, per stage. Set ``OMP_NUM_THREADS=1
OPENBLAS_NUM_THREADS=1`` for the single-core figure (the script sets them if unset, before
numpy is imported by the pipeline, but the dispatcher may already have imported numpy).

``env_frame_hz`` / ``env_frame_cpu_ms`` time, alternately with each whole-pipeline call, the
call the env makes for every frame it observes: ``detect(..., centroid=False)`` (the env takes
its centroid candidate from the viewpoint's last frame alone), so that the rate at which the
env keeps up with its 10 Hz sensor is measured, not inferred.

The floor, measured in the same run after each frame: one bare numpy pass that reads every
pixel the way the pipeline's first stage must (back-projection of the depth image to camera
points, into preallocated arrays): ``floor_ms_per_frame`` (thread CPU time) and
``floor_ratio`` = ``cpu_ms_per_frame / floor_ms_per_frame``. It is no bound the pipeline
could reach, but a fixed amount of per-pixel work timed beside it, so the ratio moves less
than the milliseconds when other jobs share the core; ``stages`` says where the time goes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--width", type=int, default=320, help="image width (px)")
    parser.add_argument("--height", type=int, default=240, help="image height (px)")
    parser.add_argument("--frames", type=int, default=30, help="timed repetitions")
    parser.add_argument("--warmup", type=int, default=3, help="untimed repetitions first")
    parser.add_argument("--config", default=None, help="perception YAML preset")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    parser.add_argument("--warm-start", action="store_true",
                        help="ransac.warm_start on: time a sequence of frames of the still "
                             "camera (new sensor noise each), each given the previous detection")


def run(args: argparse.Namespace) -> dict:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    import numpy as np

    from shapegrasp_env.config import from_yaml, replace
    from shapegrasp_env.perception import CameraIntrinsics, PerceptionConfig, PerceptionPipeline
    from shapegrasp_env.perception.synthetic import (
        camera_on_sphere,
        render_depth,
        several_objects_scene,
    )

    if args.width < 32 or args.height < 24:
        raise ValueError(f"image too small: {args.width}x{args.height}")
    config = from_yaml(PerceptionConfig, args.config) if args.config else PerceptionConfig()
    if args.warm_start:
        config = replace(config, {"ransac": {"warm_start": True}})
    intr = CameraIntrinsics.from_fov(args.width, args.height, 58.0, 45.0)
    T = camera_on_sphere((0.0, 0.0, 0.05), 0.85, 50.0, 200.0)
    depth = render_depth(several_objects_scene(), intr, T, np.random.default_rng(args.seed))
    pipe = PerceptionPipeline(config)
    sequence = [depth]
    if args.warm_start:  # the still camera's frames: the same scene, new noise each
        noise = np.random.default_rng(args.seed + 1)
        sequence += [render_depth(several_objects_scene(), intr, T, noise)
                     for _ in range(args.warmup + args.frames - 1)]
    det = None
    for k in range(args.warmup):
        det = pipe.detect(sequence[k % len(sequence)], intr, T, previous=det)
    floor = _BackProjection(intr)
    floor.run(depth)
    totals, cpu, floors, stages, env_totals, env_cpu = [], [], [], {}, [], []
    for k in range(args.frames):
        frame = sequence[(args.warmup + k) % len(sequence)]
        # the env's per-frame call first: no centroid stage (its centroid comes from the
        # viewpoint's last frame), the same previous detection
        t0, c0 = time.perf_counter(), time.process_time()
        pipe.detect(frame, intr, T, previous=det, centroid=False)
        env_totals.append((time.perf_counter() - t0) * 1e3)
        env_cpu.append((time.process_time() - c0) * 1e3)
        t0, c0 = time.perf_counter(), time.process_time()
        det = pipe.detect(frame, intr, T, previous=det)
        totals.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
        floors.append(floor.run(depth) * 1e3)
        for k, v in det.timings_ms.items():
            stages.setdefault(k, []).append(v)
    ms = statistics.median(totals)
    cpu_ms = statistics.median(cpu)
    floor_ms = statistics.median(floors)
    return {
        "hz": 1000.0 / ms,
        "ms_per_frame": ms,
        # CPU time of this process per frame: what one core does when the machine is shared
        # (wall time above also counts the time the scheduler gave the core to others)
        "cpu_ms_per_frame": cpu_ms,
        "cpu_hz": 1000.0 / cpu_ms,
        "stages": {k: statistics.median(v) for k, v in stages.items() if k != "total"},
        "floor_ms_per_frame": floor_ms,
        "floor_ratio": cpu_ms / floor_ms,
        # the same frames as the env processes them while it observes (detect without the
        # centroid stage), timed alternately with the whole pipeline above
        "env_frame_hz": 1000.0 / statistics.median(env_totals),
        "env_frame_cpu_ms": statistics.median(env_cpu),
        "env_frame_cpu_hz": 1000.0 / statistics.median(env_cpu),
        "width": args.width,
        "height": args.height,
        "frames": args.frames,
        "pregrasps": len(det.pregrasps) if det else 0,
        "strategies": sorted({p.strategy for p in det.pregrasps}) if det else [],
        "threads": os.environ.get("OMP_NUM_THREADS"),
        "warm_start": bool(args.warm_start),
    }


class _BackProjection:
    """The floor's work: camera points ``((u - cx) z / fx, (v - cy) z / fy, z)`` of every
    pixel and the valid mask, in arrays made once (one read of the frame, four writes)."""

    def __init__(self, intr) -> None:
        import numpy as np

        self.np = np
        self.x = ((np.arange(intr.width) - intr.cx) / intr.fx).astype(np.float32)[None, :]
        self.y = ((np.arange(intr.height) - intr.cy) / intr.fy).astype(np.float32)[:, None]
        shape = (intr.height, intr.width)
        self.points = np.empty((3, *shape), dtype=np.float32)
        self.valid = np.empty(shape, dtype=bool)

    def run(self, depth) -> float:
        """Back-project ``depth``; the thread CPU seconds it took."""
        np = self.np
        c0 = time.thread_time()
        np.multiply(depth, self.x, out=self.points[0])
        np.multiply(depth, self.y, out=self.points[1])
        np.copyto(self.points[2], depth)
        np.greater(depth, 0, out=self.valid)
        return time.thread_time() - c0
