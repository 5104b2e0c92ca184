#!/usr/bin/env python
"""Which generated objects the candidates fail on: ``python scripts/class_outcomes.py DIR
[--json FILE] [--min-trials N]`` on a trial collection (``scripts/collect.py`` or
``scripts/probe.py``) of generated objects.

Every generated object's name says its seed and index (``gen{seed}_{index}_...``), so the
object is rebuilt by the generator (``sim.generator.generate_object``) for its class, shape,
material and mass. The recorded trials (every filled slot, from the restored state) are then
grouped by class and shape, per strategy, and by the object's mass: the held rate and the
most common failures of each group. What fails on every strategy is a physics or perception
problem of that shape, not a selection problem. Objects that are not generated (named ones,
meshes of ``--objects-dir``) are the class ``other``, and each is its own row of the shape
table. Exit status 0; 2 with a one-line message on bad input.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import Counter
from functools import cache

import numpy as np

_GENERATED = re.compile(r"^gen(\d+)_(\d{4})_")
MASS_BINS_KG = (0.0, 0.03, 0.1, 0.3, np.inf)


@cache
def object_facts(name: str) -> tuple[str, str, float | None]:
    """(class, shape, mass in kg) of a generated object's name; ("other", name, mass) for a
    named object and ("other", name, None) for any other (a mesh folder's)."""
    from shapegrasp_env.sim.generator import generate_object, generated_class, generated_material
    from shapegrasp_env.sim.objects import named_objects

    match = _GENERATED.match(name)
    if match is None:
        named = named_objects().get(name)
        return "other", name, None if named is None else float(named.mass)
    spec = generate_object(int(match.group(1)), int(match.group(2)))
    if spec.name != name:
        raise ValueError(f"{name!r} is not what the generator builds for its seed and index "
                         f"({spec.name!r}): another generator version")
    cls, material = generated_class(spec), generated_material(spec)
    shape = name[match.end() + len(cls) + 1 : -(len(material) + 1)]  # ..._{cls}_{shape}_{material}
    return cls, shape, float(spec.mass)


def _group(outcome: np.ndarray, mask: np.ndarray) -> dict:
    n = int(mask.sum())
    failures = Counter(o for o in outcome[mask].tolist() if o != "held")
    return {"trials": n, "held_rate": float(np.mean(outcome[mask] == "held")) if n else None,
            "failures": dict(failures.most_common(3))}


def class_outcomes(data: dict[str, np.ndarray], min_trials: int = 20) -> dict:
    """The grouping of the module docstring as a JSON-ready dict (groups with fewer than
    ``min_trials`` trials are left out of ``by_shape``)."""
    objects = np.asarray(data["object"]).astype(str)
    facts = [object_facts(name) for name in objects]
    cls = np.array([f[0] for f in facts])
    # generated objects by class and shape; any other object (named, a mesh folder) by name
    shape = np.array([f"{f[0]} {f[1]}" if f[0] != "other" else f[1] for f in facts])
    mass = np.array([np.nan if f[2] is None else f[2] for f in facts])
    outcome = np.where(np.asarray(data["success"], bool), "held",
                       np.asarray(data["reason"]).astype(str))
    strategy = np.asarray(data["strategy"]).astype(str)
    strategies = sorted(set(strategy.tolist()))
    out: dict = {"trials": int(len(outcome)), "strategies": strategies, "by_class": {},
                 "by_shape": {}, "by_mass": []}

    def per_strategy(members: np.ndarray) -> dict:
        return {s: _group(outcome, members & (True if s == "all" else strategy == s))
                for s in ["all", *strategies]}

    for name in sorted(set(cls.tolist())):
        out["by_class"][name] = per_strategy(cls == name)
    for name in sorted(set(shape.tolist())):
        row = per_strategy(shape == name)
        if row["all"]["trials"] >= min_trials:
            out["by_shape"][name] = row
    descriptor = strategy != "centroid"
    for lo, hi in zip(MASS_BINS_KG[:-1], MASS_BINS_KG[1:], strict=True):
        group = _group(outcome, descriptor & (mass >= lo) & (mass < hi))
        out["by_mass"].append({"from_kg": lo, "to_kg": None if np.isinf(hi) else hi, **group})
    return out


def _cell(group: dict) -> str:
    if not group["trials"]:
        return "-"
    return f"{group['held_rate']:.0%} of {group['trials']}"


def print_report(result: dict) -> None:
    strategies = ["all", *result["strategies"]]
    print(f"{result['trials']} trials; held rate (of trials) per strategy")
    for title, table in (("class", result["by_class"]), ("shape", result["by_shape"])):
        print(f"  {title:26s} " + " ".join(f"{s:>12s}" for s in strategies))
        for name, row in table.items():
            print(f"  {name:26s} " + " ".join(f"{_cell(row[s]):>12s}" for s in strategies))
    print("descriptor strategies (no centroid) by object mass:")
    for row in result["by_mass"]:
        hi = "" if row["to_kg"] is None else f"{1000 * row['to_kg']:.0f}"
        top = ", ".join(f"{k} {v}" for k, v in row["failures"].items())
        print(f"  {1000 * row['from_kg']:.0f}-{hi} g: {_cell(row)} ({top})")


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--min-trials", type=int, default=20,
                        help="shapes with fewer trials are left out of the shape table "
                             "(default 20)")


def _analyse(args: argparse.Namespace) -> dict:
    from shapegrasp_env.evaluation.collection import load_collection

    if args.min_trials < 0:
        raise ValueError(f"--min-trials must be >= 0, got {args.min_trials}")
    return class_outcomes(load_collection(args.data), args.min_trials)


def main(argv: list[str] | None = None) -> int:
    from shapegrasp_env.evaluation.collection_report import report_main

    return report_main(argv, __doc__.split("\n\n")[0], _analyse, print_report,
                       _add_arguments)


if __name__ == "__main__":
    sys.exit(main())
