"""Grasp-selection policies with one SB3-style ``predict`` interface (see shared design).

``make_policy(name, env, model=None)`` builds any of them for an env:

- ``descriptor``: the paper's scripted policy (best descriptor pre-grasp above a threshold; on
  a table, of the pre-grasps approached from above until the last viewpoint,
  ``scripted.DEFAULT_MAX_TILT_DEG``);
- ``sphere``, ``cylinder``, ``box``, ``disk``: one strategy alone; ``centroid``: the baseline;
- ``random``: a uniformly random filled slot (the chance baseline);
- ``learned``: a MaskablePPO or DQN model loaded from ``model`` (a ``.zip`` path, the CLI's
  ``--model``; ``model_path=`` is the same argument's older name); without one, the selector
  shipped in ``policies/models/`` (``shipped_model()``), where this checkout has one.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from policies.base import DESCRIPTOR_STRATEGIES, Policy, SlotLayout
from policies.scripted import (
    DEFAULT_MAX_TILT_DEG,
    DEFAULT_THRESHOLD,
    RandomValidPolicy,
    ThresholdPolicy,
    descriptor_max_tilt_deg,
    descriptor_policy,
    strategy_policy,
)

POLICY_NAMES: tuple[str, ...] = (
    "descriptor", "sphere", "cylinder", "box", "disk", "centroid", "random", "learned",
)
SHIPPED_MODEL = Path(__file__).resolve().parent / "models" / "table_selector.zip"
"""The trained selector ``--policy learned`` uses without ``--model`` (docs/learning.md)."""


def shipped_model() -> Path:
    """The shipped selector's path; FileNotFoundError saying what to do when there is none."""
    if not SHIPPED_MODEL.is_file():
        raise FileNotFoundError(
            f"the learned policy needs a model file: none is shipped at {SHIPPED_MODEL}; "
            "pass --model PATH.zip (train one with scripts/train.py)"
        )
    return SHIPPED_MODEL


def make_policy(
    name: str,
    env: gym.Env,
    model: str | Path | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    rng: np.random.Generator | None = None,
    *,
    model_path: str | Path | None = None,
    max_tilt_deg: float | None = None,
) -> Policy:
    """The policy called ``name`` for ``env`` (``model`` only for ``learned``).
    ``max_tilt_deg`` (descriptor only): the approach rule's angle instead of the scene's
    default (``DEFAULT_MAX_TILT_DEG`` on a table, none on the tripod); 180 keeps every
    approach, the paper's rule."""
    if model is not None and model_path is not None and Path(model) != Path(model_path):
        raise ValueError(f"give the model once: model={str(model)!r} and "
                         f"model_path={str(model_path)!r} differ")
    model_path = model if model is not None else model_path
    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {name!r}; choose from {', '.join(POLICY_NAMES)}")
    if name == "learned":
        if model_path is None:
            model_path = shipped_model()
        from policies.learned import LearnedPolicy  # torch only when needed

        return LearnedPolicy.load(env, model_path)
    if model_path is not None:
        raise ValueError(f"policy {name!r} takes no model file (got {str(model_path)!r})")
    if max_tilt_deg is not None and name != "descriptor":  # before the env's layout is read
        raise ValueError(f"max_tilt_deg is the descriptor's approach rule; policy {name!r} "
                         "takes none")
    layout = SlotLayout.from_env(env)
    if name == "descriptor":
        return descriptor_policy(layout, threshold,
                                 descriptor_max_tilt_deg(_scene(env), max_tilt_deg))
    if name == "random":
        return RandomValidPolicy(layout, rng)
    return strategy_policy(layout, name, threshold)


def _scene(env: gym.Env) -> str:
    """The env's scene kind (an env-like object without a scene config counts as the table
    scenario, as the replay env's default)."""
    config = getattr(getattr(env, "unwrapped", env), "config", None)
    return str(getattr(config, "scene", "table"))


__all__ = [
    "DEFAULT_MAX_TILT_DEG",
    "DEFAULT_THRESHOLD",
    "DESCRIPTOR_STRATEGIES",
    "POLICY_NAMES",
    "Policy",
    "RandomValidPolicy",
    "SlotLayout",
    "ThresholdPolicy",
    "make_policy",
    "shipped_model",
]
