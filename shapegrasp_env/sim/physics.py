"""Stepping MuJoCo without letting a blow-up pass silently.

MuJoCo resets the state when accelerations go bad (unless ``autoreset`` is disabled, which the
scenes do) and otherwise only counts warnings in ``data.warning``. ``step`` advances the
simulation and raises ``SimulationError`` as soon as a warning counter moved or the state is
no longer finite, so a trial reports ``sim_error`` instead of a result from a reset world.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

_WARNING_NAMES = [mujoco.mjtWarning(i).name for i in range(int(mujoco.mjtWarning.mjNWARNING))]


class SimulationError(RuntimeError):
    """The simulation produced a MuJoCo warning or a non-finite state."""


def warning_counts(data: mujoco.MjData) -> np.ndarray:
    """Current MuJoCo warning counters, one per ``mjtWarning``."""
    return np.asarray(data.warning.number, dtype=np.int64).copy()


def check_state(model: mujoco.MjModel, data: mujoco.MjData,
                baseline: np.ndarray | None = None) -> None:
    """Raise ``SimulationError`` on new warnings (versus ``baseline``) or non-finite qpos/qvel."""
    counts = data.warning.number
    base = 0 if baseline is None else baseline
    if np.any(counts > base):
        counts = warning_counts(data)
        base = np.zeros_like(counts) if baseline is None else baseline
        new = np.nonzero(counts > base)[0]
        names = ", ".join(f"{_WARNING_NAMES[i]} (x{counts[i] - base[i]})" for i in new)
        raise SimulationError(f"MuJoCo warning at t={data.time:.3f}s: {names}")
    if not (np.isfinite(data.qpos.sum()) and np.isfinite(data.qvel.sum())):
        raise SimulationError(f"non-finite state at t={data.time:.3f}s")


def step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
    """Advance ``nstep`` physics steps, then check for warnings and a non-finite state.

    Raises ``SimulationError``; the time check also catches an auto-reset in models that
    did not disable it.
    """
    _step_checked(model, data, nstep, data.warning.number, data.qpos, data.qvel)


class Stepper:
    """``step`` for one ``MjData``, many times (a control loop): the same physics call and
    checks, with the views of the warning counters and the state looked up once."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        self._warnings, self._qpos, self._qvel = data.warning.number, data.qpos, data.qvel

    def __call__(self, nstep: int = 1) -> None:
        _step_checked(self.model, self.data, nstep, self._warnings, self._qpos, self._qvel)


def _step_checked(model: mujoco.MjModel, data: mujoco.MjData, nstep: int,
                  warnings: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """``step`` given the views of ``data``'s warning counters, qpos and qvel."""
    t0 = data.time
    mujoco.mj_step(model, data, nstep)  # looked up per call (wrappers may patch it)
    if data.time < t0:
        raise SimulationError(
            f"simulation was reset (time went from {t0:.3f}s to {data.time:.3f}s)")
    # the common case in a few microseconds; check_state names what went wrong. One test for
    # both sums: not finite when either is not (or, both finite, their sum overflows: then
    # check_state finds nothing and returns)
    if _count_nonzero(warnings) or not math.isfinite(_sum(qpos) + _sum(qvel)):
        check_state(model, data)


_count_nonzero, _sum = np.count_nonzero, np.add.reduce
