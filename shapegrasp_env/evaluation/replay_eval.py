"""Scoring a policy on replayed episodes: every episode of a ``ReplayEnv`` once, exactly.

``replay_success(policy, env)`` plays each of the env's episodes from its first table with the
policy's deterministic choice and counts the recorded outcomes, so a learned model and the
scripted policies are compared on the same tables and trials (the validation split of
training, a held-out test split). ``oracle_success(env)`` is the ceiling: the share of
episodes where some recorded slot, at some table of the path, held.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from shapegrasp_env.envs.replay import ReplayEnv


def replay_success(policy: Any, env: ReplayEnv, per_episode: bool = False) -> dict[str, Any]:
    """Success rate and what the policy did on every episode of ``env`` (deterministic).

    ``policy`` has the SB3 ``predict(obs, action_masks=..., deterministic=True)`` signature (a
    MaskablePPO model or any of ``policies``). ``per_episode``: also ``"per_episode"``, 1/0 per
    episode in ``env.episodes`` order (for paired tests and clustered intervals).
    """
    successes = grasps = 0
    won: list[int] = []
    strategies: Counter[str] = Counter()
    wins: Counter[str] = Counter()
    moves = 0
    for episode in env.episodes:
        tables, _, outcome = play_episode(policy, env, int(episode))
        moves += len(tables) - 1
        held = outcome is not None and outcome["success"]
        if outcome is not None and not outcome["invalid_action"]:
            grasps += 1
            strategies[outcome["strategy"]] += 1
            wins[outcome["strategy"]] += int(held)
        successes += int(held)
        won.append(int(held))
    n = len(env.episodes)
    result = {"episodes": n, "successes": successes, "success_rate": successes / n,
              "grasps": grasps, "next_viewpoint_steps": moves,
              "per_strategy": {s: {"grasps": strategies[s], "successes": wins[s]}
                               for s in sorted(strategies)}}
    if per_episode:
        result["per_episode"] = won
    return result


def play_episode(policy: Any, env: ReplayEnv, position: int
                 ) -> tuple[list[int], int | None, dict[str, Any] | None]:
    """Episode ``position`` of ``env`` played with the policy's deterministic choice: the
    tables it looked at (global indices, in order), the action that ended it at the last of
    them and that slot's recorded outcome (``info["outcome"]``); None, None when it moved on
    past the last table."""
    obs, info = env.reset(options={"episode": position})
    tables = []
    while True:
        tables.append(int(info["table"]))
        action, _ = policy.predict(obs, action_masks=env.action_masks(), deterministic=True)
        obs, _, terminated, truncated, info = env.step(int(action))
        if terminated:
            return tables, int(action), info["outcome"]
        if truncated:
            return tables, None, None


def oracle_success(env: ReplayEnv) -> float:
    """Share of the env's episodes in which some recorded slot of some table held."""
    return float(np.mean([env.could_succeed(int(e)) for e in env.episodes]))


def compare_on_collection(data: Any, model: str | None = None,
                          policies: tuple[str, ...] = ("descriptor", "centroid"),
                          threshold: float | None = None, max_tilt_deg: float | None = None,
                          ) -> dict[str, Any]:
    """Every policy (and ``model``, as ``learned``) on every usable episode of a collection
    (its folder or ``load_collection``'s arrays): the same recorded tables and trials.
    ``threshold`` (scripted policies) and ``max_tilt_deg`` (the descriptor's approach rule)
    replace the defaults, to compare settings of the scripted policies without simulating."""
    from policies import DEFAULT_THRESHOLD, make_policy

    env = ReplayEnv(data)
    out: dict[str, Any] = {"episodes": len(env.episodes), "oracle_success_rate":
                           oracle_success(env)}
    t = DEFAULT_THRESHOLD if threshold is None else threshold
    for name in policies:
        rule = {"max_tilt_deg": max_tilt_deg} if name == "descriptor" else {}
        out[name] = replay_success(make_policy(name, env, threshold=t, **rule), env)
    if model is not None:
        out["learned"] = replay_success(make_policy("learned", env, model=model), env)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m shapegrasp_env.evaluation.replay_eval --data DIR [--model ZIP]
    [--threshold T] [--max-tilt-deg DEG]``."""
    import argparse
    import json
    import sys

    from shapegrasp_env.evaluation.arg_types import TILT_DEG, number_arg

    p = argparse.ArgumentParser(description="Policies on a trial collection's recorded tables "
                                "and outcomes (exact counterfactuals, no simulation).")
    p.add_argument("--data", required=True, help="collection folder (scripts/collect.py)")
    p.add_argument("--model", help="a learned model .zip (reported as 'learned')")
    p.add_argument("--threshold", type=number_arg(float, 0.0, 1.0), default=None,
                   help="confidence threshold of the scripted policies (default: theirs)")
    p.add_argument("--max-tilt-deg", type=TILT_DEG, default=None,
                   metavar="DEG", help="the descriptor's approach rule (default: the table's; "
                   "180: every approach, the paper's rule)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    args = p.parse_args(argv)
    try:
        result = compare_on_collection(args.data, args.model, threshold=args.threshold,
                                       max_tilt_deg=args.max_tilt_deg)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{result['episodes']} episodes; some recorded slot held in "
          f"{result['oracle_success_rate']:.1%}")
    for name in ("learned", "descriptor", "centroid"):
        if name in result:
            r = result[name]
            print(f"{name:10s} {r['successes']:4d} / {r['episodes']}  {r['success_rate']:.1%}  "
                  f"(grasps {r['grasps']}, next-viewpoint steps {r['next_viewpoint_steps']})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
