"""The command line every report on one trial collection shares (``scripts/approach_stops.py``,
``scripts/class_outcomes.py``): ``DIR [--json FILE]`` plus the report's own options; the
report printed, its result also written as JSON on request; bad input (not a collection, a
bad option value) a one-line ``error:`` with exit status 2."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path


def report_main(argv: Sequence[str] | None, description: str,
                analyse: Callable[[argparse.Namespace], dict],
                print_report: Callable[[dict], None],
                add_arguments: Callable[[argparse.ArgumentParser], None] | None = None) -> int:
    """Parse ``argv``, ``result = analyse(args)`` (which loads ``args.data`` itself, after
    checking its own options), print it, write ``--json``; exit status 0, or 2 when
    ``analyse`` raises ValueError, FileNotFoundError or KeyError."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("data", help="trial collection folder (scripts/collect.py or probe.py)")
    parser.add_argument("--json", help="also write the result to this JSON file")
    if add_arguments is not None:
        add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        result = analyse(args)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print_report(result)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0
