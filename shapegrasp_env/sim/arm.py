"""PUMA 560 arm: inverse kinematics and the joint/operational-space control laws.

Gravity of arm and hand is compensated by MuJoCo's body ``gravcomp`` (set by scene.py), so the
laws here only add the feedback terms:

* joint space (``move_arm_to``): PD on a minimum-jerk joint trajectory, gains scaled by the
  joint-space inertia so all joints settle at the same rate;
* operational space (the approach, lift and hold, as in the paper):
  ``tau = J^T Lambda (w^2 e - 2 zeta w v)``, ``Lambda = (J M^-1 J^T)^-1``, ``e`` the 6-D pose
  error of the palm site, ``v`` its twist; ``stiffness_scale`` lowers ``w^2`` (and the damping
  with it) for the compliant final stage.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from shapegrasp_env.config import NON_NEGATIVE, check_fields
from shapegrasp_env.sim import physics


@dataclass(frozen=True)
class ArmConfig:
    """Control rates and gains of the arm (chosen, see docs/robot.md)."""

    control_hz: float = 100.0
    """Control rate; physics runs timestep-wise in between (mj_step with nstep)."""
    joint_freq_hz: float = 2.0
    """Closed-loop natural frequency of the joint-space PD."""
    task_freq_hz: float = 3.0
    """Closed-loop natural frequency of the operational-space law at full stiffness."""
    task_rot_freq_hz: float = 3.0
    damping_ratio: float = 1.0
    max_joint_speed: tuple[float, ...] = (1.5, 1.5, 1.5, 3.0, 3.0, 3.0)
    """Peak rad/s per joint on a joint-space move (sets its duration; PUMA wrist joints are
    about twice as fast as the major axes)."""
    min_move_s: float = 0.6
    settle_tol: float = 0.01
    """rad: max joint error for a joint-space move to count as arrived."""
    settle_timeout_s: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self, default=NON_NEGATIVE)  # finite numbers (shapegrasp_env/config.py)
        if len(self.max_joint_speed) != 6 or min(self.max_joint_speed) <= 0:
            raise ValueError(f"ArmConfig.max_joint_speed must be 6 positive numbers, got "
                             f"{self.max_joint_speed}")
        for name in ("control_hz", "joint_freq_hz", "task_freq_hz", "task_rot_freq_hz",
                     "damping_ratio", "min_move_s", "settle_tol",
                     "settle_timeout_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"ArmConfig.{name} must be positive, got {value}")


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking ``R`` to ``R_target``."""
    qt, q, qe, out = np.empty(4), np.empty(4), np.empty(4), np.empty(3)
    mujoco.mju_mat2Quat(qt, np.ascontiguousarray(R_target, dtype=float).ravel())
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    mujoco.mju_negQuat(q, q)
    mujoco.mju_mulQuat(qe, qt, q)
    if qe[0] < 0:
        qe *= -1.0
    mujoco.mju_quat2Vel(out, qe, 1.0)
    return out


