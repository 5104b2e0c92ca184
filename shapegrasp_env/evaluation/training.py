"""Training the learned policy: MaskablePPO on vector envs of generated objects, evaluated on
held-out named objects (train and evaluation object sets are disjoint and recorded).

``train(config, out)`` writes ``out/model.zip``, ``out/config.yaml`` (the resolved config),
``out/split.json`` (which objects trained, which evaluated), ``out/checkpoints/``,
``out/eval/`` (the evaluation callback's log and best model) and ``out/tb/`` (TensorBoard).
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import yaml

from policies.learned import CandidateObservation
from shapegrasp_env.config import ConfigError, from_yaml, replace, to_dict
from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.envs.object_pool import ObjectPool
from shapegrasp_env.evaluation.runner import ENV_IDS


@dataclass(frozen=True)
class PPOConfig:
    """MaskablePPO hyperparameters (SB3 defaults unless noted)."""

    learning_rate: float = 3e-4
    n_steps: int = 256  # per env; SB3's 2048 would make one update take ~10 min of episodes here
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01  # some exploration: rewards are sparse (one grasp per episode)
    vf_coef: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)


@dataclass(frozen=True)
class TrainConfig:
    """What ``train.py`` trains; YAML presets in configs/train_*.yaml override it."""

    scenario: Literal["tripod", "table", "clutter"] = "table"
    timesteps: int = 20_000
    n_envs: int = 2
    vec_env: Literal["subproc", "dummy"] = "subproc"
    seed: int = 0
    # Overrides shared by training and evaluation envs (the fast observation, say).
    env: dict[str, Any] = field(default_factory=lambda: {"fast": True})
    # Training objects: generated ones. Evaluation objects: the named library (held out).
    train_objects: dict[str, Any] = field(
        default_factory=lambda: {"procedural": 200, "procedural_seed": 1}
    )
    eval_objects: dict[str, Any] = field(default_factory=dict)  # {} = all 38 named objects
    eval_freq: int = 2_000  # total env steps between evaluations
    eval_episodes: int = 20
    eval_seed: int = 10_000  # evaluation episodes use seeds eval_seed + i
    checkpoint_freq: int = 5_000  # total env steps between checkpoints
    ppo: PPOConfig = field(default_factory=PPOConfig)

    def __post_init__(self) -> None:
        for name in ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("train_objects", "eval_objects"):
            bad = set(getattr(self, name)) - {"objects", "procedural", "procedural_seed",
                                              "objects_dir"}
            if bad:
                raise ConfigError(f"{name}: only objects/procedural/procedural_seed/objects_dir "
                                  f"choose objects, got {sorted(bad)}")

    def env_kwargs(self, split: Literal["train", "eval"]) -> dict[str, Any]:
        objects = self.train_objects if split == "train" else self.eval_objects
        kwargs = {**self.env, **objects}
        if "objects" in kwargs:
            kwargs["objects"] = tuple(kwargs["objects"])
        return kwargs


def load_config(path: str | Path, timesteps: int | None = None) -> TrainConfig:
    config = from_yaml(TrainConfig, path)
    if timesteps is not None:
        config = replace(config, {"timesteps": timesteps})
    return config


def object_split(config: TrainConfig) -> dict[str, Any]:
    """The training and evaluation object sets; ConfigError if they share an object."""
    split = {}
    for name in ("train", "eval"):
        kwargs = config.env_kwargs(name)
        pool = ObjectPool.from_config(scenario_config(config.scenario, **kwargs))
        split[name] = {"source": pool.source, "objects": pool.names}
    shared = set(split["train"]["objects"]) & set(split["eval"]["objects"])
    if shared:
        raise ConfigError(f"train and eval object sets overlap: {sorted(shared)}")
    return split


def make_env(scenario: str, kwargs: dict[str, Any]) -> gym.Env:
    """A learner env: the ShapeGrasp env, Monitor for episode stats, depth dropped."""
    from stable_baselines3.common.monitor import Monitor

    return CandidateObservation(Monitor(gym.make(ENV_IDS[scenario], **kwargs)))


class _EnvFactory:
    """Picklable env constructor for SubprocVecEnv."""

    def __init__(self, scenario: str, kwargs: dict[str, Any]) -> None:
        self.scenario, self.kwargs = scenario, kwargs

    def __call__(self) -> gym.Env:
        import torch

        torch.set_num_threads(1)
        return make_env(self.scenario, self.kwargs)


def _callbacks(config: TrainConfig, out: Path, eval_env: Any) -> list[Any]:
    from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from tqdm import tqdm

    class Progress(BaseCallback):
        """tqdm bar over timesteps (SB3's own bar needs `rich`)."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=config.timesteps, unit="step", desc="train",
                            dynamic_ncols=True)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    class GraspStats(BaseCallback):
        """Logs the executed grasps' success rate and the share of "next viewpoint" actions."""

        def __init__(self) -> None:
            super().__init__()
            self.grasps = self.wins = self.views = 0

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                outcome = info.get("outcome")
                if outcome is None:
                    self.views += 1
                elif not outcome.get("invalid_action"):
                    self.grasps += 1
                    self.wins += int(outcome["success"])
            return True

        def _on_rollout_end(self) -> None:
            if self.grasps:
                self.logger.record("rollout/grasp_success_rate", self.wins / self.grasps)
            total = self.grasps + self.views
            if total:
                self.logger.record("rollout/next_viewpoint_share", self.views / total)
            self.grasps = self.wins = self.views = 0

    per_env = max(1, config.n_envs)
    return [
        Progress(),
        GraspStats(),
        CheckpointCallback(max(1, config.checkpoint_freq // per_env), str(out / "checkpoints"),
                           name_prefix="model"),
        MaskableEvalCallback(eval_env, n_eval_episodes=config.eval_episodes,
                             eval_freq=max(1, config.eval_freq // per_env),
                             best_model_save_path=str(out / "eval"), log_path=str(out / "eval"),
                             deterministic=True, verbose=0),
    ]


def train(config: TrainConfig, out: str | Path) -> Path:
    """Train MaskablePPO per ``config``; the path of the saved ``model.zip``."""
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    split = object_split(config)
    (out / "config.yaml").write_text(yaml.safe_dump(to_dict(config), sort_keys=False))
    (out / "split.json").write_text(json.dumps(split, indent=1))
    factories = [_EnvFactory(config.scenario, config.env_kwargs("train"))
                 for _ in range(config.n_envs)]
    vec_cls = SubprocVecEnv if config.vec_env == "subproc" and config.n_envs > 1 else DummyVecEnv
    venv = vec_cls(factories)
    venv.seed(config.seed)
    eval_env = DummyVecEnv([_EnvFactory(config.scenario, config.env_kwargs("eval"))])
    eval_env.seed(config.eval_seed)
    ppo = config.ppo
    model = MaskablePPO(
        "MultiInputPolicy",
        venv,
        learning_rate=ppo.learning_rate,
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        policy_kwargs={"net_arch": list(ppo.net_arch)},
        tensorboard_log=str(out / "tb"),
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
    try:
        model.learn(total_timesteps=config.timesteps, callback=_callbacks(config, out, eval_env),
                    tb_log_name="maskable_ppo")
    finally:
        path = out / "model.zip"
        model.save(str(path))
        wall = time.perf_counter() - t0
        (out / "training.json").write_text(json.dumps(
            {"timesteps": int(model.num_timesteps), "wall_s": round(wall, 1),
             "steps_per_s": round(model.num_timesteps / wall, 3) if wall > 0 else None,
             "n_envs": config.n_envs}, indent=1))
        venv.close()
        eval_env.close()
    return path


def eval_log(out: str | Path) -> list[dict[str, float]]:
    """The evaluation callback's history: timesteps and mean reward (= success rate)."""
    path = Path(out) / "eval" / "evaluations.npz"
    if not path.exists():
        return []
    data = np.load(path)
    return [{"timesteps": int(t), "success_rate": float(np.mean(r))}
            for t, r in zip(data["timesteps"], data["results"], strict=True)]
