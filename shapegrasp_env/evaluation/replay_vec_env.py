"""The replay env vectorized for SB3 training (``ReplayVecEnv``): see its docstring."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from shapegrasp_env.envs.candidates import STRATEGIES
from shapegrasp_env.envs.replay import ReplayEnv


class ReplayVecEnv(VecEnv):
    """``num_envs`` replays of one ``ReplayEnv``'s episodes stepped together in numpy: an SB3
    ``VecEnv`` for training (no per-env Python loop, Monitor or wrapper).

    Its observations are the learner's depth-free view (``"candidates"``, ``"action_mask"``);
    ``full_observation_space`` is the real env's, which a saved model answers for. Episode
    rules, rewards and ``info["outcome"]`` are ``ReplayEnv``'s; a finished episode's info has
    SB3's ``terminal_observation`` and Monitor's ``episode`` entries
    and the env starts its next episode at once. Sub-env ``i`` draws its episodes with its
    own generator seeded ``seed + i`` (``seed()`` then ``reset()``), so a seed fixes the run.
    """

    def __init__(self, source: ReplayEnv, num_envs: int) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.source = source
        self.full_observation_space = source.observation_space
        view = spaces.Dict({k: source.observation_space[k] for k in ("candidates",
                                                                      "action_mask")})
        super().__init__(num_envs, view, source.action_space)
        self._tables = np.full(num_envs, -1, dtype=np.int64)
        self._returns = np.zeros(num_envs)
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        self._rngs = [np.random.default_rng() for _ in range(num_envs)]
        self._actions = np.zeros(num_envs, dtype=np.int64)
        self._start = time.perf_counter()

    @property
    def current_tables(self) -> np.ndarray:
        """(num_envs,) the recorded table each sub-env is at (source's global indices)."""
        return self._tables.copy()

    # ------------------------------------------------------------------ VecEnv interface
    def reset(self) -> dict[str, np.ndarray]:
        for i, seed in enumerate(self._seeds):
            if seed is not None:
                self._rngs[i] = np.random.default_rng(seed)
        self._reset_seeds()
        for i in range(self.num_envs):
            self._start_episode(i)
        return self._observation(self._tables)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self):
        src, k = self.source, self.source.n_slots
        tables, actions = self._tables, self._actions
        if np.any((actions < 0) | (actions > k)):
            raise ValueError(f"actions outside Discrete({k + 1}): {actions}")
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        moving = actions == k
        nxt = src.next_tables[tables]
        truncated = moving & (nxt < 0)
        grasping = ~moving
        outcome = np.where(grasping, src.outcomes[tables, np.minimum(actions, k - 1)], -1)
        rewards[grasping] = (outcome[grasping] > 0).astype(np.float32)
        dones = truncated | grasping
        self._tables = np.where(moving & ~truncated, nxt, tables)
        self._returns += rewards
        self._lengths += 1
        terminal = self._observation(tables) if dones.any() else None
        for i in np.flatnonzero(dones):
            info = infos[i]
            if grasping[i]:
                a = int(actions[i])
                if outcome[i] < 0:
                    info["outcome"] = {"invalid_action": True, "success": False,
                                       "reason": "empty_slot"}
                else:
                    info["outcome"] = {
                        "invalid_action": False, "success": bool(outcome[i]),
                        "reason": src.reason(int(tables[i]), a) or None,
                        "strategy": STRATEGIES[a // src.config.slots_per_strategy], "slot": a}
            info["terminal_observation"] = {key: value[i] for key, value in terminal.items()}
            # "next viewpoint" at the last table has nothing after it (the return from there
            # is 0), so PPO must not bootstrap a value there as after a time limit
            info["TimeLimit.truncated"] = False
            info["truncated_at_last_table"] = bool(truncated[i])
            info["episode"] = {"r": float(self._returns[i]), "l": int(self._lengths[i]),
                               "t": round(time.perf_counter() - self._start, 6)}
            self._start_episode(i)
        return self._observation(self._tables), rewards, dones, infos

    def close(self) -> None:
        return None

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = (getattr(self, attr_name) if attr_name == "full_observation_space"
                 else getattr(self.source, attr_name))
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        raise AttributeError(f"ReplayVecEnv has no settable attribute {attr_name!r}")

    def env_method(self, method_name: str, *args: Any, indices: Any = None,
                   **kwargs: Any) -> list[Any]:
        if method_name != "action_masks":
            raise AttributeError(f"ReplayVecEnv has no method {method_name!r}")
        masks = self.source.masks[self._tables].astype(bool)
        return [masks[i] for i in self._get_indices(indices)]

    def has_attr(self, attr_name: str) -> bool:
        return attr_name in ("action_masks", "full_observation_space") or hasattr(
            self.source, attr_name)

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    # ------------------------------------------------------------------------- pieces
    def _start_episode(self, i: int) -> None:
        src = self.source
        position = int(src.episodes[self._rngs[i].integers(len(src.episodes))])
        self._tables[i] = int(src.episode_starts[position])
        self._returns[i] = 0.0
        self._lengths[i] = 0

    def _observation(self, tables: np.ndarray) -> dict[str, np.ndarray]:
        return {"candidates": self.source.features[tables].copy(),
                "action_mask": self.source.masks[tables].copy()}
