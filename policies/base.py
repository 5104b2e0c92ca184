"""The one policy interface (SB3's ``predict`` signature) and helpers shared by all policies.

Every policy, scripted or learned, answers ``predict(observation, state=None,
episode_start=None, deterministic=True, action_masks=None) -> (action, state)`` so one
evaluation loop serves all of them (docs/evaluation.md, "Policies"). ``observation`` is the
env's Dict observation, single (``candidates`` of shape (K, F)) or batched ((N, K, F)); the
action is a numpy integer array of shape () or (N,) accordingly.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from shapegrasp_env.envs.candidates import STRATEGIES

DESCRIPTOR_STRATEGIES: tuple[str, ...] = STRATEGIES[:4]  # sphere, cylinder, box, disk


@dataclass(frozen=True)
class SlotLayout:
    """Where things are in an env's action space and candidate table."""

    slots_per_strategy: int
    features: tuple[str, ...]

    @classmethod
    def from_env(cls, env: gym.Env) -> SlotLayout:
        base = env.unwrapped
        return cls(
            slots_per_strategy=int(base.config.slots_per_strategy),
            features=tuple(base.candidate_features),
        )

    @property
    def n_slots(self) -> int:
        return len(STRATEGIES) * self.slots_per_strategy

    @property
    def next_viewpoint(self) -> int:
        """The action that moves to the next viewpoint (the last one)."""
        return self.n_slots

    def strategy_slots(self, strategy: str) -> np.ndarray:
        """Slot indices of one strategy, best first."""
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; choose from {STRATEGIES}")
        start = STRATEGIES.index(strategy) * self.slots_per_strategy
        return np.arange(start, start + self.slots_per_strategy)

    def strategy_of(self, action: int) -> str | None:
        """The strategy of a slot action, None for "next viewpoint"."""
        if action >= self.n_slots:
            return None
        return STRATEGIES[action // self.slots_per_strategy]

    def column(self, name: str) -> int:
        if name not in self.features:
            raise ValueError(f"the candidate table has no column {name!r}: {self.features}")
        return self.features.index(name)


class Policy(ABC):
    """A grasp-selection policy with the SB3 ``predict`` signature."""

    name: str = "policy"

    def __init__(self, layout: SlotLayout) -> None:
        self.layout = layout

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        action_masks: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Any]:
        """The action(s) for one observation or a batch, and the (unused) recurrent state."""
        candidates = np.asarray(observation["candidates"], dtype=np.float32)
        mask = observation["action_mask"] if action_masks is None else action_masks
        mask = np.asarray(mask).astype(bool)
        single = candidates.ndim == 2
        if single:
            candidates, mask = candidates[None], mask[None]
        if candidates.shape[1] != self.layout.n_slots or mask.shape[-1] != self.layout.n_slots + 1:
            raise ValueError(
                f"{self.name}: expected {self.layout.n_slots} candidate rows and a mask of "
                f"{self.layout.n_slots + 1}, got {candidates.shape} and {mask.shape}"
            )
        actions = np.array(
            [self._act(c, m, deterministic) for c, m in zip(candidates, mask, strict=True)],
            dtype=np.int64,
        )
        return (actions[0] if single else actions), state

    def reset_episode(self, seed: int | None = None) -> None:
        """Called by the evaluation loop before each episode (stateless policies ignore it)."""
        return None

    @abstractmethod
    def _act(self, candidates: np.ndarray, mask: np.ndarray, deterministic: bool) -> int:
        """The action for one (K, F) candidate table and its (K + 1,) bool mask."""
