#!/usr/bin/env python
"""Record one seeded episode as a video: the viewpoints (the arm moving there and observing),
the chosen pre-grasp drawn in the scene (yellow arrow from the intermediate pose, hand x/y
axes, palm disk), the approach, the fingers closing, the lift and the hold, captioned with the
object, the strategy, its score and the outcome.

    MUJOCO_GL=egl python scripts/record_episode.py --scenario table --object soda_can \\
        --placement upright --seed 0 --policy descriptor --out grasp.mp4

Frames are rendered every 1/--fps s of simulated time (the env's ``rgb_array_list`` mode) and
played at --fps x --speed; the last frame is held for a second. ``.mp4`` needs the ``video``
extra (imageio, imageio-ffmpeg); ``.gif`` is written with Pillow.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

SCENARIOS = ("tripod", "table", "clutter")
END_HOLD_S = 1.0
"""Seconds of video the last frame is held for, so the outcome can be read."""


def build_parser() -> argparse.ArgumentParser:
    from policies import POLICY_NAMES

    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--scenario", default="table", help=f"one of {', '.join(SCENARIOS)}")
    p.add_argument("--object", help="object name (clutter: comma-separated names); default: "
                   "drawn from the seed")
    p.add_argument("--placement", default="random",
                   help="random, upright or lying (default: random)")
    p.add_argument("--viewpoint", type=int, default=0, help="starting viewpoint (0-4)")
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    p.add_argument("--policy", default="descriptor", help=f"one of {', '.join(POLICY_NAMES)}")
    p.add_argument("--model", help="learned policy .zip (default: the shipped selector)")
    p.add_argument("--fps", type=float, default=10.0,
                   help="frames per second of simulated time (default 10)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="playback speed: the video runs at fps x speed (default 1, real time)")
    p.add_argument("--width", type=int, default=640, help="frame width in pixels")
    p.add_argument("--height", type=int, default=480, help="frame height in pixels")
    p.add_argument("--camera", default="side", help="side (default) or overview")
    p.add_argument("--hold-s", type=float, default=None,
                   help="hold time after the lift (default: the protocol's 10 s)")
    p.add_argument("--fast", action="store_true",
                   help="the learning configuration (0.6 s observation per viewpoint)")
    p.add_argument("--max-steps", type=int, default=20, help="stop after this many env steps")
    p.add_argument("--out", required=True, help="output video, .mp4 or .gif")
    return p


def check_args(args: argparse.Namespace) -> str | None:
    """The first usage error in ``args`` as a message, or None."""
    from policies import POLICY_NAMES
    from shapegrasp_env.envs.recording import CAMERAS

    if args.scenario not in SCENARIOS:
        return f"unknown scenario {args.scenario!r}; choose from {', '.join(SCENARIOS)}"
    if args.policy not in POLICY_NAMES:
        return f"unknown policy {args.policy!r}; choose from {', '.join(POLICY_NAMES)}"
    if args.model and args.policy != "learned":
        return f"--model is only for the learned policy, not {args.policy!r}"
    if args.placement not in ("random", "upright", "lying"):
        return f"unknown placement {args.placement!r}; choose from random, upright, lying"
    if args.camera not in CAMERAS:
        return f"unknown camera {args.camera!r}; choose from {', '.join(CAMERAS)}"
    if Path(args.out).suffix.lower() not in (".mp4", ".gif"):
        return f"--out must end in .mp4 or .gif, got {args.out!r}"
    if not (args.fps > 0 and args.speed > 0):
        return "--fps and --speed must be positive"
    if args.width < 16 or args.height < 16 or args.width % 2 or args.height % 2:
        return f"--width and --height must be even and >= 16, got {args.width}x{args.height}"
    if args.hold_s is not None and args.hold_s < 0:
        return f"--hold-s must be >= 0, got {args.hold_s}"
    if args.object is not None:
        from shapegrasp_env.sim.objects import named_objects

        known = named_objects()
        for name in args.object.split(","):
            if name not in known:
                return f"unknown object {name!r}; choose from {', '.join(sorted(known))}"
        if args.scenario != "clutter" and "," in args.object:
            return f"--object takes one name in the {args.scenario} scenario"
    return None


def record(args: argparse.Namespace) -> tuple[list, dict]:
    """Run the episode; return its captioned frames and a summary of the last grasp."""
    import gymnasium as gym

    import shapegrasp_env  # noqa: F401
    from policies import make_policy
    from shapegrasp_env.envs.recording import caption

    overrides = {} if args.hold_s is None else {"hold_s": args.hold_s}
    env = gym.make(
        f"ShapeGrasp-{args.scenario.capitalize()}-v0",
        render_mode="rgb_array_list",
        render_fps=args.fps,
        render_camera=args.camera,
        render_width=args.width,
        render_height=args.height,
        fast=args.fast,
        **overrides,
    )
    try:
        policy = make_policy(args.policy, env, model_path=args.model)
        options = {"placement": args.placement, "viewpoint": args.viewpoint}
        if args.object is not None:
            names = args.object.split(",")
            options["object"] = names if args.scenario == "clutter" else names[0]
        obs, info = env.reset(seed=args.seed, options=options)
        objects = ", ".join(info["objects"])
        steps = [(env.unwrapped.recorded_frames(), None)]
        outcome = None
        for _ in range(args.max_steps):
            action, _ = policy.predict(obs, action_masks=env.unwrapped.action_masks())
            obs, _, terminated, truncated, info = env.step(action)
            step_outcome = info.get("outcome")
            outcome = step_outcome or outcome
            steps.append((env.unwrapped.recorded_frames(), step_outcome))
            if terminated or truncated:
                break
    finally:
        env.close()
    hold = "10 s" if args.hold_s is None else f"{args.hold_s:g} s (shortened)"
    speed = "" if args.speed == 1 else f", {args.speed:g}x speed"
    header = f"{args.scenario}: {objects} ({args.placement}), seed {args.seed}, {args.policy}"
    images = []
    for frames, step_outcome in steps:
        result = _describe(step_outcome, hold) if step_outcome else "perceiving"
        for frame in frames:
            lines = [header, result, f"t = {frame.sim_time:5.1f} s  {frame.phase}{speed}"]
            images.append(caption(frame.image, lines))
    summary = {"objects": objects, "outcome": outcome, "frames": len(images)}
    return images, summary


def _describe(outcome: dict, hold: str) -> str:
    if outcome.get("invalid_action"):
        return "empty slot chosen: failed"
    head = f"{outcome['strategy']} grasp, score {outcome['score']:.2f}"
    if outcome["success"]:
        return f"{head}: success (lifted {100 * outcome['lift_height']:.0f} cm, held {hold})"
    return f"{head}: failed ({outcome['reason']})"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    error = check_args(args)
    if error is not None:
        print(f"record_episode.py: error: {error}", file=sys.stderr)
        return 2
    from shapegrasp_env.envs.recording import write_video

    try:
        images, summary = record(args)
        if not images:
            raise RuntimeError("the episode produced no frames")
        video_fps = args.fps * args.speed
        images += [images[-1]] * round(END_HOLD_S * video_fps)
        path = write_video(args.out, images, video_fps)
    except (ValueError, RuntimeError, FileNotFoundError, ImportError) as exc:
        print(f"record_episode.py: error: {exc}", file=sys.stderr)
        return 1
    outcome = summary["outcome"]
    result = "no grasp attempted" if outcome is None else (
        "success" if outcome["success"] else f"failed ({outcome['reason']})")
    print(f"{summary['objects']}: {result}; {summary['frames']} frames -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
