"""``results.json``, ``report.md`` and figures of one evaluation run."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shapegrasp_env.envs.candidates import STRATEGIES
from shapegrasp_env.evaluation import figures


def pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def ci(pair: Sequence[float]) -> str:
    return f"[{100 * pair[0]:.1f}, {100 * pair[1]:.1f}] %"


def object_strategy_rows(
    records: Sequence[dict[str, Any]], threshold: float
) -> dict[str, dict[str, dict]]:
    """Fig. 6/8 cells of one run: per strategy and object, episodes whose first candidate table
    held a candidate of that strategy scoring at least ``threshold`` (``predicted``), and the
    strategy's executed grasps that held (``successes``)."""
    rows: dict[str, dict[str, dict[str, int]]] = {s: {} for s in STRATEGIES}
    for r in records:
        if "error" in r:
            continue
        for obj in set(r["objects"]):
            for s in STRATEGIES:
                cell = rows[s].setdefault(obj, {"trials": 0, "predicted": 0, "successes": 0})
                cell["trials"] += 1
                cell["predicted"] += int(r["first_view_best"].get(s, -1.0) >= threshold)
        for d in r["decisions"]:
            if d["kind"] == "grasp" and d["success"] and d["strategy"] in rows:
                target = d["object"] or r["objects"][0]
                rows[d["strategy"]].setdefault(
                    target, {"trials": 0, "predicted": 0, "successes": 0})["successes"] += 1
    return rows


def write_run_outputs(
    out: Path,
    results: dict[str, Any],
    records: Sequence[dict[str, Any]],
    command: str | None,
    threshold: float,
) -> None:
    """Write results.json, report.md and figures/ for one run."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    objects = sorted(results["per_object"])
    fig = figures.strategy_rows(
        object_strategy_rows(records, threshold),
        objects,
        out / "figures" / "per_object_strategy.png",
        f"{results['scenario']} / {results['policy']}: predicted (light), grasp held (dark)",
    )
    (out / "report.md").write_text(render_report(results, command, [fig.relative_to(out)]))


def render_report(results: dict[str, Any], command: str | None, figs: Sequence[Path]) -> str:
    r = results
    lines = [
        f"# Evaluation: {r['policy']} on {r['scenario']}",
        "",
        *( [f"Command: `{command}`", ""] if command else [] ),
        "| episodes | successes | success rate | 95 % Wilson | grasp attempts | "
        "success per attempt | errors |",
        "|---|---|---|---|---|---|---|",
        f"| {r['episodes']} | {r['successes']} | {pct(r['success_rate'])} | {ci(r['ci95'])} | "
        f"{r['grasp_attempts']} | {pct(r['grasp_success_rate'])} | {r['errors']} |",
        "",
        f"Episodes with a grasp predicted (executed): {r['predicted']}; success when predicted: "
        f"{pct(r['success_given_predicted'])} {ci(r['ci95_given_predicted'])}. "
        f"Invalid actions: {r['invalid_actions']}. Mean simulated time per episode: "
        f"{r['mean_sim_time_s']} s; mean wall time per episode (one worker): {r['mean_wall_s']} s.",
        "",
        "## Per strategy (executed grasps)",
        "",
        "| strategy | attempts | successes | rate | 95 % Wilson |",
        "|---|---|---|---|---|",
    ]
    for s, st in r["per_strategy"].items():
        lines.append(f"| {s} | {st['attempts']} | {st['successes']} | "
                     f"{pct(st['success_rate'])} | {ci(st['ci95'])} |")
    lines += ["", "## Per object", "", "| object | episodes | predicted | successes |",
              "|---|---|---|---|"]
    for name, st in r["per_object"].items():
        lines.append(f"| {name} | {st['episodes']} | {st['predicted']} | {st['successes']} |")
    lines += ["", "## Why grasps failed", ""]
    lines += [f"- {k}: {v}" for k, v in r["failure_reasons"].items()] or ["- (none failed)"]
    lines += ["", "Episode ends: " + ", ".join(f"{k} {v}" for k, v in r["end_reasons"].items())]
    if r["errors"]:
        lines += ["", f"## Errors ({r['errors']} episodes not counted)", ""]
        lines += [f"- {v} x `{k}`" for k, v in r["error_messages"].items()]
    lines += ["", "## Figures", ""]
    lines += [f"![{p.stem}]({p.as_posix()})" for p in figs]
    return "\n".join(lines) + "\n"


def console_table(results: dict[str, Any]) -> str:
    """The run's results as a plain-text table for the terminal."""
    r = results
    rows = [("all episodes", r["episodes"], r["successes"], r["success_rate"], r["ci95"])]
    rows += [(f"  {s} grasps", st["attempts"], st["successes"], st["success_rate"], st["ci95"])
             for s, st in r["per_strategy"].items() if st["attempts"]]
    head = f"{'':<22}{'n':>6}{'held':>7}{'rate':>9}   95 % Wilson"
    lines = [f"{r['policy']} on {r['scenario']}", head, "-" * len(head)]
    for name, n, k, rate, pair in rows:
        lines.append(f"{name:<22}{n:>6}{k:>7}{pct(rate):>9}   {ci(pair)}")
    reasons = ", ".join(f"{k} {v}" for k, v in r["failure_reasons"].items()) or "none"
    lines += [f"failed grasps: {reasons}", f"episodes with errors (not counted): {r['errors']}"]
    return "\n".join(lines)
