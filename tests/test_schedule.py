"""Physics/control schedules (sim/schedule.py): the reference is the default, a coarse one
keeps MuJoCo's solver settings and gives the same grasp with fewer, longer steps."""

from __future__ import annotations

import pytest

from shapegrasp_env.sim.arm import ArmConfig, ArmController
from shapegrasp_env.sim.hand_frame import hand_pose
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.scene import (
    OBJECT_SITE_XY,
    TABLE_TOP_Z,
    PlacedObject,
    SceneConfig,
    build_scene,
)
from shapegrasp_env.sim.schedule import COARSE, REFERENCE, Schedule, get_schedule
from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial

CYLINDER = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)


def test_the_reference_schedule_is_the_default_physics_and_control():
    assert REFERENCE.timestep == SceneConfig().timestep
    assert REFERENCE.control_hz == ArmConfig().control_hz
    assert get_schedule("reference") is REFERENCE and get_schedule("coarse") is COARSE


def test_a_control_period_that_is_not_whole_steps_is_rejected():
    with pytest.raises(ValueError, match="whole number"):
        Schedule(timestep=0.004, control_hz=100.0)  # 2.5 steps: ArmController would round
    with pytest.raises(ValueError, match="timestep"):
        Schedule(timestep=0.02, control_hz=50.0)
    with pytest.raises(ValueError, match="control_hz"):
        Schedule(timestep=0.005, control_hz=0.0)
    with pytest.raises(ValueError, match="schedule must be one of"):
        get_schedule("fastest")


def _cylinder_trial(schedule: Schedule):
    x, y = OBJECT_SITE_XY
    z = TABLE_TOP_Z + 0.08
    scene = build_scene("table", [PlacedObject(CYLINDER, (x, y, z))], schedule.scene_config())
    pose = hand_pose((x - 0.05, y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    config = TrialConfig(hold_s=1.0, arm=schedule.arm_config())
    return scene, run_grasp_trial(scene, pose, "cylindrical", config)


def test_coarse_schedule_keeps_the_solver_and_holds_the_cylinder_as_the_reference_does():
    ref_scene, ref = _cylinder_trial(REFERENCE)
    scene, out = _cylinder_trial(COARSE)
    m, m_ref = scene.model, ref_scene.model
    assert m.opt.timestep == COARSE.timestep > m_ref.opt.timestep
    assert ArmController(scene, COARSE.arm_config()).nsub == COARSE.steps_per_period
    for name in ("impratio", "cone", "integrator", "solver", "iterations", "ls_iterations",
                 "tolerance", "noslip_iterations"):
        assert getattr(m.opt, name) == getattr(m_ref.opt, name), name
    assert ref.success and out.success, (ref.reason, out.reason)
    assert out.details["contacts_end"] > 0
    assert abs(out.lift_height - ref.lift_height) < 0.01  # same 30 cm lift, held alike
    # the same protocol in simulated time (one control period of rounding per phase)
    assert abs(out.sim_time - ref.sim_time) < 12 * (1.0 / COARSE.control_hz)
