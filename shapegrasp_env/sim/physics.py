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
    t0 = data.time
    mujoco.mj_step(model, data, nstep)
    if data.time < t0:
        raise SimulationError(
            f"simulation was reset (time went from {t0:.3f}s to {data.time:.3f}s)")
    # the common case in a few microseconds; check_state names what went wrong
    if (data.warning.number.any() or not math.isfinite(data.qpos.sum())
            or not math.isfinite(data.qvel.sum())):
        check_state(model, data)