def pose_error(T_target: np.ndarray, pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    """6-D error [position; rotation vector] from the current pose to ``T_target``."""
    return np.concatenate([T_target[:3, 3] - pos, rotation_error(T_target[:3, :3], R)])


# ---------------------------------------------------------------------------------- IK
IK_SEEDS: tuple[tuple[float, ...], ...] = tuple(
    (0.0, q2, q3, 0.0, q5, 0.0)
    for q3 in (-3.0, -2.4, -3.6) for q2 in (0.8, 0.2, 1.4) for q5 in (1.2, 0.0, -1.2)
)
"""Fixed, deterministic IK seeds (elbow/wrist configurations that cover the workspace)."""


def solve_ik(scene, world_T_target: np.ndarray, site: str = "palm",
             q_ref: np.ndarray | None = None, tol_pos: float = 1e-3, tol_rot: float = 5e-3,
             max_iter: int = 100, n_candidates: int = 3) -> np.ndarray | None:
    """Arm joint angles putting ``site`` at ``world_T_target``, or None if unreachable.

    Damped least squares from ``q_ref`` (default: the current arm configuration) and then a
    fixed list of seeds, each iterate clipped to the joint limits. A solution from ``q_ref``
    is returned at once; otherwise the one nearest ``q_ref`` among the first
    ``n_candidates`` converged seeds. Deterministic (no random restarts).
    """
    T = np.asarray(world_T_target, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"world_T_target must be a finite 4x4 matrix, got shape {T.shape}")
    if abs(np.linalg.det(T[:3, :3]) - 1.0) > 1e-3:
        raise ValueError("world_T_target's rotation part is not a rotation matrix")
    m = scene.model
    d = _ik_data(scene)
    site_id = m.site(site).id
    lo, hi = scene.arm_range[:, 0] + 1e-3, scene.arm_range[:, 1] - 1e-3
    q_ref = scene.arm_q if q_ref is None else np.asarray(q_ref, dtype=float)
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    # per-iteration buffers; the same operations as pose_error / np.linalg (same numbers; J
    # stays a fresh array: J @ J.T on a reused 6x6 buffer differed from it in the last bit, and so
    # did J stacked from slices of jacp/jacr instead of the index-array copies: keep them)
    err, quats = np.empty(6), np.empty((3, 4))
    reg = 1e-3 * np.eye(6)
    qt, qc, qe = quats
    mujoco.mju_mat2Quat(qt, np.ascontiguousarray(T[:3, :3]).ravel())
    p_target, dofs, qslice = T[:3, 3], scene.arm_dofadr, _as_slice(scene.arm_qadr)
    err_p, err_r = err[:3], err[3:]
    site_xpos, site_xmat = d.site_xpos[site_id], d.site_xmat[site_id]
    best, best_dist = None, math.inf
    found = 0
    for k, seed in enumerate((q_ref, *IK_SEEDS)):
        if (k == 1 and best is not None) or found >= n_candidates:
            break
        q = np.clip(np.asarray(seed, dtype=float), lo, hi)
        best_err, stalled = math.inf, 0
        for _ in range(max_iter):
            d.qpos[qslice] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            np.subtract(p_target, site_xpos, out=err_p)
            mujoco.mju_mat2Quat(qc, site_xmat)
            mujoco.mju_negQuat(qc, qc)
            mujoco.mju_mulQuat(qe, qt, qc)
            if qe[0] < 0:
                qe *= -1.0
            mujoco.mju_quat2Vel(err_r, qe, 1.0)
            norm_p, norm_r = math.sqrt(err_p.dot(err_p)), math.sqrt(err_r.dot(err_r))
            if norm_p < tol_pos and norm_r < tol_rot:
                found += 1
                dist = float(np.abs(q - q_ref).sum())
                if dist < best_dist:
                    best, best_dist = q.copy(), dist
                break
            # give up on a seed that stopped improving (stuck at a joint limit / out of reach)
            e_norm = norm_p + 0.1 * norm_r
            stalled = 0 if e_norm < 0.98 * best_err else stalled + 1
            best_err = min(best_err, e_norm)
            if stalled > 8:
                break
            mujoco.mj_jacSite(m, d, jacp, jacr, site_id)
            J = np.vstack([jacp[:, dofs], jacr[:, dofs]])
            _clip(err_p, -0.2, 0.2, out=err_p)
            _clip(err_r, -0.5, 0.5, out=err_r)
            dq = J.T @ _solve(J @ J.T + reg, err)
            q = _clip(q + dq, lo, hi)
    return best


def _ik_data(scene) -> mujoco.MjData:
    data = getattr(scene, "_ik_scratch", None)
    if data is None:
        data = mujoco.MjData(scene.model)
        scene._ik_scratch = data
    data.qpos[:] = scene.data.qpos
    return data


def forward_palm(scene, q: np.ndarray, site: str = "palm") -> np.ndarray:
    """4x4 world pose of ``site`` with the arm at ``q`` (scratch data; the scene is untouched)."""
    m, d = scene.model, _ik_data(scene)
    d.qpos[scene.arm_qadr] = q
    mujoco.mj_kinematics(m, d)
    sid = m.site(site).id
    T = np.eye(4)
    T[:3, :3] = d.site_xmat[sid].reshape(3, 3)
    T[:3, 3] = d.site_xpos[sid]
    return T


# ---------------------------------------------------------------------------------- control
def _lapack(name: str, signature: str, fallback: Callable) -> Callable:
    """numpy's own LAPACK gufunc ``name`` behind ``np.linalg.inv`` / ``np.linalg.solve`` (the
    same numbers) without the wrapper's per-call checks and ``errstate`` context, about half
    the cost on 6x6 matrices; the public function where a numpy build lacks the gufunc. For
    well-conditioned (regularised) systems only: a singular one gives inf/nan, not an error."""
    gufunc = getattr(getattr(np.linalg, "_umath_linalg", None), name, None)
    if gufunc is None:
        return fallback
    return lambda *arrays: gufunc(*arrays, signature=signature)


_inv = _lapack("inv", "d->d", np.linalg.inv)
_clip = getattr(getattr(getattr(np, "_core", None), "umath", None), "clip", np.clip)
"""The ufunc ``np.clip`` calls (the same numbers, without the wrapper's dispatch); ``np.clip``
itself where a numpy build does not have it there (it is not public API)."""
_solve = _lapack("solve1", "dd->d", np.linalg.solve)  # matrix, vector


class ArmController:
    """Writes the arm's joint torques each control step from a joint or task-space target."""

    def __init__(self, scene, config: ArmConfig | None = None) -> None:
        self.scene = scene
        self.config = config or ArmConfig()
        m = scene.model
        self.nsub = max(1, round(1.0 / (self.config.control_hz * m.opt.timestep)))
        self.dt = self.nsub * m.opt.timestep
        # task-space buffers, reused every update (the law runs at the control rate)
        self._J = np.zeros((6, m.nv))
        self._jacp, self._jacr = self._J[:3], self._J[3:]  # views: mj_jacSite writes into J
        self._Minv_JT = np.zeros((6, m.nv))
        self._reg = 1e-6 * np.eye(6)
        self._e = np.zeros(6)
        self._quats = np.zeros((3, 4))  # target, current (negated), error
        self._gains_for: float | None = None
        self._kp = self._kd = np.zeros(6)
        # diagonal of the CSR mass matrix data.M: last entry of each (lower-triangular) row
        self._mdiag = (m.M_rowadr + m.M_rownnz - 1)[scene.arm_dofadr]
        # per-period constants and views, so that the law allocates and looks up little: the
        # arm's dofs / actuators as a slice where they are contiguous (the usual case: the same
        # elements as the index arrays), views of the state rows the law reads
        self._dofs = _as_slice(scene.arm_dofadr)
        self._acts = _as_slice(scene.arm_act)
        self._views_of: tuple | None = None
        self._R = np.zeros((3, 3))  # the target rotation, C-contiguous for mju_mat2Quat
        self._R9 = self._R.reshape(9)
        self._e_p, self._e_r = self._e[:3], self._e[3:]
        self._qt, self._qc, self._qe = self._quats
        self._kpe, self._kdv = np.zeros(6), np.zeros(6)
        self._Td_of: np.ndarray | None = None
        self._qt_of: bytes | None = None  # the target rotation _qt was computed from
        self.mode = "joint"
        self.q_d = scene.arm_q
        self.qd_d = np.zeros(6)
        self.T_d = scene.palm_pose()
        self.stiffness_scale = 1.0

    def hold_joints(self, q_d: np.ndarray, qd_d: np.ndarray | None = None) -> None:
        self.mode = "joint"
        self.q_d = np.asarray(q_d, dtype=float)
        self.qd_d = np.zeros(6) if qd_d is None else np.asarray(qd_d, dtype=float)

    def hold_pose(self, T_d: np.ndarray, stiffness_scale: float = 1.0) -> None:
        self.mode = "task"
        self.T_d = np.asarray(T_d, dtype=float)
        self.stiffness_scale = float(stiffness_scale)

    def update(self) -> None:
        """Compute and write the arm torques for the current state and target."""
        s = self.scene
        d = s.data
        if self.mode == "joint":
            cfg = self.config
            q = d.qpos[s.arm_qadr]
            qd = d.qvel[s.arm_dofadr]
            w = 2.0 * math.pi * cfg.joint_freq_hz
            Mdiag = d.M[self._mdiag]
            tau = Mdiag * (w * w * (self.q_d - q) + 2.0 * cfg.damping_ratio * w * (self.qd_d - qd))
        else:
            tau = self._task_torques(s.model, d, s.palm_site)[self._dofs]
        d.ctrl[self._acts] = tau

    def _task_torques(self, m: mujoco.MjModel, d: mujoco.MjData, site: int) -> np.ndarray:
        """``J^T Lambda (kp e - kd v)`` over all dofs, on preallocated buffers (the same
        operations, in the same order, as ``pose_error`` and the formula: identical numbers)."""
        views = self._views_of
        if views is None or views[0] is not d or views[1] != site:
            views = self._views_of = (d, site, d.site_xpos[site], d.site_xmat[site], d.qvel)
        _, _, xpos, xmat, qvel = views
        J, Minv_JT = self._J, self._Minv_JT
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, site)
        mujoco.mj_solveM(m, d, Minv_JT, J)
        Lam = _inv(J @ Minv_JT.T + self._reg)
        T_d = self.T_d
        if T_d is not self._Td_of:  # views of the target (they follow in-place changes)
            self._Td_p, self._Td_R, self._Td_of = T_d[:3, 3], T_d[:3, :3], T_d
        e, qt, q, qe = self._e, self._qt, self._qc, self._qe
        np.subtract(self._Td_p, xpos, out=self._e_p)
        R_bytes = self._Td_R.tobytes()
        if R_bytes != self._qt_of:  # the target quaternion of the same 9 numbers is the same
            np.copyto(self._R, self._Td_R)
            mujoco.mju_mat2Quat(qt, self._R9)
            self._qt_of = R_bytes
        mujoco.mju_mat2Quat(q, xmat)
        mujoco.mju_negQuat(q, q)
        mujoco.mju_mulQuat(qe, qt, q)
        if qe[0] < 0:
            qe *= -1.0
        mujoco.mju_quat2Vel(self._e_r, qe, 1.0)
        v = J @ qvel
        if self._gains_for != self.stiffness_scale:
            cfg, k = self.config, self.stiffness_scale
            wp = 2.0 * math.pi * cfg.task_freq_hz
            wr = 2.0 * math.pi * cfg.task_rot_freq_hz
            self._kp = np.array([wp * wp] * 3 + [wr * wr] * 3) * k
            self._kd = 2.0 * cfg.damping_ratio * np.sqrt(self._kp)
            self._gains_for = k
        kpe, kdv = self._kpe, self._kdv
        np.multiply(self._kp, e, out=kpe)
        np.multiply(self._kd, v, out=kdv)
        np.subtract(kpe, kdv, out=kpe)
        F = Lam @ kpe
        return J.T @ F


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as the equivalent slice where it is a run of consecutive ids, else itself."""
    index = np.asarray(index)
    if index.ndim == 1 and len(index) and np.array_equal(
            index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


def min_jerk(s: float) -> tuple[float, float]:
    """Minimum-jerk profile value and its derivative (per unit duration) at phase ``s``."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


