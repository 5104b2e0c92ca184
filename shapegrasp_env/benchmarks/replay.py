"""Replay throughput: steps per second of the replay env and its vectorized form on a collection.

Random valid actions (seeded) on ``--data``'s recorded tables: ``ReplayEnv`` stepped one env at
a time (what Gymnasium's checker and single-env code see) and ``ReplayVecEnv`` with
``--n-envs`` envs stepped together (what replay training uses). No physics, no perception: the
figure is bookkeeping and observation copies, the reason replay training runs at thousands of
steps per second where the simulated env runs at a few.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True,
                        help="trial collection folder (scripts/collect.py)")
    parser.add_argument("--steps", type=int, default=20000, help="steps to time (default 20000)")
    parser.add_argument("--n-envs", type=int, default=32, help="envs of the vectorized replay")
    parser.add_argument("--seed", type=int, default=0, help="seed of the actions")


def _single(env, steps: int, rng: np.random.Generator) -> float:
    env.reset(seed=int(rng.integers(1 << 31)))
    t0 = time.perf_counter()
    for _ in range(steps):
        action = int(rng.choice(np.flatnonzero(env.action_masks())))
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def _vectorized(vec, steps: int, rng: np.random.Generator) -> float:
    vec.seed(int(rng.integers(1 << 31)))
    vec.reset()
    rounds = max(1, steps // vec.num_envs)
    t0 = time.perf_counter()
    for _ in range(rounds):
        masks = np.stack(vec.env_method("action_masks"))
        vec.step(np.argmax(rng.random(masks.shape) * masks, axis=1))  # a random valid action
    return rounds * vec.num_envs / (time.perf_counter() - t0)


def run(args: argparse.Namespace) -> dict:
    if args.steps < 1 or args.n_envs < 1:
        raise ValueError(f"need --steps >= 1 and --n-envs >= 1, got {args.steps} and "
                         f"{args.n_envs}")
    from shapegrasp_env.envs.replay import ReplayEnv
    from shapegrasp_env.evaluation.collection import load_collection
    from shapegrasp_env.evaluation.replay_vec_env import ReplayVecEnv

    data = load_collection(args.data)
    env = ReplayEnv(data)
    rng = np.random.default_rng(args.seed)
    single = _single(env, args.steps, rng)
    vec = ReplayVecEnv(ReplayEnv(data), args.n_envs)
    vectorized = _vectorized(vec, args.steps, rng)
    return {"steps_per_s": single, "vec_steps_per_s": vectorized, "n_envs": args.n_envs,
            "steps": args.steps, "episodes_in_data": int(len(env.episodes))}
