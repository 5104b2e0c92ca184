"""What a probe collection says: oracle, the descriptor's choice, failure reasons, calibration.

Everything is computed from ``collection.load_collection`` arrays. A policy is replayed on the
recorded tables exactly as the evaluation loop runs it (``replay_choice``): at each table it
sees the observation's candidates and mask; a slot ends the episode with that slot's recorded
trial, "next viewpoint" follows ``table_next``. With every viewpoint recorded the descriptor's
replayed outcome is the one ``evaluate.py --policy descriptor`` gets for the same seed.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from policies import make_policy
from policies.base import DESCRIPTOR_STRATEGIES, Policy, SlotLayout
from policies.scripted import DEFAULT_THRESHOLD, descriptor_policy
from shapegrasp_env.envs.candidates import STRATEGIES
from shapegrasp_env.evaluation import collection
from shapegrasp_env.evaluation.stats import wilson
from shapegrasp_env.sim.trial import REASONS

SUMMARY_FILE = "probe_summary.json"
REPORT_FILE = "probe_report.md"
TRIALS_FILE = "probe_trials.csv.gz"
TRIAL_COLUMNS = ("episode", "seed", "object", "step", "viewpoint", "slot", "strategy", "score",
                 "success", "reason", "lift_height", "sim_time", "approach_pos_error",
                 "approach_rot_error", "touching", "arm_touching", "contacts_closed")
SCORE_BINS = tuple(round(0.1 * i, 1) for i in range(11))
MOVED_ON = "moved_on"
"""``replay_choice``: the policy asked for a table the run did not record (first-view probe)."""


class _LayoutOnly:
    """Just enough of an env for ``make_policy`` (``SlotLayout.from_env``)."""

    def __init__(self, slots_per_strategy: int, features: tuple[str, ...]) -> None:
        self.unwrapped = self
        self.config = type("Config", (), {"slots_per_strategy": slots_per_strategy})()
        self.candidate_features = features


def layout_of(data: dict[str, np.ndarray]) -> SlotLayout:
    k = data["table_features"].shape[1]
    return SlotLayout(slots_per_strategy=k // len(STRATEGIES),
                      features=tuple(str(f) for f in data["candidate_features"]))


def replay_choice(data: dict[str, np.ndarray], episode: int, policy: Policy
                  ) -> tuple[int, int] | str | None:
    """``(table, row)`` that ``policy`` executes in the episode at position ``episode``; None
    when it moves past the last viewpoint (no grasp); ``MOVED_ON`` when it asks for a table
    that was not recorded."""
    t = int(data["episode_table_start"][episode])
    if data["episode_n_tables"][episode] == 0:
        raise ValueError(f"episode {data['episode_index'][episode]} has no tables "
                         f"({data['episode_error'][episode]})")
    policy.reset_episode(int(data["episode_seed"][episode]))
    start = np.ones(1, dtype=bool)
    k = data["table_features"].shape[1]
    while True:
        mask = data["table_mask"][t]
        action, _ = policy.predict({"candidates": data["table_features"][t], "action_mask": mask},
                                   episode_start=start, deterministic=True,
                                   action_masks=mask.astype(bool))
        start = np.zeros(1, dtype=bool)
        action = int(np.asarray(action).item())
        if action < k:
            r0 = int(data["table_row_start"][t])
            hits = np.flatnonzero(data["slot"][r0 : r0 + data["table_n_rows"][t]] == action)
            if hits.size != 1:
                raise ValueError(f"table {t}: the policy chose slot {action}, which has no trial")
            return t, r0 + int(hits[0])
        nxt = int(data["table_next"][t])
        if nxt == collection.END_OF_EPISODE:
            return None
        if nxt == collection.NOT_RECORDED:
            return MOVED_ON
        t = nxt


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson(k, n)
    return {"k": int(k), "n": int(n), "rate": round(k / n, 4) if n else None,
            "ci95": [round(lo, 4), round(hi, 4)]}


def _trial_stats(data: dict[str, np.ndarray], rows: np.ndarray, threshold: float
                 ) -> dict[str, Any]:
    """Outcomes of the trials ``rows``: reasons, stopped-short share, per strategy, calibration."""
    success, reason = data["success"][rows], data["reason"][rows]
    strategy, score = data["strategy"][rows], data["score"][rows]
    stopped = (reason == "collision") | ((reason == "no_contact") & data["touching"][rows])
    reasons = Counter(str(r) for r in reason[~success])
    # the centroid baseline's score is a constant 1: calibration and the threshold are about
    # the four descriptors
    desc = np.isin(strategy, DESCRIPTOR_STRATEGIES)
    above, below = desc & (score >= threshold), desc & (score < threshold)
    out: dict[str, Any] = {
        "trials": int(rows.size),
        "held": int(success.sum()),
        "reasons": {r: int(reasons.get(r, 0)) for r in REASONS if reasons.get(r, 0)},
        "stopped_short": _rate(int(stopped.sum()), int(rows.size)),
        "per_strategy": {},
        "calibration": {},
        "threshold": {"t": threshold,
                      "above": _rate(int(success[above].sum()), int(above.sum())),
                      "below": _rate(int(success[below].sum()), int(below.sum()))},
    }
    for s in (*STRATEGIES, "descriptors"):
        sel = desc if s == "descriptors" else strategy == s
        if s != "descriptors":
            r = Counter(str(x) for x in reason[sel & ~success])
            out["per_strategy"][s] = {"trials": int(sel.sum()), "held": int(success[sel].sum()),
                                      "reasons": {x: int(r[x]) for x in REASONS if r.get(x)}}
        bins = []
        for lo, hi in zip(SCORE_BINS[:-1], SCORE_BINS[1:], strict=True):
            inside = sel & (score >= lo) & ((score < hi) if hi < 1.0 else (score <= hi))
            if inside.any():
                bins.append({"bin": [lo, hi], **_rate(int(success[inside].sum()),
                                                      int(inside.sum()))})
        out["calibration"][s] = bins
    return out


def summarize(directory: str | Path, threshold: float = DEFAULT_THRESHOLD,
              label: str | None = None, episodes: Iterable[int] | None = None
              ) -> dict[str, Any]:
    """The probe summary of a collection folder (its ``episodes``, default all collected)."""
    directory = Path(directory)
    run = json.loads((directory / collection.RUN_FILE).read_text())
    data = collection.load_collection(directory, None if episodes is None else list(episodes))
    layout = layout_of(data)
    env_like = _LayoutOnly(layout.slots_per_strategy, layout.features)
    descriptor = make_policy("descriptor", env_like, threshold=threshold)
    best_score = descriptor_policy(layout, threshold=0.0, max_tilt_deg=None)  # any approach
    ok = np.flatnonzero(data["episode_n_tables"] > 0)
    first_tables = data["episode_table_start"][ok]
    first_rows = np.flatnonzero(np.isin(data["table"], first_tables))
    all_viewpoints = run["settings"]["viewpoints"] == "all"

    def held_any(tables: np.ndarray) -> bool:
        return bool(data["success"][np.isin(data["table"], tables)].any())

    per_object: dict[str, dict[str, int]] = {}
    per_episode: list[dict[str, Any]] = []
    counts = Counter()
    for e in ok:
        t0 = int(data["episode_table_start"][e])
        n_t = int(data["episode_n_tables"][e])
        obj = str(data["episode_object"][e])
        cell = per_object.setdefault(obj, Counter(dict.fromkeys(
            ("episodes", "oracle_first_view", "descriptor_held", "first_view_trials",
             "first_view_held"), 0)))
        cell["episodes"] += 1
        oracle_first = held_any(np.array([t0]))
        record: dict[str, Any] = {"index": int(data["episode_index"][e]),
                                  "seed": int(data["episode_seed"][e]), "object": obj,
                                  "oracle_first_view": oracle_first}
        per_episode.append(record)
        counts["oracle_first"] += oracle_first
        cell["oracle_first_view"] += oracle_first
        if all_viewpoints:
            counts["oracle_any"] += held_any(np.arange(t0, t0 + n_t))
        for name, policy in (("descriptor", descriptor), ("best_score", best_score)):
            choice = replay_choice(data, int(e), policy)
            if isinstance(choice, tuple):
                t, r = choice
                first = t == t0
                counts[f"{name}_first_grasped"] += first
                counts[f"{name}_first_held"] += first and bool(data["success"][r])
                counts[f"{name}_episode_held"] += bool(data["success"][r])
                if name == "descriptor":
                    cell["descriptor_held"] += bool(data["success"][r])
                record[name] = {"viewpoint": int(data["viewpoint"][r]),
                                "slot": int(data["slot"][r]), "success": bool(data["success"][r]),
                                "reason": str(data["reason"][r]) or None}
            else:
                counts[f"{name}_moved_on"] += 1
                record[name] = choice
        rows = data["table"] == t0
        cell["first_view_trials"] += int(rows.sum())
        cell["first_view_held"] += int(data["success"][rows].sum())
    n = int(ok.size)
    first_view = {
        "oracle": _rate(counts["oracle_first"], n),
        "descriptor": {**_rate(counts["descriptor_first_held"], n),
                       "grasped": counts["descriptor_first_grasped"],
                       "moved_on": n - counts["descriptor_first_grasped"]},
        "best_score_no_threshold": {**_rate(counts["best_score_first_held"], n),
                                    "grasped": counts["best_score_first_grasped"]},
        "empty_tables": int((data["table_n_rows"][first_tables] == 0).sum()),
        "tables_without_candidate_above_threshold": int(sum(
            not (data["score"][(data["table"] == t)
                               & np.isin(data["strategy"], DESCRIPTOR_STRATEGIES)]
                 >= threshold).any() for t in first_tables)),
        **_trial_stats(data, first_rows, threshold),
    }
    summary: dict[str, Any] = {
        "label": label or str(directory),
        "scenario": run["settings"]["scenario"],
        "env_kwargs": run["settings"]["env_kwargs"],
        "seed": run["settings"]["seed"],
        "viewpoints": run["settings"]["viewpoints"],
        "threshold": threshold,
        "episodes": int(data["episode_index"].size),
        "errors": {str(data["episode_index"][e]): str(data["episode_error"][e])
                   for e in np.flatnonzero(data["episode_n_tables"] == 0)},
        "git_commit": run["provenance"]["git"]["commit"],
        "git_dirty": run["provenance"]["git"]["dirty"],
        "first_view": first_view,
        "per_object": {k: dict(v) for k, v in sorted(per_object.items())},
        "per_episode": per_episode,
    }
    if all_viewpoints:
        all_rows = np.flatnonzero(np.isin(data["episode"], data["episode_index"][ok]))
        summary["all_viewpoints"] = {
            "oracle_any_view": _rate(counts["oracle_any"], n),
            "descriptor_episode": {**_rate(counts["descriptor_episode_held"], n),
                                   "no_grasp": counts["descriptor_moved_on"]},
            "best_score_first_view_episode": _rate(counts["best_score_episode_held"], n),
            "tables": int(data["episode_n_tables"][ok].sum()),
            **_trial_stats(data, all_rows, threshold),
        }
    return summary


# ------------------------------------------------------------------------------ outputs
def _pct(entry: dict[str, Any]) -> str:
    if entry["rate"] is None:
        return "n/a"
    lo, hi = entry["ci95"]
    return (f"{entry['k']}/{entry['n']} = {100 * entry['rate']:.0f} % "
            f"[{100 * lo:.0f}, {100 * hi:.0f}]")


def console_table(summary: dict[str, Any]) -> str:
    fv = summary["first_view"]
    lines = [
        f"probe: {summary['label']} ({summary['scenario']}, {summary['episodes']} episodes, "
        f"seed {summary['seed']}, errors {len(summary['errors'])})",
        f"  oracle (some first-view candidate holds)   {_pct(fv['oracle'])}",
        f"  descriptor (first view, t={summary['threshold']})          {_pct(fv['descriptor'])}"
        f"  (moved on {fv['descriptor']['moved_on']})",
        f"  best score, no threshold (first view)      {_pct(fv['best_score_no_threshold'])}",
        f"  first-view trials                          {fv['held']}/{fv['trials']} held; "
        + ", ".join(f"{r} {c}" for r, c in fv["reasons"].items()),
        f"  stopped short (collision, or no_contact after touching)  "
        f"{_pct(fv['stopped_short'])}",
    ]
    if "all_viewpoints" in summary:
        av = summary["all_viewpoints"]
        lines += [
            f"  oracle (any viewpoint)                     {_pct(av['oracle_any_view'])}",
            f"  descriptor episode (= evaluate.py)         {_pct(av['descriptor_episode'])}",
            f"  all-viewpoint trials                       {av['held']}/{av['trials']} held; "
            + ", ".join(f"{r} {c}" for r, c in av["reasons"].items()),
        ]
    return "\n".join(lines)


def _trial_markdown(stats: dict[str, Any]) -> list[str]:
    lines = ["| strategy | trials | held | " + " | ".join(REASONS) + " |",
             "|---|---|---|" + "---|" * len(REASONS)]
    for s, cell in stats["per_strategy"].items():
        if cell["trials"]:
            lines.append(f"| {s} | {cell['trials']} | {cell['held']} | "
                         + " | ".join(str(cell["reasons"].get(r, 0)) for r in REASONS) + " |")
    lines.append(f"| **all** | {stats['trials']} | {stats['held']} | "
                 + " | ".join(str(stats["reasons"].get(r, 0)) for r in REASONS) + " |")
    lines += ["", "Score calibration (held / trials per score bin):", "",
              "| strategy | " + " | ".join(f"{lo:.1f}-{hi:.1f}" for lo, hi in
                                           zip(SCORE_BINS[:-1], SCORE_BINS[1:], strict=True))
              + " |", "|---|" + "---|" * (len(SCORE_BINS) - 1)]
    for s, bins in stats["calibration"].items():
        if not bins:
            continue
        cells = {tuple(b["bin"]): f"{b['k']}/{b['n']}" for b in bins}
        lines.append(f"| {s} | " + " | ".join(
            cells.get((lo, hi), "") for lo, hi in
            zip(SCORE_BINS[:-1], SCORE_BINS[1:], strict=True)) + " |")
    th = stats["threshold"]
    lines += ["", f"Descriptor candidates (the centroid's score is a constant 1) scoring >= "
              f"{th['t']}: {_pct(th['above'])} held; below: {_pct(th['below'])}."]
    return lines


def report_markdown(summary: dict[str, Any]) -> str:
    fv = summary["first_view"]
    dirty = " (+ uncommitted changes)" if summary["git_dirty"] else ""
    lines = [
        f"# State-restore probe: {summary['label']}",
        "",
        f"Scenario {summary['scenario']}, {summary['episodes']} seeded episodes (seeds "
        f"{summary['seed']}..{summary['seed'] + summary['episodes'] - 1}), env overrides "
        f"`{json.dumps(summary['env_kwargs'])}`, code {summary['git_commit']}{dirty}. Every "
        "filled slot of the first table was run as a physical trial from the restored MuJoCo "
        "state.",
        "",
        "| measure | episodes |",
        "|---|---|",
        f"| oracle: some first-view candidate holds | {_pct(fv['oracle'])} |",
        f"| descriptor (t = {summary['threshold']}) grasps at the first view and holds | "
        f"{_pct(fv['descriptor'])} (moved on: {fv['descriptor']['moved_on']}) |",
        f"| best-scoring descriptor candidate, no threshold | "
        f"{_pct(fv['best_score_no_threshold'])} |",
        f"| first tables without a descriptor candidate >= t | "
        f"{fv['tables_without_candidate_above_threshold']} |",
        f"| trials stopped short (collision, or no_contact after touching) | "
        f"{_pct(fv['stopped_short'])} of trials |",
    ]
    if "all_viewpoints" in summary:
        av = summary["all_viewpoints"]
        lines += [f"| oracle over all viewpoints | {_pct(av['oracle_any_view'])} |",
                  f"| descriptor episode (what evaluate.py gets) | "
                  f"{_pct(av['descriptor_episode'])} |"]
    lines += ["", "## First-view trials", "", *_trial_markdown(fv)]
    if "all_viewpoints" in summary:
        lines += ["", "## Trials at every viewpoint", "", *_trial_markdown(
            summary["all_viewpoints"])]
    if summary["errors"]:
        lines += ["", "## Episodes that failed", ""]
        lines += [f"- episode {k}: {v}" for k, v in summary["errors"].items()]
    return "\n".join(lines) + "\n"


def write_report(directory: str | Path, summary: dict[str, Any]) -> None:
    directory = Path(directory)
    (directory / SUMMARY_FILE).write_text(json.dumps(summary, indent=1))
    (directory / REPORT_FILE).write_text(report_markdown(summary))


def export_trials(directory: str | Path, out: str | Path | None = None) -> Path:
    """Every trial of a collection as one gzipped CSV row (``TRIAL_COLUMNS``; deterministic
    bytes): a small record to compare a physics change against, trial by trial."""
    directory = Path(directory)
    data = collection.load_collection(directory)
    out = Path(out) if out is not None else directory / TRIALS_FILE
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(TRIAL_COLUMNS)
    for r in range(data["slot"].size):
        writer.writerow([_csv_value(data[c][r]) for c in TRIAL_COLUMNS])
    with open(out, "wb") as raw, gzip.GzipFile(filename="", fileobj=raw, mode="wb",
                                                mtime=0) as f:  # no name, no time: same bytes
        f.write(buffer.getvalue().encode())
    return out


def _csv_value(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return "" if np.isnan(value) else f"{float(value):.6g}"
    return value