class StepObserver(Protocol):
    """Watches the simulation of a scene (e.g. a video recorder); it reads state, never writes.

    ``after_step`` runs after every control period of ``run_control`` (every physics motion
    of the arm goes through it: viewpoint moves, holding still, the grasp trial);
    ``phase`` is told where the protocol is (``announce_phase``).
    """

    def after_step(self, scene) -> None: ...

    def phase(self, name: str) -> None: ...


def set_step_observer(scene, observer: StepObserver | None) -> None:
    """Install ``observer`` on ``scene`` (None removes it). Without one the loop is unchanged."""
    scene.step_observer = observer


def announce_phase(scene, name: str) -> None:
    """Tell the scene's step observer, if any, that the protocol entered phase ``name``."""
    observer = getattr(scene, "step_observer", None)
    if observer is not None:
        observer.phase(name)


def run_control(scene, arm: ArmController, duration: float,
                each_step: Callable[[], bool | None] | None = None) -> bool:
    """Run control + physics for ``duration`` s; ``each_step`` (after each period) may stop the
    loop early by returning True, in which case True is returned. The scene's step observer
    (``set_step_observer``), if any, sees the state after each period."""
    n = max(1, math.ceil(duration / arm.dt - 1e-9))
    observer = getattr(scene, "step_observer", None)
    step, update, nsub = physics.Stepper(scene.model, scene.data), arm.update, arm.nsub
    for _ in range(n):
        if each_step is not None and each_step():
            return True
        update()
        step(nsub)
        if observer is not None:
            observer.after_step(scene)
    return False


