"""Synthetic depth frames with known truth for the perception tests.

The ray caster and the Kinect-like noise model live in ``shapegrasp_env.perception.synthetic``
(the benchmark uses them too); this module adds the single-object table scenes of the
issue's checks, each with its ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shapegrasp_env.perception import CameraIntrinsics
from shapegrasp_env.perception.synthetic import (  # noqa: F401  (re-exported for the tests)
    Box,
    Cylinder,
    Plane,
    SensorNoise,
    Sphere,
    camera_on_sphere,
    disk,
    look_at,
    render_depth,
    table_scene,
)

INTRINSICS = CameraIntrinsics.from_fov(320, 240, 58.0, 45.0)  # Xtion at the paper's 320x240


@dataclass(frozen=True)
class Truth:
    """What a scene's object is (world frame)."""

    kind: str  # sphere | cylinder | box | disk
    center: np.ndarray  # sphere/cylinder: centre; box: top-face centre; disk: top-face centre
    radius: float = 0.0
    axis: np.ndarray | None = None  # cylinder axis / box or disk face normal
    face_size: tuple[float, float] | None = None  # box top face (sorted)
    box_size: tuple[float, float, float] | None = None  # full box, axis-aligned, centre below


def object_scene(name: str) -> tuple[list, Truth]:
    """One object on a table at the origin: ball, upright, lying, box or disk."""
    table = table_scene()
    if name == "ball":
        return [table, Sphere((0, 0, 0.04), 0.04)], Truth("sphere", np.array([0, 0, 0.04]), 0.04)
    if name == "upright":
        return ([table, Cylinder((0, 0, 0.08), (0, 0, 1), 0.035, 0.16)],
                Truth("cylinder", np.array([0, 0, 0.08]), 0.035, np.array([0, 0, 1.0])))
    if name == "lying":
        return ([table, Cylinder((0, 0, 0.03), (1, 0, 0), 0.03, 0.18)],
                Truth("cylinder", np.array([0, 0, 0.03]), 0.03, np.array([1.0, 0, 0])))
    if name == "box":
        rot = tuple(map(tuple, np.eye(3)))
        return ([table, Box((0, 0, 0.05), rot, (0.06, 0.1, 0.1))],
                Truth("box", np.array([0, 0, 0.1]), axis=np.array([0, 0, 1.0]),
                      face_size=(0.06, 0.1), box_size=(0.06, 0.1, 0.1)))
    if name == "disk":
        return ([table, disk((0, 0, 0.008), (0, 0, 1), 0.06, 0.016)],
                Truth("disk", np.array([0, 0, 0.016]), 0.06, np.array([0, 0, 1.0])))
    raise ValueError(f"unknown scene {name!r}")


def frame(name: str, distance: float, elevation_deg: float, azimuth_deg: float, seed: int = 0):
    """(depth, world_T_camera, truth) of a noisy view of ``object_scene(name)``."""
    shapes, truth = object_scene(name)
    T = camera_on_sphere(truth.center, distance, elevation_deg, azimuth_deg)
    depth = render_depth(shapes, INTRINSICS, T, np.random.default_rng(seed))
    return depth, T, truth


def ray_miss(point: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> float:
    """Distance of ``point`` from the ray (line) through ``origin`` along unit ``direction``."""
    return float(np.linalg.norm(np.cross(np.asarray(point) - origin, direction)))


def axis_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two undirected axes."""
    c = abs(float(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(min(1.0, c))))


def matches(primitive, truth: Truth) -> dict[str, bool]:
    """The issue's tolerances, one flag each (for the object kind of ``truth``)."""
    out = {"kind": primitive.kind == truth.kind}
    if not out["kind"]:
        return out
    if truth.kind in ("sphere", "cylinder", "disk"):
        r = primitive.radius
        out["radius"] = abs(r - truth.radius) <= min(0.15 * truth.radius, 0.01)
    if truth.kind == "cylinder":
        out["axis"] = axis_angle_deg(primitive.axis, truth.axis) <= 15.0
    if truth.kind == "box":
        # the seen face may be any of the box's faces: compare with the one it is closest to
        size3 = np.asarray(truth.box_size)
        centre = truth.center - np.array([0, 0, size3[2] / 2])
        best = None
        for k in range(3):
            for sign in (1.0, -1.0):
                n = np.zeros(3)
                n[k] = sign
                face_c = centre + n * size3[k] / 2
                dist = float(np.linalg.norm(primitive.center - face_c))
                if best is None or dist < best[0]:
                    best = (dist, n, face_c, sorted(np.delete(size3, k)))
        _, n, face_c, face = best
        size = sorted(primitive.size[:2])
        out["face"] = all(abs(s - t) <= 0.2 * t for s, t in zip(size, face, strict=True))
        out["axis"] = axis_angle_deg(primitive.normal, n) <= 15.0
        out["center"] = float(np.linalg.norm(primitive.center - face_c)) <= 0.02
        return out
    if truth.kind == "disk":
        out["axis"] = axis_angle_deg(primitive.normal, truth.axis) <= 15.0
    out["center"] = float(np.linalg.norm(primitive.center - truth.center)) <= 0.02
    return out
