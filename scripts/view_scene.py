#!/usr/bin/env python
"""Look at a scene: ``python scripts/view_scene.py --kind table [--object cylinder] [--grasp]
[--snapshot out.png] [--camera overview|wrist_depth]``.

Without ``--snapshot`` it opens MuJoCo's viewer; with it, it renders headless to a PNG
(MUJOCO_GL=egl unless set). ``--grasp`` first runs the demo grasp trial (short hold) so the
picture shows the object lifted in the hand.
"""

from __future__ import annotations

import argparse
import os
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=("tripod", "table", "clutter"), default="table")
    parser.add_argument("--object", choices=("cylinder", "ball", "none"), default="cylinder")
    parser.add_argument("--grasp", action="store_true", help="run the demo grasp trial first")
    parser.add_argument("--snapshot", metavar="PNG", help="render headless to this file")
    parser.add_argument("--camera", default="overview")
    parser.add_argument("--width", type=int, default=960)
    parser.add_argument("--height", type=int, default=720)
    args = parser.parse_args(argv)
    if args.snapshot:
        os.environ.setdefault("MUJOCO_GL", "egl")

    from shapegrasp_env.sim import viewer
    from shapegrasp_env.sim.hand_frame import hand_pose
    from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
    from shapegrasp_env.sim.scene import (
        OBJECT_SITE_XY,
        TABLE_TOP_Z,
        TRIPOD_TOP_Z,
        PlacedObject,
        build_scene,
    )
    from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial

    x, y = OBJECT_SITE_XY
    top = TRIPOD_TOP_Z if args.kind == "tripod" else TABLE_TOP_Z
    objects, pose, preshape = [], None, "cylindrical"
    if args.object == "cylinder":
        spec = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)
        objects.append(PlacedObject(spec, (x, y, top + 0.08)))
        pose = hand_pose((x - 0.05, y, top + 0.08), approach=(1, 0, 0), y_axis=(0, 0, 1))
    elif args.object == "ball":
        spec = ObjectSpec("ball", (GeomSpec("sphere", (0.06,)),), mass=0.2)
        objects.append(PlacedObject(spec, (x, y, top + 0.06)))
        pose = hand_pose((x, y, top + 0.125), approach=(0, 0, -1), y_axis=(0, -1, 0))
        preshape = "spherical"
    if args.kind == "clutter" and args.object != "none":
        box = ObjectSpec("box", (GeomSpec("box", (0.03, 0.04, 0.05)),), mass=0.3,
                         rgba=(0.2, 0.5, 0.8, 1.0))
        objects.append(PlacedObject(box, (x + 0.15, y - 0.1, top + 0.05)))
    scene = build_scene(args.kind, objects)
    if args.grasp:
        if pose is None:
            parser.error("--grasp needs an --object")
        out = run_grasp_trial(scene, pose, preshape, TrialConfig(hold_s=0.5), objects[0].spec.name)
        print(f"trial: success={out.success} reason={out.reason} lift={out.lift_height:.3f} m "
              f"sim={out.sim_time:.2f} s wall={out.wall_time:.3f} s")
    if args.snapshot:
        viewer.snapshot(scene, args.snapshot, args.camera, args.width, args.height)
        print(f"wrote {args.snapshot}")
    else:
        viewer.open_viewer(scene)
    return 0


if __name__ == "__main__":
    sys.exit(main())
