"""Figures in the style of the paper's Fig. 6 and 8: per object, predicted vs succeeded."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

LIGHT, DARK = "#9ecae1", "#08519c"  # the paper's light (predicted) and dark (succeeded) bars


def strategy_rows(
    rows: Mapping[str, Mapping[str, Mapping[str, int]]],
    objects: Sequence[str],
    path: Path,
    title: str,
) -> Path:
    """One row of bars per strategy (Fig. 6/8): for each object, the fraction of its trials in
    which a grasp was predicted (light) and in which it succeeded (dark).

    ``rows[strategy][object]`` holds ``trials``, ``predicted``, ``successes``.
    """
    strategies = list(rows)
    fig, axes = plt.subplots(
        len(strategies), 1, figsize=(max(8, 0.42 * len(objects) + 2), 1.6 * len(strategies) + 1.4),
        sharex=True, squeeze=False,
    )
    x = range(len(objects))
    for ax, strategy in zip(axes[:, 0], strategies, strict=True):
        cells = [rows[strategy].get(o, {}) for o in objects]
        pred = [c.get("predicted", 0) / c["trials"] if c.get("trials") else 0.0 for c in cells]
        succ = [c.get("successes", 0) / c["trials"] if c.get("trials") else 0.0 for c in cells]
        ax.bar(x, pred, color=LIGHT, width=0.8, label="predicted")
        ax.bar(x, succ, color=DARK, width=0.5, label="succeeded")
        ax.set_ylim(0, 1)
        ax.set_yticks([0, 0.5, 1])
        ax.set_ylabel(strategy, rotation=0, ha="right", va="center")
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8, ncol=2)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xticks(list(x))
    axes[-1, 0].set_xticklabels(objects, rotation=60, ha="right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def policy_comparison(
    results: Mapping[str, Mapping[str, object]], path: Path, title: str
) -> Path:
    """Success rate with its Wilson 95 % interval, one bar per policy."""
    names = list(results)
    rates = [float(results[n]["success_rate"] or 0.0) for n in names]
    lows = [r - float(results[n]["ci95"][0]) for r, n in zip(rates, names, strict=True)]
    highs = [float(results[n]["ci95"][1]) - r for r, n in zip(rates, names, strict=True)]
    fig, ax = plt.subplots(figsize=(1.3 * len(names) + 2, 3.4))
    ax.bar(names, rates, color=DARK, yerr=[lows, highs], capsize=6)
    for i, n in enumerate(names):
        ax.text(i, 0.02, f"{results[n]['successes']}/{results[n]['episodes']}", ha="center",
                color="white", fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("success rate (95 % Wilson)")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
