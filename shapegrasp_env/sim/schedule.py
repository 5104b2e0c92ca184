"""Physics/control schedules of the grasp trial: the timestep and the control rate, together.

The trial's cost is its physics steps (``mj_step``, ~60 % at the reference 2 ms) plus the
Python of each control period (arm law, hand, checks: ``physics.step`` checks once per period).
A schedule chooses both: ``timestep`` goes into ``SceneConfig`` (``opt.timestep``), the
control rate into ``ArmConfig`` (the hand and the trial's watches run in the same period).
MuJoCo's own solver settings (``impratio`` 100, elliptic cones, Newton, line search) stay as
the scene files set them in every schedule: cutting them changed outcomes.

* ``reference``: 2 ms, 100 Hz (the default of ``SceneConfig`` / ``ArmConfig``).
* ``coarse``: 5 ms, 50 Hz (``COARSE``); compared with the reference on a recorded trial set
  (docs/robot.md, "Speed"); not the default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from shapegrasp_env.sim.arm import ArmConfig
from shapegrasp_env.sim.scene import SceneConfig


@dataclass(frozen=True)
class Schedule:
    """A physics timestep and a control rate whose period is a whole number of steps."""

    timestep: float
    """s per physics step (``SceneConfig.timestep``)."""
    control_hz: float
    """Arm/hand control rate (``ArmConfig.control_hz``)."""

    def __post_init__(self) -> None:
        if not (0 < self.timestep <= 0.01):
            raise ValueError(f"Schedule.timestep must be in (0, 0.01] s, got {self.timestep}")
        if not (self.control_hz > 0 and math.isfinite(self.control_hz)):
            raise ValueError(f"Schedule.control_hz must be positive, got {self.control_hz}")
        steps = 1.0 / (self.control_hz * self.timestep)
        if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"Schedule: the control period 1/{self.control_hz} s must be a whole number of "
                f"{self.timestep} s steps, got {steps:.3f} (ArmController would round it)")

    @property
    def steps_per_period(self) -> int:
        return round(1.0 / (self.control_hz * self.timestep))

    def scene_config(self, base: SceneConfig | None = None) -> SceneConfig:
        """``base`` (default ``SceneConfig()``) with this schedule's timestep."""
        return replace(base or SceneConfig(), timestep=self.timestep)

    def arm_config(self, base: ArmConfig | None = None) -> ArmConfig:
        """``base`` (default ``ArmConfig()``) with this schedule's control rate."""
        return replace(base or ArmConfig(), control_hz=self.control_hz)


REFERENCE = Schedule(timestep=0.002, control_hz=100.0)
COARSE = Schedule(timestep=0.005, control_hz=50.0)
"""5 ms steps, 10 steps per 20 ms control period: ~2.3x the reference's speed (benchmark trial
96-101x real time in CPU time on a loaded core). On 448 recorded trials its outcome agrees
with ``REFERENCE`` on 88.6 % (the reference against itself with the pre-grasps moved 0.1 mm:
96.4 %), with the same outcome rates (held 192 vs 194): docs/robot.md, "Speed"."""
SCHEDULES: dict[str, Schedule] = {"reference": REFERENCE, "coarse": COARSE}


def get_schedule(name: str) -> Schedule:
    """The schedule called ``name``; ValueError naming the known ones otherwise."""
    if name not in SCHEDULES:
        raise ValueError(f"schedule must be one of {sorted(SCHEDULES)}, got {name!r}")
    return SCHEDULES[name]
