"""Whole grasp trial (approach, close, lift, 10 s hold) wall time versus simulated time.

Runs the hand-placed side grasp of an upright cylinder on the table ``--repeats`` times (a
fresh scene each time, single thread) and reports the median: ``wall_s`` per trial,
``sim_s`` simulated per trial and ``realtime_factor`` = sim_s / wall_s.
"""

from __future__ import annotations

import argparse
import statistics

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
    walls, sims, successes = [], [], 0
    for _ in range(args.repeats):
        scene = build_scene("table", [PlacedObject(cylinder, (x, y, z))])
        out = run_grasp_trial(scene, pose, "cylindrical", TrialConfig(hold_s=args.hold_s))
        walls.append(out.wall_time)
        sims.append(out.sim_time)
        successes += out.success
    wall, sim = statistics.median(walls), statistics.median(sims)
    return {"wall_s": wall, "sim_s": sim, "realtime_factor": sim / wall,
            "repeats": args.repeats, "successes": successes}
