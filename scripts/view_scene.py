#!/usr/bin/env python
"""Look at a scene: ``python scripts/view_scene.py --kind table [--object NAME] [--grasp]
[--snapshot out.png] [--camera overview]``.

Without ``--snapshot`` it opens MuJoCo's viewer; with it, it renders headless to a PNG
(MUJOCO_GL=egl unless set). ``--object cylinder`` / ``ball`` are demo primitives with a
scripted grasp; any named object (``soda_can``, ...), a generated one (``--procedural N``) or
a mesh of ``--objects-dir`` is placed, settled and observed as an episode does it, and
``--grasp`` then runs the best pre-grasp the perception proposes. ``--kind clutter`` shows
``--count`` objects (5, the paper's) or the comma-separated ``--object`` list.
"""

from __future__ import annotations

import argparse
import os
import sys

from shapegrasp_env.evaluation.arg_types import POSITIVE_INT, SEED, number_arg

PROG = "view_scene.py"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--kind", choices=("tripod", "table", "clutter"), default="table",
                   help="the scene: tripod, table or clutter (default table)")
    p.add_argument("--object", metavar="NAME",
                   help="cylinder or ball (demo primitives, default on tripod/table), none "
                   "(empty scene), or an object of the object set; clutter: a comma list")
    p.add_argument("--count", type=POSITIVE_INT, default=5,
                   help="clutter: number of objects drawn when --object is not given "
                   "(default 5, the paper's)")
    p.add_argument("--seed", type=SEED, default=0,
                   help="seed of the object draw, placement and sensor noise (default 0)")
    p.add_argument("--placement", choices=("upright", "lying", "random"),
                   help="how named objects are put down (default: the scenario's)")
    p.add_argument("--procedural", type=number_arg(int, 0), default=0, metavar="N",
                   help="object set: N generated objects instead of the named ones")
    p.add_argument("--procedural-seed", type=SEED, default=0,
                   help="seed of the generated objects (default 0)")
    p.add_argument("--objects-dir", metavar="DIR",
                   help="object set: every .obj/.stl mesh in DIR (see docs/objects.md)")
    p.add_argument("--grasp", action="store_true",
                   help="run a grasp trial first (short 0.5 s hold): the scripted demo grasp, "
                   "or the best pre-grasp of the perception")
    p.add_argument("--snapshot", metavar="PNG", help="render headless to this file")
    p.add_argument("--camera", default="overview",
                   help="camera of --snapshot (default overview; wrist_depth is the depth "
                   "sensor's); an unknown name lists the scene's cameras")
    p.add_argument("--width", type=POSITIVE_INT, default=960, help="snapshot width in pixels")
    p.add_argument("--height", type=POSITIVE_INT, default=720, help="snapshot height in pixels")
    return p


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.snapshot:
        os.environ.setdefault("MUJOCO_GL", "egl")
    from shapegrasp_env.sim import viewer

    names = [n.strip() for n in (args.object or "").split(",") if n.strip()]
    if args.kind != "clutter" and len(names) > 1:
        return _fail(f"--object takes one object on {args.kind}; a comma list is for clutter")
    env = None
    try:
        if _is_demo(args, names):
            scene, grasp = _demo(args.kind, names[0] if names else "cylinder")
        else:
            env, info, message = _episode(args, names)
            if env is None:
                return _fail(message)
            scene = env.unwrapped._scene
            print(f"{args.kind}: {', '.join(info['objects'])}")
            grasp = _perceived_grasp(env, info)
        if args.snapshot:
            viewer.check_camera(scene.model, args.camera)  # before a trial, not after
        if args.grasp:
            grasp()
        if args.snapshot:
            viewer.snapshot(scene, args.snapshot, args.camera, args.width, args.height)
            print(f"wrote {args.snapshot}")
        else:
            viewer.open_viewer(scene)
    except ValueError as exc:
        return _fail(str(exc))
    finally:
        if env is not None:
            env.close()
    return 0


def _is_demo(args: argparse.Namespace, names: list[str]) -> bool:
    """A demo primitive (or the empty scene) rather than an episode's objects."""
    if args.kind == "clutter":
        return names == ["none"]
    if not names:
        return not (args.procedural or args.objects_dir)
    return names[0] in ("cylinder", "ball", "none")


def _demo(kind: str, name: str):
    """The demo scene and its scripted grasp trial."""
    from shapegrasp_env.sim import viewer
    from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial

    scene, pose, preshape = viewer.demo_scene(kind, None if name == "none" else name)

    def grasp() -> None:
        if pose is None:
            raise ValueError("--grasp needs an object")
        out = run_grasp_trial(scene, pose, preshape, TrialConfig(hold_s=0.5),
                              scene.object_bodies[0])
        print(f"trial: success={out.success} reason={out.reason} lift={out.lift_height:.3f} m "
              f"sim={out.sim_time:.2f} s wall={out.wall_time:.3f} s")

    return scene, grasp


def _episode(args: argparse.Namespace, names: list[str]):
    """(env, reset info, "") of the episode's scene, or (None, None, error message)."""
    from shapegrasp_env.envs import view
    from shapegrasp_env.sim.viewer import DEMO_OBJECTS

    pool = dict(procedural=args.procedural, procedural_seed=args.procedural_seed,
                objects_dir=args.objects_dir)
    valid = view.pool_names(args.kind, **pool)
    unknown = [n for n in names if n not in valid]
    if unknown:
        demo = [] if args.procedural or args.objects_dir or args.kind == "clutter" else list(
            DEMO_OBJECTS)
        return None, None, (f"unknown object {', '.join(map(repr, unknown))}; choose from: "
                            f"{', '.join([*demo, 'none', *valid])}")
    env, info = view.episode_env(args.kind, names or None, args.seed, args.placement,
                                 args.count, **pool)
    return env, info, ""


def _perceived_grasp(env, info):
    """The trial of the perception's best pre-grasp in the episode."""
    from shapegrasp_env.envs import view

    def grasp() -> None:
        out = view.grasp_best(env, info)
        if out is None:
            print("trial: the perception proposed no pre-grasp from this viewpoint")
            return
        print(f"trial: {out['strategy']} {out['score']:.2f}: success={out['success']} "
              f"reason={out['reason']} lift={out['lift_height']:.3f} m "
              f"sim={out['sim_time']:.2f} s")

    return grasp


if __name__ == "__main__":
    sys.exit(main())