def move_arm_to(scene, q_target: np.ndarray, arm: ArmController | None = None,
                hand=None, duration: float | None = None) -> bool:
    """Move the arm physically to ``q_target`` along a minimum-jerk joint path.

    ``hand`` (a HandController) is updated on the way. Returns False if the arm did not
    settle within ``settle_tol`` of the target (e.g. it was blocked by a collision).
    """
    q_target = np.asarray(q_target, dtype=float)
    if q_target.shape != (6,) or not np.isfinite(q_target).all():
        raise ValueError(f"q_target must be 6 finite joint angles, got {q_target}")
    arm = arm or ArmController(scene)
    cfg = arm.config
    q0 = scene.arm_q
    # min-jerk peak speed is 1.875 * distance / duration
    span = float((np.abs(q_target - q0) / np.asarray(cfg.max_joint_speed)).max())
    T = duration if duration is not None else max(cfg.min_move_s, 1.875 * span)
    t0 = scene.data.time

    def follow() -> None:
        s = (scene.data.time - t0) / T
        p, v = min_jerk(s)
        arm.hold_joints(q0 + p * (q_target - q0), (q_target - q0) * v / T)
        if hand is not None:
            hand.update(arm.dt)

    run_control(scene, arm, T, follow)
    arm.hold_joints(q_target)

    def settled() -> bool:
        if hand is not None:
            hand.update(arm.dt)
        d = scene.data
        return bool(np.abs(d.qpos[scene.arm_qadr] - q_target).max() < cfg.settle_tol
                    and np.abs(d.qvel[scene.arm_dofadr]).max() < 0.05)

    return run_control(scene, arm, cfg.settle_timeout_s, settled)
