"""What a policy does per shape class: which strategy it executes, how often it moves on.

Read from an evaluation run's per-episode records (``episodes.jsonl[.gz]``) on generated
objects, whose names carry their class (``gen<seed>_<index>_<class>_...``,
``sim.generator``). ``python -m shapegrasp_env.evaluation.behaviour --out FIG RUN [RUN ...]``
prints one table per run and draws them side by side (docs/learning.md, "What it learned").
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shapegrasp_env.envs.candidates import STRATEGIES
from shapegrasp_env.evaluation.records import load_run_records
from shapegrasp_env.sim.generator import class_from_name

NO_GRASP = "no grasp"


def shape_class(name: str) -> str:
    """The class of a generated object's name ("round", "thin", ...); "other" otherwise."""
    return class_from_name(name) or "other"


def behaviour(records: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per shape class: episodes, successes, the executed strategy's counts (``NO_GRASP`` when
    none was executed) with their successes, and the "next viewpoint" steps taken."""
    out: dict[str, dict[str, Any]] = {}
    for r in records:
        if "error" in r:
            continue
        cell = out.setdefault(shape_class(r["objects"][0]), {
            "episodes": 0, "successes": 0, "moved_on": 0, "episodes_moved_on": 0,
            "chosen": Counter(), "held": Counter()})
        grasps = [d for d in r["decisions"] if d["kind"] == "grasp"]
        moves = sum(d["kind"] == "next_viewpoint" for d in r["decisions"])
        chosen = grasps[0]["strategy"] if grasps else NO_GRASP
        cell["episodes"] += 1
        cell["successes"] += int(bool(r["success"]))
        cell["moved_on"] += moves
        cell["episodes_moved_on"] += int(moves > 0)
        cell["chosen"][chosen] += 1
        cell["held"][chosen] += int(bool(r["success"]))
    return dict(sorted(out.items()))


def table_lines(name: str, cells: dict[str, dict[str, Any]]) -> list[str]:
    header = ["class", "episodes", "held", *STRATEGIES, NO_GRASP, "moved on (episodes)"]
    lines = [f"**{name}**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]
    for cls, c in cells.items():
        picks = [f"{c['chosen'][s]} ({c['held'][s]})" if c["chosen"][s] else ""
                 for s in (*STRATEGIES, NO_GRASP)]
        lines.append(f"| {cls} | {c['episodes']} | {c['successes']} | " + " | ".join(picks)
                     + f" | {c['episodes_moved_on']} |")
    return lines + ["", "(cells: executed N times (held M))"]


def plot(runs: dict[str, dict[str, dict[str, Any]]], path: Path, title: str) -> Path:
    """Per class, one stacked bar per run: the share of episodes executing each strategy; the
    dot is the run's success rate, the cross its share of episodes that moved on."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    classes = sorted({c for cells in runs.values() for c in cells})
    kinds = (*STRATEGIES, NO_GRASP)
    colors = dict(zip(kinds, ("#4daf4a", "#377eb8", "#ff7f00", "#984ea3", "#999999", "#e0e0e0"),
                      strict=True))
    width = 0.8 / max(1, len(runs))
    fig, ax = plt.subplots(figsize=(max(7, 1.6 * len(classes) + 2), 4.2))
    for j, (name, cells) in enumerate(runs.items()):
        xs = [i - 0.4 + width * (j + 0.5) for i in range(len(classes))]
        bottom = [0.0] * len(classes)
        for kind in kinds:
            share = [cells[c]["chosen"][kind] / cells[c]["episodes"] if c in cells else 0.0
                     for c in classes]
            ax.bar(xs, share, width * 0.92, bottom=bottom, color=colors[kind],
                   label=kind if j == 0 else None, edgecolor="white", linewidth=0.5)
            bottom = [b + s for b, s in zip(bottom, share, strict=True)]
        held = [cells[c]["successes"] / cells[c]["episodes"] if c in cells else float("nan")
                for c in classes]
        moved = [cells[c]["episodes_moved_on"] / cells[c]["episodes"] if c in cells
                 else float("nan") for c in classes]
        ax.plot(xs, held, "ko", ms=5, label="success rate" if j == 0 else None)
        ax.plot(xs, moved, "kx", ms=6, label="moved on" if j == 0 else None)
        for x in xs:
            ax.text(x, 1.02, name[:1].upper(), ha="center", fontsize=8)
    counts = [max((cells[c]["episodes"] for cells in runs.values() if c in cells), default=0)
              for c in classes]
    ax.set_xticks(range(len(classes)), [f"{c}\n({n})" for c, n in zip(classes, counts,
                                                                        strict=True)])
    ax.set_ylim(0, 1.08)
    ax.set_ylabel("share of episodes")
    ax.set_title(title + "   (bars: " + ", ".join(f"{n[:1].upper()} = {n}" for n in runs) + ")",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.18))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Per shape class: the strategy a policy executes "
                                "and how often it moves on, from evaluation records of "
                                "generated objects.")
    p.add_argument("runs", nargs="+", help="evaluation run folders (NAME=DIR or DIR)")
    p.add_argument("--out", required=True, help="figure path (.png)")
    p.add_argument("--title", default="executed strategy per shape class")
    args = p.parse_args(argv)
    runs: dict[str, dict[str, dict[str, Any]]] = {}
    try:
        for spec in args.runs:
            name, _, folder = spec.rpartition("=")
            folder_path = Path(folder)
            runs[name or folder_path.name] = behaviour(load_run_records(folder_path))
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for name, cells in runs.items():
        print("\n".join(table_lines(name, cells)) + "\n")
    print(f"wrote {plot(runs, Path(args.out), args.title)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
