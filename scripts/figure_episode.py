#!/usr/bin/env python
"""One seeded table episode as a picture: the wrist depth frame with its candidate pre-grasps,
and the scene before closing and after the lift and hold.

    MUJOCO_GL=egl python scripts/figure_episode.py --object soda_can --seed 0 \
        --out episode.png

Default output: runs/figures/episode_<object>_seed<seed>.png.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import shapegrasp_env  # noqa: E402,F401
from shapegrasp_env.envs.candidates import STRATEGIES  # noqa: E402
from shapegrasp_env.sim import hand as hand_mod  # noqa: E402
from shapegrasp_env.sim.objects import named_objects  # noqa: E402

PROG = "figure_episode.py"

COLOURS = dict(
    zip(STRATEGIES, ("tab:blue", "tab:red", "tab:green", "tab:purple", "gold"), strict=True)
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--scenario", choices=("tripod", "table"), default="table",
                   help="the scene (default table)")
    p.add_argument("--object", default="soda_can",
                   help="a named object (docs/objects.md; default soda_can)")
    p.add_argument("--placement", choices=("upright", "lying", "random"), default="upright",
                   help="how the object is put down (default upright)")
    p.add_argument("--viewpoint", type=int, default=0,
                   help="index of the first of the paper's viewpoints, 0-4 (default 0)")
    p.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    p.add_argument("--out", metavar="PNG",
                   help="output file (default runs/figures/episode_<object>_seed<seed>.png)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    names = sorted(named_objects())
    if args.object not in names:
        print(f"{PROG}: error: unknown object {args.object!r}; choose from: "
              f"{', '.join(names)}", file=sys.stderr)
        return 2
    out = args.out or os.path.join("runs", "figures",
                                   f"episode_{args.object}_seed{args.seed}.png")
    env = gym.make(
        f"ShapeGrasp-{args.scenario.capitalize()}-v0",
        render_mode="rgb_array",
        render_width=480,
        render_height=360,
    )
    try:
        return _figure(env, args, out)
    except ValueError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        env.close()


def _figure(env: gym.Env, args: argparse.Namespace, out: str) -> int:
    """Run the episode and draw it."""
    obs, info = env.reset(
        seed=args.seed,
        options={"object": args.object, "placement": args.placement, "viewpoint": args.viewpoint},
    )
    frame = env.unwrapped._frame  # the pose and intrinsics of the observation's depth image
    filled = [c for c in info["candidates"] if c is not None]
    best = max(
        (c for c in filled if c["strategy"] != "centroid"), key=lambda c: c["score"], default=None
    )
    action = best["slot"] if best is not None else env.action_space.n - 1

    # Snapshot the scene when the fingers start closing, by wrapping the hand's close command.
    before: list[np.ndarray] = []
    start_close = hand_mod.HandController.start_close

    def start_close_and_snap(self) -> None:
        before.append(env.render())
        start_close(self)

    hand_mod.HandController.start_close = start_close_and_snap
    try:
        _, reward, _, _, step_info = env.step(action)
    finally:
        hand_mod.HandController.start_close = start_close
    after = env.render()
    outcome = step_info.get("outcome", {})

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    depth = np.where(obs["depth"] > 0, obs["depth"], np.nan)
    axes[0].imshow(depth, cmap="viridis")
    K = frame.intrinsics.matrix
    cam_T_world = np.linalg.inv(frame.world_T_camera)
    for cand in filled:
        p = cam_T_world @ np.append(np.asarray(cand["pose"])[:3, 3], 1.0)
        if p[2] <= 0:
            continue
        u, v, _ = K @ (p[:3] / p[2])
        axes[0].plot(
            u,
            v,
            "o",
            color=COLOURS[cand["strategy"]],
            ms=4 + 8 * cand["score"],
            mfc="none",
            mew=2,
            label=f"{cand['strategy']} {cand['score']:.2f}",
        )
    axes[0].legend(fontsize=7, loc="lower right")
    axes[0].set_title(f"wrist depth, viewpoint {info['viewpoint']}: candidate palm positions")
    axes[1].imshow(before[0] if before else np.zeros_like(after))
    axes[1].set_title(f"closing starts ({best['strategy'] if best else 'no grasp'})")
    axes[2].imshow(after)
    result = "held after lift + 10 s" if reward else f"failed: {outcome.get('reason')}"
    axes[2].set_title(f"after the trial: {result}")
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"{args.scenario}, {args.object}, seed {args.seed}")
    fig.tight_layout()
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    print(f"{args.object}: {result}; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
