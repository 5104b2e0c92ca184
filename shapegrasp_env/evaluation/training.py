"""Training the learned policy: MaskablePPO on vector envs of generated objects, evaluated on
held-out named objects (train and evaluation object sets are disjoint and recorded).

``train(config, out)`` writes ``out/model.zip``, ``out/config.yaml`` (the resolved config),
``out/split.json`` (which objects trained, which evaluated), ``out/checkpoints/``,
``out/eval/`` (the evaluation callback's log and best model) and ``out/tb/`` (TensorBoard).
"""

from __future__ import annotations

import json
import math
import shutil
import time
import warnings
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

from policies import make_policy
from policies.learned import CandidateObservation, MaskedPredictor, with_observation_space
from policies.slot_network import SlotSharedDQNPolicy, SlotSharedPolicy, TableExtractor
from shapegrasp_env.config import ConfigError, from_yaml, replace, to_dict
from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.envs.object_pool import ObjectPool
from shapegrasp_env.evaluation.replay_eval import oracle_success, replay_success
from shapegrasp_env.evaluation.runlock import run_lock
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
    net_arch: tuple[int, ...] = (64, 64)  # the flat policy's MLP
    hidden: int = 64  # the slot-shared policy's layer width

    def __post_init__(self) -> None:
        _check_range("ppo.learning_rate", self.learning_rate, low=0.0, low_open=True)
        _check_range("ppo.n_steps", self.n_steps, low=2)  # SB3 normalizes advantages over it
        _check_range("ppo.batch_size", self.batch_size, low=2)
        _check_range("ppo.n_epochs", self.n_epochs, low=1)
        _check_range("ppo.gamma", self.gamma, low=0.0, high=1.0)
        _check_range("ppo.gae_lambda", self.gae_lambda, low=0.0, high=1.0)
        _check_range("ppo.clip_range", self.clip_range, low=0.0, low_open=True)
        _check_range("ppo.ent_coef", self.ent_coef, low=0.0)
        _check_range("ppo.vf_coef", self.vf_coef, low=0.0)
        if not self.net_arch:
            raise ConfigError("ppo.net_arch must list at least one layer width")
        for i, width in enumerate(self.net_arch):
            _check_range(f"ppo.net_arch[{i}]", width, low=1)
        _check_range("ppo.hidden", self.hidden, low=1)


@dataclass(frozen=True)
class DQNConfig:
    """DQN hyperparameters (``algorithm: dqn``; replay training only); the defaults are
    configs/train_replay_dqn.yaml's, exploration chosen on held-out generated objects
    (docs/learning.md)."""

    learning_rate: float = 3e-4
    buffer_size: int = 100_000
    learning_starts: int = 2_000
    batch_size: int = 256
    train_freq: int = 1  # vector-env steps (of n_envs transitions each) between updates
    gradient_steps: int = 2
    target_update_interval: int = 2_000
    exploration_fraction: float = 0.05
    exploration_final_eps: float = 0.05
    gamma: float = 0.99
    hidden: int = 64  # the slot-shared Q network's layer width

    def __post_init__(self) -> None:
        _check_range("dqn.learning_rate", self.learning_rate, low=0.0, low_open=True)
        for name in ("buffer_size", "batch_size", "train_freq", "gradient_steps",
                     "target_update_interval", "hidden"):
            _check_range(f"dqn.{name}", getattr(self, name), low=1)
        _check_range("dqn.learning_starts", self.learning_starts, low=0)
        _check_range("dqn.exploration_fraction", self.exploration_fraction, low=0.0, high=1.0)
        _check_range("dqn.exploration_final_eps", self.exploration_final_eps, low=0.0,
                     high=1.0)
        _check_range("dqn.gamma", self.gamma, low=0.0, high=1.0)


def _check_range(path: str, value: float, low: float | None = None, high: float | None = None,
                 low_open: bool = False) -> None:
    """ConfigError naming ``path`` unless ``value`` is finite and within the bounds."""
    if not math.isfinite(value):
        raise ConfigError(f"{path} must be finite, got {value}")
    if low is not None and (value <= low if low_open else value < low):
        raise ConfigError(f"{path} must be {'>' if low_open else '>='} {low}, got {value}")
    if high is not None and value > high:
        raise ConfigError(f"{path} must be <= {high}, got {value}")


