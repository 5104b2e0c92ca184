"""Barrett BH8-262 control: preshapes, closing to stall, and the TorqueSwitch breakaway.

Each finger has one motor that drives its inner and outer joint through the TorqueSwitch. The
model has a position servo per joint (``bh8_262.xml``) whose force limit is the torque the
motor/worm can give; ``HandController`` is the motor and clutch:

* **engaged** (clutch holds): the motor advances at ``close_speed``; the inner servo target
  moves at that speed and the outer one at ``coupling`` times it. The inner servo's force is the
  torque the contacts oppose to the inner link (plus the tiny free-motion load), so physics
  decides when it exceeds ``breakaway_torque``;
* **broken away**: the inner target is frozen where it was (worm drive, not backdrivable: the
  servo holds it with the worm's force limit) and only the outer target keeps advancing;
* **stalled**: the joint the motor drives cannot follow its target any more (tracking error
  beyond what the saturated servo can give): the motor stops and keeps its stall torque;
* **at limit**: the driven joint reached its range without being blocked.

Premature breakaway (paper, sec. VI) appears when ``breakaway_torque`` is lowered below the
free-motion load: the inner link stops with no contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Literal

import mujoco
import numpy as np

from shapegrasp_env.config import NON_NEGATIVE, check_fields

Preshape = Literal["spherical", "cylindrical"]
FINGERS = ("f1", "f2", "f3")


@dataclass(frozen=True)
class HandConfig:
    """TorqueSwitch and motion parameters of the hand (defaults: hardware.md)."""

    breakaway_torque: float = 0.8
    """Inner-link torque (N m) at which the clutch slips. Not published; chosen so that ~20 N on
    the middle of the inner link breaks away, while the free-motion load (~0.05 N m) and a
    fingertip grazing the table do not (then the tip slides on along the table)."""
    close_speed: float = 2.44
    """Motor speed in inner-joint rad/s: 140 deg in ~1.0 s (hardware.md, unverified)."""
    outer_speed: float = 2.44
    """Outer-joint rad/s after breakaway (motor speed through the outer gear train)."""
    coupling: float = 1.0 / 3.0
    """Outer/inner ratio while the clutch holds (Barrett wiki; GraspIt d1*0.333)."""
    speed_ramp_s: float = 0.1
    """Time for the motor to reach full speed (keeps the start-up load below breakaway)."""
    stall_margin: float = 1.1
    """Stall when the driven joint lags its target by this factor times force_limit / kp."""
    spread_time_s: float = 0.5
    """Full 180 deg spread time (hardware.md, unverified)."""
    spherical_spread: float = math.radians(60.0)
    """Spread of the spherical preshape: fingers ~120 deg apart (hardware.md)."""
    cylindrical_spread: float = 0.0
    spherical_preclose: tuple[float, float, float] = (math.radians(18.6), math.radians(18.6), 0.0)
    """Inner-joint angles (rad) of fingers 1-3 the spherical preshape moves to before the grasp
    (outer = coupling x inner); the Barrett hand positions each finger on its own, and a
    preshape is a configuration of all internal degrees of freedom (paper, sec. III). Fingers
    1/2's inner joints are 79 mm from the point where the three closing lines meet, finger 3's
    36 mm: pre-closed 18.6 deg, their tips are as far from that point as finger 3's (69 mm),
    so all three reach a centred ball together instead of finger 3 pushing it out between
    fingers 1 and 2 (docs/robot.md)."""
    cylindrical_preclose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    close_timeout_s: float = 2.5

    def __post_init__(self) -> None:
        check_fields(self, default=NON_NEGATIVE)  # finite numbers (shapegrasp_env/config.py)
        for name in ("breakaway_torque", "close_speed", "outer_speed", "coupling",
                     "spread_time_s", "close_timeout_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"HandConfig.{name} must be positive, got {value}")
        for name in ("spherical_preclose", "cylindrical_preclose"):
            value = getattr(self, name)
            if len(value) != 3 or not all(0.0 <= v < math.radians(140.0) for v in value):
                raise ValueError(f"HandConfig.{name} must be 3 inner angles in [0, 140) deg, "
                                 f"got {value}")
        if self.stall_margin <= 1.0:
            raise ValueError(f"HandConfig.stall_margin must exceed 1, got {self.stall_margin}")


class FingerState(str, Enum):
    OPEN = "open"
    ENGAGED = "engaged"
    BROKEN = "broken_away"
    STALLED = "stalled"
    AT_LIMIT = "at_limit"


@dataclass
class _Finger:
    """Ids and state of one finger (mutable: the controller's own bookkeeping)."""

    inner_act: int
    outer_act: int
    inner_actadr: int
    outer_actadr: int
    inner_qadr: int
    outer_qadr: int
    outer_max: float
    state: FingerState = FingerState.OPEN
    open_target: float = 0.0  # inner motor position of the preshape (outer: coupling x it)
    inner_speed: float = 0.0
    outer_speed: float = 0.0
    breakaway_time: float | None = None
    stop_time: float | None = None


class HandController:
    """The motor + TorqueSwitch of each finger and the spread motor, run at the control rate.

    The finger servos' targets are their actuators' activations (``data.act``), integrated by
    MuJoCo from the speeds this controller commands, so they advance smoothly at every physics
    step; the controller decides the speeds (coupled, outer only, or stopped) once per period.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: HandConfig) -> None:
        self.model, self.data, self.config = model, data, config
        self.spread_act = model.actuator("spread").id
        self.spread_qadr = int(model.joint("f1_spread").qposadr[0])
        self.fingers: dict[str, _Finger] = {}
        for f in FINGERS:
            inner_a, outer_a = model.actuator(f"{f}_inner"), model.actuator(f"{f}_outer")
            self.fingers[f] = _Finger(
                inner_act=inner_a.id,
                outer_act=outer_a.id,
                inner_actadr=int(model.actuator_actadr[inner_a.id]),
                outer_actadr=int(model.actuator_actadr[outer_a.id]),
                inner_qadr=int(model.joint(f"{f}_inner").qposadr[0]),
                outer_qadr=int(model.joint(f"{f}_outer").qposadr[0]),
                outer_max=float(model.joint(f"{f}_outer").range[1]),
            )
        self._finger_list = list(self.fingers.values())
        f1 = self.fingers["f1"]

        def stall_lag(act: int) -> float:  # lag beyond which a saturated servo can't follow
            kp = float(model.actuator_gainprm[act, 0])
            return config.stall_margin * float(model.actuator_forcerange[act, 1]) / kp

        self._outer_stall_lag = stall_lag(f1.outer_act)
        self._inner_motor_max = float(model.actuator_actrange[f1.inner_act, 1])
        self.spread_target = float(data.qpos[self.spread_qadr])
        self._spread_goal = self.spread_target
        self._close_start: float | None = None
        self.open()

    # ------------------------------------------------------------------ commands
    def open(self) -> None:
        """Drive the fingers open (to joint zero) and re-engage the clutches."""
        for f in self.fingers.values():
            f.state = FingerState.OPEN
            f.open_target = 0.0
            f.inner_speed = f.outer_speed = -self.config.close_speed
            f.breakaway_time = f.stop_time = None
        self._close_start = None
        self._write()

    def preshape(self, kind: Preshape) -> None:
        """Start moving the spread to the preshape (``spherical`` or ``cylindrical``)."""
        if kind == "spherical":
            self._spread_goal = self.config.spherical_spread
            preclose = self.config.spherical_preclose
        elif kind == "cylindrical":
            self._spread_goal = self.config.cylindrical_spread
            preclose = self.config.cylindrical_preclose
        else:
            raise ValueError(f"preshape must be 'spherical' or 'cylindrical', got {kind!r}")
        for f, angle in zip(self.fingers.values(), preclose, strict=True):
            f.open_target = float(angle)

    def start_close(self) -> None:
        """Begin closing all fingers until each one stalls or reaches its limit."""
        self._close_start = self.data.time
        for f in self.fingers.values():
            f.state = FingerState.ENGAGED

    # ------------------------------------------------------------------ queries
    @property
    def closed(self) -> bool:
        """True once every finger has stopped (stall or limit) or the close timed out."""
        if self._close_start is None:
            return False
        if self.data.time - self._close_start > self.config.close_timeout_s:
            return True
        return all(f.state in (FingerState.STALLED, FingerState.AT_LIMIT)
                   for f in self.fingers.values())

    def states(self) -> dict[str, str]:
        return {name: f.state.value for name, f in self.fingers.items()}

    # ------------------------------------------------------------------ control step
    def update(self, dt: float) -> None:
        """Decide the motor speeds for the next control period ``dt`` and write them."""
        cfg, d = self.config, self.data
        step = math.pi / cfg.spread_time_s * dt
        self.spread_target += max(-step, min(step, self._spread_goal - self.spread_target))
        # this period's readings as Python floats (the same values; reads only, nothing below
        # writes act, actuator_force or qpos)
        act = d.act.tolist()
        fingers = self._finger_list
        v = cfg.close_speed
        for f in fingers:
            if f.state is _OPEN:  # motor to the preshape's finger position within dt, at
                # most close_speed
                f.inner_speed = max(-v, min(v, (f.open_target - act[f.inner_actadr]) / dt))
                f.outer_speed = max(-v, min(v, (cfg.coupling * f.open_target
                                                - act[f.outer_actadr]) / dt))
        if self._close_start is not None:
            now = d.time
            ramp = min(1.0, (now - self._close_start + dt) / cfg.speed_ramp_s)
            lag = self._outer_stall_lag
            force = q = None  # read once a finger needs them (none does once all stopped)
            for f in fingers:
                state = f.state
                if state is not _ENGAGED and state is not _BROKEN:
                    continue
                if q is None:
                    force, q = d.actuator_force.tolist(), d.qpos.tolist()
                if state is _ENGAGED:
                    if force[f.inner_act] >= cfg.breakaway_torque:
                        f.state = state = _BROKEN  # clutch slips; the worm holds the inner link
                        f.breakaway_time = now
                    elif act[f.outer_actadr] - q[f.outer_qadr] > lag:
                        self._stop(f, FingerState.STALLED)  # tip blocked while coupled
                    else:
                        f.inner_speed = cfg.close_speed * ramp
                        at_outer_limit = act[f.outer_actadr] >= f.outer_max
                        f.outer_speed = 0.0 if at_outer_limit else cfg.coupling * f.inner_speed
                        if act[f.inner_actadr] >= self._inner_motor_max:
                            self._stop(f, FingerState.AT_LIMIT)
                if state is _BROKEN:
                    f.inner_speed = 0.0
                    if act[f.outer_actadr] - q[f.outer_qadr] > lag:
                        self._stop(f, FingerState.STALLED)
                    elif act[f.outer_actadr] >= f.outer_max:
                        self._stop(f, FingerState.AT_LIMIT)
                    else:
                        f.outer_speed = cfg.outer_speed
        self._write()

    def _stop(self, f: _Finger, state: FingerState) -> None:
        f.state = state
        f.stop_time = self.data.time
        f.inner_speed = f.outer_speed = 0.0  # motor stopped; the servos keep their targets

    def _write(self) -> None:
        ctrl = self.data.ctrl
        ctrl[self.spread_act] = self.spread_target
        for f in self._finger_list:
            ctrl[f.inner_act] = f.inner_speed
            ctrl[f.outer_act] = f.outer_speed


_OPEN, _ENGAGED, _BROKEN = FingerState.OPEN, FingerState.ENGAGED, FingerState.BROKEN


def finger_joint_positions(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(3, 2) inner/outer joint angles of fingers 1-3, for logging trajectories."""
    adr = [[model.joint(f"{f}_{p}").qposadr[0] for p in ("inner", "outer")] for f in FINGERS]
    return data.qpos[np.array(adr)]
