"""Whole grasp trial (approach, close, lift, 10 s hold) wall time versus simulated time.

Runs the hand-placed side grasp of an upright cylinder on the table ``--repeats`` times (a
fresh scene each time, single thread) and reports the median: ``wall_s`` per trial,
``sim_s`` simulated per trial, ``realtime_factor`` = sim_s / wall_s, and the same from the
thread's CPU time (``cpu_s``, ``cpu_realtime_factor``), which a busy machine inflates less.

The floor, measured in the same run right after each trial: the trial's physics alone. Every
``mujoco.mj_step`` call of the trial is recorded with its controls (``data.ctrl``), then the
trial's initial state is restored and the same calls are replayed with plain ``mj_step`` and
no controller, checks or Python around them (``floor_wall_s``, ``floor_cpu_s``,
``floor_realtime_factor`` = sim_s / floor_wall_s, ``floor_ratio`` = median of wall_s /
floor_wall_s per trial: what the controller costs on top of the physics; ``floor_cpu_ratio``
and ``floor_cpu_realtime_factor``: the same from the thread's CPU times).
``floor_replay_max_diff`` is the largest difference between the replay's final qpos/qvel and
the trial's (0: the controls are the whole input the physics had). ``--schedule coarse`` times
the trial under ``sim.schedule.COARSE`` (timestep, control rate; reported as ``schedule``,
``timestep``, ``control_hz``).
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from shapegrasp_env.sim.hand_frame import hand_pose
from shapegrasp_env.sim.object_spec import GeomSpec, ObjectSpec
from shapegrasp_env.sim.scene import OBJECT_SITE_XY, TABLE_TOP_Z, PlacedObject, build_scene
from shapegrasp_env.sim.schedule import SCHEDULES, get_schedule
from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="trials to time (median reported)")
    parser.add_argument("--hold-s", type=float, default=10.0, help="hold time of each trial")
    parser.add_argument("--schedule", default="reference", choices=sorted(SCHEDULES),
                        help="physics timestep and control rate (sim/schedule.py)")


class StepRecorder:
    """While active, records the controls and step count of every ``mujoco.mj_step`` call on
    one ``MjData`` (a wrapper around the function; the physics is the same)."""

    def __init__(self, data: mujoco.MjData) -> None:
        self.data = data
        self.calls: list[tuple[np.ndarray, int]] = []
        self._step = None

    def __enter__(self) -> StepRecorder:
        step, target = mujoco.mj_step, self.data

        def recording_step(model, data, nstep=1):
            if data is target:
                self.calls.append((data.ctrl.copy(), nstep))
            step(model, data, nstep)

        self._step, mujoco.mj_step = step, recording_step
        return self

    def __exit__(self, *exc) -> None:
        mujoco.mj_step = self._step


def replay(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray, calls) -> float:
    """Restore ``state`` and replay the recorded steps with bare ``mj_step``; thread CPU s."""
    mujoco.mj_setState(model, data, state, _STATE)
    step, ctrl = mujoco.mj_step, data.ctrl
    c0 = time.thread_time()
    for controls, nstep in calls:
        ctrl[:] = controls
        step(model, data, nstep)
    return time.thread_time() - c0


def _state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(model, _STATE))
    mujoco.mj_getState(model, data, state, _STATE)
    return state


def run(args: argparse.Namespace) -> dict:
    if args.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {args.repeats}")
    schedule = get_schedule(getattr(args, "schedule", "reference"))
    trial_config = TrialConfig(hold_s=args.hold_s, arm=schedule.arm_config())
    x, y = OBJECT_SITE_XY
    z = TABLE_TOP_Z + 0.08
    cylinder = ObjectSpec("cylinder", (GeomSpec("cylinder", (0.035, 0.08)),), mass=0.3)
    pose = hand_pose((x - 0.05, y, z), approach=(1, 0, 0), y_axis=(0, 0, 1))
    walls, cpus, sims, successes = [], [], [], 0
    floor_walls, floor_cpus, ratios, diffs = [], [], [], []
    for _ in range(args.repeats):
        scene = build_scene("table", [PlacedObject(cylinder, (x, y, z))],
                            schedule.scene_config())
        start = _state(scene.model, scene.data)
        with StepRecorder(scene.data) as recorder:
            cpu0 = time.thread_time()
            out = run_grasp_trial(scene, pose, "cylindrical", trial_config)
            cpus.append(time.thread_time() - cpu0)
        walls.append(out.wall_time)
        sims.append(out.sim_time)
        successes += out.success
        end = np.concatenate([scene.data.qpos, scene.data.qvel])
        wall0 = time.perf_counter()
        floor_cpus.append(replay(scene.model, scene.data, start, recorder.calls))
        floor_walls.append(time.perf_counter() - wall0)
        ratios.append(out.wall_time / floor_walls[-1])
        replayed = np.concatenate([scene.data.qpos, scene.data.qvel])
        diffs.append(float(np.abs(replayed - end).max()))
    wall, sim, cpu = statistics.median(walls), statistics.median(sims), statistics.median(cpus)
    floor_wall = statistics.median(floor_walls)
    cpu_ratio = statistics.median([c / f for c, f in zip(cpus, floor_cpus, strict=True)])
    # cpu_s (this thread's CPU time) shows the one-core cost when the machine is shared
    return {"wall_s": wall, "sim_s": sim, "realtime_factor": sim / wall, "cpu_s": cpu,
            "cpu_realtime_factor": sim / cpu, "repeats": args.repeats, "successes": successes,
            "floor_wall_s": floor_wall, "floor_cpu_s": statistics.median(floor_cpus),
            "floor_realtime_factor": sim / floor_wall, "floor_ratio": statistics.median(ratios),
            "floor_cpu_ratio": cpu_ratio,
            "floor_cpu_realtime_factor": sim / statistics.median(floor_cpus),
            "floor_replay_max_diff": max(diffs), "schedule": getattr(args, "schedule", "reference"),
            "timestep": schedule.timestep, "control_hz": schedule.control_hz}  # fmt: skip
