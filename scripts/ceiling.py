#!/usr/bin/env python
"""How much a selector could still gain: ``python scripts/ceiling.py DIR [--records PREFIX]
[--model ZIP] [--csv FILE] [--json FILE]`` on a trial collection (``scripts/collect.py``, every
viewpoint) of an evaluation's seeds.

The ceiling of an episode is whether some recorded slot of some table on its "next viewpoint"
path held; the first-view oracle, whether a slot of its first table did. Each policy (learned, the
shipped selector or ``--model``; descriptor; centroid) is replayed on the recorded tables, and
every episode it fails although the ceiling holds is sorted by what went wrong: the wrong slot
of a table that had a holder, a good table passed and a bad one grasped at, a bad table
grasped at before a good one, or no grasp at all. ``--records PREFIX`` compares the replay with
the simulated evaluation of the same seeds, ``PREFIX_POLICY/episodes.jsonl.gz`` (evaluate.py's
records): collected on the same code, the two agree episode by episode (the probe restores the
RNG after every trial). Learned and centroid are also paired with the descriptor on the same
episodes (points, discordant pairs, exact McNemar p; ``--model`` compares any selector).
``--csv`` writes one row per episode. Exit status 0; 2 with a one-line
message on bad input.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

POLICIES = ("learned", "descriptor", "centroid")
WRONG_SLOT = "wrong slot in a table that had a holder"
PASSED_GOOD = "passed a table that had a holder, grasped at a later one that had none"
TOO_EARLY = "grasped at a table that had none, a later one had a holder"
NO_GRASP = "no grasp (moved on past every table)"
MISSES = (WRONG_SLOT, PASSED_GOOD, TOO_EARLY, NO_GRASP)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--records", metavar="PREFIX",
                        help="evaluation records of the same seeds: PREFIX_learned, "
                             "PREFIX_descriptor, PREFIX_centroid (evaluate.py --out folders)")
    parser.add_argument("--model", help="learned model .zip (default: the shipped selector)")
    parser.add_argument("--csv", help="write one row per episode to this .csv or .csv.gz")


def miss_kind(visited: list[int], chosen: tuple[int, int] | None, good: set[int]) -> str:
    """What went wrong in an episode that failed although a table of its path had a holder."""
    if chosen is None:
        return NO_GRASP
    if chosen[0] in good:
        return WRONG_SLOT
    return PASSED_GOOD if good.intersection(visited) else TOO_EARLY


def _records(prefix: str, policy: str) -> dict[int, bool]:
    path = Path(f"{prefix}_{policy}") / "episodes.jsonl.gz"
    if not path.is_file():
        path = path.with_suffix("")  # a live run's episodes.jsonl
    if not path.is_file():
        raise FileNotFoundError(f"no records at {path}(.gz)")
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        return {int(r["seed"]): bool(r["success"]) for r in map(json.loads, f) if "seed" in r}


def analyse(args: argparse.Namespace) -> dict:
    from policies import make_policy
    from shapegrasp_env.envs.replay import ReplayEnv
    from shapegrasp_env.evaluation.collection import END_OF_EPISODE, load_collection
    from shapegrasp_env.evaluation.replay_eval import play_episode
    from shapegrasp_env.evaluation.stats import mcnemar_exact, wilson

    data = load_collection(args.data)
    env = ReplayEnv(data)
    positions = [int(p) for p in env.episodes]
    seeds = [int(data["episode_seed"][p]) for p in positions]
    paths = [env.episode_tables(p) for p in positions]
    if any(data["table_next"][t[-1]] != END_OF_EPISODE for t in paths):  # probe.py's first
        raise ValueError(f"{args.data} holds first tables only: collect every viewpoint "
                         "(collect.py, not probe.py without --all-viewpoints)")
    good = [{t for t in tables if np.any(env.outcomes[t] == 1)} for tables in paths]
    ceiling = np.array([bool(g) for g in good])
    first = np.array([tables[0] in g for tables, g in zip(paths, good, strict=True)])
    n = len(positions)

    def rate(k: int) -> dict:
        return {"k": k, "n": n, "rate": k / n, "wilson": list(wilson(k, n))}

    result = {"data": str(args.data), "episodes": n, "seeds": [min(seeds), max(seeds)],
              "ceiling": rate(int(ceiling.sum())), "first_view_oracle": rate(int(first.sum())),
              "policies": {}}
    rows = [{"seed": s, "object": str(data["episode_object"][p]), "ceiling": int(c),
             "first_view_oracle": int(f)}
            for s, p, c, f in zip(seeds, positions, ceiling, first, strict=True)]
    per_episode: dict[str, list[bool]] = {}
    for name in POLICIES:
        policy = make_policy(name, env, **({"model": args.model}
                                           if name == "learned" and args.model else {}))
        won, misses = [], Counter()
        for i, position in enumerate(positions):
            visited, action, outcome = play_episode(policy, env, position)
            chosen = None if action is None else (visited[-1], action)
            held = outcome is not None and outcome["success"]
            won.append(bool(held))
            rows[i][name] = int(held)
            rows[i][f"{name}_miss"] = ""
            if not held and ceiling[i]:
                kind = miss_kind(visited, chosen, good[i])
                misses[kind] += 1
                rows[i][f"{name}_miss"] = kind
        entry = {**rate(int(sum(won))), "share_of_ceiling": sum(won) / max(1, ceiling.sum()),
                 "misses_below_ceiling": {k: misses[k] for k in MISSES}}
        if args.records:
            recorded = _records(args.records, name)
            missing = [s for s in seeds if s not in recorded]
            if missing:
                raise ValueError(f"{args.records}_{name} has no record of seeds {missing[:5]}")
            agree = [recorded[s] == w for s, w in zip(seeds, won, strict=True)]
            entry["records"] = {"successes": int(sum(recorded[s] for s in seeds)),
                                "episodes_agreeing": int(sum(agree))}
        result["policies"][name] = entry
        per_episode[name] = won
    descriptor = per_episode["descriptor"]
    for name in ("learned", "centroid"):  # paired with the descriptor on the same episodes
        only = sum(w and not d for w, d in zip(per_episode[name], descriptor, strict=True))
        only_descriptor = sum(d and not w for w, d in zip(per_episode[name], descriptor,
                                                          strict=True))
        result["policies"][name]["vs_descriptor"] = {
            "points": 100 * (sum(per_episode[name]) - sum(descriptor)) / n,
            "only_this": only, "only_descriptor": only_descriptor,
            "mcnemar_p": mcnemar_exact(only, only_descriptor)}
    if args.csv:
        _write_csv(Path(args.csv), rows)
    return result


def _write_csv(path: Path, rows: list[dict]) -> None:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "wt", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def print_report(result: dict) -> None:
    c, f = result["ceiling"], result["first_view_oracle"]
    print(f"{result['data']}: {result['episodes']} episodes, seeds "
          f"{result['seeds'][0]}-{result['seeds'][1]}")
    print(f"  ceiling (some slot of some table held)  {c['k']}/{c['n']} = {100 * c['rate']:.1f} %")
    print(f"  first-view oracle                        {f['k']}/{f['n']} = {100 * f['rate']:.1f} %")
    for name, p in result["policies"].items():
        line = (f"  {name:10s} {p['k']}/{p['n']} = {100 * p['rate']:.1f} % "
                f"({100 * p['share_of_ceiling']:.1f} % of the ceiling)")
        if "records" in p:
            r = p["records"]
            line += (f"; records {r['successes']}, {r['episodes_agreeing']}/{p['n']} episodes "
                     "agree")
        print(line)
        if "vs_descriptor" in p:
            v = p["vs_descriptor"]
            print(f"      vs descriptor {v['points']:+.1f} points, only this / only descriptor "
                  f"{v['only_this']} / {v['only_descriptor']}, McNemar p = {v['mcnemar_p']:.2g}")
        for kind, count in p["misses_below_ceiling"].items():
            if count:
                print(f"      {count:3d}  {kind}")


if __name__ == "__main__":
    from shapegrasp_env.evaluation.collection_report import report_main

    sys.exit(report_main(None, __doc__.splitlines()[0], analyse, print_report, add_arguments))
