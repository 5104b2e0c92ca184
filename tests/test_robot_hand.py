"""Barrett hand: preshapes, closing to the joint limits, TorqueSwitch breakaway and stall."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shapegrasp_env.sim.arm import ArmController, run_control
from shapegrasp_env.sim.hand import FINGERS, HandConfig, HandController, finger_joint_positions
from shapegrasp_env.sim.hand_frame import hand_pose
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.scene import (
    OBJECT_SITE_XY,
    TABLE_TOP_Z,
    PlacedObject,
    SceneConfig,
    build_scene,
)
from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial

CYLINDER = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)


def _close_in_free_space(hand_config: HandConfig, preshape: str = "cylindrical"):
    """Arm held at home (hand in the air), preshape, close; returns scene, hand, trajectory."""
    scene = build_scene("table", config=SceneConfig(hand=hand_config))
    arm = ArmController(scene)
    arm.hold_joints(scene.arm_q)
    hand = HandController(scene.model, scene.data, hand_config)
    hand.preshape(preshape)
    run_control(scene, arm, 0.6, lambda: hand.update(arm.dt))
    hand.start_close()
    traj = []

    def step() -> bool:
        hand.update(arm.dt)
        traj.append(finger_joint_positions(scene.model, scene.data))
        return hand.closed

    run_control(scene, arm, 3.0, step)
    return scene, hand, np.array(traj)


def test_without_object_the_fingers_close_to_their_limits():
    scene, hand, traj = _close_in_free_space(HandConfig())
    final = np.degrees(traj[-1])
    assert np.all(final[:, 0] > 139.0)  # inner range 0-140 deg
    assert np.all(final[:, 1] > 47.0)   # outer range 0-48 deg
    assert all(s == "at_limit" for s in hand.states().values())
    assert scene.data.ncon == 0 or not np.isin(scene.data.contact.geom[: scene.data.ncon],
                                               scene.hand_geoms).any()
    # while the clutch held (no contact), the outer joint followed the inner with ratio 1/3
    mid = traj[len(traj) // 3]
    assert mid[:, 1] == pytest.approx(mid[:, 0] / 3.0, abs=math.radians(2.0))


def test_spherical_preshape_spreads_fingers_120_degrees_apart():
    scene, hand, _ = _close_in_free_space(HandConfig(close_timeout_s=0.05), "spherical")
    m, d = scene.model, scene.data
    s1 = d.qpos[m.joint("f1_spread").qposadr[0]]
    s2 = d.qpos[m.joint("f2_spread").qposadr[0]]
    assert s1 == pytest.approx(math.radians(60), abs=math.radians(2))
    assert s2 == pytest.approx(s1, abs=1e-3)  # fingers 1 and 2 coupled symmetrically
    T = scene.palm_pose()
    # each finger closes toward its knuckle frame's -x: directions in the palm plane
    dirs = []
    for f in FINGERS:
        R = d.xmat[m.body(f"{f}_knuckle").id].reshape(3, 3)
        v = T[:3, :3].T @ (-R[:, 0])
        dirs.append(math.degrees(math.atan2(v[1], v[0])))
    def separation(a: float, b: float) -> float:
        diff = abs(a - b) % 360
        return min(diff, 360 - diff)

    seps = [separation(dirs[i], dirs[j]) for i, j in ((0, 1), (1, 2), (2, 0))]
    assert seps == pytest.approx([120, 120, 120], abs=3)


def test_lowered_breakaway_threshold_stops_fingers_without_contact():
    """The paper's premature breakaway: the clutch slips on the free-motion load alone."""
    scene, hand, traj = _close_in_free_space(HandConfig(breakaway_torque=0.01))
    final = np.degrees(traj[-1])
    assert np.all(final[:, 0] < 10.0)   # inner links stopped almost at once...
    assert np.all(final[:, 1] > 47.0)   # ...the outer links closed alone
    assert all(hand.fingers[f].breakaway_time is not None for f in FINGERS)
    n = scene.data.ncon
    assert n == 0 or not np.isin(scene.data.contact.geom[:n], scene.hand_geoms).any()


