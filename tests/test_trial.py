"""Grasp trials decided by physics: success, each failure reason, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shapegrasp_env.sim import physics
from shapegrasp_env.sim.hand import FINGERS
from shapegrasp_env.sim.hand_frame import hand_pose
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.scene import (
    OBJECT_SITE_XY,
    TABLE_TOP_Z,
    TRIPOD_TOP_Z,
    PlacedObject,
    build_scene,
)
from shapegrasp_env.sim.trial import REASONS, TrialConfig, run_grasp_trial

X, Y = OBJECT_SITE_XY
CYLINDER = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)
BALL = ObjectSpec("ball", (GeomSpec("sphere", (0.07,)),), mass=0.2)
LYING = ObjectSpec("lying", (GeomSpec("cylinder", (0.03, 0.08)),), mass=0.2)
LYING_QUAT = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # axis along world y


def _upright_cylinder_trial(config: TrialConfig | None = None, dx: float = 0.0, dy: float = 0.0):
    """Side grasp from the robot's side, palm 15 mm in front of the cylinder; the object
    can be displaced by (dx, dy) from where the pre-grasp expects it."""
    z = TABLE_TOP_Z + 0.08
    scene = build_scene("table", [PlacedObject(CYLINDER, (X + dx, Y + dy, z))])
    pose = hand_pose((X - 0.05, Y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    return scene, run_grasp_trial(scene, pose, "cylindrical", config)


def _ball_from_above(spec: ObjectSpec, kind: str = "table"):
    top = TRIPOD_TOP_Z if kind == "tripod" else TABLE_TOP_Z
    r = spec.geoms[0].size[0]
    scene = build_scene(kind, [PlacedObject(spec, (X, Y, top + r))])
    # palm 5 mm above the ball; the spherical preshape's fingertips clear the table
    pose = hand_pose((X, Y, top + 2 * r + 0.005), approach=(0, 0, -1), y_axis=(0, -1, 0))
    return scene, run_grasp_trial(scene, pose, "spherical")


def _held(out) -> None:
    assert out.success, (out.reason, out.details)
    assert out.reason is None
    assert out.lift_height > 0.8 * 0.30
    assert out.details["contacts_end"] > 0
    assert out.sim_time > 10.0  # the whole 10 s hold was simulated


def test_upright_cylinder_is_grasped_and_held_for_10_s():
    scene, out = _upright_cylinder_trial()
    _held(out)
    assert out.object_body == "cylinder"
    # still in the hand at the end: object moved with the palm, not just lifted once
    palm = scene.palm_pose()[:3, 3]
    assert np.linalg.norm(scene.object_pos("cylinder") - palm) < 0.1


def test_ball_on_the_table_is_grasped_from_above_and_held():
    _, out = _ball_from_above(BALL)
    _held(out)


def test_lying_cylinder_is_picked_from_above_with_fingertips_sliding_on_the_table():
    z = TABLE_TOP_Z + 0.03
    scene = build_scene("table", [PlacedObject(LYING, (X, Y, z), LYING_QUAT)])
    # palm 5 cm above the cylinder: the open fingertips rest on the table (compliant arm)
    pose = hand_pose((X, Y, TABLE_TOP_Z + 0.11), approach=(0, 0, -1), y_axis=(0, 1, 0))
    out = run_grasp_trial(scene, pose, "cylindrical", TrialConfig(record=True))
    _held(out)
    traj = out.details["trajectory"]
    slid = False
    for i in range(len(FINGERS)):
        touching = np.nonzero(traj["tip_env"][:, i])[0]
        if len(touching) < 2:
            continue
        tips = traj["tip_pos"][touching, i, :2]
        # horizontal travel of the fingertip while it touched the table
        slid |= float(np.linalg.norm(tips[-1] - tips[0])) > 0.01
    assert slid


class _ObjectInPalm:
    """Step observer: the object's position in the palm frame after every hold step."""

    def __init__(self, body: str) -> None:
        self.body, self.current, self.track = body, None, []

    def phase(self, name: str) -> None:
        self.current = name

    def after_step(self, scene) -> None:
        if self.current == "hold":
            T = scene.palm_pose()
            self.track.append(T[:3, :3].T @ (scene.object_pos(self.body) - T[:3, 3]))


