"""The paper's three experiments (Sec. V), run with the exact protocol through ``reset(options)``.

- A, tripod: 21 objects x 5 orientations; each of the four strategies and the centroid
  baseline decides independently, once, from the first viewpoint (Fig. 6).
- B, table: 23 objects x 5 viewpoints x 4 strategies = 460 trials (Fig. 8), and the same with
  the environment-constraint refinement switched off (the paper's claim as an ablation).
- C, clutter: 5 objects on the table, the descriptor policy decides again after every grasp
  until the table is clear or 5 attempts were made (Fig. 11).

Each experiment writes ``OUT/<experiment>/`` with one run folder per strategy (episodes.jsonl,
results.json, report.md, figures; resumable), a ``report.md`` and ``figures/``.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shapegrasp_env.evaluation import figures
from shapegrasp_env.evaluation.episodes import EpisodeSpec
from shapegrasp_env.evaluation.report import ci, pct, write_run_outputs
from shapegrasp_env.evaluation.runlock import run_lock
from shapegrasp_env.evaluation.runner import RunSpec, run_episodes
from shapegrasp_env.evaluation.stats import bootstrap_over_clusters, mcnemar_exact, rate, wilson
from shapegrasp_env.evaluation.summary import summarize

# The paper's Fig. 5 shows its test objects without naming them all; these are our choices
# from the 38 named objects (shapegrasp_env.sim.objects.named_objects()), covering every
# descriptor's shape class. A: things that stand on a tripod; B: includes the three objects the
# paper discusses (globe and wizard: low friction; the flat tape: disk top not detected).
TRIPOD_OBJECTS: tuple[str, ...] = (
    "tennis_ball", "softball", "foam_ball", "globe", "apple", "orange", "water_bottle",
    "soda_can", "chips_can", "spray_can", "glue_stick", "thermos", "mug", "paper_cup",
    "tea_box", "cereal_box", "sugar_box", "wooden_cube", "sponge", "tape_roll_upright",
    "rubber_duck",
)
TABLE_OBJECTS: tuple[str, ...] = (
    "tennis_ball", "softball", "globe", "apple", "water_bottle", "soda_can", "chips_can",
    "spray_can", "thermos", "mug", "paper_cup", "tea_box", "cereal_box", "biscuit_box",
    "toothpaste_box", "wooden_cube", "tape_roll_flat", "plate", "toy_disk", "wizard_figurine",
    "rubber_duck", "toy_car", "water_bottle_lying",
)
# C: small and medium objects, five of which fit around the object site (the paper's Fig. 10
# scene: a few household objects, a bottle among them).
CLUTTER_POOL: tuple[str, ...] = (
    "tennis_ball", "apple", "orange", "soda_can", "glue_stick", "tea_box", "wooden_cube",
    "sponge", "rubber_duck", "toy_car", "paper_cup", "toy_brick", "water_bottle",
)
ORIENTATIONS = 5  # paper, A: "Each object was placed 5 times in different orientations"
VIEWPOINTS = 5  # paper, B: "observed from five different viewpoints" (Fig. 7)
CLUTTER_OBJECTS = 5  # paper, C: "an example with five objects"
STRATEGIES_A = ("centroid", "sphere", "cylinder", "box", "disk")  # Fig. 6 rows
STRATEGIES_B = ("sphere", "cylinder", "box", "disk")  # Fig. 8 rows
# "Predicted" in A and B: the strategy's best pre-grasp scores at least this. Kept at 0.5, not
# the descriptor policy's calibrated threshold (policies.scripted.DEFAULT_THRESHOLD, 0.05 at
# which nearly every fit is "predicted"), so that the paper's "success when predicted" still
# separates confident fits from weak ones; docs/evaluation.md shows it over every threshold.
PREDICTION_THRESHOLD = 0.5

PAPER = {
    "A": "Fig. 6 (bars only, no numbers in the text): whenever a descriptor predicted a grasp, "
    "the grasp very likely succeeded; no strategy is dominated by another; every one of the "
    "21 objects was grasped by at least one strategy; the centroid baseline already grasps "
    "successfully.",
    "B": "Fig. 8: performance is lower than on the tripod; success is still predicted reliably "
    "most of the time; the globe and the wizard (near-spheres with low friction) fail; "
    "spherical preshapes suffer from a premature breakaway; the flat tape is not detected by "
    "any strategy.",
    "C": "Fig. 11 (one qualitative scene): five successive decisions from one viewpoint, all "
    "grasps but the last (a bottle near the table edge) succeeded: 4 of 5 objects cleared.",
}


@dataclass(frozen=True)
class ReproduceOptions:
    """How to run the experiments: output, subset (``quick``), speed and seeds."""

    out: Path
    experiments: tuple[str, ...] = ("A", "B", "C")
    quick: bool = False
    workers: int = 1
    seed: int = 0
    fast: bool = False
    hold_s: float | None = None
    threshold: float = PREDICTION_THRESHOLD
    max_tilt_deg: float | None = None  # C's descriptor: its approach rule (None: the default)
    clutter_episodes: int = 10
    progress: bool = True
    backend: str = "process"

    def env_kwargs(self, **extra: Any) -> dict[str, Any]:
        kwargs: dict[str, Any] = dict(extra)
        if self.fast:
            kwargs["fast"] = True
        if self.hold_s is not None:
            kwargs["hold_s"] = self.hold_s
        return kwargs


def _objects(full: tuple[str, ...], quick: bool) -> tuple[str, ...]:
    return full[::7] if quick else full  # quick: 3 (A: 21 -> 3; B: 23 -> 4) spread objects


def _run(opts: ReproduceOptions, folder: Path, run: RunSpec, specs: Sequence[EpisodeSpec]
         ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    with run_lock(folder):  # held until the outputs are written
        records = run_episodes(run, specs, folder, opts.workers, resume="auto",
                               progress=opts.progress, backend=opts.backend)
        results = summarize(records, run.scenario, run.policy)
        results.update(env_kwargs=run.env_kwargs, threshold=run.threshold,
                       single_view=run.single_view)
        if run.descriptor_rule is not None:  # C's descriptor
            results["max_tilt_deg"] = run.descriptor_rule
        write_run_outputs(folder, results, records, None, run.threshold)
    return results, records


def specs_a(objects: Sequence[str], orientations: int, seed: int) -> list[EpisodeSpec]:
    """Object i, orientation k: seed + i * orientations + k, a uniformly random rotation drawn
    from that seed (the same for every strategy), decided from the first viewpoint."""
    return [
        EpisodeSpec(i * orientations + k, seed + i * orientations + k,
                    {"object": name, "placement": "random", "viewpoint": 0})
        for i, name in enumerate(objects) for k in range(orientations)
    ]


def specs_b(objects: Sequence[str], viewpoints: int, seed: int) -> list[EpisodeSpec]:
    """Object i from viewpoint v: seed + i (the same upright pose for all five viewpoints and
    every strategy), decided from viewpoint v."""
    return [
        EpisodeSpec(i * viewpoints + v, seed + i, {"object": name, "placement": "upright",
                                                   "viewpoint": v})
        for i, name in enumerate(objects) for v in range(viewpoints)
    ]


def experiment_a(opts: ReproduceOptions) -> dict[str, Any]:
    objects = _objects(TRIPOD_OBJECTS, opts.quick)
    orientations = 1 if opts.quick else ORIENTATIONS
    specs = specs_a(objects, orientations, opts.seed)
    folder = opts.out / "A_tripod"
    runs = {}
    for strategy in STRATEGIES_A:
        run = RunSpec("tripod", strategy, opts.env_kwargs(objects=objects),
                      threshold=opts.threshold, single_view=True)
        runs[strategy] = _run(opts, folder / strategy, run, specs)
    return _strategy_report(folder, "A", "Tripod: shape match without environmental "
                            "constraints", objects, runs, opts,
                            f"{len(objects)} objects x {orientations} orientations")


def experiment_b(opts: ReproduceOptions, refine: bool = True) -> dict[str, Any]:
    objects = _objects(TABLE_OBJECTS, opts.quick)
    viewpoints = 2 if opts.quick else VIEWPOINTS
    specs = specs_b(objects, viewpoints, opts.seed)
    name = "B_table" if refine else "B_table_no_refine"
    folder = opts.out / name
    extra: dict[str, Any] = {"objects": objects}
    if not refine:
        extra["perception"] = {"refine": {"enabled": False}}
    runs = {}
    for strategy in STRATEGIES_B:
        run = RunSpec("table", strategy, opts.env_kwargs(**extra), threshold=opts.threshold,
                      single_view=True)
        runs[strategy] = _run(opts, folder / strategy, run, specs)
    title = "Table: shape match under simple environmental constraints" + (
        "" if refine else " (ablation: environment-constraint refinement off)")
    return _strategy_report(folder, "B", title, objects, runs, opts,
                            f"{len(objects)} objects x {viewpoints} viewpoints")


def experiment_c(opts: ReproduceOptions) -> dict[str, Any]:
    episodes = 1 if opts.quick else opts.clutter_episodes
    n_objects = 3 if opts.quick else CLUTTER_OBJECTS
    folder = opts.out / "C_clutter"
    run = RunSpec("clutter", "descriptor",
                  opts.env_kwargs(objects=CLUTTER_POOL, clutter_objects=n_objects,
                                  max_attempts=n_objects, placement="upright"),
                  threshold=opts.threshold, max_tilt_deg=opts.max_tilt_deg)
    specs = [EpisodeSpec(i, opts.seed + i) for i in range(episodes)]
    results, records = _run(opts, folder / "descriptor", run, specs)
    cleared = [r.get("successes", 0) for r in records if "error" not in r]
    lines = [
        "# Experiment C: clutter (successive decisions)", "",
        f"{episodes} seeded scenes of {n_objects} objects drawn from `CLUTTER_POOL` (seeds "
        f"{opts.seed}..{opts.seed + episodes - 1}); the descriptor policy decides again after "
        f"every grasp, at most {n_objects} grasp attempts per scene. Scenes the env could not "
        f"place without overlap: {results['errors']} (not counted; "
        f"{'; '.join(results['error_messages']) or 'none'}).", "",
        "| scenes | objects cleared | all cleared | grasp attempts | success per attempt | "
        "95 % Wilson |", "|---|---|---|---|---|---|",
        f"| {results['episodes']} | {sum(cleared)} / {n_objects * len(cleared)} | "
        f"{results['successes']} | {results['grasp_attempts']} | "
        f"{pct(results['grasp_success_rate'])} | {ci(results['grasp_ci95'])} |", "",
        "Per scene: " + ", ".join(f"{c}/{n_objects}" for c in cleared), "",
        "Failure reasons: " + (", ".join(f"{k} {v}" for k, v in
                                         results["failure_reasons"].items()) or "none"), "",
        "## Per strategy", "", "| strategy | attempts | successes | rate |", "|---|---|---|---|",
        *[f"| {s} | {v['attempts']} | {v['successes']} | {pct(v['success_rate'])} |"
          for s, v in results["per_strategy"].items() if v["attempts"]],
        "", "## The paper", "", PAPER["C"], "",
        f"Here: {sum(cleared)} of {n_objects * len(cleared)} objects cleared "
        f"({pct(rate(sum(cleared), n_objects * len(cleared)))}).", "",
        "Run folder: `descriptor/` (episodes.jsonl, results.json, report.md).",
    ]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.md").write_text("\n".join(lines) + "\n")
    summary = {"experiment": "C", "scenes": results["episodes"], "objects_cleared": sum(cleared),
               "objects_total": n_objects * len(cleared), "results": results}
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def object_cells(records: Sequence[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per object of a single-object run: its trials, predicted and successes (errors left
    out); the clusters of the experiments' intervals over objects."""
    cells: dict[str, dict[str, int]] = {}
    for r in records:
        if "error" in r:
            continue
        cell = cells.setdefault(r["objects"][0], {"trials": 0, "predicted": 0, "successes": 0})
        cell["trials"] += 1
        cell["predicted"] += int(r["predicted"])
        cell["successes"] += int(r["success"])
    return cells


