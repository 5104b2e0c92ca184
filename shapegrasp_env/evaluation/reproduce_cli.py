"""``reproduce_paper.py``: the paper's experiments A (tripod), B (table + ablation), C (clutter)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shapegrasp_env.evaluation.arg_types import POSITIVE_INT, SEED, TILT_DEG, number_arg
from shapegrasp_env.evaluation.backends import BACKENDS, WorkerLost
from shapegrasp_env.evaluation.reproduce import PREDICTION_THRESHOLD


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Run the paper's experiments in simulation: A tripod (21 objects x 5 "
        "orientations x 5 strategies), B table (23 objects x 5 viewpoints x 4 strategies, and "
        "the same without the environment refinement), C clutter (5 objects). Each writes "
        "OUT/<experiment>/report.md and figures/; runs resume where they stopped."
    )
    p.add_argument("--out", required=True, help="output folder (one subfolder per experiment)")
    p.add_argument("--experiments", default="A,B,C", help="comma-separated subset of A,B,C")
    p.add_argument("--quick", action="store_true",
                   help="smoke version: 3-4 objects, 1 orientation / 2 viewpoints, 1 scene")
    p.add_argument("--workers", type=POSITIVE_INT, default=1,
                   help="worker processes or Ray actors (default 1: in this process)")
    p.add_argument("--backend", choices=BACKENDS, default="process",
                   help="where the workers run: local processes (default) or Ray actors "
                        "(RAY_ADDRESS=... joins a cluster)")
    p.add_argument("--seed", type=SEED, default=0, help="base seed of the episodes (default 0)")
    p.add_argument("--fast", action="store_true", help="fast observation (0.6 s at 5 Hz)")
    p.add_argument("--hold-s", type=number_arg(float, 0.0),
                   help="hold time, s (default: the paper's 10 s)")
    p.add_argument("--threshold", type=number_arg(float, 0.0, 1.0), default=PREDICTION_THRESHOLD,
                   help="score a pre-grasp needs to be predicted (default "
                   f"{PREDICTION_THRESHOLD}; the paper gives none)")
    p.add_argument("--max-tilt-deg", type=TILT_DEG, default=None,
                   metavar="DEG",
                   help="C's descriptor policy: its approach rule (default 18 deg from straight "
                        "down until the last viewpoint; 180: every approach, the paper's rule); "
                        "A and B score single strategies, which keep every approach")
    p.add_argument("--clutter-episodes", type=POSITIVE_INT, default=10,
                   help="seeded clutter scenes in C (default 10)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from shapegrasp_env.evaluation.reproduce import ReproduceOptions, reproduce

    opts = ReproduceOptions(
        out=Path(args.out),
        experiments=tuple(e.strip().upper() for e in args.experiments.split(",") if e.strip()),
        quick=args.quick, workers=args.workers, seed=args.seed, fast=args.fast,
        hold_s=args.hold_s, threshold=args.threshold, max_tilt_deg=args.max_tilt_deg,
        clutter_episodes=args.clutter_episodes,
        progress=not args.no_progress, backend=args.backend,
    )
    try:
        done = reproduce(opts)
    except (ValueError, OSError, ImportError, WorkerLost) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: finished episodes are kept under {opts.out}; run the same command "
              "again to continue", file=sys.stderr)
        return 130
    print(results_tables(done))
    print(f"wrote {', '.join(sorted(done))} under {opts.out}")
    return 0


def results_tables(done: dict[str, Any]) -> str:
    """The experiments' results as the README's tables (Markdown), from their summaries."""
    from shapegrasp_env.evaluation.report import pct

    def rate_ci(t: dict[str, Any]) -> str:
        if t["success_given_predicted"] is None:
            return "n/a (none predicted)"
        low, high = t["ci95_given_predicted"]
        return f"{pct(t['success_given_predicted'])} [{100 * low:.1f}, {100 * high:.1f}]"

    blocks: list[str] = []
    if "A" in done:
        rows = ["| strategy | trials | predicted | succeeded | success when predicted "
                "(95 % Wilson) |", "|---|---|---|---|---|"]
        rows += [f"| {t['strategy']} | {t['trials']} | {t['predicted']} | {t['successes']} | "
                 f"{rate_ci(t)} |" for t in done["A"]["strategies"]]
        blocks.append("\n".join([f"A, tripod ({len(done['A']['objects'])} objects):", *rows]))
    if "B" in done:
        without = {t["strategy"]: t for t in done.get("B_no_refine", {}).get("strategies", [])}
        rows = ["| strategy | predicted | succeeded | success when predicted (95 % Wilson) | "
                "without refinement: succeeded | success when predicted |",
                "|---|---|---|---|---|---|"]
        for t in done["B"]["strategies"]:
            u = without.get(t["strategy"])
            rows.append(f"| {t['strategy']} | {t['predicted']} | {t['successes']} | "
                        f"{rate_ci(t)} | "
                        + (f"{u['successes']} | {rate_ci(u)} |" if u else "n/a | n/a |"))
        trials = sum(t["trials"] for t in done["B"]["strategies"])
        blocks.append("\n".join([f"B, table ({len(done['B']['objects'])} objects, {trials} "
                                  "trials):", *rows]))
    if "C" in done:
        c, r = done["C"], done["C"]["results"]
        per = ", ".join(f"{s} {v['successes']}/{v['attempts']}"
                        for s, v in r["per_strategy"].items() if v["attempts"])
        scenes = f"{c['scenes']} scene{'s' * (c['scenes'] != 1)}"
        blocks.append(f"C, clutter ({scenes}): {c['objects_cleared']} of "
                      f"{c['objects_total']} objects cleared, {r['successes']} scenes cleared "
                      f"completely, {pct(r['grasp_success_rate'])} success per attempt "
                      f"({per or 'no attempts'}).")
    return "\n\n".join(blocks)
