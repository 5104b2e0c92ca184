"""Premature breakaway of the TorqueSwitch (paper, Sec. V-B), measured over breakaway torques.

The paper: "Another problem -- especially with the spherical preshapes -- was a pre-mature
activation of the breakaway mechanism. Fingers stopped even when not in contact with [the]
object." Here a finger's breakaway is **premature** when, at the control period in which its
clutch slipped (``HandController``: inner servo force >= ``breakaway_torque``), neither its
inner nor its outer link touched the object and the inner joint was not at its stop: the inner
link stopped on something else (the table) or on nothing (its own motion load). A finger that
closed fully past the object and broke away on its joint stop missed the object; it did not
stop short, and is counted apart (``joint_limit``). A trial has a premature breakaway when at
least one finger has one.

``FingerContactLog`` (a step observer, ``sim.arm.set_step_observer``) records during the close
what each finger link touches and the inner servo's force at every control period: the same
state the controller's check reads, because the observer runs right after the physics step
that precedes the next check. ``classify_breakaways`` combines it with the trial's
``details["breakaway_s"]``. ``run_experiment`` runs hand-placed trials: the pre-grasp pose of
the descriptor matching the object (sphere for balls, cylinder for cylinders) as the env
perceives it, closed with both preshapes, at each breakaway torque, every trial from the same
restored observation state (``evaluation.probe``). The torque is overridden on that scene's
config for the trial only; the default (``HandConfig.breakaway_torque``) is unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from shapegrasp_env.evaluation import probe
from shapegrasp_env.evaluation.findings import best_slot, observing
from shapegrasp_env.sim import trial as trial_mod
from shapegrasp_env.sim.hand import FINGERS

PRESHAPE_OF_STRATEGY = {"sphere": "spherical", "cylinder": "cylindrical"}
DEFAULT_TORQUES: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.8)
"""N m. 0.8 is the default; the free-motion load of a finger is ~0.05 N m (hand.py)."""
DEFAULT_OBJECTS: tuple[tuple[str, str], ...] = (
    ("tennis_ball", "sphere"), ("softball", "sphere"), ("apple", "sphere"),
    ("soda_can", "cylinder"), ("water_bottle", "cylinder"), ("chips_can", "cylinder"))
"""(object, the descriptor whose best pre-grasp pose is used) on the table, upright."""


@dataclass
class FingerContactLog:
    """Step observer: per control period of the close phase, per finger (f1, f2, f3), whether
    the inner / outer link touches the object or the static environment, and the inner
    servo's force (N m); ``t`` is the time since the close started (s)."""

    scene: Any
    obj: str
    active: bool = False
    t_close: float = 0.0
    t: list[float] = field(default_factory=list)
    inner_obj: list[list[bool]] = field(default_factory=list)
    outer_obj: list[list[bool]] = field(default_factory=list)
    inner_env: list[list[bool]] = field(default_factory=list)
    outer_env: list[list[bool]] = field(default_factory=list)
    inner_force: list[list[float]] = field(default_factory=list)
    inner_q: list[list[float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        m = self.scene.model
        self._inner = [m.geom(f"{f}_inner_geom").id for f in FINGERS]
        self._outer = [m.geom(f"{f}_outer_geom").id for f in FINGERS]
        self._act = [m.actuator(f"{f}_inner").id for f in FINGERS]
        self._qadr = [int(m.joint(f"{f}_inner").qposadr[0]) for f in FINGERS]
        self.inner_limit = float(m.joint("f1_inner").range[1])
        self._obj = {int(g) for g in self.scene.object_geoms[self.obj]}
        robot = {int(g) for g in self.scene.robot_geoms}
        self._env = {g for g in range(m.ngeom)
                     if m.body_weldid[m.geom_bodyid[g]] == 0 and g not in robot}

    def phase(self, name: str) -> None:
        self.active = name == "close"
        if self.active:
            self.t_close = float(self.scene.data.time)
            self.after_step(self.scene)  # the state the close's first check reads

    def after_step(self, scene) -> None:
        if not self.active:
            return
        d = scene.data
        touch = {g: set() for g in self._inner + self._outer}
        for c in range(d.ncon):
            if d.contact.efc_address[c] < 0:
                continue
            g1, g2 = (int(g) for g in d.contact.geom[c])
            if g1 in touch:
                touch[g1].add(g2)
            if g2 in touch:
                touch[g2].add(g1)
        self.t.append(float(d.time) - self.t_close)
        self.inner_obj.append([bool(touch[g] & self._obj) for g in self._inner])
        self.outer_obj.append([bool(touch[g] & self._obj) for g in self._outer])
        self.inner_env.append([bool(touch[g] & self._env) for g in self._inner])
        self.outer_env.append([bool(touch[g] & self._env) for g in self._outer])
        self.inner_force.append([float(d.actuator_force[a]) for a in self._act])
        self.inner_q.append([float(d.qpos[a]) for a in self._qadr])

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": np.asarray(self.t, dtype=float),
                "inner_obj": np.asarray(self.inner_obj, dtype=bool).reshape(-1, 3),
                "outer_obj": np.asarray(self.outer_obj, dtype=bool).reshape(-1, 3),
                "inner_env": np.asarray(self.inner_env, dtype=bool).reshape(-1, 3),
                "outer_env": np.asarray(self.outer_env, dtype=bool).reshape(-1, 3),
                "inner_force": np.asarray(self.inner_force, dtype=float).reshape(-1, 3),
                "inner_q": np.asarray(self.inner_q, dtype=float).reshape(-1, 3)}


def classify_breakaways(breakaway_s: dict[str, float | None], log: dict[str, np.ndarray],
                        inner_limit: float | None = None, limit_tol: float = math.radians(3.0),
                        tol: float = 1e-6) -> dict[str, dict[str, Any]]:
    """Per finger: ``broke_away``; at the control period of the breakaway (the last logged
    period at or before ``breakaway_s[f]``): ``touching`` (``object`` if its inner or outer
    link touched the object, else ``environment`` if one touched the static environment, else
    ``joint_limit`` if the inner joint was within ``limit_tol`` of ``inner_limit`` (rad: the
    finger closed fully on nothing and broke away on its stop, hand.py), else ``nothing``),
    ``premature`` (broke away on the environment or on nothing: the finger stopped short,
    not touching the object), ``inner_force`` (N m, what the check read) and ``force_step``
    (its rise over the period before, N m)."""
    out: dict[str, dict[str, Any]] = {}
    t = log["t"]
    for k, f in enumerate(FINGERS):
        tb = breakaway_s.get(f)
        if tb is None:
            out[f] = {"broke_away": False, "premature": False, "touching": None,
                      "inner_force": None, "force_step": None}
            continue
        idx = np.nonzero(t <= tb + tol)[0]
        if len(idx) == 0:
            raise ValueError(f"finger {f} broke away at {tb} s, before the first logged period")
        i = int(idx[-1])
        on_obj = bool(log["inner_obj"][i, k] or log["outer_obj"][i, k])
        on_env = bool(log["inner_env"][i, k] or log["outer_env"][i, k])
        at_limit = (inner_limit is not None and "inner_q" in log
                    and float(log["inner_q"][i, k]) >= inner_limit - limit_tol)
        force = float(log["inner_force"][i, k])
        step = force - float(log["inner_force"][i - 1, k]) if i > 0 else None
        touching = ("object" if on_obj else "environment" if on_env
                    else "joint_limit" if at_limit else "nothing")
        out[f] = {"broke_away": True, "premature": touching in ("environment", "nothing"),
                  "touching": touching,
                  "inner_force": force, "force_step": step}
    return out


def premature_count(fingers: dict[str, dict[str, Any]]) -> int:
    """Fingers whose breakaway was premature (``classify_breakaways``)."""
    return sum(1 for v in fingers.values() if v["premature"])


def hand_placed_trial(env: gym.Env, slot: int, preshape: str, torque: float
                      ) -> dict[str, Any]:
    """The trial of ``slot``'s pre-grasp pose closed with ``preshape`` at breakaway torque
    ``torque`` (N m), from the env's current state; the scene config is restored after."""
    base = env.unwrapped
    scene = base._scene
    pregrasp = base._table.slots[slot]
    obj = base._target_body(pregrasp)
    saved = scene.config
    scene.config = replace(saved, hand=replace(saved.hand, breakaway_torque=float(torque)))
    log = FingerContactLog(scene, obj)
    try:
        with observing(scene, log):
            outcome = trial_mod.run_grasp_trial(scene, pregrasp.pose, preshape,
                                                base._trial_config(), obj)
    finally:
        scene.config = saved
    details = outcome.details
    arrays = log.arrays()
    fingers = (classify_breakaways(details["breakaway_s"], arrays, log.inner_limit)
               if "breakaway_s" in details else {})
    return {"preshape": preshape, "torque": float(torque), "success": bool(outcome.success),
            "reason": outcome.reason, "object_body": obj, "fingers": fingers,
            "premature_fingers": premature_count(fingers) if fingers else 0,
            "closed": "breakaway_s" in details,
            "finger_states": details.get("finger_states"),
            "contacts_closed": details.get("contacts_closed")}


def run_experiment(env: gym.Env, objects: Sequence[tuple[str, str, int]],
                   torques: Sequence[float] = DEFAULT_TORQUES,
                   viewpoints: Sequence[int] = (0, 2), progress=None) -> list[dict[str, Any]]:
    """For each (object, strategy, seed) and viewpoint: reset (upright on the table), take the
    strategy's best pre-grasp pose (any score) and run it with both preshapes at every torque,
    each trial from the restored observation state. One record per trial."""
    for t in torques:
        if not (t > 0 and math.isfinite(t)):
            raise ValueError(f"breakaway torques must be positive, got {t}")
    records = []
    spp = env.unwrapped.config.slots_per_strategy
    for name, strategy, seed in objects:
        if strategy not in PRESHAPE_OF_STRATEGY:
            raise ValueError(f"strategy must be one of {sorted(PRESHAPE_OF_STRATEGY)}, "
                             f"got {strategy!r}")
        for v in viewpoints:
            obs, info = env.reset(seed=seed, options={"object": name, "placement": "upright",
                                                      "viewpoint": v})
            slot = best_slot(np.asarray(obs["candidates"]), strategy, spp)
            head = {"object": name, "strategy": strategy, "seed": seed, "viewpoint": v,
                    "slot": slot}
            if slot is None:
                records.append({**head, "skipped": "no pre-grasp of the strategy"})
                continue
            head["score"] = float(env.unwrapped._table.slots[slot].score)
            snap = probe.snapshot(env)
            try:
                for preshape in ("spherical", "cylindrical"):
                    for torque in torques:
                        probe.restore(env, snap)
                        records.append({**head, **hand_placed_trial(env, slot, preshape,
                                                                    torque)})
                        if progress is not None:
                            progress(records[-1])
            finally:
                probe.restore(env, snap)
    return records


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per preshape and torque: trials, premature-breakaway trials and their rate, successes,
    success with and without a premature breakaway, the range of inner forces the check fired
    at (``fired_at_min``/``max``); over all: the fired force over the threshold and its rise
    per control period."""
    trials = [r for r in records if "skipped" not in r]
    cells: dict[str, dict[str, dict[str, Any]]] = {}
    for r in trials:
        cell = cells.setdefault(r["preshape"], {}).setdefault(f"{r['torque']:g}", {
            "torque": r["torque"], "trials": 0, "premature": 0, "successes": 0,
            "successes_premature": 0, "successes_clean": 0, "premature_fingers": 0,
            "breakaways": 0,
            "touching": {"object": 0, "environment": 0, "joint_limit": 0, "nothing": 0},
            "fired_at": []})
        cell["trials"] += 1
        pre = r["premature_fingers"] > 0
        cell["premature"] += int(pre)
        cell["premature_fingers"] += r["premature_fingers"]
        cell["successes"] += int(r["success"])
        cell["successes_premature" if pre else "successes_clean"] += int(r["success"])
        for v in r["fingers"].values():
            if v["broke_away"]:
                cell["breakaways"] += 1
                cell["touching"][v["touching"]] += 1
                cell["fired_at"].append(v["inner_force"])
    for per_torque in cells.values():
        for c in per_torque.values():
            c["premature_rate"] = c["premature"] / c["trials"]
            c["success_rate"] = c["successes"] / c["trials"]
            clean = c["trials"] - c["premature"]
            c["success_rate_premature"] = (c["successes_premature"] / c["premature"]
                                           if c["premature"] else None)
            c["success_rate_clean"] = c["successes_clean"] / clean if clean else None
            fired = c.pop("fired_at")
            c["fired_at_min"] = float(min(fired)) if fired else None  # N m, at the check
            c["fired_at_max"] = float(max(fired)) if fired else None
    ratios = [v["inner_force"] / r["torque"] for r in trials for v in r["fingers"].values()
              if v["broke_away"]]
    steps = [v["force_step"] for r in trials for v in r["fingers"].values()
             if v["broke_away"] and v["force_step"] is not None]
    firing = {"breakaways": len(ratios)}
    if ratios:
        firing.update(force_over_threshold_min=float(min(ratios)),
                      force_over_threshold_median=float(np.median(ratios)),
                      force_over_threshold_max=float(max(ratios)),
                      force_rise_per_period_median=float(np.median(steps)) if steps else None,
                      force_rise_per_period_max=float(max(steps)) if steps else None)
    return {"cells": cells, "firing": firing, "trials": len(trials),
            "skipped": len(records) - len(trials)}


def plot(summary: dict[str, Any], path: Path, check_hz: float) -> Path:
    """Premature-breakaway rate and success rate over the breakaway torque, per preshape."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    colors = {"spherical": "#d95f02", "cylindrical": "#1b9e77"}
    for preshape, per_torque in summary["cells"].items():
        cs = sorted(per_torque.values(), key=lambda c: c["torque"])
        x = [c["torque"] for c in cs]
        axes[0].plot(x, [c["premature_rate"] for c in cs], "o-", color=colors.get(preshape),
                     label=preshape)
        axes[1].plot(x, [c["success_rate"] for c in cs], "o-", color=colors.get(preshape),
                     label=f"{preshape}: all trials")
        clean = [(c["torque"], c["success_rate_clean"]) for c in cs
                 if c["success_rate_clean"] is not None]
        pre = [(c["torque"], c["success_rate_premature"]) for c in cs
               if c["success_rate_premature"] is not None]
        if pre:
            axes[1].plot(*zip(*pre, strict=True), "x:", color=colors.get(preshape),
                         label=f"{preshape}: with a premature breakaway")
        if clean:
            axes[1].plot(*zip(*clean, strict=True), "s--", color=colors.get(preshape), alpha=0.5,
                         ms=4, label=f"{preshape}: without")
    for ax in axes:
        ax.axvline(0.8, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("breakaway torque (N m); dashed: default 0.8")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("trials with a premature breakaway")
    axes[1].set_ylabel("success rate")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=7)
    n = summary["trials"]
    fig.suptitle(f"Premature breakaway over the TorqueSwitch torque ({n} hand-placed trials, "
                 f"checked at {check_hz:g} Hz)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
