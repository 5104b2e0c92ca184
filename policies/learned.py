"""The learned policy: sb3-contrib MaskablePPO (or SB3 DQN) over the candidate table and the
action mask.

The learner sees what the scripted policies see, the descriptor scores and features of every
slot (``"candidates"``) and which slots are filled (``"action_mask"``), not the raw depth image:
its networks (policies.slot_network) ignore ``"depth"``. A saved model carries the env's own
Dict observation space (``with_observation_space``), so plain sb3-contrib works on the env::

    model = MaskablePPO.load("model.zip")          # imports policies.slot_network itself
    action, _ = model.predict(obs, action_masks=env.unwrapped.action_masks())

    model = DQN.load("dqn.zip")                    # a DQN selector (algorithm: dqn)
    action, _ = model.predict(obs, deterministic=True)   # its Q network reads the mask in obs

``CandidateObservation`` (depth dropped) is what training rolls out on, so the rollout buffer
does not hold 15 depth images per step; nothing the networks compute depends on it.
"""

from __future__ import annotations

import json
import zipfile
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
        self.full_observation_space = space  # what a saved model answers for

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: observation[k] for k in KEPT_KEYS}

    def action_masks(self) -> np.ndarray:
        return self.env.unwrapped.action_masks()


def candidate_space(env: gym.Env) -> spaces.Dict:
    """The observation space the learner is trained on, for an env (wrapped or not)."""
    return CandidateObservation(env).observation_space


def with_observation_space(model: Any, observation_space: spaces.Dict) -> Any:
    """``model`` answering for ``observation_space`` (the env's full Dict, depth included).

    The networks read only ``KEPT_KEYS`` (their shapes must match), so a model trained on the
    depth-free view predicts the same on the full observation; saved after this, the zip's
    observation space is the env's own and ``MaskablePPO.load(path).predict(obs)`` needs no
    wrapper.
    """
    for key in KEPT_KEYS:
        if model.observation_space[key].shape != observation_space[key].shape:
            raise ValueError(f"observation[{key!r}] shapes differ: "
                             f"{model.observation_space[key].shape} != "
                             f"{observation_space[key].shape}")
    model.observation_space = observation_space
    model.policy.observation_space = observation_space
    for net in ("q_net", "q_net_target"):  # a DQN's Q networks preprocess by their own space
        if hasattr(model.policy, net):
            getattr(model.policy, net).observation_space = observation_space
    return model


def check_spaces(model: Any, observation_space: spaces.Space, action_space: spaces.Space,
                 path: str | Path) -> None:
    """Raise ValueError naming the mismatch when a saved model does not fit the env."""
    problems = []
    saved_obs = model.observation_space
    if not isinstance(saved_obs, spaces.Dict) or not set(KEPT_KEYS) <= set(saved_obs.spaces):
        problems.append(f"observation keys {getattr(saved_obs, 'spaces', saved_obs)!s} lack "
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


def is_dqn(model: Any) -> bool:
    """Whether ``model`` is an SB3 DQN (its mask is in the observation, not an argument)."""
    try:
        from stable_baselines3 import DQN
    except ImportError:  # pragma: no cover - the learn extra is optional
        return False
    return isinstance(model, DQN)


class MaskedPredictor:
    """``predict(obs, action_masks=..., deterministic=...)`` for MaskablePPO and DQN alike:
    a DQN gets the mask written into the observation (its network masks by it) and acts
    greedily (epsilon-greedy exploration is for training only)."""

    def __init__(self, model: Any) -> None:
        self.model, self.dqn = model, is_dqn(model)

    def predict(self, observation: dict[str, np.ndarray], state: Any = None,
                episode_start: np.ndarray | None = None, deterministic: bool = True,
                action_masks: np.ndarray | None = None) -> tuple[np.ndarray, Any]:
        obs = {k: np.asarray(observation[k]) for k in self.model.observation_space.spaces}
        mask = obs["action_mask"] if action_masks is None else action_masks
        if self.dqn:
            obs["action_mask"] = np.asarray(mask).astype(obs["action_mask"].dtype)
            return self.model.predict(obs, state=state, episode_start=episode_start,
                                      deterministic=True)
        return self.model.predict(obs, state=state, episode_start=episode_start,
                                  deterministic=deterministic,
                                  action_masks=np.asarray(mask).astype(bool))


def _saved_algorithm(path: Path) -> str:
    """``"dqn"`` or ``"ppo"``: what an SB3 zip holds (its saved attributes tell them apart)."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise ValueError(f"{str(path)!r} is not a saved SB3 model ({exc})") from exc
    return "dqn" if "target_update_interval" in data else "ppo"


class LearnedPolicy(Policy):
    """A MaskablePPO or DQN model loaded from a ``.zip``, behind the common ``predict``
    interface."""

    name = "learned"

    def __init__(self, layout: SlotLayout, model: Any) -> None:
        super().__init__(layout)
        self.model = model
        self._predictor = MaskedPredictor(model)

    @classmethod
    def load(cls, env: gym.Env, path: str | Path, device: str = "cpu") -> LearnedPolicy:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no model file at {str(path)!r} (train one with train.py)")
        try:
            from sb3_contrib import MaskablePPO
            from stable_baselines3 import DQN
        except ImportError as exc:  # the "learn" extra is optional
            raise ImportError(
                "the learned policy needs sb3-contrib: pip install 'shapegrasp[learn]'"
            ) from exc
        dqn = _saved_algorithm(path) == "dqn"
        # a DQN zip saved before its replay buffer was saved small (training._save) would
        # otherwise build a buffer of its training size over the depth-image space on load
        model = (DQN.load(str(path), device=device, buffer_size=1) if dqn
                 else MaskablePPO.load(str(path), device=device))
        check_spaces(model, env.observation_space, env.action_space, path)
        return cls(SlotLayout.from_env(env), model)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        action_masks: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Any]:
        # the keys the model was saved with (older models: the table and the mask only)
        action, state = self._predictor.predict(
            observation, state=state, episode_start=episode_start,
            deterministic=deterministic, action_masks=action_masks)
        return np.asarray(action, dtype=np.int64), state

    def _act(self, candidates: np.ndarray, mask: np.ndarray, deterministic: bool) -> int:
        raise NotImplementedError("LearnedPolicy overrides predict()")  # pragma: no cover
