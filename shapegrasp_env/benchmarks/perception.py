"""Perception speed: the whole pipeline on a synthetic table scene with several objects.

Reports wall-clock ``hz`` / ``ms_per_frame`` / per-stage ``stages`` (medians) and the
process CPU time per frame (``cpu_ms_per_frame``, ``cpu_hz``), which is what one core
achieves even when other jobs share the machine.

Renders one noisy depth frame of a table with a ball, an upright and a lying cylinder, a
box and a flat disk (``perception.synthetic.several_objects_scene``), then times
``PerceptionPipeline.detect`` on it, per stage. Set ``OMP_NUM_THREADS=1
OPENBLAS_NUM_THREADS=1`` for the single-core figure (the script sets them if unset, before
numpy is imported by the pipeline, but the dispatcher may already have imported numpy).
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


def run(args: argparse.Namespace) -> dict:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    import numpy as np

    from shapegrasp_env.config import from_yaml
    from shapegrasp_env.perception import CameraIntrinsics, PerceptionConfig, PerceptionPipeline
    from shapegrasp_env.perception.synthetic import (
        camera_on_sphere,
        render_depth,
        several_objects_scene,
    )

    if args.width < 32 or args.height < 24:
        raise ValueError(f"image too small: {args.width}x{args.height}")
    config = from_yaml(PerceptionConfig, args.config) if args.config else PerceptionConfig()
    intr = CameraIntrinsics.from_fov(args.width, args.height, 58.0, 45.0)
    T = camera_on_sphere((0.0, 0.0, 0.05), 0.85, 50.0, 200.0)
    depth = render_depth(several_objects_scene(), intr, T, np.random.default_rng(args.seed))
    pipe = PerceptionPipeline(config)
    for _ in range(args.warmup):
        pipe.detect(depth, intr, T)
    totals, cpu, stages = [], [], {}
    det = None
    for _ in range(args.frames):
        t0, c0 = time.perf_counter(), time.process_time()
        det = pipe.detect(depth, intr, T)
        totals.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
        for k, v in det.timings_ms.items():
            stages.setdefault(k, []).append(v)
    ms = statistics.median(totals)
    cpu_ms = statistics.median(cpu)
    return {
        "hz": 1000.0 / ms,
        "ms_per_frame": ms,
        # CPU time of this process per frame: what one core does when the machine is shared
        # (wall time above also counts the time the scheduler gave the core to others)
        "cpu_ms_per_frame": cpu_ms,
        "cpu_hz": 1000.0 / cpu_ms,
        "stages": {k: statistics.median(v) for k, v in stages.items() if k != "total"},
        "width": args.width,
        "height": args.height,
        "frames": args.frames,
        "pregrasps": len(det.pregrasps) if det else 0,
        "strategies": sorted({p.strategy for p in det.pregrasps}) if det else [],
        "threads": os.environ.get("OMP_NUM_THREADS"),
    }