@pytest.mark.parametrize("mass", [0.2, 0.6])
def test_object_does_not_creep_out_of_a_static_grasp(mass):
    """Static friction holds: in the 10 s hold the lying cylinder moves < 3 mm in the palm
    frame (MuJoCo's soft friction let it creep 10-13 mm at impratio 10; 1-2 mm at 100)."""
    spec = ObjectSpec("lying", (GeomSpec("cylinder", (0.03, 0.08)),), mass=mass)
    scene = build_scene("table", [PlacedObject(spec, (X, Y, TABLE_TOP_Z + 0.03), LYING_QUAT)])
    watch = _ObjectInPalm("lying")
    scene.step_observer = watch
    pose = hand_pose((X, Y, TABLE_TOP_Z + 0.11), approach=(0, 0, -1), y_axis=(0, 1, 0))
    _held(run_grasp_trial(scene, pose, "cylindrical"))
    track = np.array(watch.track)
    assert len(track) >= 900  # the whole hold at 100 Hz was watched
    assert np.linalg.norm(track[-1] - track[0]) < 0.003


def test_same_pregrasp_30_cm_from_the_object_fails_with_no_contact():
    _, out = _upright_cylinder_trial(dy=-0.30)
    assert not out.success and out.reason == "no_contact"


def test_pose_out_of_reach_fails_with_unreachable():
    scene = build_scene("table", [PlacedObject(CYLINDER, (X, Y, TABLE_TOP_Z + 0.08))])
    pose = hand_pose((1.6, 0.0, 0.5), approach=(1, 0, 0), y_axis=(0, 0, 1))
    q_before = scene.arm_q
    out = run_grasp_trial(scene, pose, "cylindrical")
    assert out.reason == "unreachable" and not out.success
    assert np.array_equal(scene.arm_q, q_before)  # nothing was simulated


