"""Where the wrist sensor looks from: the paper's five viewpoints, and getting the arm there.

Fig. 7 of the paper shows the sensor observing the object on the table from five perspectives
around and above it, from the robot's side of the table. We place them on a sphere around
the object centre: azimuths spread symmetrically about the direction from the object to the
robot, elevations from oblique to nearly overhead, 0.6-0.75 m away (inside the paper's
0.5-1.0 m and beyond the sensor's 0.5 m minimum range for objects up to ~0.2 m across).

Poses are ``world_T_camera`` in the OpenCV convention (z forward, y down), the camera's
x axis kept horizontal so the image is upright.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shapegrasp_env.sim.camera_frames import opencv_to_mujoco, pose_matrix


@dataclass(frozen=True)
class Viewpoint:
    """One viewpoint relative to the object: azimuth offset and elevation (deg), distance (m)."""

    azimuth_deg: float
    elevation_deg: float
    distance_m: float


# Our reading of Fig. 7: two oblique views from either side, two steeper ones, one near the top.
PAPER_VIEWPOINTS: tuple[Viewpoint, ...] = (
    Viewpoint(-50.0, 40.0, 0.75),
    Viewpoint(-25.0, 55.0, 0.65),
    Viewpoint(0.0, 75.0, 0.60),
    Viewpoint(25.0, 55.0, 0.65),
    Viewpoint(50.0, 40.0, 0.75),
)


def look_at(
    eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """OpenCV ``world_T_camera`` at ``eye`` looking at ``target``, image up along ``up``."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # OpenCV: x right = forward x up
    if np.linalg.norm(x) < 1e-6:  # looking along `up`: pick any horizontal x
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return pose_matrix(np.column_stack([x, y, z]), eye)


def paper_viewpoints(
    object_xyz: Sequence[float],
    robot_xy: Sequence[float] = (0.0, 0.0),
    viewpoints: Sequence[Viewpoint] = PAPER_VIEWPOINTS,
) -> list[np.ndarray]:
    """Five ``world_T_camera`` poses (OpenCV) looking at ``object_xyz`` from the robot's side."""
    target = np.asarray(object_xyz, dtype=np.float64)
    if target.shape != (3,):
        raise ValueError(f"object_xyz must be 3 numbers, got {object_xyz!r}")
    to_robot = np.asarray(robot_xy, dtype=np.float64) - target[:2]
    base_az = math.atan2(to_robot[1], to_robot[0]) if np.linalg.norm(to_robot) > 1e-9 else math.pi
    poses = []
    for vp in viewpoints:
        az, el = base_az + math.radians(vp.azimuth_deg), math.radians(vp.elevation_deg)
        offset = vp.distance_m * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        poses.append(look_at(target + offset, target))
    return poses


class UnreachableViewpoint(RuntimeError):
    """The arm cannot put the wrist sensor at the requested pose."""


def observe_from(
    scene, sensor, world_T_camera: np.ndarray, rng: np.random.Generator, tol_m: float = 0.01
):
    """Move the arm so the wrist camera is at ``world_T_camera``, then take a depth frame there.

    Inverse kinematics solves for the camera site/frame itself; the arm then moves there in
    simulation. Raises :class:`UnreachableViewpoint` when IK finds no solution, the motion
    fails, or the camera ends up more than ``tol_m`` from the asked position: the frame
    is never taken from a pose other than the one asked for without saying so.
    """
    from shapegrasp_env.sim import arm  # the robot side; imported here to keep this module light

    target_mj = opencv_to_mujoco(np.asarray(world_T_camera, dtype=np.float64))
    q = arm.solve_ik(scene, target_mj, site=sensor.camera_site)
    if q is None:
        raise UnreachableViewpoint(
            f"no IK solution puts the camera at {np.round(world_T_camera[:3, 3], 3)}"
        )
    if not arm.move_arm_to(scene, q):
        raise UnreachableViewpoint("the arm did not reach the IK solution for the viewpoint")
    frame = sensor.capture(scene.data, rng)
    err = float(np.linalg.norm(frame.world_T_camera[:3, 3] - np.asarray(world_T_camera)[:3, 3]))
    if err > tol_m:
        raise UnreachableViewpoint(
            f"camera ended {err * 1000:.0f} mm from the viewpoint (tolerance {tol_m * 1000:.0f} mm)"
        )
    return frame
