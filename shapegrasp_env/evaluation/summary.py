"""Every reported number, recomputed from the per-episode records alone."""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from typing import Any

from shapegrasp_env.envs.candidates import STRATEGIES
from shapegrasp_env.evaluation.stats import bootstrap_over_clusters, rate, wilson


def _ci(k: int, n: int) -> list[float]:
    return [round(x, 4) for x in wilson(k, n)]


def object_clusters(records: Sequence[dict[str, Any]]) -> list[tuple[int, int]]:
    """(successes, episodes) per object set of the episodes (clutter: per scene's objects)."""
    cells: dict[tuple[str, ...], list[int]] = defaultdict(lambda: [0, 0])
    for r in records:
        cell = cells[tuple(sorted(r["objects"]))]
        cell[0] += int(bool(r["success"]))
        cell[1] += 1
    return [tuple(c) for c in cells.values()]


def summarize(records: Sequence[dict[str, Any]], scenario: str, policy: str) -> dict[str, Any]:
    """The results.json dict of a run (the keys in docs/evaluation.md, "scripts/evaluate.py",
    plus breakdowns).

    ``per_object[name]``: episodes the object was in, ``successes`` (episodes in which it was
    lifted and held), ``predicted`` (episodes with a grasp attempted on it), attempts.
    ``per_strategy[s]``: grasp attempts executed with strategy ``s`` and how many held.
    ``ci95_objects``: the success rate's 95 % interval bootstrapped over objects (objects
    repeat across episodes, so the Wilson interval ``ci95`` is too narrow when they do).
    """
    ok = [r for r in records if "error" not in r]
    errors = [r for r in records if "error" in r]
    n = len(ok)
    wins = sum(bool(r["success"]) for r in ok)
    grasps = [(r, d) for r in ok for d in r["decisions"] if d["kind"] == "grasp"]
    per_object: dict[str, dict[str, int]] = defaultdict(
        lambda: {"episodes": 0, "successes": 0, "predicted": 0, "attempts": 0}
    )
    for r in ok:
        for name in set(r["objects"]):
            per_object[name]["episodes"] += 1
        held = {d["object"] for d in r["decisions"] if d["kind"] == "grasp" and d["success"]}
        tried = {d["object"] for d in r["decisions"] if d["kind"] == "grasp"}
        for name in set(r["objects"]):
            # single-object scenes: the grasp is on the object even if the trial names none
            single = len(r["objects"]) == 1
            per_object[name]["successes"] += int(name in held or (single and bool(held)))
            per_object[name]["predicted"] += int(name in tried or (single and bool(tried)))
        for d in r["decisions"]:
            if d["kind"] == "grasp":
                target = d["object"] or (r["objects"][0] if len(r["objects"]) == 1 else "?")
                per_object[target]["attempts"] += 1
    per_strategy = {s: {"attempts": 0, "successes": 0} for s in STRATEGIES}
    per_object_strategy: dict[str, dict[str, dict[str, int]]] = defaultdict(dict)
    reasons: Counter[str] = Counter()
    for r, d in grasps:
        s = d["strategy"] or "?"
        per_strategy.setdefault(s, {"attempts": 0, "successes": 0})
        per_strategy[s]["attempts"] += 1
        per_strategy[s]["successes"] += int(d["success"])
        target = d["object"] or r["objects"][0]
        cell = per_object_strategy[target].setdefault(s, {"attempts": 0, "successes": 0})
        cell["attempts"] += 1
        cell["successes"] += int(d["success"])
        if not d["success"]:
            reasons[d["reason"] or "unknown"] += 1
    for stats in per_strategy.values():
        stats["success_rate"] = rate(stats["successes"], stats["attempts"])
        stats["ci95"] = _ci(stats["successes"], stats["attempts"])
    attempts = len(grasps)
    grasp_wins = sum(int(d["success"]) for _, d in grasps)
    predicted = sum(bool(r["predicted"]) for r in ok)
    return {
        "scenario": scenario,
        "policy": policy,
        "episodes": n,
        "successes": wins,
        "success_rate": rate(wins, n),
        "ci95": _ci(wins, n),
        "ci95_objects": [round(x, 4) for x in bootstrap_over_clusters(object_clusters(ok))],
        "predicted": predicted,
        "success_given_predicted": rate(wins, predicted),
        "ci95_given_predicted": _ci(wins, predicted),
        "grasp_attempts": attempts,
        "grasp_successes": grasp_wins,
        "grasp_success_rate": rate(grasp_wins, attempts),
        "grasp_ci95": _ci(grasp_wins, attempts),
        "invalid_actions": sum(not d["valid"] for r in ok for d in r["decisions"]),
        "failure_reasons": dict(reasons.most_common()),
        "end_reasons": dict(Counter(r["end"] for r in ok).most_common()),
        "per_object": {k: per_object[k] for k in sorted(per_object)},
        "per_strategy": per_strategy,
        "per_object_strategy": {k: per_object_strategy[k] for k in sorted(per_object_strategy)},
        "mean_sim_time_s": round(sum(r["sim_time"] for r in ok) / n, 3) if n else None,
        "mean_wall_s": round(sum(r["wall_s"] for r in ok) / n, 3) if n else None,
        "errors": len(errors),
        "error_messages": dict(Counter(r["error"] for r in errors).most_common(10)),
        "seeds": [r["seed"] for r in sorted(records, key=lambda r: r["index"])],
    }
