"""Collect counterfactual trial data: ``python scripts/collect.py --help``
(logic in shapegrasp_env.evaluation.collect_cli)."""

import sys

from shapegrasp_env.evaluation.collect_cli import collect_main

if __name__ == "__main__":
    sys.exit(collect_main())
