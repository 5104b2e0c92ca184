"""A scene set up as an episode sets it up, to look at it (``scripts/view_scene.py``).

Named, generated or mesh objects are placed, settled and observed by the environment
itself, so the picture is the episode's: clutter shows all its objects (5 by default), and
the grasp is the one the perception proposes, run in physics.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.envs.object_pool import ObjectPool


def pool_names(kind: str, **objects: Any) -> list[str]:
    """Names of the objects the ``kind`` scenario can use with these object-set kwargs
    (``procedural``, ``procedural_seed``, ``objects_dir``)."""
    return ObjectPool.from_config(scenario_config(kind, **objects)).names


def episode_env(kind: str, names: list[str] | None, seed: int, placement: str | None = None,
                count: int = 5, hold_s: float = 0.5,
                **objects: Any) -> tuple[gym.Env, dict[str, Any]]:
    """The ``kind`` env reset with ``seed`` on ``names`` (None: drawn from the object set;
    clutter: ``count`` of them), and the reset's info. ``objects``: object-set kwargs."""
    kwargs: dict[str, Any] = dict(fast=True, hold_s=hold_s, **objects)
    if kind == "clutter":
        kwargs["clutter_objects"] = len(names) if names else count
    options: dict[str, Any] = {}
    if names:
        options["object"] = names if kind == "clutter" else names[0]
    if placement is not None:
        options["placement"] = placement
    env = gym.make(f"shapegrasp_env:ShapeGrasp-{kind.capitalize()}-v0", **kwargs)
    try:
        _, info = env.reset(seed=seed, options=options)
    except BaseException:
        env.close()
        raise
    return env, info


def grasp_best(env: gym.Env, info: dict[str, Any]) -> dict[str, Any] | None:
    """Run the best-scoring shape pre-grasp of the observation ``info`` describes (the
    descriptor policy without its threshold); its outcome, or None without a pre-grasp."""
    shaped = [c for c in info["candidates"] if c is not None and c["strategy"] != "centroid"]
    if not shaped:
        return None
    best = max(shaped, key=lambda c: c["score"])
    _, _, _, _, step_info = env.step(np.int64(best["slot"]))
    return step_info["outcome"]
