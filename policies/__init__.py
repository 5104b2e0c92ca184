"""Grasp-selection policies with one SB3-style ``predict`` interface (see shared design).

``make_policy(name, env, model_path=None)`` builds any of them for an env:

- ``descriptor``: the paper's scripted policy (best descriptor pre-grasp above a threshold);
- ``sphere``, ``cylinder``, ``box``, ``disk``: one strategy alone; ``centroid``: the baseline;
- ``random``: a uniformly random filled slot (the chance baseline);
- ``learned``: a MaskablePPO model loaded from ``model_path``.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from policies.base import DESCRIPTOR_STRATEGIES, Policy, SlotLayout
from policies.scripted import (
    DEFAULT_THRESHOLD,
    RandomValidPolicy,
    ThresholdPolicy,
    descriptor_policy,
    strategy_policy,
)

POLICY_NAMES: tuple[str, ...] = (
    "descriptor", "sphere", "cylinder", "box", "disk", "centroid", "random", "learned",
)


def make_policy(
    name: str,
    env: gym.Env,
    model_path: str | Path | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    rng: np.random.Generator | None = None,
) -> Policy:
    """The policy called ``name`` for ``env`` (``model_path`` only for ``learned``)."""
    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {name!r}; choose from {', '.join(POLICY_NAMES)}")
    if name == "learned":
        if model_path is None:
            raise ValueError("the learned policy needs a model file (--model PATH.zip)")
        from policies.learned import LearnedPolicy  # torch only when needed

        return LearnedPolicy.load(env, model_path)
    if model_path is not None:
        raise ValueError(f"policy {name!r} takes no model file (got {str(model_path)!r})")
    layout = SlotLayout.from_env(env)
    if name == "descriptor":
        return descriptor_policy(layout, threshold)
    if name == "random":
        return RandomValidPolicy(layout, rng)
    return strategy_policy(layout, name, threshold)


__all__ = [
    "DEFAULT_THRESHOLD",
    "DESCRIPTOR_STRATEGIES",
    "POLICY_NAMES",
    "Policy",
    "RandomValidPolicy",
    "SlotLayout",
    "ThresholdPolicy",
    "make_policy",
]
