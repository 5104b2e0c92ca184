"""Env throughput: whole episodes per second, default or fast configuration, 1..W worker processes.

An episode is ``reset`` (scene build, settling, arm to the viewpoint, observation) followed by
the grasp trial (full 10 s hold) of the highest-scoring filled descriptor slot (sphere,
cylinder, box, disk; the centroid slot, always scored 1, is left out), or "next viewpoint"
while none is filled: the descriptor policy's episodes, with no confidence threshold. Each
worker process owns one env and runs ``episodes // workers`` episodes; the figure is episodes
finished / wall time of the slowest worker.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

import numpy as np

from shapegrasp_env.envs.candidates import CANDIDATE_FEATURES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", choices=("tripod", "table", "clutter"), default="table",
                        help="the env to time (default table)")
    parser.add_argument("--fast", action="store_true", help="the fast (learning) configuration")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    parser.add_argument("--episodes", type=int, default=8, help="episodes in all (per worker: /W)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")


def run_episodes(scenario: str, fast: bool, seeds: list[int]) -> tuple[int, float]:
    """Run one episode per seed in this process; (episodes, wall seconds)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import gymnasium as gym

    import shapegrasp_env  # noqa: F401  (registers the ids)

    env = gym.make(f"ShapeGrasp-{scenario.capitalize()}-v0", fast=fast)
    score = CANDIDATE_FEATURES.index("score")
    n_descriptor_slots = env.unwrapped.n_slots - env.unwrapped.config.slots_per_strategy
    t0 = time.perf_counter()
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            mask = obs["action_mask"].astype(bool)
            slots = np.flatnonzero(mask[:n_descriptor_slots])  # centroid slots come last
            if len(slots):
                action = int(slots[np.argmax(obs["candidates"][slots, score])])
            else:
                action = len(mask) - 1
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    wall = time.perf_counter() - t0
    env.close()
    return len(seeds), wall


def run(args: argparse.Namespace) -> dict:
    if args.workers < 1 or args.episodes < args.workers:
        raise ValueError(f"need --workers >= 1 and --episodes >= --workers, got "
                         f"{args.workers} and {args.episodes}")
    per_worker = args.episodes // args.workers
    jobs = [
        (
            args.scenario,
            args.fast,
            list(range(args.seed + w * per_worker, args.seed + (w + 1) * per_worker)),
        )
        for w in range(args.workers)
    ]
    t0 = time.perf_counter()
    if args.workers == 1:
        results = [run_episodes(*jobs[0])]
    else:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            results = pool.starmap(run_episodes, jobs)
    total_wall = time.perf_counter() - t0
    episodes = sum(n for n, _ in results)
    slowest = max(w for _, w in results)
    return {
        "episodes_per_s": episodes / slowest,
        "workers": args.workers,
        "episodes": episodes,
        "fast": bool(args.fast),
        "scenario": args.scenario,
        "wall_s_including_startup": total_wall,
    }
