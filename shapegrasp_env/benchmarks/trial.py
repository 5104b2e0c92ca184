"""Whole grasp trial (approach, close, lift, 10 s hold) wall time versus simulated time.

Runs the hand-placed side grasp of an upright cylinder on the table ``--repeats`` times (a
fresh scene each time, single thread) and reports the median: ``wall_s`` per trial,
``sim_s`` simulated per trial, ``realtime_factor`` = sim_s / wall_s, and the same from the
thread's CPU time (``cpu_s``, ``cpu_realtime_factor``), which a busy machine inflates less.
"""

from __future__ import annotations

import argparse
import statistics
import time

from shapegrasp_env.sim.hand_frame import hand_pose
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.scene import OBJECT_SITE_XY, TABLE_TOP_Z, PlacedObject, build_scene
from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="trials to time (median reported)")
    parser.add_argument("--hold-s", type=float, default=10.0, help="hold time of each trial")


def run(args: argparse.Namespace) -> dict:
    if args.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {args.repeats}")
    x, y = OBJECT_SITE_XY
    z = TABLE_TOP_Z + 0.08
    cylinder = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)
    pose = hand_pose((x - 0.05, y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    walls, cpus, sims, successes = [], [], [], 0
    for _ in range(args.repeats):
        scene = build_scene("table", [PlacedObject(cylinder, (x, y, z))])
        cpu0 = time.thread_time()
        out = run_grasp_trial(scene, pose, "cylindrical", TrialConfig(hold_s=args.hold_s))
        cpus.append(time.thread_time() - cpu0)
        walls.append(out.wall_time)
        sims.append(out.sim_time)
        successes += out.success
    wall, sim, cpu = statistics.median(walls), statistics.median(sims), statistics.median(cpus)
    # cpu_s (this thread's CPU time) shows the one-core cost when the machine is shared
    return {"wall_s": wall, "sim_s": sim, "realtime_factor": sim / wall, "cpu_s": cpu,
            "cpu_realtime_factor": sim / cpu, "repeats": args.repeats, "successes": successes}