def _strategy_report(folder: Path, exp: str, title: str, objects: Sequence[str],
                     runs: dict[str, tuple[dict[str, Any], list[dict[str, Any]]]],
                     opts: ReproduceOptions, protocol: str) -> dict[str, Any]:
    """The experiment's report: per strategy predicted / succeeded, objects nobody grasped."""
    rows: dict[str, dict[str, dict[str, int]]] = {}
    table = []
    grasped_by: dict[str, set[str]] = defaultdict(set)
    reasons: dict[str, Counter[str]] = defaultdict(Counter)
    outcomes: dict[str, dict[str, bool]] = {}
    for strategy, (results, records) in runs.items():
        cells = object_cells(records)
        outcomes[strategy] = {str(r["index"]): bool(r["success"]) for r in records
                              if "error" not in r}
        for r in records:
            if "error" in r:
                continue
            obj = r["objects"][0]
            if r["success"]:
                grasped_by[obj].add(strategy)
            for d in r["decisions"]:
                if d["kind"] == "grasp" and not d["success"]:
                    reasons[obj][f"{strategy}:{d['reason']}"] += 1
        rows[strategy] = cells
        # trials of one object are not independent (5 orientations / viewpoints of one shape):
        # intervals that resample objects, beside the Wilson ones that treat trials as such
        by_trials = [(c["successes"], c["trials"]) for c in cells.values()]
        by_predicted = [(c["successes"], c["predicted"]) for c in cells.values()]
        n, p, s = results["episodes"], results["predicted"], results["successes"]
        table.append({"strategy": strategy, "trials": n, "predicted": p, "successes": s,
                      "predicted_rate": rate(p, n), "success_rate": rate(s, n),
                      "ci95": list(wilson(s, n)),
                      "success_given_predicted": rate(s, p),
                      "ci95_given_predicted": list(wilson(s, p)),
                      "ci95_objects": list(bootstrap_over_clusters(by_trials)),
                      "ci95_objects_given_predicted": list(bootstrap_over_clusters(by_predicted)),
                      "errors": results["errors"], "failure_reasons": results["failure_reasons"]})
    fig = figures.strategy_rows(rows, list(objects), folder / "figures" / "fig_strategies.png",
                                f"{exp}: {title}\npredicted (light) / succeeded (dark)")
    never = [o for o in objects if not grasped_by.get(o)]
    never_predicted = [o for o in never
                       if all(rows[s].get(o, {}).get("predicted", 0) == 0 for s in rows)]
    lines = [f"# Experiment {exp}: {title}", "",
             f"Protocol: {protocol}, each strategy run independently, one decision from the "
             f"starting viewpoint (a strategy with no pre-grasp scoring >= {opts.threshold} "
             f"there predicts no grasp). Env overrides: "
             f"`{json.dumps(next(iter(runs.values()))[0]['env_kwargs'])}`; base seed "
             f"{opts.seed}.", "",
             "| strategy | trials | predicted | succeeded | success when predicted | 95 % Wilson "
             "| 95 % over objects | success overall | errors |",
             "|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        lines.append(f"| {t['strategy']} | {t['trials']} | {t['predicted']} "
                     f"({pct(t['predicted_rate'])}) | {t['successes']} | "
                     f"{pct(t['success_given_predicted'])} | {ci(t['ci95_given_predicted'])} | "
                     f"{ci(t['ci95_objects_given_predicted'])} | "
                     f"{pct(t['success_rate'])} | {t['errors']} |")
    lines += ["", f"![strategies]({fig.relative_to(folder).as_posix()})", "",
              "## Objects no strategy grasped", ""]
    if not never:
        lines.append(f"None: every one of the {len(objects)} objects was grasped by at least "
                     "one strategy.")
    for o in never:
        why = ", ".join(f"{k} x{v}" for k, v in reasons[o].most_common()) or \
            "no strategy predicted a grasp"
        lines.append(f"- {o}: {why}")
    lines += ["", "Grasped by: " + "; ".join(
        f"{o}: {', '.join(sorted(grasped_by[o]))}" for o in objects if grasped_by.get(o)), "",
        "## The paper", "", PAPER[exp], "", "Here: " + (
        f"{len(objects) - len(never)} of {len(objects)} objects grasped by at least one strategy; "
        f"never predicted by any strategy: {', '.join(never_predicted) or 'none'}; success when "
        "predicted per strategy: " + ", ".join(
            f"{t['strategy']} {pct(t['success_given_predicted'])}" for t in table) + "."), ""]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.md").write_text("\n".join(lines) + "\n")
    summary = {"experiment": exp, "title": title, "objects": list(objects), "strategies": table,
               "never_grasped": never, "never_predicted": never_predicted,
               "outcomes": outcomes}
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def ablation_report(out: Path, with_refine: dict[str, Any], without: dict[str, Any]) -> None:
    """B with vs without the environment-constraint refinement, per strategy."""
    lines = ["# Ablation: environment-constraint refinement (experiment B)", "",
             "The paper's claim: exploiting the table (refining pre-grasps by the environment "
             "inside the closing volume) helps. Same objects, poses, viewpoints and seeds.", "",
             "| strategy | success with refinement | 95 % Wilson | without | 95 % Wilson |",
             "|---|---|---|---|---|"]
    by_name = {t["strategy"]: t for t in without["strategies"]}
    for t in with_refine["strategies"]:
        u = by_name[t["strategy"]]
        lines.append(f"| {t['strategy']} | {t['successes']}/{t['trials']} = "
                     f"{pct(t['success_rate'])} | {ci(t['ci95'])} | {u['successes']}/"
                     f"{u['trials']} = {pct(u['success_rate'])} | {ci(u['ci95'])} |")
    tot_w = sum(t["successes"] for t in with_refine["strategies"])
    tot_o = sum(t["successes"] for t in without["strategies"])
    n = sum(t["trials"] for t in with_refine["strategies"])
    m = sum(t["trials"] for t in without["strategies"])
    lines += ["", f"All strategies: {tot_w}/{n} with, {tot_o}/{m} without refinement."]
    paired = paired_ablation(with_refine.get("outcomes", {}), without.get("outcomes", {}))
    if paired:
        lines += ["", "Paired (the same trial with and without the refinement; two-sided exact "
                  "McNemar test on the trials only one of the two grasped):", "",
                  "| strategy | paired trials | both | only with | only without | neither | "
                  "McNemar p |", "|---|---|---|---|---|---|---|"]
        lines += [f"| {k} | {c['pairs']} | {c['both']} | {c['only_a']} | {c['only_b']} | "
                  f"{c['neither']} | {c['mcnemar_p']:.3g} |" for k, c in paired.items()]
    (out / "ablation_refinement.md").write_text("\n".join(lines) + "\n")
    (out / "ablation_refinement.json").write_text(json.dumps(paired, indent=1))


