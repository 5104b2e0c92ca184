"""Console entry points; the scripts in ``scripts/`` are thin wrappers around these."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

BENCHMARKS = ("sensor", "perception", "trial", "env", "bigmesh", "replay")


def bench_main(argv: Sequence[str] | None = None) -> int:
    """``shapegrasp-bench {sensor,perception,trial,env,bigmesh,replay} [--json]``.

    Each benchmark lives in ``shapegrasp_env.benchmarks.<name>`` with ``add_arguments(parser)``
    and ``run(args) -> dict``. Keys of the JSON line (stable): sensor ``ms_per_frame``,
    ``width``, ``height``; perception ``hz``, ``ms_per_frame``, ``stages``, ``width``,
    ``height``; trial ``wall_s``, ``sim_s``, ``realtime_factor``; env ``episodes_per_s``,
    ``workers``; replay ``steps_per_s``, ``vec_steps_per_s``. What each measures: the README's
    "Speed" table, docs/sensor.md, docs/learning.md, docs/perception.md ("Speed") and
    docs/robot.md ("Measured numbers").
    """
    parser = argparse.ArgumentParser(prog="shapegrasp-bench", description=bench_main.__doc__)
    sub = parser.add_subparsers(dest="benchmark", required=True)
    for name in BENCHMARKS:
        try:
            module = importlib.import_module(f"shapegrasp_env.benchmarks.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"shapegrasp_env.benchmarks.{name}":
                raise
            continue  # that part of the project is not built yet
        p = sub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        p.add_argument("--json", action="store_true", help="print one JSON object as the last line")
        module.add_arguments(p)
    args = parser.parse_args(argv)
    module = importlib.import_module(f"shapegrasp_env.benchmarks.{args.benchmark}")
    try:
        result = module.run(args)
    except (ValueError, FileNotFoundError) as exc:  # ConfigError is a ValueError
        # a bad --config preset or argument (--width 10, --repeats 0): one line, no traceback
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        print_table(args.benchmark, result)
    return 0


def print_table(title: str, result: dict) -> None:
    """Readable two-column table of a (possibly nested) result dict."""
    rows: list[tuple[str, str]] = []

    def walk(prefix: str, value: object) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}{k}." if isinstance(v, dict) else f"{prefix}{k}", v)
        else:
            rows.append((prefix, f"{value:.4g}" if isinstance(value, float) else str(value)))

    walk("", result)
    width = max((len(k) for k, _ in rows), default=10)
    print(f"benchmark: {title}")
    for key, value in rows:
        print(f"  {key.ljust(width)}  {value}")
    sys.stdout.flush()
