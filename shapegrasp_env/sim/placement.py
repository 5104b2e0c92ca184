"""Seeded object poses on a support surface, and letting objects settle before the first frame.

``sample_pose`` puts an object's lowest point ``gap`` above the surface (exact for primitives
and mesh hulls, see ``objects.lowest_point``), so it drops a millimetre and rests without
interpenetration. Modes:

- ``"upright"``: the object as the library defines it (bottles standing), random yaw;
- ``"lying"``: turned 90 deg about a horizontal axis (a bottle on its side), random yaw;
- ``"random"``: a uniformly random orientation; the object then topples into some rest pose
  (meant for faceted shapes: MuJoCo's default contacts have no rolling friction, so round
  ones may roll for long);
- ``"fixed"``: exactly the body frame as defined (no yaw), for reproducible single poses.

``settle`` steps the physics until every named body is at rest (linear and angular speed
under thresholds for ``hold_s``) and raises ``SettleError`` if that does not happen within
``max_time_s``; MuJoCo warnings raise ``physics.SimulationError``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np

from shapegrasp_env.sim import physics
from shapegrasp_env.sim.object_spec import ObjectSpec
from shapegrasp_env.sim.objects import axis_angle_quat, lowest_point, quat_mul

PoseMode = Literal["upright", "lying", "random", "fixed"]
POSE_MODES: tuple[str, ...] = ("upright", "lying", "random", "fixed")


class SettleError(RuntimeError):
    """Objects kept moving: the placement is not a stable rest pose."""


def _uniform_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def sample_pose(
    obj: ObjectSpec,
    rng: np.random.Generator,
    surface_z: float,
    xy: tuple[float, float] = (0.0, 0.0),
    mode: str = "upright",
    gap: float = 0.001,
    xy_jitter: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """World ``(pos, quat)`` of ``obj`` resting ``gap`` above ``surface_z`` at ``xy``.

    ``xy_jitter`` (m) shifts the position uniformly within a square of that half width.
    """
    if mode not in POSE_MODES:
        raise ValueError(f"unknown pose mode {mode!r}; valid: {', '.join(POSE_MODES)}")
    if gap < 0 or xy_jitter < 0:
        raise ValueError("gap and xy_jitter must be >= 0")
    yaw = axis_angle_quat((0, 0, 1), rng.uniform(-math.pi, math.pi))
    if mode == "fixed":
        quat = np.array([1.0, 0.0, 0.0, 0.0])
    elif mode == "upright":
        quat = yaw
    elif mode == "lying":
        quat = quat_mul(yaw, axis_angle_quat((1, 0, 0), math.pi / 2))
    else:
        quat = _uniform_quat(rng)
    offset = rng.uniform(-xy_jitter, xy_jitter, size=2) if xy_jitter > 0 else np.zeros(2)
    z = surface_z + gap - lowest_point(obj, quat)
    pos = np.array([xy[0] + offset[0], xy[1] + offset[1], z])
    return pos, quat / np.linalg.norm(quat)


def _free_dofs(model: mujoco.MjModel, body_names: Sequence[str]) -> list[int]:
    """qvel addresses of the free joints of ``body_names``."""
    adrs = []
    for name in body_names:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise ValueError(f"no body named {name!r} in the model")
        jnt = model.body_jntadr[bid]
        if jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body {name!r} has no free joint")
        adrs.append(int(model.jnt_dofadr[jnt]))
    return adrs


def settle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    body_names: Sequence[str],
    max_time_s: float = 5.0,
    lin_tol: float = 0.005,
    ang_tol: float = 0.05,
    hold_s: float = 0.2,
    chunk_s: float = 0.02,
    step=None,
) -> float:
    """Step until ``body_names`` rest (speeds < ``lin_tol`` m/s, ``ang_tol`` rad/s for ``hold_s``).

    Returns the simulated settling time. ``step(model, data, n)`` defaults to
    ``physics.step`` (raises ``SimulationError`` on MuJoCo warnings). The caller keeps its
    controls (e.g. an arm holding its pose) in ``data.ctrl`` meanwhile.
    """
    if not body_names:
        return 0.0
    step = step or physics.step
    dofs = _free_dofs(model, body_names)
    lin = np.array([[a, a + 1, a + 2] for a in dofs])
    ang = lin + 3
    n = max(1, round(chunk_s / model.opt.timestep))
    t0, still_since = data.time, None
    mujoco.mj_forward(model, data)
    physics.check_state(model, data)
    while data.time - t0 < max_time_s:
        step(model, data, n)
        v, w = data.qvel[lin], data.qvel[ang]
        at_rest = (
            np.linalg.norm(v, axis=1).max() < lin_tol and np.linalg.norm(w, axis=1).max() < ang_tol
        )
        if at_rest:
            still_since = data.time if still_since is None else still_since
            if data.time - still_since >= hold_s:
                return data.time - t0
        else:
            still_since = None
    speeds = np.linalg.norm(data.qvel[lin], axis=1)
    moving = [b for b, s in zip(body_names, speeds, strict=True) if s >= lin_tol]
    raise SettleError(
        f"objects did not come to rest within {max_time_s:.1f} s (still moving: "
        f"{moving or body_names}, max speed {speeds.max():.3f} m/s)"
    )