def test_breakaway_on_a_cylinder_from_the_joint_trajectories():
    """A touching finger's inner link stops while its outer link goes on; then it stalls."""
    x, y = OBJECT_SITE_XY
    z = TABLE_TOP_Z + 0.08
    thin = ObjectSpec("thin", (GeomSpec("cylinder", (0.03, 0.08)),), mass=0.2)
    scene = build_scene("table", [PlacedObject(thin, (x, y, z))])
    pose = hand_pose((x - 0.05, y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))  # palm 2 cm off
    out = run_grasp_trial(scene, pose, "cylindrical", TrialConfig(record=True, hold_s=0.0))
    traj = out.details["trajectory"]
    t, q = traj["t"], np.degrees(traj["q"])
    broke = [f for f in FINGERS if out.details["breakaway_s"][f] is not None]
    assert len(broke) >= 2
    for f in broke:
        i = FINGERS.index(f)
        tb = out.details["breakaway_s"][f]
        assert 0.1 < tb < 1.0                       # on the cylinder, long before the limit
        after = t >= tb + 0.02
        inner, outer = q[after, i, 0], q[t >= tb, i, 1]
        assert np.ptp(inner) < 1.0                  # worm drive: the inner link stays put
        assert outer.max() - outer[0] > 3.0         # the outer link kept closing
        assert inner[-1] < 100.0 and outer[-1] < 47.0   # stopped short of its limits: stall
        assert np.ptp(q[t > t[-1] - 0.05, i, 1]) < 0.3  # and stayed stopped
    assert all(s == "stalled" for s in out.details["finger_states"].values())
    assert out.details["contacts_closed"] >= 3


def test_hand_config_rejects_bad_values():
    with pytest.raises(ValueError, match="breakaway_torque"):
        HandConfig(breakaway_torque=0.0)
    with pytest.raises(ValueError, match="stall_margin"):
        HandConfig(stall_margin=0.9)
    with pytest.raises(ValueError, match="spherical_preclose"):
        HandConfig(spherical_preclose=(0.3, 0.3))
    with pytest.raises(ValueError, match="cylindrical_preclose"):
        HandConfig(cylindrical_preclose=(0.0, -0.1, 0.0))
    scene = build_scene("table")
    with pytest.raises(ValueError, match="preshape"):
        HandController(scene.model, scene.data, HandConfig()).preshape("pinch")


def _preshaped(kind: str):
    """Arm held at home, the hand preshaped for 0.6 s: scene and per-finger palm-frame data."""
    scene = build_scene("table")
    arm = ArmController(scene)
    arm.hold_joints(scene.arm_q)
    hand = HandController(scene.model, scene.data, HandConfig())
    hand.open()
    hand.preshape(kind)
    run_control(scene, arm, 0.6, lambda: hand.update(arm.dt))
    return scene, hand


def test_spherical_preshape_puts_the_three_fingertips_equally_far_from_the_closing_centre():
    """Fingers 1/2's inner joints are farther from where the closing lines meet than finger
    3's; the preshape pre-closes them so that all three tips reach a centred ball together."""
    scene, hand = _preshaped("spherical")
    m, d = scene.model, scene.data
    T = scene.palm_pose()
    q = np.degrees(finger_joint_positions(m, d))
    assert q[2, 0] == pytest.approx(0.0, abs=1.0)      # finger 3 stays open
    assert q[:2, 0] == pytest.approx([18.6, 18.6], abs=1.5)
    assert q[:2, 1] == pytest.approx(q[:2, 0] / 3.0, abs=1.0)  # outer coupled while engaged
    assert all(s == "open" for s in hand.states().values())
    # closing lines in the palm plane: through each inner joint along its knuckle's -x
    lines = []
    for f in FINGERS:
        p = T[:3, :3].T @ (d.xpos[m.body(f"{f}_inner").id] - T[:3, 3])
        v = T[:3, :3].T @ (-d.xmat[m.body(f"{f}_knuckle").id].reshape(3, 3)[:, 0])
        lines.append((p[:2], v[:2]))
    (p1, v1), (p3, v3) = lines[0], lines[2]
    s = np.linalg.solve(np.column_stack([v1, -v3]), p3 - p1)
    centre = p1 + s[0] * v1
    assert centre[0] == pytest.approx(-0.014, abs=0.002) and abs(centre[1]) < 1e-3
    tips = [T[:3, :3].T @ (d.site_xpos[m.site(f"{f}_tip").id] - T[:3, 3]) for f in FINGERS]
    radial = [float(np.linalg.norm(t[:2] - centre)) for t in tips]
    assert max(radial) - min(radial) < 0.003, radial
    assert 0.06 < min(radial) and max(radial) < 0.08  # room for balls up to ~14 cm


def test_cylindrical_preshape_keeps_the_fingers_open():
    scene, hand = _preshaped("cylindrical")
    q = np.degrees(finger_joint_positions(scene.model, scene.data))
    assert np.all(np.abs(q) < 1.0)