OBJECT_KEYS = ("objects", "procedural", "procedural_seed", "procedural_classes", "objects_dir")
"""The env kwargs ``train_objects`` / ``eval_objects`` may hold: the object set, nothing else."""


@dataclass(frozen=True)
class TrainConfig:
    """What ``train.py`` trains; YAML presets in configs/train_*.yaml override it."""

    scenario: Literal["tripod", "table", "clutter"] = "table"
    # "slot": one MLP scores every slot (policies.slot_network); "flat": an MLP over the
    # flattened table (the first learner's network)
    policy: Literal["slot", "flat"] = "slot"
    # "ppo": sb3-contrib MaskablePPO; "dqn": SB3 DQN with the slot-shared masked Q network
    # (replay training on a collection only: its exploration takes empty slots too)
    algorithm: Literal["ppo", "dqn"] = "ppo"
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
    dqn: DQNConfig = field(default_factory=DQNConfig)
    # Replay training: `data` is a collection folder (scripts/collect.py); the envs replay its
    # tables (envs.replay) instead of simulating, env/train_objects/eval_objects are unused,
    # and val_fraction of its objects (drawn with split_seed) are held out for validation.
    data: str | None = None
    val_fraction: float = 0.2
    split_seed: int = 0
    # Share of the training objects (after the validation hold-out) that train, drawn with
    # split_seed: < 1 for learning curves (scripts/learning_curve.py); validation unchanged.
    train_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.val_fraction < 1.0:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if not 0.0 < self.train_fraction <= 1.0:
            raise ConfigError(f"train_fraction must be in (0, 1], got {self.train_fraction}")
        for name in ("timesteps", "n_envs", "eval_freq", "eval_episodes", "checkpoint_freq"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("train_objects", "eval_objects"):
            objects = getattr(self, name)
            bad = set(objects) - set(OBJECT_KEYS)
            if bad:
                raise ConfigError(f"{name}: only {'/'.join(OBJECT_KEYS)} choose objects, got "
                                  f"{sorted(bad)}")
            # the env reads procedural: 0 as "not procedural" and would fall back silently
            # to the named objects (the evaluation set)
            if "procedural" in objects and not (
                isinstance(objects["procedural"], int)
                and not isinstance(objects["procedural"], bool)
                and objects["procedural"] >= 1
            ):
                raise ConfigError(f"{name}.procedural must be an integer >= 1 (the number of "
                                  f"generated objects), got {objects['procedural']!r}")
        if self.algorithm == "dqn" and self.policy != "slot":
            raise ConfigError("algorithm: dqn trains the slot network only (policy: slot)")
        if self.algorithm == "ppo" and self.ppo.batch_size > self.rollout_steps:
            raise ConfigError(f"ppo.batch_size ({self.ppo.batch_size}) is larger than one "
                              f"rollout, ppo.n_steps x n_envs = {self.rollout_steps}")
        if self.timesteps < self.rollout_steps:
            raise ConfigError(
                f"timesteps ({self.timesteps}) is less than one rollout: PPO collects "
                f"ppo.n_steps x n_envs = {self.ppo.n_steps} x {self.n_envs} = "
                f"{self.rollout_steps} steps before each update (lower ppo.n_steps or raise "
                "timesteps)"
            )

    @property
    def rollout_steps(self) -> int:
        """Env steps per PPO update (SB3 trains in whole rollouts); DQN: one step of every
        env."""
        return self.ppo.n_steps * self.n_envs if self.algorithm == "ppo" else self.n_envs

    @property
    def trained_timesteps(self) -> int:
        """``timesteps`` rounded up to whole rollouts: what SB3 will actually train."""
        return math.ceil(self.timesteps / self.rollout_steps) * self.rollout_steps

    def env_kwargs(self, split: Literal["train", "eval"]) -> dict[str, Any]:
        objects = self.train_objects if split == "train" else self.eval_objects
        kwargs = {**self.env, **objects}
        for key in ("objects", "procedural_classes"):
            if key in kwargs:
                kwargs[key] = tuple(kwargs[key])
        return kwargs


def load_config(path: str | Path, timesteps: int | None = None,
                data: str | Path | None = None) -> TrainConfig:
    """The YAML preset with the CLI's overrides; ConfigError naming what is wrong."""
    config = from_yaml(TrainConfig, path)
    if timesteps is not None:
        config = replace(config, {"timesteps": timesteps})
    if data is not None:
        config = replace(config, {"data": str(data)})
    if config.data is not None and not (Path(config.data) / "run.json").is_file():
        raise ConfigError(f"data: {config.data} is not a trial collection (no run.json; make "
                          "one with scripts/collect.py)")
    return config


def object_split(config: TrainConfig) -> dict[str, Any]:
    """The training and evaluation object sets; ConfigError if they share an object."""
    if config.data is not None:
        return replay_split(config)[0]
    split = {}
    for name in ("train", "eval"):
        kwargs = config.env_kwargs(name)
        pool = ObjectPool.from_config(scenario_config(config.scenario, **kwargs))
        split[name] = {"source": pool.source, "objects": pool.names}
    shared = set(split["train"]["objects"]) & set(split["eval"]["objects"])
    if shared:
        raise ConfigError(f"train and eval object sets overlap: {sorted(shared)}")
    return split


def replay_split(config: TrainConfig) -> tuple[dict[str, Any], dict[str, np.ndarray],
                                               np.ndarray, np.ndarray]:
    """(split record, the collection's arrays, train and validation episode positions)."""
    from shapegrasp_env.envs.replay import split_by_object
    from shapegrasp_env.evaluation.collection import load_collection

    data = load_collection(config.data)
    train_eps, val_eps = split_by_object(data, config.val_fraction, config.split_seed)
    objects = data["episode_object"]
    if config.train_fraction < 1.0:
        train_eps = _object_subset(train_eps, objects, config.train_fraction, config.split_seed)
    if len(train_eps) == 0:
        raise ConfigError(f"data: {config.data} has no usable episode to train on")
    split = {"train": {"source": f"collection:{config.data}",
                       "objects": sorted(set(objects[train_eps].tolist())),
                       "episodes": len(train_eps)},
             "eval": {"source": f"collection:{config.data} (validation split, seed "
                                f"{config.split_seed})",
                      "objects": sorted(set(objects[val_eps].tolist())),
                      "episodes": len(val_eps)}}
    return split, data, train_eps, val_eps


def _object_subset(episodes: np.ndarray, objects: np.ndarray, fraction: float, seed: int
                   ) -> np.ndarray:
    """The episodes of ``fraction`` of their objects (at least one), drawn with ``seed``; the
    first objects of one seeded order, so a smaller fraction's objects are in every larger's."""
    names = np.random.default_rng([seed, 1]).permutation(np.unique(objects[episodes]))
    chosen = set(names[: max(1, int(round(fraction * len(names))))].tolist())
    return episodes[np.array([o in chosen for o in objects[episodes]], dtype=bool)]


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


def _callbacks(config: TrainConfig, out: Path, eval_callback: Any) -> list[Any]:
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
        _Checkpoint(max(1, config.checkpoint_freq // per_env), str(out / "checkpoints"),
                    name_prefix="model"),
        *([eval_callback] if eval_callback is not None else []),
    ]


OUTPUTS = ("model.zip", "model_interrupted.zip", "config.yaml", "split.json", "training.json",
           "run.json", "checkpoints", "eval", "tb")
"""What ``train`` writes into its folder (``--force`` removes exactly these)."""


def prepare_out(config: TrainConfig, out: str | Path, resume: bool = False,
                force: bool = False) -> Path:
    """Check the output folder: a fresh run refuses one that holds a run unless ``force``
    (which removes that run's files, nothing else); ``resume`` needs the run's model.zip and
    the same config."""
    out = Path(out)
    if resume and force:
        raise ValueError("--resume and --force exclude each other")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    present = [name for name in OUTPUTS if (out / name).exists()]
    if resume:
        if not (out / "model.zip").is_file():
            raise FileNotFoundError(f"--resume: no model.zip in {str(out)!r} to continue from")
        saved = out / "config.yaml"
        if saved.is_file():
            from shapegrasp_env.config import from_mapping

            previous = from_mapping(TrainConfig, yaml.safe_load(saved.read_text()))
            if replace(previous, {"timesteps": config.timesteps}) != config:
                raise ValueError(f"--resume: the config differs from the run's {str(saved)!r} "
                                 "(only timesteps may change)")
        record = out / "training.json"
        done = json.loads(record.read_text())["timesteps"] if record.is_file() else 0
        if done >= config.trained_timesteps:
            raise ValueError(f"--resume: the run already trained {done} >= {config.timesteps} "
                             "timesteps (raise --timesteps)")
        return out
    if present and not force:
        raise ValueError(f"--out {str(out)!r} already holds a training run "
                         f"({', '.join(present)}); pass --resume to continue it or --force to "
                         "overwrite it")
    for name in present:
        path = out / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    out.mkdir(parents=True, exist_ok=True)
    return out


def train(config: TrainConfig, out: str | Path, resume: bool = False,
          force: bool = False) -> Path:
    """Train MaskablePPO (or DQN) per ``config``; the path of the saved ``model.zip``.

    ``timesteps`` that are not whole rollouts are rounded up (a warning says so and
    ``training.json`` records both numbers). ``model.zip`` is written only when training
    completes; an interrupt (Ctrl-C) saves ``model_interrupted.zip``. ``run.json`` records
    the provenance (command, git commit, versions, resolved configs).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    if config.algorithm == "dqn" and config.data is None:
        raise ConfigError("algorithm: dqn trains on a trial collection only (data: DIR or "
                          "--data DIR): its exploration takes empty slots, which the "
                          "simulated env would run as trials")
    with run_lock(out):  # a second live run into this folder is refused, naming this PID
        return _train(config, out, resume, force)


def _train(config: TrainConfig, out: Path, resume: bool, force: bool) -> Path:
    from shapegrasp_env.evaluation.provenance import run_provenance

    out = prepare_out(config, out, resume=resume, force=force)
    if config.trained_timesteps != config.timesteps:
        warnings.warn(f"timesteps {config.timesteps} is not a whole number of rollouts "
                      f"({config.rollout_steps} steps each): training "
                      f"{config.trained_timesteps}", stacklevel=2)
    if config.data is not None:
        split, venv, eval_callback, env_config = _replay_envs(config, out, resume)
    else:
        split, venv, eval_callback, env_config = _simulated_envs(config, out)
    (out / "config.yaml").write_text(yaml.safe_dump(to_dict(config), sort_keys=False))
    (out / "split.json").write_text(json.dumps(split, indent=1))
    (out / "run.json").write_text(json.dumps(
        run_provenance({"train": config, "env": env_config}), indent=1))
    try:
        model = _model(config, venv, out, resume)
        done = int(model.num_timesteps)
        remaining = config.trained_timesteps - done
        t0, cpu0 = time.perf_counter(), time.process_time()
        warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
        try:
            model.learn(total_timesteps=remaining,
                        callback=_callbacks(config, out, eval_callback),
                        tb_log_name="maskable_ppo" if config.algorithm == "ppo" else "dqn",
                        reset_num_timesteps=not resume)
        except KeyboardInterrupt:
            _save(model, venv, out / "model_interrupted.zip")
            raise
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        path = _save(model, venv, out / "model.zip")
        record = {"timesteps_requested": config.timesteps, "timesteps": int(model.num_timesteps),
                  "timesteps_this_run": int(model.num_timesteps) - done, "resumed": resume,
                  "wall_s": round(wall, 1),
                  "steps_per_s": round((model.num_timesteps - done) / wall, 3) if wall > 0
                  else None,
                  # this process's CPU time: steps per CPU second do not depend on how busy
                  # the machine was (simulated training's env workers are not in it)
                  "cpu_s": round(cpu, 1),
                  "steps_per_cpu_s": round((model.num_timesteps - done) / cpu, 1) if cpu > 0
                  else None,
                  "n_envs": config.n_envs}
        validation = getattr(eval_callback, "history", None)
        if validation:
            record["validation"] = validation
        (out / "training.json").write_text(json.dumps(record, indent=1))
    finally:
        venv.close()
        closer = getattr(eval_callback, "eval_env", None)
        if closer is not None:
            closer.close()
    return path


def _simulated_envs(config: TrainConfig, out: Path) -> tuple[dict, Any, Any, Any]:
    """Training envs of the real simulator and the evaluation callback on held-out objects."""
    from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    split = object_split(config)
    factories = [_EnvFactory(config.scenario, config.env_kwargs("train"))
                 for _ in range(config.n_envs)]
    vec_cls = SubprocVecEnv if config.vec_env == "subproc" and config.n_envs > 1 else DummyVecEnv
    venv = vec_cls(factories)
    venv.seed(config.seed)
    eval_env = DummyVecEnv([_EnvFactory(config.scenario, config.env_kwargs("eval"))])
    eval_env.seed(config.eval_seed)
    callback = MaskableEvalCallback(
        eval_env, n_eval_episodes=config.eval_episodes,
        eval_freq=max(1, config.eval_freq // config.n_envs),
        best_model_save_path=str(out / "eval"), log_path=str(out / "eval"),
        deterministic=True, verbose=0)
    return split, venv, callback, scenario_config(config.scenario,
                                                  **config.env_kwargs("train"))


def _replay_envs(config: TrainConfig, out: Path, resume: bool = False
                 ) -> tuple[dict, Any, Any, Any]:
    """Replay envs over the collection's training episodes, validation on the held-out ones."""
    from shapegrasp_env.envs.replay import ReplayEnv
    from shapegrasp_env.evaluation.replay_vec_env import ReplayVecEnv

    split, data, train_eps, val_eps = replay_split(config)
    run = json.loads((Path(config.data) / "run.json").read_text())
    scenario = run.get("settings", {}).get("scenario", config.scenario)

    venv = ReplayVecEnv(ReplayEnv(data, train_eps, scenario=scenario), config.n_envs)
    venv.seed(config.seed)
    val_env = ReplayEnv(data, val_eps, scenario=scenario) if len(val_eps) else None
    best = None  # a resumed run keeps its best model unless it does better
    if resume and (out / "training.json").is_file():
        best = json.loads((out / "training.json").read_text()).get("validation", {}).get("best")
    callback = _ReplayValidation(val_env, config.eval_freq // config.n_envs, out / "eval", best)
    return split, venv, callback, run.get("settings", {})
def _model(config: TrainConfig, venv: Any, out: Path, resume: bool) -> Any:
    """A new MaskablePPO (or DQN) for ``config``, or (``resume``) the run's saved one on
    ``venv``."""
    from sb3_contrib import MaskablePPO

    if config.algorithm == "dqn":
        return _dqn_model(config, venv, out, resume)
    if resume:  # saved with the env's full space; rolls out on the depth-free view again
        return MaskablePPO.load(str(out / "model.zip"), env=venv, device="cpu",
                                custom_objects={"observation_space": venv.observation_space},
                                tensorboard_log=str(out / "tb"))
    ppo = config.ppo
    if config.policy == "slot":
        policy: Any = SlotSharedPolicy
        policy_kwargs: dict[str, Any] = {"hidden": ppo.hidden}
    else:
        policy = "MultiInputPolicy"
        policy_kwargs = {"net_arch": list(ppo.net_arch),
                         "features_extractor_class": TableExtractor}
    return MaskablePPO(
        policy,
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
        policy_kwargs=policy_kwargs,
        tensorboard_log=str(out / "tb"),
        seed=config.seed,
        device="cpu",
        verbose=0,
    )


def _dqn_model(config: TrainConfig, venv: Any, out: Path, resume: bool) -> Any:
    """SB3 DQN with the slot-shared masked Q network (``SlotSharedDQNPolicy``)."""
    from stable_baselines3 import DQN

    if resume:
        return DQN.load(str(out / "model.zip"), env=venv, device="cpu",
                        custom_objects={"observation_space": venv.observation_space},
                        tensorboard_log=str(out / "tb"), buffer_size=config.dqn.buffer_size)
    dqn = config.dqn
    return DQN(SlotSharedDQNPolicy, venv, learning_rate=dqn.learning_rate,
               buffer_size=dqn.buffer_size, learning_starts=dqn.learning_starts,
               batch_size=dqn.batch_size, train_freq=dqn.train_freq,
               gradient_steps=dqn.gradient_steps,
               target_update_interval=dqn.target_update_interval,
               exploration_fraction=dqn.exploration_fraction,
               exploration_final_eps=dqn.exploration_final_eps, gamma=dqn.gamma,
               policy_kwargs={"hidden": dqn.hidden}, tensorboard_log=str(out / "tb"),
               seed=config.seed, device="cpu", verbose=0)


@contextmanager
def _env_space(model: Any, venv: Any) -> Iterator[Any]:
    """``model`` answering for the env's own observation space (depth included) inside the
    block, for the depth-free rollout view again after it."""
    rollout_space = model.observation_space
    with_observation_space(model, venv.get_attr("full_observation_space", [0])[0])
    try:
        yield model
    finally:
        with_observation_space(model, rollout_space)


def _save(model: Any, venv: Any, path: Path) -> Path:
    """Save ``model`` with the env's own observation space, so plain
    ``MaskablePPO.load(path).predict(obs)`` works on the env's observation."""
    with _env_space(model, venv), _small_replay_buffer(model):
        model.save(str(path))
    deflate_zip(path)
    return path


@contextmanager
def _small_replay_buffer(model: Any) -> Iterator[None]:
    """A DQN saved with a one-transition replay buffer: ``DQN.load`` builds an empty buffer of
    the saved size over the saved (depth-image) observation space, which at the preset's
    100,000 is ~29 GiB (refused on a 24 GB machine); prediction needs none, and ``--resume``
    sets the configured size again (``_dqn_model``). The buffer's contents are never saved."""
    if not hasattr(model, "replay_buffer"):
        yield
        return
    size = model.buffer_size
    model.buffer_size = 1
    try:
        yield
    finally:
        model.buffer_size = size


def deflate_zip(path: Path) -> None:
    """Recompress an SB3 zip (SB3 stores it uncompressed; the serialized depth-image space
    alone is ~1 MB of constant bounds, ~10 kB deflated). ``MaskablePPO.load`` reads both."""
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item.filename, src.read(item.filename))
    tmp.replace(path)


class _Checkpoint(CheckpointCallback):
    """SB3's checkpoints, saved as ``model.zip`` is (the env's own observation space)."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            _save(self.model, self.training_env, Path(self._checkpoint_path(extension="zip")))
        return True


class _ReplayValidation(BaseCallback):
    """Every ``freq`` calls, the deterministic policy on every validation episode;
    the best one is saved as ``eval/best_model.zip``; ``history`` holds the scores with
    the descriptor policy's and the ceiling's on the same episodes."""

    def __init__(self, val_env: Any, freq: int, folder: Path,
                 best: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.eval_env, self.freq, self.folder = val_env, max(1, freq), folder
        self.history: dict[str, Any] = {}
        self.previous_best = best
        self.best = -1.0 if best is None else float(best["success_rate"])

    def _on_training_start(self) -> None:
        if self.eval_env is None:
            return
        descriptor = replay_success(make_policy("descriptor", self.eval_env), self.eval_env)
        self.history = {"episodes": len(self.eval_env.episodes),
                        "descriptor_success_rate": descriptor["success_rate"],
                        "oracle_success_rate": oracle_success(self.eval_env),
                        "learned": []}
        if self.previous_best is not None:
            self.history["best"] = self.previous_best
        self.folder.mkdir(parents=True, exist_ok=True)

    def _evaluate(self) -> None:
        with _env_space(self.model, self.training_env):
            result = replay_success(MaskedPredictor(self.model), self.eval_env)
        self.history["learned"].append({"timesteps": int(self.num_timesteps),
                                        "success_rate": result["success_rate"],
                                        "grasps": result["grasps"]})
        self.logger.record("val/success_rate", result["success_rate"])
        self.logger.record("val/descriptor_success_rate",
                           self.history["descriptor_success_rate"])
        if result["success_rate"] > self.best:
            self.best = result["success_rate"]
            self.history["best"] = self.history["learned"][-1]
            _save(self.model, self.training_env, self.folder / "best_model.zip")

    def _on_step(self) -> bool:
        if self.eval_env is not None and self.n_calls % self.freq == 0:
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.eval_env is not None and (
                not self.history["learned"]
                or self.history["learned"][-1]["timesteps"] != self.num_timesteps):
            self._evaluate()


def eval_log(out: str | Path) -> list[dict[str, float]]:
    """The evaluation callback's history: timesteps and mean reward (= success rate)."""
    path = Path(out) / "eval" / "evaluations.npz"
    if not path.exists():
        return []
    data = np.load(path)
    return [{"timesteps": int(t), "success_rate": float(np.mean(r))}
            for t, r in zip(data["timesteps"], data["results"], strict=True)]
