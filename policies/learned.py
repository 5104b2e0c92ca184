"""The learned policy: sb3-contrib MaskablePPO over the candidate table and the action mask.

The learner sees what the scripted policies see, the descriptor scores and features of every
slot (``"candidates"``) and which slots are filled (``"action_mask"``), not the raw depth image:
``CandidateObservation`` drops ``"depth"`` from the env's observation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from policies.base import Policy, SlotLayout

KEPT_KEYS = ("candidates", "action_mask")


class CandidateObservation(gym.ObservationWrapper):
    """Keeps only the candidate table and the mask; forwards ``action_masks()``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        missing = [k for k in KEPT_KEYS if k not in space.spaces]
        if missing:
            raise ValueError(f"the env's observation has no {missing}; is it a ShapeGrasp env?")
        self.observation_space = spaces.Dict({k: space[k] for k in KEPT_KEYS})

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: observation[k] for k in KEPT_KEYS}

    def action_masks(self) -> np.ndarray:
        return self.env.unwrapped.action_masks()


def candidate_space(env: gym.Env) -> spaces.Dict:
    """The observation space the learner is trained on, for an env (wrapped or not)."""
    return CandidateObservation(env).observation_space


def check_spaces(model: Any, observation_space: spaces.Space, action_space: spaces.Space,
                 path: str | Path) -> None:
    """Raise ValueError naming the mismatch when a saved model does not fit the env."""
    problems = []
    saved_obs = model.observation_space
    if not isinstance(saved_obs, spaces.Dict) or set(saved_obs.spaces) != set(KEPT_KEYS):
        problems.append(f"observation keys {getattr(saved_obs, 'spaces', saved_obs)!s} != "
                        f"{list(KEPT_KEYS)}")
    else:
        for key in KEPT_KEYS:
            if saved_obs[key].shape != observation_space[key].shape:
                problems.append(
                    f"observation[{key!r}] shape {saved_obs[key].shape} != env's "
                    f"{observation_space[key].shape}"
                )
    if model.action_space != action_space:
        problems.append(f"action space {model.action_space} != env's {action_space}")
    if problems:
        raise ValueError(
            f"the model {str(path)!r} does not fit this env: " + "; ".join(problems)
            + " (was it trained with another slots_per_strategy or candidate feature set?)"
        )


class LearnedPolicy(Policy):
    """A MaskablePPO model loaded from a ``.zip``, behind the common ``predict`` interface."""

    name = "learned"

    def __init__(self, layout: SlotLayout, model: Any) -> None:
        super().__init__(layout)
        self.model = model

    @classmethod
    def load(cls, env: gym.Env, path: str | Path, device: str = "cpu") -> LearnedPolicy:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no model file at {str(path)!r} (train one with train.py)")
        try:
            from sb3_contrib import MaskablePPO
        except ImportError as exc:  # the "learn" extra is optional
            raise ImportError(
                "the learned policy needs sb3-contrib: pip install 'shapegrasp[learn]'"
            ) from exc
        model = MaskablePPO.load(str(path), device=device)
        check_spaces(model, candidate_space(env), env.action_space, path)
        return cls(SlotLayout.from_env(env), model)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        action_masks: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Any]:
        obs = {k: np.asarray(observation[k]) for k in KEPT_KEYS}
        mask = obs["action_mask"] if action_masks is None else action_masks
        action, state = self.model.predict(
            obs,
            state=state,
            episode_start=episode_start,
            deterministic=deterministic,
            action_masks=np.asarray(mask).astype(bool),
        )
        return np.asarray(action, dtype=np.int64), state

    def _act(self, candidates: np.ndarray, mask: np.ndarray, deterministic: bool) -> int:
        raise NotImplementedError("LearnedPolicy overrides predict()")  # pragma: no cover