def paired_ablation(with_refine: dict[str, dict[str, bool]],
                    without: dict[str, dict[str, bool]]) -> dict[str, dict[str, Any]]:
    """Per strategy and pooled ("all"): the trials (episode indices) both runs finished, how
    many only one of them grasped, and the two-sided exact McNemar p of that split."""
    out: dict[str, dict[str, Any]] = {}
    pooled = [0, 0, 0, 0]  # pairs, both, only with, only without
    for strategy in with_refine:
        a, b = with_refine[strategy], without.get(strategy, {})
        keys = sorted(a.keys() & b.keys())
        both = sum(a[k] and b[k] for k in keys)
        only_a = sum(a[k] and not b[k] for k in keys)
        only_b = sum(b[k] and not a[k] for k in keys)
        out[strategy] = {"pairs": len(keys), "both": both, "only_a": only_a, "only_b": only_b,
                         "neither": len(keys) - both - only_a - only_b,
                         "mcnemar_p": mcnemar_exact(only_a, only_b)}
        for i, v in enumerate((len(keys), both, only_a, only_b)):
            pooled[i] += v
    if out:
        n, both, only_a, only_b = pooled
        out["all"] = {"pairs": n, "both": both, "only_a": only_a, "only_b": only_b,
                      "neither": n - both - only_a - only_b,
                      "mcnemar_p": mcnemar_exact(only_a, only_b)}
    return out


def reproduce(opts: ReproduceOptions) -> dict[str, Any]:
    """Run the chosen experiments; their summaries (also written under ``opts.out``)."""
    unknown = set(opts.experiments) - {"A", "B", "C"}
    if unknown:
        raise ValueError(f"unknown experiment(s) {sorted(unknown)}; choose from A, B, C")
    opts.out.mkdir(parents=True, exist_ok=True)
    (opts.out / "objects.json").write_text(json.dumps(
        {"A_tripod": list(_objects(TRIPOD_OBJECTS, opts.quick)),
         "B_table": list(_objects(TABLE_OBJECTS, opts.quick)), "quick": opts.quick}, indent=1))
    done: dict[str, Any] = {}
    if "A" in opts.experiments:
        done["A"] = experiment_a(opts)
    if "B" in opts.experiments:
        done["B"] = experiment_b(opts, refine=True)
        done["B_no_refine"] = experiment_b(opts, refine=False)
        ablation_report(opts.out, done["B"], done["B_no_refine"])
    if "C" in opts.experiments:
        done["C"] = experiment_c(opts)
    return done
