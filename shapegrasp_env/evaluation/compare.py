"""Side-by-side comparison of evaluation runs (same scenario and seeds): a table and a figure.

``python -m shapegrasp_env.evaluation.compare --out DIR RUN_DIR [RUN_DIR ...]`` reads each
run's results.json and per-episode records and writes ``DIR/comparison.md``,
``DIR/comparison.json`` and ``DIR/comparison.png``: per policy the Wilson interval and the
interval bootstrapped over objects, and for every pair of policies the paired exact McNemar
test on the episodes of the same seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from policies.scripted import descriptor_max_tilt_deg
from shapegrasp_env.evaluation import figures
from shapegrasp_env.evaluation.records import load_run_records
from shapegrasp_env.evaluation.report import ci, pct
from shapegrasp_env.evaluation.stats import bootstrap_over_clusters, mcnemar_exact
from shapegrasp_env.evaluation.summary import object_clusters


def paired(records_a: Sequence[dict[str, Any]], records_b: Sequence[dict[str, Any]]
           ) -> dict[str, Any]:
    """Paired outcome counts of two runs over the seeds both finished without error."""
    a = {r["seed"]: bool(r["success"]) for r in records_a if "error" not in r}
    b = {r["seed"]: bool(r["success"]) for r in records_b if "error" not in r}
    seeds = sorted(a.keys() & b.keys())
    both = sum(a[s] and b[s] for s in seeds)
    only_a = sum(a[s] and not b[s] for s in seeds)
    only_b = sum(b[s] and not a[s] for s in seeds)
    return {"pairs": len(seeds), "both": both, "only_a": only_a, "only_b": only_b,
            "neither": len(seeds) - both - only_a - only_b,
            "mcnemar_p": mcnemar_exact(only_a, only_b)}


def run_name(results: dict[str, Any]) -> str:
    """A run's name in the comparison: its policy, and the descriptor's approach rule when it
    is not the scene's default (``--max-tilt-deg``)."""
    name = str(results["policy"])
    rule = results.get("max_tilt_deg")
    if rule is not None and rule != descriptor_max_tilt_deg(str(results["scenario"])):
        name += f" (max tilt {rule:g} deg)"
    return name


def compare(run_dirs: Sequence[Path], out: Path) -> dict[str, dict[str, Any]]:
    """Comparison of runs; ValueError if they were not on the same scenario and seeds."""
    results, folders = {}, {}
    for d in run_dirs:
        r = json.loads((Path(d) / "results.json").read_text())
        name = run_name(r)
        if name in results:  # the same policy and settings twice: tell them by folder
            name = f"{name} ({Path(d).name})"
        results[name], folders[name] = r, d
    first = next(iter(results.values()))
    for name, r in results.items():
        if r["scenario"] != first["scenario"] or r["seeds"] != first["seeds"]:
            raise ValueError(f"run {name!r} used another scenario or other seeds than "
                             f"{first['policy']!r}: not comparable")
    records = {name: load_run_records(d) for name, d in folders.items()}
    for name, recs in records.items():
        ok = [r for r in recs if "error" not in r]
        results[name]["ci95_objects"] = list(bootstrap_over_clusters(object_clusters(ok)))
    names = list(results)
    pairs = {f"{a} vs {b}": paired(records[a], records[b])
             for i, a in enumerate(names) for b in names[i + 1:]}
    out.mkdir(parents=True, exist_ok=True)
    (out / "comparison.json").write_text(json.dumps(
        {"policies": {n: {k: results[n][k] for k in ("episodes", "successes", "success_rate",
                                                      "ci95", "ci95_objects")} for n in names},
         "paired": pairs}, indent=1))
    fig = figures.policy_comparison(
        results, out / "comparison.png",
        f"{first['scenario']}: {first['episodes']} episodes per policy, same seeds")
    lines = ["| policy | episodes | successes | success rate | 95 % Wilson | 95 % over objects | "
             "grasps executed | success per executed grasp | errors |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['episodes']} | {r['successes']} | {pct(r['success_rate'])}"
                     f" | {ci(r['ci95'])} | {ci(r['ci95_objects'])} | {r['grasp_attempts']} | "
                     f"{pct(r['grasp_success_rate'])} | {r['errors']} |")
    lines += ["", "| pair (A vs B) | paired episodes | both held | only A | only B | neither | "
              "exact McNemar p |", "|---|---|---|---|---|---|---|"]
    for label, c in pairs.items():
        lines.append(f"| {label} | {c['pairs']} | {c['both']} | {c['only_a']} | {c['only_b']} | "
                     f"{c['neither']} | {c['mcnemar_p']:.3g} |")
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
