#!/usr/bin/env python
"""Where the guarded approach stops, and what that does to the grasp: ``python
scripts/approach_stops.py DIR [--json FILE]`` on a trial collection (``scripts/collect.py`` or
``scripts/probe.py``).

Every recorded trial's ``diagnosis`` says what the hand touched first during the approach and
when (``first_touch``, ``first_touch_s`` as a share of the approach time) and how far the palm
ended from its pre-grasp (``approach_pos_error``). This groups the trials by that: no touch;
the environment (table) touched at the very start of the approach line (the preshaped hand
already rests on the table at the intermediate pose, so the whole approach is compliant);
touched later. Per group: trials, outcomes and the held rate; then the held rate by how far
short of the pre-grasp the palm stopped, per strategy; and the held rate by the approach's
direction (its world z component, the ``approach_z`` feature: from above, oblique, from the
side), per strategy. Exit status 0; 2 with a one-line message on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter

import numpy as np

START_SHARE = 0.05  # first touch within the first 5 % of the approach time: "at start"
STOP_BINS_M = (0.0, 0.02, 0.05, 0.08, np.inf)
APPROACH_BINS = (("from above", -np.inf, -0.9), ("oblique", -0.9, -0.5),
                 ("from the side", -0.5, 0.5))


def approach_stops(data: dict[str, np.ndarray]) -> dict:
    """The grouping of the module docstring as a JSON-ready dict."""
    diagnoses = [json.loads(text) for text in data["diagnosis"]]
    touch = np.array([d.get("first_touch") or "none" for d in diagnoses])
    when = np.array([d.get("first_touch_s", np.nan) for d in diagnoses], dtype=float)
    short = np.array([d.get("approach_pos_error", np.nan) for d in diagnoses], dtype=float)
    outcome = np.where(np.asarray(data["success"], bool), "held",
                       np.asarray(data["reason"]).astype(str))
    strategy = np.asarray(data["strategy"]).astype(str)
    env = touch == "environment"
    groups = {"no touch": touch == "none", "environment at start": env & (when < START_SHARE),
              "environment later": env & (when >= START_SHARE)}
    out: dict = {"trials": int(len(outcome)), "groups": {}, "by_stop_distance": {}}
    for name, mask in groups.items():
        n = int(mask.sum())
        out["groups"][name] = {
            "trials": n, "held_rate": float(np.mean(outcome[mask] == "held")) if n else None,
            "median_stop_m": float(np.nanmedian(short[mask])) if n else None,
            "outcomes": dict(Counter(outcome[mask].tolist()).most_common()),
            "strategies": dict(Counter(strategy[mask].tolist()).most_common())}
    for name in ["all", *sorted(set(strategy.tolist()))]:
        rows = []
        for lo, hi in zip(STOP_BINS_M[:-1], STOP_BINS_M[1:], strict=True):
            mask = (short >= lo) & (short < hi) & (True if name == "all" else strategy == name)
            n = int(mask.sum())
            rows.append({"from_m": lo, "to_m": None if np.isinf(hi) else hi, "trials": n,
                         "held_rate": float(np.mean(outcome[mask] == "held")) if n else None})
        out["by_stop_distance"][name] = rows
    if "features" in data and "candidate_features" in data:
        column = [str(c) for c in data["candidate_features"]].index("approach_z")
        approach_z = np.asarray(data["features"], dtype=float)[:, column]
        out["by_approach"] = {}
        for name in sorted(set(strategy.tolist())):
            rows = []
            for label, lo, hi in APPROACH_BINS:
                mask = (approach_z >= lo) & (approach_z < hi) & (strategy == name)
                n = int(mask.sum())
                rows.append({"approach": label, "trials": n, "held_rate":
                             float(np.mean(outcome[mask] == "held")) if n else None})
            out["by_approach"][name] = rows
    return out


def _rate(value: float | None) -> str:
    return "-" if value is None else f"{value:.0%}"


def _bin_label(row: dict) -> str:
    if row["to_m"] is None:
        return f">= {100 * row['from_m']:.0f} cm"
    return f"{100 * row['from_m']:.0f}-{100 * row['to_m']:.0f} cm"


def print_report(result: dict) -> None:
    print(f"{result['trials']} trials")
    for name, g in result["groups"].items():
        top = ", ".join(f"{k} {v}" for k, v in list(g["outcomes"].items())[:4])
        stop = "-" if g["median_stop_m"] is None else f"{100 * g['median_stop_m']:.1f} cm"
        print(f"  {name:22s} {g['trials']:6d} trials, held {_rate(g['held_rate']):>4s}, "
              f"median stop {stop} short ({top})")
    print("held rate by how far short of the pre-grasp the palm stopped:")
    labels = [_bin_label(r) for r in next(iter(result["by_stop_distance"].values()))]
    print(f"  {'strategy':10s} " + " ".join(f"{label:>16s}" for label in labels))
    for name, rows in result["by_stop_distance"].items():
        cells = [f"{_rate(r['held_rate'])} of {r['trials']}" for r in rows]
        print(f"  {name:10s} " + " ".join(f"{c:>16s}" for c in cells))
    if "by_approach" in result:
        print("held rate by approach direction (approach_z < -0.9 / -0.9..-0.5 / >= -0.5):")
        print(f"  {'strategy':10s} " + " ".join(f"{label:>16s}" for label, *_ in APPROACH_BINS))
        for name, rows in result["by_approach"].items():
            cells = [f"{_rate(r['held_rate'])} of {r['trials']}" for r in rows]
            print(f"  {name:10s} " + " ".join(f"{c:>16s}" for c in cells))


def _analyse(args: argparse.Namespace) -> dict:
    from shapegrasp_env.evaluation.collection import load_collection

    data = load_collection(args.data)
    if "diagnosis" not in data:
        raise ValueError(f"{args.data}: the collection has no trial diagnoses")
    return approach_stops(data)


def main(argv: list[str] | None = None) -> int:
    from shapegrasp_env.evaluation.collection_report import report_main

    return report_main(argv, __doc__.split("\n\n")[0], _analyse, print_report)


if __name__ == "__main__":
    sys.exit(main())
