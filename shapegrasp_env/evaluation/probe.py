"""The state-restore trial probe: every candidate of an observed table, run from the same state.

At an env's current observation (after ``reset()`` or a "next viewpoint" step) ``snapshot``
saves everything a grasp trial or the next observation reads: the MuJoCo state
(``mj_getState(..., mjSTATE_INTEGRATION)``: time, qpos, qvel, act, the solver's warm start,
ctrl, applied forces...), a full copy of ``MjData`` (``mj_copyData``: the quantities derived at
the last step too -- mass matrix, site poses, contacts, warning counters -- which the first
control step of a trial reads before the physics has stepped once), the env's RNG state and
its episode counters. ``probe_table`` runs the physical trial of every filled slot, restoring
that snapshot before each trial and after the last, so each outcome is exactly what
``env.step(slot)`` would have given at that observation, and the episode can go on
("next viewpoint") as if no trial had run.

The trial is ``sim.trial.run_grasp_trial`` with the same pre-grasp, preshape, trial config and
target object that ``env.step`` passes. The trial writes only ``MjData`` (and the IK scratch
data, which is overwritten from ``data.qpos`` before every use), never the model, so restoring
the data restores the world. ``env.step`` in the clutter scenario also takes a held object out
of the scene after a success (``_drop_in_bin`` edits model fields); the probe never does: it
reports trials, not what the episode does after one. The scripts use it on single-object
scenes (tripod, table).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from shapegrasp_env.envs.candidates import STRATEGIES
from shapegrasp_env.sim import trial as trial_mod

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
"""What ``mj_getState`` saves: the whole integration state (time, qpos, qvel, act, warm start,
ctrl, applied forces, mocap, equality flags, user data, plugin and history state)."""

_ENV_FIELDS = ("_sim_time", "_attempts", "_remaining", "_viewpoint", "_skipped_viewpoints",
               "_unreachable_viewpoint", "_timings")
"""Episode state of ``ShapeGraspEnv`` that a step reads or changes (copied, restored)."""


@dataclass
class EnvSnapshot:
    """One observation's world and episode state (see the module docstring)."""

    state: np.ndarray
    """``mj_getState(model, data, state, mjSTATE_INTEGRATION)``, float64."""
    data: mujoco.MjData
    rng_state: dict[str, Any]
    fields: dict[str, Any]


def snapshot(env: gym.Env) -> EnvSnapshot:
    """Save the state of ``env`` (a ShapeGrasp env or a wrapper of one) at its observation."""
    base = _base(env)
    model, data = base._scene.model, base._scene.data
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC), dtype=np.float64)
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    copy = mujoco.MjData(model)
    mujoco.mj_copyData(copy, model, data)
    fields = {name: _copy_value(getattr(base, name)) for name in _ENV_FIELDS}
    return EnvSnapshot(state=state, data=copy,
                       rng_state=_copy_value(base.np_random.bit_generator.state), fields=fields)


def restore(env: gym.Env, snap: EnvSnapshot) -> None:
    """Put ``env`` back into the snapshot's state (MuJoCo data, RNG, episode counters)."""
    base = _base(env)
    model, data = base._scene.model, base._scene.data
    mujoco.mj_copyData(data, model, snap.data)
    base.np_random.bit_generator.state = _copy_value(snap.rng_state)
    for name, value in snap.fields.items():
        setattr(base, name, _copy_value(value))


@dataclass(frozen=True)
class SlotTrial:
    """The trial of one candidate slot, from the observation's restored state."""

    slot: int
    strategy: str
    score: float
    preshape: str
    features: np.ndarray
    """The slot's observation row, ``obs["candidates"][slot]`` (float32)."""
    success: bool
    reason: str | None
    """None on success, else one of ``sim.trial.REASONS``."""
    lift_height: float
    sim_time: float
    wall_time: float
    object: str | None
    diagnosis: dict[str, Any] = field(default_factory=dict)
    """Trial details for diagnosis (where the trial got that far): approach_pos_error (m),
    approach_rot_error (rad), touching / arm_touching (the robot touched something during the
    approach), via_offset, unreachable / blocked_at (why it stopped), close_s, finger_states,
    breakaway_s, contacts_closed, rise_after_lift, dropped_after_s, contacts_end; of the
    guarded approach: first_touch (what a hand geom touched first), first_touch_s,
    first_touch_distance (palm to pre-grasp then, m); approach_max_force and
    approach_rest_force (N: the largest hand contact force during the approach, and at its
    end)."""

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["features"] = [float(x) for x in self.features]
        return out


_DIAGNOSIS_KEYS = ("approach_pos_error", "approach_rot_error", "touching", "arm_touching",
                   "via_offset", "unreachable", "blocked_at", "close_s", "finger_states",
                   "breakaway_s", "contacts_closed", "rise_after_lift", "dropped_after_s",
                   "contacts_end", "error", "first_touch", "first_touch_s",
                   "first_touch_distance", "approach_max_force", "approach_rest_force")


def run_slot_trial(env: gym.Env, slot: int) -> SlotTrial:
    """The physical trial of ``slot`` from the env's current state, as ``env.step`` runs it.

    Leaves the env in the state after the trial (``probe_table`` restores it). ValueError for
    a slot outside the table or an empty one.
    """
    base = _base(env)
    table = base._table
    if table is None:
        raise RuntimeError("call reset() before probing")
    if not 0 <= slot < len(table.slots):
        raise ValueError(f"slot must be in [0, {len(table.slots) - 1}], got {slot}")
    pregrasp = table.slots[slot]
    if pregrasp is None:
        raise ValueError(f"slot {slot} is empty in this candidate table")
    outcome = trial_mod.run_grasp_trial(base._scene, pregrasp.pose, pregrasp.preshape,
                                        base._trial_config(), base._target_body(pregrasp))
    details = outcome.details
    diagnosis = {k: _plain(details[k]) for k in _DIAGNOSIS_KEYS if k in details}
    return SlotTrial(
        slot=int(slot),
        strategy=pregrasp.strategy,
        score=float(pregrasp.score),
        preshape=pregrasp.preshape,
        features=table.features[slot].copy(),
        success=bool(outcome.success),
        reason=outcome.reason,
        lift_height=float(outcome.lift_height),
        sim_time=float(outcome.sim_time),
        wall_time=float(outcome.wall_time),
        object=outcome.object_body,
        diagnosis=diagnosis,
    )


