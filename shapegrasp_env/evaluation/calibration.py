"""Calibrating the descriptor policy's confidence threshold on collected trials.

The paper executes a pre-grasp only "if [its] confidence exceeded a pre-defined threshold" and
does not give the value. A collection (``scripts/collect.py``) holds the physical outcome of
every candidate of every table along each episode's "next viewpoint" path, so the threshold can
be measured instead of guessed:

- ``candidate_curve``: precision and recall of "score >= t" against the recorded outcomes, per
  descriptor strategy and pooled (every candidate row, and the best descriptor candidate of each
  table, which is the one the policy would execute);
- ``policy_curve``: the descriptor policy's episode success at each t, replayed exactly on the
  recorded tables (``replay_eval.replay_success``), with an interval bootstrapped over objects;
- ``choose_threshold``: the t with the highest replayed episode success (ties: nearest the
  prior 0.5).

Calibrate on generated objects only: the named and external sets are for evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from policies.base import DESCRIPTOR_STRATEGIES

DEFAULT_GRID: tuple[float, ...] = tuple(round(0.05 * i, 2) for i in range(19))  # 0.0 .. 0.9
PRIOR_THRESHOLD = 0.5


def _precision_recall(scores: np.ndarray, held: np.ndarray, grid: Sequence[float]
                      ) -> list[dict[str, Any]]:
    total_held = int(held.sum())
    out = []
    for t in grid:
        predicted = scores >= t
        n_pred, n_held = int(predicted.sum()), int((predicted & held).sum())
        out.append({"threshold": float(t), "predicted": n_pred, "held": n_held,
                    "precision": n_held / n_pred if n_pred else None,
                    "recall": n_held / total_held if total_held else None})
    return out


def candidate_curve(data: Mapping[str, np.ndarray], grid: Sequence[float] = DEFAULT_GRID
                    ) -> dict[str, Any]:
    """Precision/recall of "score >= t" per descriptor strategy and pooled.

    ``rows``: every recorded descriptor candidate (the score's calibration); ``best``: per
    table the highest-scoring descriptor candidate only (what the policy executes when it
    passes t: the paper's "success when predicted").
    """
    strategy = np.asarray(data["strategy"]).astype(str)
    score = np.asarray(data["score"], dtype=np.float64)
    held = np.asarray(data["success"], dtype=bool)
    table = np.asarray(data["table"], dtype=np.int64)
    descriptor = np.isin(strategy, DESCRIPTOR_STRATEGIES)
    rows: dict[str, Any] = {"pooled": _precision_recall(score[descriptor], held[descriptor], grid)}
    for s in DESCRIPTOR_STRATEGIES:
        pick = strategy == s
        rows[s] = _precision_recall(score[pick], held[pick], grid)
    # best descriptor row per table: sort by (table, -score), keep the first of each table
    idx = np.flatnonzero(descriptor)
    order = idx[np.lexsort((-score[idx], table[idx]))]
    first = order[np.r_[True, table[order][1:] != table[order][:-1]]] if order.size else order
    best: dict[str, Any] = {"pooled": _precision_recall(score[first], held[first], grid)}
    for s in DESCRIPTOR_STRATEGIES:
        pick = first[strategy[first] == s]
        best[s] = _precision_recall(score[pick], held[pick], grid)
    return {"rows": rows, "best": best, "n_rows": int(descriptor.sum()),
            "n_tables": int(first.size)}


def policy_curve(data: Mapping[str, np.ndarray], grid: Sequence[float] = DEFAULT_GRID,
                 n_boot: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
    """The descriptor policy's replayed episode success at every threshold of ``grid``."""
    from policies import make_policy
    from shapegrasp_env.envs.replay import ReplayEnv
    from shapegrasp_env.evaluation.replay_eval import replay_success
    from shapegrasp_env.evaluation.stats import bootstrap_over_clusters, wilson

    env = ReplayEnv(data)
    objects = np.asarray(env.episode_objects)
    out = []
    for t in grid:
        result = replay_success(make_policy("descriptor", env, threshold=float(t)), env,
                                per_episode=True)
        wins = np.asarray(result["per_episode"], dtype=np.int64)
        clusters = [(int(wins[objects == o].sum()), int((objects == o).sum()))
                    for o in np.unique(objects)]
        out.append({"threshold": float(t), "episodes": result["episodes"],
                    "successes": result["successes"], "success_rate": result["success_rate"],
                    "grasps": result["grasps"],
                    "wilson95": list(wilson(result["successes"], result["episodes"])),
                    "over_objects95": list(bootstrap_over_clusters(clusters, n_boot, seed))})
    return out


def choose_threshold(curve: Sequence[Mapping[str, Any]], prior: float = PRIOR_THRESHOLD) -> float:
    """The threshold of the highest replayed success; among equals, the one nearest ``prior``."""
    if not curve:
        raise ValueError("empty policy curve")
    best = max(int(c["successes"]) for c in curve)
    tied = [float(c["threshold"]) for c in curve if int(c["successes"]) == best]
    return min(tied, key=lambda t: (abs(t - prior), t))


def calibrate(data: Mapping[str, np.ndarray], grid: Sequence[float] = DEFAULT_GRID
              ) -> dict[str, Any]:
    """Both curves and the chosen threshold for one collection."""
    curve = policy_curve(data, grid)
    objects = np.asarray(data["episode_object"])
    return {"grid": [float(t) for t in grid],
            "episodes": curve[0]["episodes"] if curve else 0,
            "objects": int(np.unique(objects[objects != ""]).size),
            "policy": curve, "candidates": candidate_curve(data, grid),
            "chosen": choose_threshold(curve), "prior": PRIOR_THRESHOLD}


def plot(result: Mapping[str, Any], path: Any, title: str = "") -> Any:
    """Left: the best descriptor candidate's success when predicted (solid) and recall
    (dashed) over t, per strategy; right: the replayed episode success over t."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for name in ("pooled", *DESCRIPTOR_STRATEGIES):
        points = result["candidates"]["best"][name]
        t = [p["threshold"] for p in points]
        prec = [np.nan if p["precision"] is None else p["precision"] for p in points]
        rec = [np.nan if p["recall"] is None else p["recall"] for p in points]
        width = 2.5 if name == "pooled" else 1.2
        (line,) = left.plot(t, prec, lw=width, label=f"{name} ({points[0]['predicted']})")
        left.plot(t, rec, lw=width * 0.7, ls="--", color=line.get_color())
    left.set_xlabel("threshold t")
    left.set_ylabel("held | best score >= t (solid); recall (dashed)")
    left.set_ylim(0, 1.02)
    left.legend(fontsize=8, title="best candidate of a table (n)", title_fontsize=8)
    curve = result["policy"]
    t = [c["threshold"] for c in curve]
    rate = [c["success_rate"] for c in curve]
    lo = [c["over_objects95"][0] for c in curve]
    hi = [c["over_objects95"][1] for c in curve]
    right.fill_between(t, lo, hi, alpha=0.2, label="95 % over objects")
    right.plot(t, rate, lw=2, label="descriptor policy (replayed)")
    right.axvline(result["chosen"], color="k", lw=1, label=f"chosen t = {result['chosen']:.2f}")
    right.axvline(result["prior"], color="grey", lw=1, ls=":", label=f"prior t = {result['prior']}")
    right.set_xlabel("threshold t")
    right.set_ylabel(f"episode success ({result['episodes']} episodes)")
    right.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """``python scripts/calibrate_threshold.py --data DIR --out OUT``."""
    import argparse
    import json
    import sys
    from pathlib import Path

    from shapegrasp_env.evaluation.collection import load_collection

    p = argparse.ArgumentParser(description="Calibrate the descriptor policy's confidence "
                                "threshold on a trial collection (scripts/collect.py) of "
                                "generated objects: precision/recall of 'score >= t' and the "
                                "replayed episode success over t.")
    p.add_argument("--data", required=True, help="collection folder (scripts/collect.py)")
    p.add_argument("--out", required=True, help="folder for calibration.json and .png")
    p.add_argument("--title", default="", help="figure title")
    args = p.parse_args(argv)
    try:
        data = load_collection(args.data)
        result = calibrate(data)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result["data"] = str(args.data)
    (out / "calibration.json").write_text(json.dumps(result, indent=1))
    plot(result, out / "calibration.png", args.title)
    print(f"{result['episodes']} episodes of {result['objects']} objects")
    print("   t   episode success   grasps   best-candidate precision / recall")
    best = result["candidates"]["best"]["pooled"]
    for c, b in zip(result["policy"], best, strict=True):
        prec, rec = ("-" if v is None else f"{v:.3f}" for v in (b["precision"], b["recall"]))
        print(f"{c['threshold']:4.2f}   {c['successes']:4d} ({c['success_rate']:6.1%})"
              f"   {c['grasps']:6d}   {prec} / {rec}")
    print(f"chosen threshold: {result['chosen']:.2f} (highest replayed success; ties: nearest "
          f"{result['prior']})")
    print(f"wrote {out / 'calibration.json'} and {out / 'calibration.png'}")
    return 0
