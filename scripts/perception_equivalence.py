#!/usr/bin/env python
"""Check that a perception change (speed work, refactoring) leaves its output unchanged.

    python scripts/perception_equivalence.py record   --frames runs/equiv/frames.pkl
    python scripts/perception_equivalence.py snapshot --frames runs/equiv/frames.pkl \\
        --out runs/equiv/before.pkl
    ... change the code ...
    python scripts/perception_equivalence.py compare  --frames runs/equiv/frames.pkl \\
        --snapshot runs/equiv/before.pkl

``record`` keeps every depth frame the pipeline sees during seeded resets of the three
environments (fast configuration) plus synthetic table scenes at 320x240 and 640x480
(``--synthetic-only`` skips the simulator). ``snapshot`` runs ``detect`` on each frame with a
generator seeded by the frame's index and stores what an episode depends on: every pre-grasp
(strategy, preshape, score, pose, refinement and accessibility terms, segment), every
hypothesis, the centroid candidate, the segment count and the generator's state afterwards.
``compare`` reruns that and reports, per frame, the largest difference; it exits 1 when any
frame differs. Floats are compared exactly: identical output on the same machine is what
keeps seeded results (the README's tables) reproducible. Another CPU or BLAS build can differ
in the last bits, so record and snapshot on the machine that compares.
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from shapegrasp_env.perception import CameraIntrinsics, PerceptionPipeline  # noqa: E402
from shapegrasp_env.perception.synthetic import (  # noqa: E402
    camera_on_sphere,
    render_depth,
    several_objects_scene,
)

ENV_RESETS = (("ShapeGrasp-Table-v0", 30), ("ShapeGrasp-Tripod-v0", 10),
              ("ShapeGrasp-Clutter-v0", 10))

Frame = tuple[np.ndarray, CameraIntrinsics, np.ndarray]  # depth, intrinsics, world_T_camera


def synthetic_frames(seed: int = 5) -> list[Frame]:
    """The benchmark's table scene from six viewpoints, at 320x240 and 640x480."""
    rng = np.random.default_rng(seed)
    frames = []
    for width, height in ((320, 240), (640, 480)):
        intrinsics = CameraIntrinsics.from_fov(width, height, 58.0, 45.0)
        for k in range(6):
            T = camera_on_sphere((0.0, 0.0, 0.05), 0.6 + 0.08 * k, 35 + 8 * k, 40 * k)
            frames.append((render_depth(several_objects_scene(), intrinsics, T, rng),
                           intrinsics, T))
    return frames


def simulator_frames(resets: tuple[tuple[str, int], ...] = ENV_RESETS) -> list[Frame]:
    """Every frame ``detect`` receives during seeded resets (seeds 100, 101, ...)."""
    import gymnasium as gym

    import shapegrasp_env  # noqa: F401  (registers the ids)

    frames: list[Frame] = []
    original = PerceptionPipeline.detect

    def recording(self, depth, intrinsics, world_T_camera, rng=None):
        frames.append((np.array(depth), intrinsics, np.array(world_T_camera)))
        return original(self, depth, intrinsics, world_T_camera, rng)

    PerceptionPipeline.detect = recording
    try:
        for env_id, n in resets:
            env = gym.make(env_id, fast=True)
            for seed in range(n):
                env.reset(seed=100 + seed)
            env.close()
    finally:
        PerceptionPipeline.detect = original
    return frames


def snapshot(frames: list[Frame]) -> list[dict]:
    """What each frame's detection gives, with its generator seeded by the frame index."""
    pipeline = PerceptionPipeline()
    out = []
    for i, (depth, intrinsics, T) in enumerate(frames):
        rng = np.random.default_rng(i)
        det = pipeline.detect(depth, intrinsics, T, rng=rng)
        out.append({
            "n_segments": det.n_segments,
            "rng_state": rng.bit_generator.state["state"],
            "pregrasps": [(p.strategy, p.preshape, p.score, p.pose, p.g_points, p.g_maxpoints,
                           p.e_surface, p.region_coords, p.collisions, p.accessibility,
                           p.refined, p.segment_id) for p in det.pregrasps],
            "hypotheses": [(h.primitive.kind, h.primitive.center, h.quality.score)
                           for h in det.hypotheses],
            "centroid": None if det.centroid is None else det.centroid.pose,
        })
    return out


def difference(a, b) -> float:
    """Largest absolute difference of two nested results; inf where their structure (or a
    string, bool, count or None) differs."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if a is None or b is None or np.shape(a) != np.shape(b):
            return math.inf
        a, b = np.asarray(a, float), np.asarray(b, float)
        return float(np.max(np.abs(a - b))) if a.size else 0.0
    if isinstance(a, (list, tuple)):
        if not isinstance(b, (list, tuple)) or len(a) != len(b):
            return math.inf
        return max((difference(x, y) for x, y in zip(a, b, strict=True)), default=0.0)
    if isinstance(a, dict):
        if not isinstance(b, dict) or a.keys() != b.keys():
            return math.inf
        return max((difference(a[k], b[k]) for k in a), default=0.0)
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b)
    return 0.0 if a == b else math.inf


def compare(frames: list[Frame], before: list[dict]) -> list[tuple[int, float]]:
    """(frame index, largest difference) of every frame whose detection changed."""
    if len(frames) != len(before):
        raise ValueError(f"snapshot has {len(before)} frames, the frame file {len(frames)}")
    after = snapshot(frames)
    return [(i, d) for i, (a, b) in enumerate(zip(before, after, strict=True))
            if (d := difference(a, b)) > 0.0]


def _load(path: str):
    with open(path, "rb") as f:
        return pickle.load(f)


def _dump(obj, path: str) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        pickle.dump(obj, f)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="collect the frames")
    rec.add_argument("--frames", required=True, help="output file (pickle)")
    rec.add_argument("--synthetic-only", action="store_true", help="no simulator frames")
    snap = sub.add_parser("snapshot", help="store the current code's detections")
    snap.add_argument("--frames", required=True, help="frame file written by record")
    snap.add_argument("--out", required=True, help="output file of the detections (pickle)")
    cmp_ = sub.add_parser("compare", help="rerun and compare with a snapshot")
    cmp_.add_argument("--frames", required=True, help="frame file written by record")
    cmp_.add_argument("--snapshot", required=True,
                      help="detections written by snapshot before the change")
    args = parser.parse_args(argv)

    if args.command == "record":
        frames = ([] if args.synthetic_only else simulator_frames()) + synthetic_frames()
        _dump(frames, args.frames)
        print(f"{len(frames)} frames -> {args.frames}")
        return 0
    frames = _load(args.frames)
    if args.command == "snapshot":
        _dump(snapshot(frames), args.out)
        print(f"{len(frames)} detections -> {args.out}")
        return 0
    changed = compare(frames, _load(args.snapshot))
    print(f"{len(frames)} frames, {len(changed)} with a different detection")
    for i, d in changed[:20]:
        print(f"  frame {i}: largest difference {d:.3g}")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
