"""Numbers and figures of docs/evaluation.md's "The paper's findings side by side" from the
records of ``findings_run`` (committed under docs/evaluation_results/paper_findings/).

``python -m shapegrasp_env.evaluation.findings_report --results DIR --figures DIR`` writes
``DIR/findings_summary.json`` and the figures (success when predicted over the threshold;
Fig. 6 / Fig. 8 style per-object rows at the chosen threshold).
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from collections import Counter, defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shapegrasp_env.evaluation import figures
from shapegrasp_env.evaluation.stats import bootstrap_over_clusters, mcnemar_exact, rate, wilson
from shapegrasp_env.sim.scene import TRIPOD_TOP_Z

THRESHOLD = 0.5
BASE_PLATE_Z = 0.05
"""A primitive centred below this height (m) lies on the tripod's base plate (scenes/tripod.xml:
a 0.12 m radius disk on the floor, top at 0.02 m), not on the object 0.5 m up."""
KINEMATIC = ("unreachable", "collision")
"""Failure reasons decided by the workcell (reach, the arm or hand running into something
before the fingers close), not by the hand-object match."""


def load(path: Path) -> list[dict[str, Any]]:
    with gzip.open(path, "rt") as f:
        return [json.loads(line) for line in f if line.strip()]


def _tried(records: Sequence[dict[str, Any]], friction: float | None = None) -> list[dict]:
    return [r for r in records if "error" not in r and r.get("best_score") is not None
            and r.get("friction") == friction]


def predicted_table(records: Sequence[dict[str, Any]], strategies: Sequence[str],
                    threshold: float = THRESHOLD) -> dict[str, dict[str, Any]]:
    """Per strategy at ``threshold``: set-ups, predicted, succeeded, success when predicted
    (Wilson and over-objects intervals), failure reasons, and the same with the kinematic
    failures left out."""
    setups = Counter(r["strategy"] for r in records if "error" not in r)
    out = {}
    for s in strategies:
        pred = [r for r in _tried(records) if r["strategy"] == s and r["best_score"] >= threshold]
        wins = sum(r["success"] for r in pred)
        cells: dict[str, list[int]] = defaultdict(lambda: [0, 0])
        for r in pred:
            cells[r["object"]][0] += int(r["success"])
            cells[r["object"]][1] += 1
        reasons = Counter(r["reason"] for r in pred if not r["success"])
        kin = sum(reasons[k] for k in KINEMATIC)
        out[s] = {"setups": setups[s], "predicted": len(pred), "successes": wins,
                  "success_given_predicted": rate(wins, len(pred)),
                  "ci95": list(wilson(wins, len(pred))),
                  "ci95_objects": list(bootstrap_over_clusters(list(cells.values()))),
                  "failure_reasons": dict(reasons.most_common()),
                  "kinematic_failures": kin,
                  "success_given_predicted_and_reached": rate(wins, len(pred) - kin),
                  "ci95_reached": list(wilson(wins, len(pred) - kin))}
    return out


def threshold_curve(records: Sequence[dict[str, Any]], strategy: str,
                    thresholds: Sequence[float]) -> list[dict[str, Any]]:
    """Success when predicted at each threshold: among set-ups whose best pre-grasp of
    ``strategy`` scores >= t, the share whose trial succeeded (every best pre-grasp was tried,
    whatever its score, so the curve is measured below the chosen threshold too)."""
    rows = [r for r in _tried(records) if r["strategy"] == strategy]
    out = []
    for t in thresholds:
        pred = [r for r in rows if r["best_score"] >= t]
        wins = sum(r["success"] for r in pred)
        out.append({"threshold": float(t), "predicted": len(pred), "successes": wins,
                    "rate": rate(wins, len(pred)), "ci95": list(wilson(wins, len(pred)))})
    return out


def plot_threshold_curves(curves: dict[str, dict[str, list[dict[str, Any]]]], path: Path,
                          threshold: float = THRESHOLD) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(5.2 * len(curves), 3.8), squeeze=False)
    for ax, (exp, per_strategy) in zip(axes[0], curves.items(), strict=True):
        for strategy, rows in per_strategy.items():
            pts = [(r["threshold"], r["rate"], r["predicted"]) for r in rows
                   if r["rate"] is not None and r["predicted"] >= 5]
            if not pts:
                continue
            x, y, _ = zip(*pts, strict=True)
            (line,) = ax.plot(x, y, "-", label=strategy)
            at = [r for r in rows if abs(r["threshold"] - threshold) < 1e-9]
            if at and at[0]["rate"] is not None:
                lo, hi = at[0]["ci95"]
                ax.errorbar([threshold], [at[0]["rate"]], yerr=[[at[0]["rate"] - lo],
                                                                [hi - at[0]["rate"]]],
                            fmt="o", color=line.get_color(), capsize=4)
        ax.axvline(threshold, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("confidence threshold (a grasp is predicted when its best score >= it)")
        ax.set_ylabel("success when predicted")
        ax.set_ylim(-0.03, 1.03)
        ax.set_title(exp, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Success when predicted over the threshold (points: the chosen 0.5, 95 % "
                 "Wilson; curves drawn where >= 5 set-ups are predicted)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def per_object_rows(records: Sequence[dict[str, Any]], strategies: Sequence[str],
                    threshold: float = THRESHOLD) -> dict[str, dict[str, dict[str, int]]]:
    """``figures.strategy_rows`` input: per strategy and object, set-ups, predicted (best
    score >= threshold) and succeeded (predicted and the trial held)."""
    rows: dict[str, dict[str, dict[str, int]]] = {s: {} for s in strategies}
    for r in records:
        if "error" in r or r["strategy"] not in rows or r.get("friction") is not None:
            continue
        cell = rows[r["strategy"]].setdefault(r["object"], {"trials": 0, "predicted": 0,
                                                            "successes": 0})
        cell["trials"] += 1
        hit = r.get("best_score") is not None and r["best_score"] >= threshold
        cell["predicted"] += int(hit)
        cell["successes"] += int(hit and r["success"])
    return rows


def tripod_kinematics(records: Sequence[dict[str, Any]], strategies: Sequence[str] = ("box",
                      "disk"), threshold: float = THRESHOLD) -> dict[str, Any]:
    """Why predicted tripod grasps fail: the primitive fitted to the tripod's base plate on the
    floor instead of the object, unreachable (which pose IK could not solve), and what the
    robot touched on the way to a collision (post, base plate, pad, floor, object)."""
    out = {}
    for s in strategies:
        pred = [r for r in _tried(records) if r["strategy"] == s and r["best_score"] >= threshold]
        below = [r for r in pred if r["primitive"].get("lowest_z", 1.0) < TRIPOD_TOP_Z - 0.02]
        # the tripod's base plate: a 0.24 m disk on the floor, its top 0.02 m high
        base = [r for r in pred if r["primitive"].get("center", [0, 0, 1.0])[2] < BASE_PLATE_Z]
        rest = [r for r in pred if r not in base]
        touched: Counter[str] = Counter()
        for r in pred:
            if r["reason"] == "collision":
                names = {pair.split("|")[1] for ph in ("transit", "approach")
                         for pair in r["contacts"].get(ph, [])}
                for n in names:
                    touched[_kind_of(n)] += 1
        out[s] = {
            "predicted": len(pred),
            "successes": sum(r["success"] for r in pred),
            "reasons": dict(Counter(r["reason"] for r in pred if not r["success"])),
            "unreachable_pose": dict(Counter(r["diagnosis"].get("unreachable")
                                             for r in pred if r["reason"] == "unreachable")),
            "primitive_below_pad": len(below),
            "primitive_below_pad_successes": sum(r["success"] for r in below),
            "primitive_below_pad_reasons": dict(Counter(r["reason"] for r in below
                                                        if not r["success"])),
            "fitted_to_base_plate": len(base),
            "fitted_to_base_plate_successes": sum(r["success"] for r in base),
            "fitted_to_base_plate_reasons": dict(Counter(r["reason"] for r in base
                                                         if not r["success"])),
            "on_the_object": len(rest),
            "on_the_object_successes": sum(r["success"] for r in rest),
            "on_the_object_reasons": dict(Counter(r["reason"] for r in rest
                                                  if not r["success"])),
            "on_the_object_unreachable_pose": dict(Counter(
                r["diagnosis"].get("unreachable") for r in rest if r["reason"] == "unreachable")),
            "collision_touched": dict(touched.most_common()),
            "blocked_at": dict(Counter(r["diagnosis"].get("blocked_at") for r in pred
                                       if r["reason"] == "collision")),
            "arm_touching": sum(bool(r["diagnosis"].get("arm_touching")) for r in pred
                                if r["reason"] == "collision"),
            "approach_down": sum(r["approach"][2] < -0.7 for r in pred),
            "approach_up": sum(r["approach"][2] > 0.3 for r in pred),
            "unreachable_approach_up": sum(r["approach"][2] > 0.3 for r in pred
                                           if r["reason"] == "unreachable"),
        }
    return out


def _kind_of(geom: str) -> str:
    """What a touched geom is (scenes/tripod.xml names; objects' geoms are ``name/gK``)."""
    if geom == "tripod_post":
        return "tripod post"
    if geom == "tripod#geom":
        return "tripod base plate"
    if geom == "tripod_pad":
        return "tripod pad"
    if "/g" in geom:
        return "object"
    return geom


def friction_effect(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per object and hand-object friction: the descriptor's choice (the strategy with the
    highest best score, if >= the threshold) and its outcomes, and the sphere strategy's."""
    out: dict[str, Any] = {}
    by_setup: dict[tuple, dict[tuple, dict]] = defaultdict(dict)
    for r in records:
        if "error" in r or r.get("best_score") is None:
            continue
        key = (r["object"], r["options"]["viewpoint"])
        by_setup[key][(r["strategy"], r["friction"])] = r
    for (obj, _v), rows in sorted(by_setup.items()):
        frictions = sorted({f for (_, f) in rows}, key=lambda f: -1 if f is None else f)
        for f in frictions:
            cands = [r for (s, ff), r in rows.items() if ff == f and r["best_score"] >= THRESHOLD]
            cell = out.setdefault(obj, {}).setdefault("default" if f is None else f"{f:g}", {
                "setups": 0, "descriptor_predicted": 0, "descriptor_successes": 0,
                "descriptor_reasons": Counter(), "descriptor_strategies": Counter(),
                "sphere_tried": 0, "sphere_successes": 0, "sphere_top_down": 0,
                "sphere_top_down_successes": 0})
            cell["setups"] += 1
            if cands:
                best = max(cands, key=lambda r: r["best_score"])
                cell["descriptor_predicted"] += 1
                cell["descriptor_successes"] += int(best["success"])
                cell["descriptor_strategies"][best["strategy"]] += 1
                if not best["success"]:
                    cell["descriptor_reasons"][best["reason"]] += 1
            sph = rows.get(("sphere", f))
            if sph is not None:
                cell["sphere_tried"] += 1
                cell["sphere_successes"] += int(sph["success"])
                if sph["approach"][2] < -0.9:
                    cell["sphere_top_down"] += 1
                    cell["sphere_top_down_successes"] += int(sph["success"])
    for per_f in out.values():
        for cell in per_f.values():
            cell["descriptor_reasons"] = dict(cell["descriptor_reasons"])
            cell["descriptor_strategies"] = dict(cell["descriptor_strategies"])
    return out


def paired_refinement(with_r: Sequence[dict[str, Any]], without: Sequence[dict[str, Any]],
                      strategies: Sequence[str] = ("sphere", "cylinder"),
                      threshold: float = THRESHOLD) -> dict[str, Any]:
    """The refinement ablation paired by set-up (same seed, object and viewpoint): a set-up
    succeeds for a strategy when its best pre-grasp is predicted and its trial holds."""
    def key(r):
        return (r["seed"], r["object"], r["options"]["viewpoint"], r["strategy"])

    def won(r):
        return bool(r.get("best_score") is not None and r["best_score"] >= threshold
                    and r["success"])

    a = {key(r): won(r) for r in with_r if "error" not in r and r["strategy"] in strategies}
    b = {key(r): won(r) for r in without if "error" not in r and r["strategy"] in strategies}
    out = {}
    for s in [*strategies, "all"]:
        keys = [k for k in a.keys() & b.keys() if s == "all" or k[3] == s]
        only_a = sum(a[k] and not b[k] for k in keys)
        only_b = sum(b[k] and not a[k] for k in keys)
        out[s] = {"pairs": len(keys), "with": sum(a[k] for k in keys),
                  "without": sum(b[k] for k in keys), "only_with": only_a,
                  "only_without": only_b, "mcnemar_p": mcnemar_exact(only_a, only_b)}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--figures", type=Path, required=True)
    args = parser.parse_args(argv)
    res = args.results
    summary: dict[str, Any] = {"threshold": THRESHOLD}
    thresholds = np.round(np.arange(0.0, 1.0001, 0.05), 2)
    curves: dict[str, dict[str, list]] = {}
    for name, file, strategies, fig_name in (
            ("A, tripod", "tripod.jsonl.gz", ("centroid", "sphere", "cylinder", "box", "disk"),
             "paper_findings_A_fig6.png"),
            ("B, table", "table.jsonl.gz", ("sphere", "cylinder", "box", "disk"),
             "paper_findings_B_fig8.png")):
        path = res / file
        if not path.exists():
            print(f"skipping {name}: {path} not found", file=sys.stderr)
            continue
        records = load(path)
        summary[name] = {"predicted": predicted_table(records, strategies)}
        curves[name] = {s: threshold_curve(records, s, thresholds) for s in strategies
                        if s != "centroid"}
        summary[name]["threshold_curve"] = curves[name]
        objects = list(dict.fromkeys(r["object"] for r in records if "error" not in r))
        figures.strategy_rows(per_object_rows(records, strategies), objects,
                              args.figures / fig_name,
                              f"{name}: predicted (light) / succeeded (dark) per object, "
                              f"threshold {THRESHOLD} (probe of every best pre-grasp)")
        if file == "tripod.jsonl.gz":
            summary[name]["kinematics"] = tripod_kinematics(records)
    if curves:
        plot_threshold_curves(curves, args.figures / "success_when_predicted_threshold.png")
    if (res / "friction.jsonl.gz").exists():
        summary["friction"] = friction_effect(load(res / "friction.jsonl.gz"))
    if (res / "table.jsonl.gz").exists() and (res / "table_no_refine.jsonl.gz").exists():
        summary["refinement_paired"] = paired_refinement(load(res / "table.jsonl.gz"),
                                                         load(res / "table_no_refine.jsonl.gz"))
    (res / "findings_summary.json").write_text(json.dumps(summary, indent=1, default=str))
    print(f"wrote {res / 'findings_summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