def filled_slots(env: gym.Env) -> list[int]:
    """The slots of the current candidate table that hold a pre-grasp."""
    return [i for i, pg in enumerate(_base(env)._table.slots) if pg is not None]


def probe_table(env: gym.Env, slots: Sequence[int] | None = None) -> list[SlotTrial]:
    """Trials of ``slots`` (default: every filled slot), each from the current observation's
    restored state; the env is left exactly as it was before (state restored after the last)."""
    slots = filled_slots(env) if slots is None else list(slots)
    snap = snapshot(env)
    trials = []
    try:
        for slot in slots:
            restore(env, snap)
            trials.append(run_slot_trial(env, slot))
    finally:
        restore(env, snap)
    return trials


@dataclass(frozen=True)
class ProbedTable:
    """One observed candidate table and the trials of its filled slots."""

    step: int
    """Index of the table in its episode (0 = the reset's observation)."""
    viewpoint: int
    """``info["viewpoint"]`` of the observation (skipped unreachable viewpoints advance it)."""
    features: np.ndarray
    """(K, F) float32, ``obs["candidates"]``."""
    mask: np.ndarray
    """(K + 1,) int8, ``obs["action_mask"]``."""
    state: np.ndarray
    """The observation's ``mj_getState`` vector (mjSTATE_INTEGRATION)."""
    trials: tuple[SlotTrial, ...]
    unreachable_viewpoint: bool = False

    def outcome(self, slot: int) -> SlotTrial | None:
        for t in self.trials:
            if t.slot == slot:
                return t
        return None


@dataclass(frozen=True)
class ProbedEpisode:
    """The candidate tables of one seeded episode along its "next viewpoint" path."""

    seed: int
    objects: tuple[str, ...]
    tables: tuple[ProbedTable, ...]
    truncated_after_last: bool
    """True when "next viewpoint" at the last table ends the episode (always, when every
    viewpoint was probed; False when the probe stopped early at ``max_tables``)."""


def probe_episode(env: gym.Env, seed: int, options: dict[str, Any] | None = None,
                  max_tables: int | None = None) -> ProbedEpisode:
    """Reset with ``seed``, probe the table at each viewpoint and step "next viewpoint" through
    all of them (or only the first ``max_tables``)."""
    obs, info = env.reset(seed=seed, options=options)
    base = _base(env)
    tables: list[ProbedTable] = []
    truncated = False
    while True:
        trials = probe_table(env)
        state = np.empty(mujoco.mj_stateSize(base._scene.model, STATE_SPEC))
        mujoco.mj_getState(base._scene.model, base._scene.data, state, STATE_SPEC)
        tables.append(ProbedTable(
            step=len(tables), viewpoint=int(info["viewpoint"]),
            features=np.asarray(obs["candidates"]).copy(),
            mask=np.asarray(obs["action_mask"]).copy(), state=state, trials=tuple(trials),
            unreachable_viewpoint=bool(info["unreachable_viewpoint"])))
        if max_tables is not None and len(tables) >= max_tables:
            break
        obs, _, terminated, truncated, info = env.step(base.next_viewpoint_action)
        if terminated or truncated:
            break
    return ProbedEpisode(seed=int(seed), objects=tuple(info["objects"]), tables=tuple(tables),
                         truncated_after_last=bool(truncated))


def policy_choice(policy, episode: ProbedEpisode) -> tuple[ProbedTable, SlotTrial] | None:
    """What ``policy`` (the SB3 ``predict`` interface) executes in the recorded episode.

    Walks the tables as the evaluation loop does: at each table the policy sees the
    observation's candidates and mask; a slot ends the episode with that slot's recorded trial;
    "next viewpoint" moves to the next table. None when it moved on past the last recorded
    table (no grasp; with ``max_tables`` set, "unknown beyond the probe").
    """
    if hasattr(policy, "reset_episode"):
        policy.reset_episode(episode.seed)
    start = np.ones(1, dtype=bool)
    for table in episode.tables:
        obs = {"candidates": table.features, "action_mask": table.mask}
        action, _ = policy.predict(obs, episode_start=start, deterministic=True,
                                   action_masks=table.mask.astype(bool))
        start = np.zeros(1, dtype=bool)
        action = int(np.asarray(action).item())
        if action < len(table.mask) - 1:
            trial = table.outcome(action)
            if trial is None:
                raise ValueError(f"policy chose empty slot {action} at table {table.step}")
            return table, trial
    return None


def strategy_of_slot(slot: int, slots_per_strategy: int) -> str:
    return STRATEGIES[slot // slots_per_strategy]


# ------------------------------------------------------------------------------ helpers
def _base(env: gym.Env):
    base = env.unwrapped
    if getattr(base, "_scene", None) is None:
        raise RuntimeError("call reset() before probing")
    return base


def _copy_value(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _copy_value(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.copy()
    return value


def _plain(value: Any) -> Any:
    """JSON-friendly copy of a trial detail."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, float)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if hasattr(value, "value") and isinstance(value.value, str):  # str enums
        return value.value
    return value