def test_low_friction_ball_slips_where_the_normal_one_holds():
    """Side grasp of a heavy ball: friction holds it (the fingers' plane passes its centre)."""
    outcomes = {}
    for friction in (0.8, 0.02):
        ball = ObjectSpec("ball", (GeomSpec("sphere", (0.07,)),), mass=1.0, friction=friction)
        z = TABLE_TOP_Z + 0.07
        scene = build_scene("table", [PlacedObject(ball, (X, Y, z))])
        pose = hand_pose((X - 0.085, Y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
        outcomes[friction] = run_grasp_trial(scene, pose, "cylindrical")
    _held(outcomes[0.8])
    assert outcomes[0.02].reason in ("slipped", "dropped")
    assert outcomes[0.02].lift_height < 0.1


def test_lowered_breakaway_threshold_makes_the_cylinder_grasp_fail():
    """Premature breakaway (paper sec. VI): the inner links stop before touching the object."""
    from shapegrasp_env.sim.hand import HandConfig
    from shapegrasp_env.sim.scene import SceneConfig

    z = TABLE_TOP_Z + 0.08
    scene = build_scene("table", [PlacedObject(CYLINDER, (X, Y, z))],
                        SceneConfig(hand=HandConfig(breakaway_torque=0.01)))
    pose = hand_pose((X - 0.05, Y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    out = run_grasp_trial(scene, pose, "cylindrical")
    assert out.reason == "no_contact"  # the same pre-grasp succeeds at the default threshold
    assert all(t is not None and t < 0.15 for t in out.details["breakaway_s"].values())


def test_upright_cylinder_on_the_tripod_is_grasped():
    z = TRIPOD_TOP_Z + 0.08
    scene = build_scene("tripod", [PlacedObject(CYLINDER, (X, Y, z))])
    pose = hand_pose((X - 0.05, Y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    _held(run_grasp_trial(scene, pose, "cylindrical"))


def test_tripod_holds_the_object_quasi_statically():
    """The sticky top keeps a tall cylinder up against a sideways push that would topple it."""
    z = TRIPOD_TOP_Z + 0.08
    for adhesion, stays in ((1.0, True), (0.0, False)):
        from shapegrasp_env.sim.scene import SceneConfig

        scene = build_scene("tripod", [PlacedObject(CYLINDER, (X, Y, z))],
                            SceneConfig(tripod_adhesion=adhesion))
        body = scene.model.body("cylinder").id
        for _ in range(100):  # 0.2 s push of 1 N at the centre of mass
            scene.data.xfrc_applied[body, :3] = (1.0, 0.0, 0.0)
            physics.step(scene.model, scene.data, 1)
        scene.data.xfrc_applied[body] = 0.0
        physics.step(scene.model, scene.data, 500)
        upright = scene.data.xmat[body].reshape(3, 3)[2, 2] > 0.99
        assert upright == stays


def test_same_inputs_give_the_same_outcome_and_final_state():
    config = TrialConfig(hold_s=1.0)
    scene_a, a = _upright_cylinder_trial(config)
    scene_b, b = _upright_cylinder_trial(config)
    assert (a.success, a.reason, a.lift_height, a.sim_time) == (b.success, b.reason, b.lift_height,
                                                               b.sim_time)
    assert np.array_equal(scene_a.data.qpos, scene_b.data.qpos)
    assert np.array_equal(scene_a.data.qvel, scene_b.data.qvel)
    # Scene.reset() restores the start: the same scene gives the same trial again
    final = scene_a.data.qpos.copy()
    scene_a.reset()
    pose = hand_pose((X - 0.05, Y, TABLE_TOP_Z + 0.08), approach=(1, 0, 0), y_axis=(0, 0, 1))
    again = run_grasp_trial(scene_a, pose, "cylindrical", config)
    assert again.sim_time == a.sim_time and np.array_equal(scene_a.data.qpos, final)


def test_a_blow_up_is_reported_as_sim_error():
    z = TABLE_TOP_Z + 0.08
    scene = build_scene("table", [PlacedObject(CYLINDER, (X, Y, z))])
    scene.data.qvel[-1] = np.nan  # a corrupted state must not be reset away silently
    pose = hand_pose((X - 0.05, Y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    out = run_grasp_trial(scene, pose, "cylindrical")
    assert out.reason == "sim_error"
    assert "BADQVEL" in out.details["error"] or "non-finite" in out.details["error"]


def test_physics_step_raises_on_mujoco_warnings():
    scene = build_scene("table")
    scene.data.qacc_warmstart[:] = 0
    scene.data.qpos[0] = np.inf
    with pytest.raises(physics.SimulationError):
        physics.step(scene.model, scene.data, 5)


def test_bad_inputs_are_rejected():
    scene = build_scene("table", [PlacedObject(CYLINDER, (X, Y, TABLE_TOP_Z + 0.08))])
    with pytest.raises(ValueError, match="preshape"):
        run_grasp_trial(scene, np.eye(4), "pinch")
    with pytest.raises(ValueError, match="4x4"):
        run_grasp_trial(scene, np.eye(3), "spherical")
    with pytest.raises(ValueError, match="object_body"):
        run_grasp_trial(scene, np.eye(4), "spherical", object_body="nope")
    with pytest.raises(ValueError, match="lift_height"):
        TrialConfig(lift_height=0.0)
    assert set(REASONS) == {"unreachable", "collision", "no_contact", "slipped", "dropped",
                            "sim_error"}


def test_hand_blocked_before_the_pregrasp_fails_with_collision():
    """A 500 kg block stands where the hand should arrive: it is stopped before closing."""
    z = TABLE_TOP_Z + 0.08
    wall = ObjectSpec("wall", (GeomSpec("box", (0.04, 0.12, 0.08)),), mass=500.0)
    scene = build_scene("table", [PlacedObject(wall, (X, Y, z))])
    # pre-grasp 8 cm inside the block's near face (x - 0.04): the open fingers (reaching ~10 cm
    # ahead of the palm) meet the face before the palm even gets to the intermediate pose
    pose = hand_pose((X + 0.04, Y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    out = run_grasp_trial(scene, pose, "cylindrical")
    assert out.reason == "collision", out.details
    # blocked on the way (joint-space move) or short of the pre-grasp while touching
    assert out.details.get("blocked_at") == "transit" or (
        out.details["approach_pos_error"] > 0.10 and out.details["touching"])
    assert "finger_states" not in out.details  # it never closed


def _small_ball_from_above(radius: float, hand, palm_shift: float, dy: float = 0.0):
    """A light 5-8 cm ball on the table, pre-grasp as perception places it: palm 15 mm above
    the top, approach straight down, the palm ``palm_shift`` toward fingers 1/2 (hand +x)."""
    from shapegrasp_env.sim.scene import SceneConfig

    ball = ObjectSpec("ball", (GeomSpec("sphere", (radius,)),), mass=0.06)
    scene = build_scene("table", [PlacedObject(ball, (X, Y, TABLE_TOP_Z + radius + 0.001))],
                        SceneConfig(hand=hand))
    # hand +x = world -x here
    pose = hand_pose((X - palm_shift, Y + dy, TABLE_TOP_Z + 2 * radius + 0.015),
                     approach=(0, 0, -1), y_axis=(0, 1, 0))
    return run_grasp_trial(scene, pose, "spherical", TrialConfig(hold_s=1.0))


@pytest.mark.parametrize("radius", [0.0335, 0.038])
def test_small_ball_from_above_needs_the_preclosed_preshape_and_the_centred_palm(radius):
    """Tennis ball / orange: the open fingertips land on the table and slide in below the
    equator. Pre-closed fingers 1/2 (all tips as far from the closing centre) with the ball
    at the closing centre cage it; fully open fingers let finger 3 push it out between
    fingers 1 and 2 (no contact left after closing); the palm centred over the ball instead
    squeezes it out or drops it."""
    from shapegrasp_env.sim.hand import HandConfig

    preclosed, open_hand = HandConfig(), HandConfig(spherical_preclose=(0.0, 0.0, 0.0))
    assert min(preclosed.spherical_preclose[:2]) > math.radians(15)
    for dy in (0.0, 0.005):
        out = _small_ball_from_above(radius, preclosed, 0.014, dy)
        assert out.success, (dy, out.reason, out.details.get("finger_states"))
        assert out.lift_height > 0.8 * 0.30
    assert _small_ball_from_above(radius, open_hand, 0.014).reason == "no_contact"
    assert not _small_ball_from_above(radius, preclosed, 0.0).success


def _lying_cylinder_from_too_low(config: TrialConfig):
    """Pre-grasp 5 mm above a lying cylinder: the open fingertips (12.4 cm ahead of the palm)
    meet the table 6 cm before the palm gets there."""
    scene = build_scene("table", [PlacedObject(LYING, (X, Y, TABLE_TOP_Z + 0.03), LYING_QUAT)])
    pose = hand_pose((X, Y, TABLE_TOP_Z + 0.065), approach=(0, 0, -1), y_axis=(0, 1, 0))
    return run_grasp_trial(scene, pose, "cylindrical", config)


def test_guarded_approach_goes_compliant_at_the_first_table_contact_and_closes_from_there():
    guarded = _lying_cylinder_from_too_low(TrialConfig(hold_s=1.0))
    d = guarded.details
    assert d["first_touch"] == "environment"
    assert d["first_touch_distance"] > 0.04  # the fingertips met the table well short
    # the impact is all the table takes: no full-stiffness push through it afterwards
    assert d["approach_max_force"] < 50.0, d["approach_max_force"]
    assert d["approach_rest_force"] < 5.0  # resting on its fingertips, compliant
    # it closed from where the table stopped it (not pushed on to the pre-grasp) and held
    assert abs(d["approach_pos_error"] - d["first_touch_distance"]) < 0.015
    assert guarded.success, guarded.reason
    # the time-switched approach (compliant only for its last 20 %) drives the fingertips
    # into the table at full stiffness
    timed = _lying_cylinder_from_too_low(TrialConfig(hold_s=1.0, guarded=False))
    assert timed.details["approach_max_force"] > 70.0, timed.details["approach_max_force"]


def test_guarded_approach_pushes_on_through_the_object_it_grasps():
    """Contacts with the grasped object do not make the hand compliant: the fingertips meet
    the 14 cm ball 8 cm before the pre-grasp and the hand pushes on to surround it. (Stopped
    on top instead, the fingertips still hold the ball since static friction is stiff,
    impratio 100; they failed at impratio 10.)"""
    _, out = _ball_from_above(BALL)
    _held(out)
    assert out.details["approach_pos_error"] < 0.04
    config = TrialConfig(hold_s=1.0, guard_on="any")
    r = BALL.geoms[0].size[0]
    scene = build_scene("table", [PlacedObject(BALL, (X, Y, TABLE_TOP_Z + r))])
    pose = hand_pose((X, Y, TABLE_TOP_Z + 2 * r + 0.005), approach=(0, 0, -1), y_axis=(0, -1, 0))
    stopped = run_grasp_trial(scene, pose, "spherical", config)
    assert stopped.details["first_touch"] == "object"
    assert stopped.details["approach_pos_error"] > 0.06  # compliant from there: stuck on top


def test_bad_guard_options_are_rejected():
    with pytest.raises(ValueError, match="guard_on"):
        TrialConfig(guard_on="table")
    with pytest.raises(ValueError, match="after_contact"):
        TrialConfig(after_contact="halt")


def _plate_from_above(radius: float):
    """Disk pre-grasp of a 2 cm plate: approach along its normal, palm 7 cm off the face."""
    h = 0.02
    plate = ObjectSpec("plate", (GeomSpec("cylinder", (radius, h / 2)),), mass=0.2)
    scene = build_scene("table", [PlacedObject(plate, (X, Y, TABLE_TOP_Z + h / 2))])
    pose = hand_pose((X, Y, TABLE_TOP_Z + h + 0.07), approach=(0, 0, -1), y_axis=(0, 1, 0))
    return run_grasp_trial(scene, pose, "spherical", TrialConfig(hold_s=1.0))


def test_disk_grasp_needs_the_rim_inside_the_open_fingertips():
    """The open spherical preshape's fingertips land 6.4-8.3 cm from the palm axis: they
    slide in on the table and close on a small plate's rim, and land on a large plate's face
    (nothing to close on). Perception's disk size limit lies between the two."""
    from shapegrasp_env.perception.config import DiskConfig

    small = _plate_from_above(0.05)
    assert small.success, small.reason
    assert small.details["first_touch"] == "environment"  # the fingertips reached the table
    large = _plate_from_above(0.09)
    assert large.reason == "no_contact"
    assert large.details["first_touch"] is None  # on the face: the table was never reached
    assert 0.05 < DiskConfig().max_radius < 0.09
