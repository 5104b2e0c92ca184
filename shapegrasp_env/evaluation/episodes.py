"""One evaluation episode: reset with a recorded seed and options, let a policy act, record.

The record is a plain JSON-able dict; ``summary.summarize`` recomputes every reported number
from these records alone.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from policies.base import Policy, SlotLayout
from shapegrasp_env.envs.candidates import STRATEGIES

_INSTANCE_SUFFIX = re.compile(r"_\d+$")


@dataclass(frozen=True)
class EpisodeSpec:
    """Which episode to run: its index in the run, its seed and its ``reset`` options."""

    index: int
    seed: int
    options: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "seed": self.seed, "options": dict(self.options)}


def base_name(body: str, scenario: str) -> str:
    """The object-set name of a scene body (clutter bodies carry an ``_i`` instance suffix)."""
    return _INSTANCE_SUFFIX.sub("", body) if scenario == "clutter" else body


def best_scores(info: dict[str, Any]) -> dict[str, float]:
    """Best candidate score per strategy in the current table (strategies without any omitted)."""
    best: dict[str, float] = {}
    for cand in info.get("candidates", []):
        if cand is not None:
            s = cand["strategy"]
            best[s] = max(best.get(s, 0.0), float(cand["score"]))
    return {s: round(best[s], 5) for s in STRATEGIES if s in best}


def run_episode(
    env: gym.Env,
    policy: Policy,
    spec: EpisodeSpec,
    scenario: str,
    single_view: bool = False,
) -> dict[str, Any]:
    """Run one episode and return its record.

    ``single_view``: the paper's per-viewpoint protocol (experiments A and B): the decision at
    the starting viewpoint is the only one; a policy that asks for the next viewpoint there
    "predicts no grasp" and the episode ends.
    """
    layout = SlotLayout.from_env(env)
    t0 = time.perf_counter()
    policy.reset_episode(spec.seed)
    obs, info = env.reset(seed=spec.seed, options=dict(spec.options) or None)
    record: dict[str, Any] = {
        **spec.to_dict(),
        "scenario": scenario,
        "objects": [base_name(o, scenario) for o in info["objects"]],
        "start_viewpoint": int(info["viewpoint"]),
        "first_view_best": best_scores(info),
        "decisions": [],
    }
    end = "step_limit"
    episode_start = np.ones(1, dtype=bool)
    while True:
        mask = env.unwrapped.action_masks()
        action, _ = policy.predict(
            obs, episode_start=episode_start, deterministic=True, action_masks=mask
        )
        episode_start = np.zeros(1, dtype=bool)
        action = int(np.asarray(action).item())
        decision: dict[str, Any] = {
            "viewpoint": int(info["viewpoint"]),
            "action": action,
            "valid": bool(mask[action]),
            "available": best_scores(info),
        }
        if action == layout.next_viewpoint and single_view:
            decision["kind"] = "no_grasp"
            record["decisions"].append(decision)
            end = "no_prediction"
            break
        obs, reward, terminated, truncated, info = env.step(action)
        if action == layout.next_viewpoint:
            decision["kind"] = "next_viewpoint"
        else:
            out = info["outcome"]
            decision.update(
                kind="grasp",
                strategy=out.get("strategy", layout.strategy_of(action)),
                score=out.get("score"),
                success=bool(out["success"]),
                reason=out["reason"],
                object=base_name(out["object"], scenario) if out.get("object") else None,
                lift_height=out.get("lift_height"),
                sim_time=out.get("sim_time"),
                invalid_action=bool(out["invalid_action"]),
            )
        decision["reward"] = float(reward)
        record["decisions"].append(decision)
        if terminated or truncated:
            end = _end_reason(terminated, info, decision, scenario)
            break
    grasps = [d for d in record["decisions"] if d["kind"] == "grasp"]
    record.update(
        attempts=len(grasps),
        successes=sum(d["success"] for d in grasps),
        predicted=bool(grasps),
        success=_episode_success(scenario, grasps, len(record["objects"])),
        end=end,
        sim_time=float(info.get("sim_time", 0.0)),
        wall_s=round(time.perf_counter() - t0, 4),
    )
    return record


def _episode_success(scenario: str, grasps: list[dict[str, Any]], n_objects: int) -> bool:
    """Single-object scenes: the (only) grasp held; clutter: every object was removed."""
    successes = sum(d["success"] for d in grasps)
    return successes >= n_objects if scenario == "clutter" else successes > 0


def _end_reason(terminated: bool, info: dict[str, Any], decision: dict[str, Any],
                scenario: str) -> str:
    if decision["kind"] == "next_viewpoint":
        return "viewpoints_exhausted"
    if scenario == "clutter":
        return "cleared" if terminated else "max_attempts"
    return "grasp"
