"""Perception inputs from files, and a detection as plain JSON-ready data.

What ``scripts/perceive.py`` reads from a user's sensor: a depth image (16-bit PNG in
millimetres, the common sensor format, or ``.npy`` in metres), pinhole intrinsics as
``fx,fy,cx,cy`` and an optional 4x4 ``world_T_camera`` text file (OpenCV convention). Every
reader raises ``FileNotFoundError`` or ``ValueError`` naming the file and what was wrong.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from shapegrasp_env.perception.camera import CameraIntrinsics
from shapegrasp_env.perception.pipeline import Detection
from shapegrasp_env.perception.pregrasp import PreGrasp

PNG_DEPTH_SCALE = 0.001  # m per unit of a 16-bit depth PNG (millimetres)
NPY_DEPTH_SCALE = 1.0  # m per unit of a .npy depth array (metres)
MIN_IMAGE_PX = 16  # smaller images hold no neighbourhood the normals window needs
_PNG_16BIT_MODES = ("I;16", "I;16B", "I;16L", "I")


def read_depth(path: str | Path, depth_scale: float | None = None) -> np.ndarray:
    """(H, W) float32 z-depth in metres, 0 = no reading, from a 16-bit PNG or a ``.npy``.

    ``depth_scale`` is metres per stored unit (default: 0.001 for PNG, 1 for ``.npy``).
    Non-finite values and zeros mean no reading; negative values are an error.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"depth file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".png":
        raw = _read_png16(path)
        scale = PNG_DEPTH_SCALE if depth_scale is None else depth_scale
    elif suffix == ".npy":
        raw = _read_npy(path)
        scale = NPY_DEPTH_SCALE if depth_scale is None else depth_scale
    else:
        raise ValueError(f"{path}: unsupported depth file type {suffix or '(none)'!r}; expected "
                         ".png (16-bit, millimetres) or .npy (metres)")
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"depth scale must be a positive number of metres per unit, got {scale}")
    if raw.shape[0] < MIN_IMAGE_PX or raw.shape[1] < MIN_IMAGE_PX:
        raise ValueError(f"{path}: depth image of {raw.shape[1]}x{raw.shape[0]} pixels is too "
                         f"small (at least {MIN_IMAGE_PX}x{MIN_IMAGE_PX})")
    depth = raw.astype(np.float64) * scale
    depth[~np.isfinite(depth)] = 0.0
    if (depth < 0).any():
        raise ValueError(f"{path}: {int((depth < 0).sum())} negative depth values "
                         "(use 0 or NaN for no reading)")
    return depth.astype(np.float32)


def _read_png16(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.load()
            mode, bits = img.mode, img.info.get("bits")
            array = np.asarray(img)
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"{path}: not a readable PNG image ({exc})") from exc
    if mode not in _PNG_16BIT_MODES or array.ndim != 2:
        raise ValueError(f"{path}: a depth PNG must be single-channel 16-bit (millimetres), got "
                         f"mode {mode!r} ({_describe_mode(mode)}); convert it or save .npy")
    if mode == "I" and (array.min() < 0 or array.max() > 65535 or bits == 32):
        raise ValueError(f"{path}: a depth PNG must hold 16-bit values, this one is 32-bit")
    return array.astype(np.uint16)


def _describe_mode(mode: str) -> str:
    return {"L": "8-bit grey", "LA": "8-bit grey with alpha", "P": "palette",
            "RGB": "colour", "RGBA": "colour with alpha", "1": "1-bit",
            "F": "32-bit float", "I;16": "16-bit"}.get(mode, "not 16-bit grey")


def _read_npy(path: Path) -> np.ndarray:
    try:
        array = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{path}: not a readable .npy array ({exc})") from exc
    if not isinstance(array, np.ndarray):
        raise ValueError(f"{path}: expected one array, got {type(array).__name__}")
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[..., 0]
    if array.ndim != 2:
        raise ValueError(f"{path}: a depth array must be (H, W), got shape {array.shape}")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise ValueError(f"{path}: a depth array must be float (metres) or integer, "
                         f"got dtype {array.dtype}")
    return array


def parse_intrinsics(text: str, width: int, height: int) -> CameraIntrinsics:
    """``"fx,fy,cx,cy"`` (pixels) as the intrinsics of a ``width`` x ``height`` image."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"intrinsics must be four numbers fx,fy,cx,cy (pixels), got {text!r}")
    fx, fy, cx, cy = values
    if fx <= 0 or fy <= 0:
        raise ValueError(f"focal lengths fx, fy must be positive pixels, got {fx}, {fy}")
    if not (0.0 <= cx <= width and 0.0 <= cy <= height):
        raise ValueError(f"principal point ({cx}, {cy}) lies outside the {width}x{height} "
                         "depth image (order: fx,fy,cx,cy)")
    return CameraIntrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height)


def read_pose(path: str | Path) -> np.ndarray:
    """The 4x4 ``world_T_camera`` (OpenCV convention) in a text file: 16 numbers, one row
    of four per line (``np.savetxt`` style; ``#`` comments allowed)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"pose file not found: {path}")
    try:
        T = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise ValueError(f"{path}: not a 4x4 matrix of numbers ({exc})") from exc
    if T.size == 16:
        T = T.reshape(4, 4)
    if T.shape != (4, 4):
        raise ValueError(f"{path}: world_T_camera must be a 4x4 matrix, got {T.shape[0]} rows "
                         f"of {T.shape[1] if T.ndim == 2 else 0} numbers")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{path}: world_T_camera holds non-finite values")
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=1e-9):
        raise ValueError(f"{path}: the last row of world_T_camera must be 0 0 0 1, got {T[3]}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise ValueError(f"{path}: the top-left 3x3 of world_T_camera is not a rotation matrix")
    return T


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return np.round(value.astype(np.float64), 6).tolist()
    if isinstance(value, (float, np.floating)):
        return round(float(value), 6)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def primitive_record(primitive: Any) -> dict[str, Any]:
    """A primitive dataclass as a plain dict (world frame; arrays as lists)."""
    return {key: _plain(value) for key, value in vars(primitive).items()}


def pregrasp_record(pg: PreGrasp, rank: int) -> dict[str, Any]:
    """One pre-grasp as JSON-ready data: its rank (1 = best), the contract's fields, then
    how it was scored."""
    return {
        "rank": rank,
        "strategy": pg.strategy,
        "score": _plain(pg.score),
        "preshape": pg.preshape,
        "pose": _plain(np.asarray(pg.pose)),
        "primitive": primitive_record(pg.primitive),
        "fit_score": _plain(pg.quality.score) if pg.quality is not None else None,
        "refined": bool(pg.refined),
        "accessibility": _plain(pg.accessibility),
        "collisions": int(pg.collisions),
        "segment_id": int(pg.segment_id),
    }


def detection_record(detection: Detection) -> dict[str, Any]:
    """Every pre-grasp (best first), the centroid candidate and the timings of a detection."""
    centroid = detection.centroid
    return {
        "pregrasps": [pregrasp_record(p, i) for i, p in enumerate(detection.pregrasps, 1)],
        "centroid": None if centroid is None else {
            "pose": _plain(np.asarray(centroid.pose)),
            "primitive": primitive_record(centroid.primitive),
        },
        "n_segments": int(detection.n_segments),
        "n_hypotheses": int(detection.n_hypotheses),
        "timings_ms": {k: round(float(v), 3) for k, v in detection.timings_ms.items()},
    }
