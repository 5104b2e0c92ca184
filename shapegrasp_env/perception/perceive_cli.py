"""``scripts/perceive.py``: the paper's perception on one depth image from your own sensor.

    python scripts/perceive.py --depth frame.png --intrinsics 525,525,319.5,239.5 \\
        --pose world_T_camera.txt --out runs/perceive

Writes ``OUT/pregrasps.json`` (every pre-grasp, best first: strategy, score, preshape, pose,
primitive; the centroid candidate, the stage timings and the inputs used) and
``OUT/overlay.png`` (segments, fitted primitives and approach arrows over the depth image).

What the world frame is for: the support plane (the table) and the environment refinement
are found in the image itself, in the camera frame, so they need no pose. ``--pose`` gives
the world frame the pre-grasps are reported in and the direction of gravity, which must be
world -z: the hand's roll about its approach is chosen from it for sphere and disk
pre-grasps (hand x level, so the palm's short side stands up and less of the hand sweeps
into the table). Without ``--pose`` the world frame is the camera frame (x right, y down,
z forward) and that "up" is the camera's forward axis, so those rolls are not levelled.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shapegrasp_env.config import ConfigError, from_yaml, to_dict
from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.perception.io import (
    NPY_DEPTH_SCALE,
    PNG_DEPTH_SCALE,
    detection_record,
    parse_intrinsics,
    read_depth,
    read_pose,
)
from shapegrasp_env.perception.pipeline import PerceptionPipeline

PROG = "perceive.py"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--depth", required=True, metavar="FILE",
                   help="depth image: 16-bit single-channel PNG (millimetres unless "
                   "--depth-scale) or .npy (metres); 0 or NaN = no reading")
    p.add_argument("--intrinsics", required=True, metavar="FX,FY,CX,CY",
                   help="pinhole intrinsics of the depth image in pixels (OpenCV convention)")
    p.add_argument("--pose", metavar="FILE",
                   help="text file with the 4x4 world_T_camera (OpenCV camera, world z up); "
                   "default: identity, the camera frame is the world frame")
    p.add_argument("--depth-scale", type=float, metavar="M",
                   help=f"metres per stored unit (default {PNG_DEPTH_SCALE} for PNG, "
                   f"{NPY_DEPTH_SCALE:g} for .npy)")
    p.add_argument("--config", metavar="YAML",
                   help="perception preset (e.g. configs/perception.yaml); default: the "
                   "paper's values")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder for pregrasps.json and overlay.png")
    p.add_argument("--no-overlay", action="store_true", help="write pregrasps.json only")
    return p


def perceive(depth_file: str, intrinsics_text: str, out: str | Path,
             pose_file: str | None = None, depth_scale: float | None = None,
             config_file: str | None = None, overlay: bool = True) -> dict[str, Any]:
    """Read the inputs, run ``PerceptionPipeline.detect`` and write the outputs; returns
    what ``pregrasps.json`` holds. Bad inputs raise ValueError / FileNotFoundError."""
    config = PerceptionConfig() if config_file is None else from_yaml(PerceptionConfig,
                                                                      config_file)
    depth = read_depth(depth_file, depth_scale)
    h, w = depth.shape
    intrinsics = parse_intrinsics(intrinsics_text, w, h)
    world_T_camera = np.eye(4) if pose_file is None else read_pose(pose_file)
    t0 = time.perf_counter()
    detection = PerceptionPipeline(config).detect(depth, intrinsics, world_T_camera)
    wall_ms = (time.perf_counter() - t0) * 1e3
    valid = depth > 0
    record = detection_record(detection)
    record["inputs"] = {
        "depth": str(depth_file),
        "width": w,
        "height": h,
        "depth_scale": depth_scale if depth_scale is not None else (
            PNG_DEPTH_SCALE if Path(depth_file).suffix.lower() == ".png" else NPY_DEPTH_SCALE),
        "valid_pixels": int(valid.sum()),
        "depth_range_m": ([round(float(depth[valid].min()), 4), round(float(depth[valid].max()), 4)]
                          if valid.any() else None),
        "intrinsics": {"fx": intrinsics.fx, "fy": intrinsics.fy, "cx": intrinsics.cx,
                       "cy": intrinsics.cy},
        "pose": str(pose_file) if pose_file is not None else None,
        "world_T_camera": np.asarray(world_T_camera).tolist(),
        "perception_config": str(config_file) if config_file is not None else "defaults",
    }
    record["detect_wall_ms"] = round(wall_ms, 3)
    record["perception_config"] = to_dict(config)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "pregrasps.json").write_text(_compact_json(record) + "\n")
    if overlay:
        from shapegrasp_env.perception.overlay import draw_overlay

        draw_overlay(depth, intrinsics, world_T_camera, detection, out / "overlay.png",
                     title=f"{Path(depth_file).name}: {len(detection.pregrasps)} pre-grasps")
    return record


def _compact_json(record: dict[str, Any]) -> str:
    """Indented JSON with every list of numbers on one line (4x4 poses as four rows)."""
    text = json.dumps(record, indent=1)
    return re.sub(r"\[\s+([-+0-9.eE,\s]+?)\s+\]",
                  lambda m: "[" + " ".join(m.group(1).split()) + "]", text)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        record = perceive(args.depth, args.intrinsics, args.out, args.pose, args.depth_scale,
                          args.config, overlay=not args.no_overlay)
    except (ValueError, FileNotFoundError, ConfigError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    pgs = record["pregrasps"]
    best = (f"; best: {pgs[0]['strategy']} {pgs[0]['score']:.2f}" if pgs else "")
    note = "" if args.pose else " (no --pose: poses are in the camera frame)"
    outputs = "pregrasps.json" + ("" if args.no_overlay else ", overlay.png")
    print(f"{len(pgs)} pre-grasps{best}{note} -> {args.out}/{{{outputs}}}")
    return 0
