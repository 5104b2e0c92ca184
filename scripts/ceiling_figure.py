#!/usr/bin/env python
"""The ceiling of each evaluation set beside what the policies reach: ``python
scripts/ceiling_figure.py OUT.png NAME=SET.json [NAME=SET.json ...]`` on the ``--json`` outputs
of ``scripts/ceiling.py``. One group of bars per set (ceiling, first-view oracle, learned,
descriptor, centroid), success rates with their 95 % Wilson intervals. Exit status 0; 2 with a
one-line message on bad input."""

from __future__ import annotations

import json
import sys
from pathlib import Path

BARS = (("ceiling", "ceiling (some candidate held)", "#c7c7c7"),
        ("first_view_oracle", "first-view oracle", "#9e9e9e"),
        ("learned", "learned", "#1f77b4"),
        ("descriptor", "descriptor", "#ff7f0e"),
        ("centroid", "centroid", "#2ca02c"))


def rates(result: dict) -> dict[str, dict]:
    """The five bars of one ``ceiling.py`` result: name -> {"rate", "wilson"}."""
    out = {"ceiling": result["ceiling"], "first_view_oracle": result["first_view_oracle"]}
    out.update(result["policies"])
    missing = [name for name, _, _ in BARS if name not in out]
    if missing:
        raise ValueError(f"not a ceiling.py result: no {missing}")
    return out


def draw(sets: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    width = 0.16
    for i, (name, label, color) in enumerate(BARS):
        xs, ys, lo, hi = [], [], [], []
        for j, result in enumerate(sets.values()):
            bar = rates(result)[name]
            xs.append(j + (i - 2) * width)
            ys.append(100 * bar["rate"])
            lo.append(100 * (bar["rate"] - bar["wilson"][0]))
            hi.append(100 * (bar["wilson"][1] - bar["rate"]))
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, color=color, label=label)
    ax.set_xticks(range(len(sets)), list(sets))
    ax.set_ylabel("episode success, %")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, ncols=5, loc="upper center", bbox_to_anchor=(0.5, -0.1),
              frameon=False)
    ax.set_title("What the selectors reach of what the physics allows (200 episodes per set)",
                 fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str]) -> int:
    if len(argv) < 2 or any("=" not in a for a in argv[1:]):
        print("usage: ceiling_figure.py OUT.png NAME=SET.json [NAME=SET.json ...]",
              file=sys.stderr)
        return 2
    try:
        sets = {}
        for item in argv[1:]:
            name, file = item.split("=", 1)
            sets[name] = json.loads(Path(file).read_text())
            rates(sets[name])
    except (OSError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    draw(sets, Path(argv[0]))
    print(f"wrote {argv[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
