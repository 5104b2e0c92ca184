"""Where the wrist sensor looks from: the paper's five viewpoints, and getting the arm there.

Fig. 7 of the paper shows the sensor observing the object on the table from five perspectives
around and above it, from the robot's side of the table. We place them on a sphere around
the object centre: azimuths spread symmetrically about the direction from the object to the
robot, elevations from oblique to nearly overhead, 0.6-0.65 m away (inside the paper's
0.5-1.0 m and beyond the sensor's 0.5 m minimum range for objects up to ~0.2 m across).

Poses are ``world_T_camera`` in the OpenCV convention (z forward, y down), the camera's
x axis kept horizontal so the image is upright.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from shapegrasp_env.sim.camera_frames import opencv_to_mujoco, pose_matrix


@dataclass(frozen=True)
class Viewpoint:
    """One viewpoint relative to the object: azimuth offset and elevation (deg), distance (m)."""

    azimuth_deg: float
    elevation_deg: float
    distance_m: float


# Our reading of Fig. 7: two oblique views from either side, two steeper ones, one near the
# top. Distances are at the near end of the paper's 0.5-1.0 m: the PUMA's reach around the
# object site of the table scene ends at ~0.7 m for the side views.
PAPER_VIEWPOINTS: tuple[Viewpoint, ...] = (
    Viewpoint(-40.0, 40.0, 0.60),
    Viewpoint(-30.0, 55.0, 0.65),
    Viewpoint(0.0, 75.0, 0.60),
    Viewpoint(30.0, 55.0, 0.65),
    Viewpoint(40.0, 40.0, 0.60),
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


def _rigid_offset(scene, camera_id: int, site: str) -> np.ndarray:
    """``site_T_camera`` (MuJoCo camera frame) of a camera fixed to the site's body."""
    m, d = scene.model, scene.data
    sid = m.site(site).id
    if m.cam_bodyid[camera_id] != m.site_bodyid[sid]:
        raise ValueError(f"camera {m.camera(camera_id).name!r} is not on the body of site {site!r}")
    world_T_site = pose_matrix(d.site_xmat[sid].reshape(3, 3), d.site_xpos[sid])
    world_T_cam = pose_matrix(d.cam_xmat[camera_id].reshape(3, 3), d.cam_xpos[camera_id])
    return np.linalg.inv(world_T_site) @ world_T_cam


def _roll(pose: np.ndarray, deg: float) -> np.ndarray:
    """``pose`` turned by ``deg`` about its own optical (z) axis: same view, image rotated."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    out = pose.copy()
    out[:3, :3] = pose[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return out


def camera_ik(
    scene, sensor, world_T_camera: np.ndarray, rolls=(0.0, 90.0, -90.0, 180.0), site: str = "palm"
):
    """Arm angles that put the wrist camera at ``world_T_camera`` (OpenCV), or None.

    IK runs on the hand ``site`` target that puts the rigidly attached camera at the pose.
    If the pose itself is out of reach, the same viewpoint rolled about the optical axis is
    tried (``rolls``, degrees): the camera's position and viewing direction stay exact, the
    image is rotated. Returns ``(q, pose)`` with the pose actually solved for.
    """
    from shapegrasp_env.sim import arm  # the robot side, imported here to keep this module light

    if sensor.camera_id < 0:
        raise ValueError("the sensor has no MuJoCo camera to move")
    site_T_cam = _rigid_offset(scene, sensor.camera_id, site)
    cam_T_site = np.linalg.inv(site_T_cam)
    for roll in rolls:
        pose = _roll(np.asarray(world_T_camera, dtype=np.float64), roll)
        q = arm.solve_ik(scene, opencv_to_mujoco(pose) @ cam_T_site, site=site)
        if q is not None:
            return q, pose
    return None


def observe_from(
    scene,
    sensor,
    world_T_camera: np.ndarray,
    rng: np.random.Generator,
    tol_m: float = 0.01,
    rolls=(0.0, 90.0, -90.0, 180.0),
):
    """Move the arm so the wrist camera is at ``world_T_camera``, then take a depth frame there.

    The arm moves physically (``arm.move_arm_to``). Raises :class:`UnreachableViewpoint`
    when no IK solution exists (also with the rolls of :func:`camera_ik`), the motion fails
    (e.g. blocked), or the camera ends more than ``tol_m`` from the asked position: a frame
    is never taken from somewhere else without saying so. The frame carries the camera
    pose it was actually taken from.
    """
    from shapegrasp_env.sim import arm

    solved = camera_ik(scene, sensor, world_T_camera, rolls)
    if solved is None:
        where = np.round(np.asarray(world_T_camera)[:3, 3], 3)
        raise UnreachableViewpoint(f"no arm configuration puts the camera at {where}")
    q, _ = solved
    if not arm.move_arm_to(scene, q):
        raise UnreachableViewpoint("the arm did not reach the viewpoint (blocked or not settled)")
    mujoco.mj_forward(scene.model, scene.data)
    frame = sensor.capture(scene.data, rng)
    err = float(np.linalg.norm(frame.world_T_camera[:3, 3] - np.asarray(world_T_camera)[:3, 3]))
    if err > tol_m:
        raise UnreachableViewpoint(
            f"camera ended {err * 1000:.0f} mm from the viewpoint (tolerance {tol_m * 1000:.0f} mm)"
        )
    return frame
