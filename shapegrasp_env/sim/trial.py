"""The grasp trial of the paper (sec. V), decided by physics.

From a pre-grasp (``world_T_hand``: the pose of the ``palm`` site when closing starts) and a
preshape: IK for the pre-grasp and for the intermediate pose ``approach_offset`` back along the
approach axis (hand +z); a joint-space move to the intermediate pose (the hand preshapes on the
way); a guarded operational-space approach to the pre-grasp: full stiffness until the hand
first touches the environment (the table), all gains lowered (compliant) from then on, the
target moving on to the pre-grasp (``TrialConfig.guarded``); closing from where the hand
rests until every finger stalls; a 30 cm lift and a 10 s hold under the same
operational-space law. Only contacts and friction hold the object.

Failure reasons: ``unreachable`` (no IK solution within joint limits for the pre-grasp or the
intermediate pose), ``collision`` (before closing, the arm was blocked on its way to the
intermediate pose, or the palm ended farther than the tolerances from the pre-grasp after
touching something during the approach), ``no_contact`` (after closing no hand geom touches
the object), ``slipped`` (hand contact lost during the lift, or the object did not rise with
the hand), ``dropped`` (lost during the hold), ``sim_error`` (a MuJoCo warning or non-finite state).

A step observer on the scene (``arm.set_step_observer``, e.g. a video recorder) sees every
control period and is told the phases ``transit``, ``approach``, ``close``, ``lift``, ``hold``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import mujoco
import numpy as np

from shapegrasp_env.config import FINITE, NON_NEGATIVE, POSITIVE, Range, check_fields
from shapegrasp_env.sim import arm as arm_mod
from shapegrasp_env.sim.arm import ArmConfig, ArmController, min_jerk, run_control, solve_ik
from shapegrasp_env.sim.hand import FINGERS, HandController, finger_joint_positions
from shapegrasp_env.sim.physics import SimulationError

REASONS = ("unreachable", "collision", "no_contact", "slipped", "dropped", "sim_error")
AFTER_CONTACT = ("stop", "continue")
GUARD_ON = ("any", "environment")


@dataclass(frozen=True)
class TrialConfig:
    """Grasp-trial protocol (paper sec. V) and its thresholds."""

    approach_offset: float = 0.10
    """Intermediate pose distance behind the pre-grasp along the approach axis (paper: 10 cm)."""
    lift_height: float = 0.30
    """Lift distance (paper: 30 cm)."""
    hold_s: float = 10.0
    """Hold time after the lift (paper: 10 s)."""
    approach_s: float = 1.5
    """Duration of the approach line from the intermediate pose (10 cm). Chosen on generated
    objects (docs/robot.md): 1.5 s holds 128 of 249 first-view trials vs 124 at 1.0 s, the
    hand meeting the table at lower speed (median largest contact force 23 N vs 31 N)."""
    compliant_fraction: float = 0.2
    """Final fraction of the approach path run with lowered gains (``guarded=False`` only)."""
    guarded: bool = True
    """Guarded approach: full stiffness until a hand geom first touches the environment (the
    table, the tripod, another object: what cannot give way), compliant (``compliant_scale``,
    all six directions) from then on, as the paper's hand and the compliant motion primitives
    it cites do. False: compliant for the last ``compliant_fraction`` of the approach time
    whenever the contact comes (fingertips meeting the table early were driven into it at full
    stiffness: 83 N on the hand-placed test, up to 134 N measured on external meshes)."""
    guard_on: str = "environment"
    """What switches the guarded approach to compliant: ``environment`` contacts (the hand
    pushes on through contacts with the object it grasps, which gives way, as a 14 cm ball
    approached from above needs), or ``any`` hand contact. Chosen on generated objects
    (docs/robot.md): 124 vs 114 of 268 trials held."""
    after_contact: str = "continue"
    """After the first guarding contact: ``continue`` (the palm target moves on along the line
    to the pre-grasp, compliantly: fingertips resting on the table slide on toward the object)
    or ``stop`` (the target stays where the palm was at that contact). Chosen on generated
    objects (docs/robot.md): 114 vs 100 of 268 trials held (guarding on any contact)."""
    compliant_scale: float = 0.01
    """Stiffness factor of the compliant stage (all six directions)."""
    settle_s: float = 0.2
    via_offsets: tuple[tuple[float, float], ...] = ((0.10, 0.0), (0.0, 0.10), (0.05, 0.05))
    """(back along the approach, up) offsets of the via pose from the intermediate pose, tried
    in order; a straight line leads from there to the intermediate pose."""
    via_s: float = 0.6
    transit_speed: float = 0.5
    """m/s (average) of the straight line from the turned hand to the via pose."""
    grasp_settle_s: float = 0.1
    """Time the stalled hand keeps squeezing before the lift starts."""
    lift_s: float = 1.5
    collision_pos_tol: float = 0.10
    """m: palm farther than this from the pre-grasp after the approach, and the robot touched
    something during the approach = collision: the palm got no closer to its goal than the
    intermediate pose was (blocked from the start). Perceived pre-grasps are off by cm and
    the compliant approach is meant to stop at first contact with the object or the table (the
    fingertips resting on it) and close from there, as the paper's hand does; a hand stopped
    short of the object closes on nothing and fails as ``no_contact``."""
    collision_rot_tol: float = 0.35
    """rad: same for orientation (~20 deg: the fingers no longer close around the object)."""
    close_where_stopped: bool = False
    """True: a hand stopped short by what it touched closes from there (as the paper's hand
    would) instead of failing as ``collision`` by the two tolerances above; a link of the arm
    touching anything, or the transit blocked, stays a ``collision``."""
    lift_success_fraction: float = 0.8
    """The object must end at least this fraction of lift_height above its start."""
    lost_contact_s: float = 0.25
    """No hand-object contact for this long = object lost."""
    check_hz: float = 20.0
    record: bool = False
    """Keep joint trajectories in ``details["trajectory"]`` (for tests and plots)."""
    arm: ArmConfig = field(default_factory=ArmConfig)

    def __post_init__(self) -> None:
        check_fields(self, _TRIAL_RANGES)
        if self.guard_on not in GUARD_ON:
            raise ValueError(f"TrialConfig.guard_on must be one of {GUARD_ON}, got "
                             f"{self.guard_on!r}")
        if self.after_contact not in AFTER_CONTACT:
            raise ValueError(
                f"TrialConfig.after_contact must be one of {AFTER_CONTACT}, got "
                f"{self.after_contact!r}"
            )


_SHARE = Range(gt=0.0, le=1.0)
_TRIAL_RANGES = {
    "approach_offset": POSITIVE, "lift_height": POSITIVE, "hold_s": NON_NEGATIVE,
    "approach_s": POSITIVE, "compliant_fraction": _SHARE, "compliant_scale": _SHARE,
    "settle_s": NON_NEGATIVE, "via_offsets": FINITE, "via_s": POSITIVE,
    "transit_speed": POSITIVE, "grasp_settle_s": NON_NEGATIVE, "lift_s": POSITIVE,
    "collision_pos_tol": POSITIVE, "collision_rot_tol": POSITIVE,
    "lift_success_fraction": _SHARE, "lost_contact_s": POSITIVE, "check_hz": POSITIVE,
}
"""Allowed values of the numeric ``TrialConfig`` fields (``shapegrasp_env.config.check_fields``)."""


@dataclass(frozen=True)
class TrialOutcome:
    """Result of one grasp trial; ``reason`` is None on success, else one of ``REASONS``."""

    success: bool
    reason: str | None
    lift_height: float
    """How far the object rose above its start (m; 0 if no object)."""
    sim_time: float
    wall_time: float
    object_body: str | None
    details: dict[str, Any]


class _Abort(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def run_grasp_trial(scene, world_T_hand: np.ndarray,
                    preshape: Literal["spherical", "cylindrical"],
                    config: TrialConfig | None = None,
                    object_body: str | None = None) -> TrialOutcome:
    """Run one physical grasp trial from the scene's current state (see module docstring).

    ``object_body`` is the object to grasp; default: the object nearest the pre-grasp.
    """
    config = config or TrialConfig()
    T_pg = np.asarray(world_T_hand, dtype=float)
    if T_pg.shape != (4, 4) or not np.isfinite(T_pg).all():
        raise ValueError(f"world_T_hand must be a finite 4x4 matrix, got shape {T_pg.shape}")
    if preshape not in ("spherical", "cylindrical"):
        raise ValueError(f"preshape must be 'spherical' or 'cylindrical', got {preshape!r}")
    if object_body is None and scene.object_bodies:
        object_body = min(scene.object_bodies,
                          key=lambda b: float(np.linalg.norm(scene.object_pos(b) - T_pg[:3, 3])))
    elif object_body is not None and object_body not in scene.object_bodies:
        raise ValueError(f"object_body {object_body!r} is not in the scene: {scene.object_bodies}")

    wall0, sim0 = time.perf_counter(), scene.data.time
    details: dict[str, Any] = {"preshape": preshape}
    z0 = float(scene.object_pos(object_body)[2]) if object_body else 0.0
    reason: str | None = None
    try:
        _trial(scene, T_pg, preshape, config, object_body, details)
    except _Abort as abort:
        reason = abort.reason
    except SimulationError as exc:
        reason = "sim_error"
        details["error"] = str(exc)
    rise = float(scene.object_pos(object_body)[2]) - z0 if object_body else 0.0
    return TrialOutcome(
        success=reason is None,
        reason=reason,
        lift_height=rise,
        sim_time=scene.data.time - sim0,
        wall_time=time.perf_counter() - wall0,
        object_body=object_body,
        details=details,
    )


def _trial(scene, T_pg: np.ndarray, preshape: str, config: TrialConfig, obj: str | None,
           details: dict[str, Any]) -> None:
    d = scene.data
    approach = T_pg[:3, 2] / np.linalg.norm(T_pg[:3, 2])
    T_int = T_pg.copy()
    T_int[:3, 3] = T_pg[:3, 3] - config.approach_offset * approach

    q_pg = solve_ik(scene, T_pg)
    q_int = solve_ik(scene, T_int, q_ref=q_pg) if q_pg is not None else None
    if q_pg is None or q_int is None:
        details["unreachable"] = "pre-grasp" if q_pg is None else "intermediate"
        raise _Abort("unreachable")

    arm_mod.announce_phase(scene, "transit")
    arm = ArmController(scene, config.arm)
    hand = HandController(scene.model, d, scene.config.hand)
    hand.open()
    hand.preshape(preshape)  # fingers are open; the spread moves in free space on the way
    # joint-space move to a via pose clear of the object (farther back along the approach, or
    # above), then a straight operational-space line to the intermediate pose
    q_via, T_via = None, None
    for back, up in config.via_offsets:
        T_via = T_int.copy()
        T_via[:3, 3] += -back * approach + np.array([0.0, 0.0, up])
        q_via = solve_ik(scene, T_via, q_ref=q_int)
        if q_via is not None:
            details["via_offset"] = (back, up)
            break
    # turn the hand to the grasp orientation where it is (high above the workspace), then go
    # to the via pose on a straight line: the joint-space swing happens away from the objects
    q_orient = None
    if q_via is not None:
        T_orient = T_via.copy()
        T_orient[:3, 3] = d.site_xpos[scene.palm_site]
        T_orient[2, 3] = max(T_orient[2, 3], T_via[2, 3])
        q_orient = solve_ik(scene, T_orient, q_ref=q_via)
    q_first = q_orient if q_orient is not None else (q_via if q_via is not None else q_int)
    if not arm_mod.move_arm_to(scene, q_first, arm=arm, hand=hand):
        details["blocked_at"] = "transit"
        raise _Abort("collision")
    if q_orient is not None:
        dist = float(np.linalg.norm(T_via[:3, 3] - d.site_xpos[scene.palm_site]))
        _line(scene, arm, hand, T_via, max(config.via_s, dist / config.transit_speed), 1.0)
    if q_via is not None:
        _line(scene, arm, hand, T_int, config.via_s, 1.0)
        run_control(scene, arm, config.settle_s, lambda: hand.update(arm.dt))
    details["t_intermediate"] = d.time
    if obj is not None:
        details["object_pos_intermediate"] = scene.object_pos(obj).tolist()

    # --- operational-space approach, guarded (compliant from the first environment contact)
    touched = [False]
    arm_touched = [False]
    is_arm_geom = scene.is_robot_geom & ~np.isin(scene.model.geom_bodyid,
                                                 list(scene.hand_bodies))

    peak_force = [0.0]

    def watch_touch() -> None:
        touched[0] = touched[0] or _robot_touching(scene)
        arm_touched[0] = arm_touched[0] or _robot_touching(scene, is_arm_geom)
        peak_force[0] = max(peak_force[0], _hand_contact_force(scene))

    arm_mod.announce_phase(scene, "approach")
    if config.guarded:
        T_rest = _guarded_approach(scene, arm, hand, T_pg, config, obj, watch_touch, details)
    else:
        _line(
            scene,
            arm,
            hand,
            T_pg,
            config.approach_s,
            config.compliant_scale,
            config.compliant_fraction,
            watch_touch,
        )
        T_rest = T_pg
    arm.hold_pose(T_rest, config.compliant_scale)

    def settle_step() -> None:
        hand.update(arm.dt)
        watch_touch()

    run_control(scene, arm, config.settle_s, settle_step)
    palm = scene.palm_pose()
    pos_err = float(np.linalg.norm(palm[:3, 3] - T_pg[:3, 3]))
    rot_err = float(np.linalg.norm(arm_mod.rotation_error(T_pg[:3, :3], palm[:3, :3])))
    touching = touched[0]  # the robot touched something during the approach
    details.update(approach_pos_error=pos_err, approach_rot_error=rot_err, touching=touching,
                   arm_touching=arm_touched[0], approach_max_force=peak_force[0],
                   approach_rest_force=_hand_contact_force(scene))
    if obj is not None:
        details["object_pos_pregrasp"] = scene.object_pos(obj).tolist()
    if arm_touched[0]:  # a link of the arm itself, not the hand, ran into something
        raise _Abort("collision")
    short = pos_err > config.collision_pos_tol or rot_err > config.collision_rot_tol
    if short and touching and not config.close_where_stopped:
        raise _Abort("collision")

    # --- close until stall, the arm compliant at the pre-grasp
    traj: dict[str, list] = {"t": [], "q": [], "state": [], "tip_pos": [], "tip_env": []}
    tips = [scene.model.site(f"{f}_tip").id for f in FINGERS]
    outer_geoms = np.array([scene.model.geom(f"{f}_outer_geom").id for f in FINGERS])

    def close_step() -> bool:
        hand.update(arm.dt)
        if config.record:
            traj["t"].append(d.time)
            traj["q"].append(finger_joint_positions(scene.model, d))
            traj["state"].append(hand.states())
            traj["tip_pos"].append(d.site_xpos[tips].copy())
            traj["tip_env"].append(_touching_environment(scene, outer_geoms))
        return hand.closed

    arm_mod.announce_phase(scene, "close")
    hand.start_close()
    t_close = d.time
    run_control(scene, arm, scene.config.hand.close_timeout_s + 0.1, close_step)
    details["close_s"] = d.time - t_close
    run_control(scene, arm, config.grasp_settle_s, lambda: close_step() and False)
    details["finger_states"] = hand.states()
    details["breakaway_s"] = {f: (None if hand.fingers[f].breakaway_time is None
                                  else hand.fingers[f].breakaway_time - t_close) for f in FINGERS}
    if config.record:
        details["trajectory"] = {
            "t": np.array(traj["t"]) - t_close,   # (n,) s since closing started
            "q": np.array(traj["q"]),             # (n, 3, 2) inner/outer angle per finger
            "state": traj["state"],               # finger states per step
            "tip_pos": np.array(traj["tip_pos"]),  # (n, 3, 3) fingertip sites, world
            "tip_env": np.array(traj["tip_env"]),  # (n, 3) outer link touches the environment
        }
    if obj is None or scene.hand_object_contacts(obj) == 0:
        raise _Abort("no_contact")
    details["contacts_closed"] = scene.hand_object_contacts(obj)

    # --- lift and hold under the operational-space law at full stiffness
    z_start = float(scene.object_pos(obj)[2])
    T_lift0 = scene.palm_pose()
    T_lift0[:3, :3] = T_pg[:3, :3]
    lift = T_lift0.copy()
    t_lift = d.time
    check_every = max(1, round(1.0 / (config.check_hz * arm.dt)))
    watch = _ContactWatch(scene, obj, config.lost_contact_s, check_every)

    def lift_step() -> bool:
        s = (d.time - t_lift) / config.lift_s
        lift[2, 3] = T_lift0[2, 3] + min_jerk(s)[0] * config.lift_height
        arm.hold_pose(lift, 1.0)
        hand.update(arm.dt)
        return watch.lost()

    arm_mod.announce_phase(scene, "lift")
    if run_control(scene, arm, config.lift_s + config.settle_s, lift_step):
        raise _Abort("slipped")
    rise = float(scene.object_pos(obj)[2]) - z_start
    details["rise_after_lift"] = rise
    if rise < config.lift_success_fraction * config.lift_height:
        raise _Abort("slipped")

    def hold_step() -> bool:
        hand.update(arm.dt)
        return watch.lost()

    arm_mod.announce_phase(scene, "hold")
    if run_control(scene, arm, config.hold_s, hold_step):
        details["dropped_after_s"] = d.time - t_lift - config.lift_s - config.settle_s
        raise _Abort("dropped")
    rise = float(scene.object_pos(obj)[2]) - z_start
    details["rise_after_hold"] = rise
    details["contacts_end"] = scene.hand_object_contacts(obj)
    if rise < config.lift_success_fraction * config.lift_height or details["contacts_end"] == 0:
        raise _Abort("dropped")


def _guarded_approach(
    scene,
    arm: ArmController,
    hand: HandController,
    T_pg: np.ndarray,
    config: TrialConfig,
    obj: str | None,
    on_step: Callable[[], None],
    details: dict[str, Any],
) -> np.ndarray:
    """Palm along the straight minimum-jerk line to ``T_pg`` at full stiffness until a hand
    geom first touches anything, then compliant: the target stops where the palm was at that
    contact (``after_contact="stop"``) or moves on to ``T_pg`` (``"continue"``). Returns the
    palm target the hand rests at. Records what was touched first (``first_touch``: object /
    environment / other_object), when (``first_touch_s``, fraction of the approach time), how
    far the palm was from the pre-grasp then (``first_touch_distance``, m)."""
    d = scene.data
    p0, p1 = d.site_xpos[scene.palm_site].copy(), T_pg[:3, 3]
    t0 = d.time
    target = T_pg.copy()
    touched: dict[str, Any] = {}

    def step() -> None:
        s = (d.time - t0) / config.approach_s
        if not touched or config.after_contact == "continue":
            target[:3, 3] = p0 + min_jerk(s)[0] * (p1 - p0)
        if not touched:
            what = _first_hand_contact(scene, obj, config.guard_on == "environment")
            if what is not None:
                palm = d.site_xpos[scene.palm_site].copy()
                touched.update(
                    first_touch=what,
                    first_touch_s=min(s, 1.0),
                    first_touch_distance=float(np.linalg.norm(palm - p1)),
                )
                if config.after_contact == "stop":
                    target[:3, 3] = palm
        arm.hold_pose(target, config.compliant_scale if touched else 1.0)
        hand.update(arm.dt)
        on_step()

    run_control(scene, arm, config.approach_s, step)
    details.update(touched or {"first_touch": None})
    return target


def _first_hand_contact(scene, obj: str | None, ignore_object: bool = False) -> str | None:
    """What an active contact of a hand geom touches: ``object`` (the one to grasp; never
    with ``ignore_object``), ``other_object``, ``environment`` (table, floor, tripod) or
    ``robot``; None if none."""
    d = scene.data
    n = d.ncon
    if n == 0:
        return None
    contact = d.contact
    geoms = contact.geom[:n]
    active = contact.efc_address[:n] >= 0
    on_hand = scene.is_hand_geom[geoms] & active[:, None]
    hits = [int(geoms[c, 1 - side]) for c, side in zip(*np.nonzero(on_hand), strict=True)]
    if not hits:
        return None
    target = set(scene.object_geoms[obj].tolist()) if obj is not None else set()
    others = {int(g) for name, gs in scene.object_geoms.items() if name != obj for g in gs}
    kinds = []
    for g in hits:
        if g in target:
            kinds.append("object")
        elif g in others:
            kinds.append("other_object")
        elif g in scene.robot_geoms:
            kinds.append("robot")
        else:
            kinds.append("environment")
    for kind in ("object", "other_object", "environment", "robot"):
        if kind in kinds and not (ignore_object and kind == "object"):
            return kind
    return None


def _hand_contact_force(scene) -> float:
    """Largest normal force (N) of an active contact between a hand geom and a non-robot geom."""
    d, m = scene.data, scene.model
    n = d.ncon
    if n == 0:
        return 0.0
    contact = d.contact
    geom = contact.geom[:n]
    on_hand = scene.is_hand_geom[geom]
    other = np.where(on_hand[:, 0], geom[:, 1], geom[:, 0])  # the geom that is not the hand's
    wanted = ((contact.efc_address[:n] >= 0) & (on_hand[:, 0] != on_hand[:, 1])
              & ~scene.is_robot_geom[other])
    best = 0.0
    wrench = np.zeros(6)
    for c in np.flatnonzero(wanted).tolist():  # in contact order, as a loop over all of them
        mujoco.mj_contactForce(m, d, c, wrench)
        best = max(best, float(wrench[0]))
    return best


def _line(
    scene,
    arm: ArmController,
    hand: HandController,
    T_goal: np.ndarray,
    duration: float,
    final_scale: float,
    final_fraction: float = 0.0,
    on_step: Callable[[], None] | None = None,
) -> None:
    """Palm along a straight minimum-jerk line to ``T_goal`` (orientation held at the goal's)
    under the operational-space law; the last ``final_fraction`` with stiffness ``final_scale``.
    ``on_step`` runs after every control period."""
    d = scene.data
    p0, p1 = d.site_xpos[scene.palm_site].copy(), T_goal[:3, 3]
    t0 = d.time
    target = T_goal.copy()

    def step() -> None:
        s = (d.time - t0) / duration
        target[:3, 3] = p0 + min_jerk(s)[0] * (p1 - p0)
        arm.hold_pose(target, final_scale if s >= 1.0 - final_fraction else 1.0)
        hand.update(arm.dt)
        if on_step is not None:
            on_step()

    run_control(scene, arm, duration, step)


class _ContactWatch:
    """Flags an object as lost after ``lost_s`` without any hand contact (checked at a low rate)."""

    def __init__(self, scene, obj: str, lost_s: float, every: int) -> None:
        self.scene, self.obj, self.lost_s, self.every = scene, obj, lost_s, every
        self.k = 0
        self.last_contact = scene.data.time

    def lost(self) -> bool:
        self.k += 1
        if self.k % self.every:
            return False
        t = self.scene.data.time
        if self.scene.hand_object_contacts(self.obj) > 0:
            self.last_contact = t
        return t - self.last_contact > self.lost_s


def _touching_environment(scene, geoms: np.ndarray) -> np.ndarray:
    """Per geom in ``geoms``: in contact with a static environment geom (table, floor, post)?"""
    d, m = scene.data, scene.model
    out = np.zeros(len(geoms), dtype=bool)
    for c in range(d.ncon):
        g1, g2 = d.contact.geom[c]
        for a, b in ((g1, g2), (g2, g1)):
            if m.body_weldid[m.geom_bodyid[b]] == 0 and b not in scene.robot_geoms:
                hit = np.nonzero(geoms == a)[0]
                out[hit] = True
    return out


def _robot_touching(scene, lookup: np.ndarray | None = None) -> bool:
    """Whether any geom of ``lookup`` (a boolean array over geom ids; default: every robot
    geom) is in contact with anything."""
    d = scene.data
    n = d.ncon
    if n == 0:
        return False
    lookup = scene.is_robot_geom if lookup is None else lookup
    return bool(np.count_nonzero(lookup[d.contact.geom[:n]]))
