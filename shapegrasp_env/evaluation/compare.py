"""Side-by-side comparison of evaluation runs (same scenario and seeds): a table and a figure.

``python -m shapegrasp_env.evaluation.compare --out DIR RUN_DIR [RUN_DIR ...]`` reads each
run's results.json and writes ``DIR/comparison.md`` and ``DIR/comparison.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shapegrasp_env.evaluation import figures
from shapegrasp_env.evaluation.report import ci, pct


def compare(run_dirs: Sequence[Path], out: Path) -> dict[str, dict[str, Any]]:
    """Comparison of runs; ValueError if they were not on the same scenario and seeds."""
    results = {}
    for d in run_dirs:
        r = json.loads((Path(d) / "results.json").read_text())
        results[r["policy"]] = r
    first = next(iter(results.values()))
    for name, r in results.items():
        if r["scenario"] != first["scenario"] or r["seeds"] != first["seeds"]:
            raise ValueError(f"run {name!r} used another scenario or other seeds than "
                             f"{first['policy']!r}: not comparable")
    out.mkdir(parents=True, exist_ok=True)
    fig = figures.policy_comparison(
        results, out / "comparison.png",
        f"{first['scenario']}: {first['episodes']} episodes per policy, same seeds")
    lines = ["| policy | episodes | successes | success rate | 95 % Wilson | grasps executed | "
             "success per executed grasp | errors |", "|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['episodes']} | {r['successes']} | {pct(r['success_rate'])}"
                     f" | {ci(r['ci95'])} | {r['grasp_attempts']} | "
                     f"{pct(r['grasp_success_rate'])} | {r['errors']} |")
    lines += ["", f"![comparison]({fig.name})", ""]
    (out / "comparison.md").write_text("\n".join(lines) + "\n")
    return results


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("runs", nargs="+", help="evaluation output folders")
    args = p.parse_args(argv)
    try:
        compare([Path(r) for r in args.runs], Path(args.out))
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print((Path(args.out) / "comparison.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
