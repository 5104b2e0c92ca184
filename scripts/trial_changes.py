#!/usr/bin/env python
"""What a physics (or pre-grasp) change changes: two probe collections of the same seeds, trial
by trial.

    python scripts/probe.py --scenario table --procedural 60 --procedural-seed 7 \\
        --episodes 80 --seed 1000 --fast --out runs/changes/before
    ... change the trial physics ...
    python scripts/probe.py ... the same flags ... --out runs/changes/after
    python scripts/trial_changes.py runs/changes/before runs/changes/after

Trials are matched by (episode, table step, slot) where the slot holds the same candidate
before and after (identical observation row). For a physics-only change every table is the
same (reported: tables with different candidates); after a perception change only the
candidates it left unchanged are matched, the totals cover all. Prints the outcome counts before and
after, the transition matrix of outcomes of matched trials, the oracle (some first-view
candidate holds) and, with ``--list``, every trial whose outcome changed. ``--json FILE``
writes all of it. Exit status 0; 2 with a one-line message on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from shapegrasp_env.evaluation.collection import load_collection

OUTCOMES = ("held", "unreachable", "collision", "no_contact", "slipped", "dropped", "sim_error")


def _outcome(data: dict[str, np.ndarray], row: int) -> str:
    return "held" if data["success"][row] else str(data["reason"][row])


def _rows(data: dict[str, np.ndarray]) -> dict[tuple[int, int, int], int]:
    return {(int(e), int(s), int(k)): r for r, (e, s, k) in
            enumerate(zip(data["episode"], data["step"], data["slot"], strict=True))}


def _stopped_short(data: dict[str, np.ndarray], row: int) -> bool:
    reason = str(data["reason"][row])
    return reason == "collision" or (reason == "no_contact" and bool(data["touching"][row]))


def compare(before_dir: str | Path, after_dir: str | Path) -> dict:
    """The comparison of two collections (see the module docstring) as a JSON-ready dict."""
    a, b = load_collection(before_dir), load_collection(after_dir)
    ra, rb = _rows(a), _rows(b)
    episodes = sorted(set(a["episode_index"].tolist()) & set(b["episode_index"].tolist()))
    keys = sorted(k for k in ra.keys() & rb.keys() if k[0] in episodes)
    ta = {(int(e), int(s)): t for t, (e, s) in enumerate(zip(a["table_episode"],
                                                             a["table_step"], strict=True))}
    tb = {(int(e), int(s)): t for t, (e, s) in enumerate(zip(b["table_episode"],
                                                             b["table_step"], strict=True))}
    same_table = {}
    for key in set(ta) & set(tb):
        same_table[key] = bool(np.array_equal(a["table_features"][ta[key]],
                                              b["table_features"][tb[key]])
                               and np.array_equal(a["table_mask"][ta[key]],
                                                  b["table_mask"][tb[key]]))
    transitions: Counter = Counter()
    changed = []
    for key in keys:
        if not np.array_equal(a["features"][ra[key]], b["features"][rb[key]]):
            continue  # another candidate in this slot (a perception change)
        oa, ob = _outcome(a, ra[key]), _outcome(b, rb[key])
        transitions[(oa, ob)] += 1
        if oa != ob:
            changed.append({"episode": key[0], "step": key[1], "slot": key[2],
                            "object": str(a["object"][ra[key]]),
                            "strategy": str(a["strategy"][ra[key]]), "before": oa, "after": ob})

    def totals(data: dict[str, np.ndarray]) -> dict:
        rows = [r for r in range(len(data["slot"])) if int(data["episode"][r]) in episodes]
        counts = Counter(_outcome(data, r) for r in rows)
        held_eps = {int(data["episode"][r]) for r in rows if data["success"][r]}
        return {"trials": len(rows), "outcomes": {o: counts.get(o, 0) for o in OUTCOMES},
                "stopped_short": sum(_stopped_short(data, r) for r in rows),
                "oracle": len(held_eps), "episodes": len(episodes)}

    return {"before": str(before_dir), "after": str(after_dir),
            "tables_compared": len(same_table),
            "tables_changed": sum(not v for v in same_table.values()),
            "totals_before": totals(a), "totals_after": totals(b),
            "transitions": [{"before": oa, "after": ob, "n": n}
                            for (oa, ob), n in sorted(transitions.items())],
            "changed": changed}


def render(result: dict, list_changes: bool) -> str:
    lines = [f"before: {result['before']}", f"after:  {result['after']}",
             f"tables compared: {result['tables_compared']} "
             f"({result['tables_changed']} with different candidates); trials matched: "
             f"{sum(t['n'] for t in result['transitions'])}"]
    for name in ("totals_before", "totals_after"):
        t = result[name]
        parts = ", ".join(f"{o} {n}" for o, n in t["outcomes"].items() if n)
        lines.append(f"{name[7:]:>6}: {t['trials']} trials: {parts}; stopped short "
                     f"{t['stopped_short']}; oracle {t['oracle']}/{t['episodes']}")
    seen = sorted({tr["before"] for tr in result["transitions"]}
                  | {tr["after"] for tr in result["transitions"]}, key=OUTCOMES.index)
    cell = {(tr["before"], tr["after"]): tr["n"] for tr in result["transitions"]}
    lines.append("matched trials, rows = before, columns = after:")
    lines.append(" " * 12 + "".join(f"{o[:10]:>11}" for o in seen))
    for oa in seen:
        lines.append(f"{oa[:11]:<12}" + "".join(f"{cell.get((oa, ob), 0):>11}" for ob in seen))
    if list_changes:
        for c in result["changed"]:
            lines.append(f"  ep {c['episode']} step {c['step']} slot {c['slot']} "
                         f"{c['object']} {c['strategy']}: {c['before']} -> {c['after']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Trial-by-trial comparison of two probe "
                                "collections of the same seeds (what a change changes).")
    p.add_argument("before", help="collection folder before the change (scripts/probe.py --out)")
    p.add_argument("after", help="collection folder after the change, same seeds")
    p.add_argument("--list", action="store_true", help="list every trial whose outcome changed")
    p.add_argument("--json", help="also write the comparison to this JSON file")
    args = p.parse_args(argv)
    try:
        result = compare(args.before, args.after)
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(render(result, args.list))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
