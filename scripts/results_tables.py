"""Recompute README's results tables from the committed records: ``python
scripts/results_tables.py --help`` (logic in shapegrasp_env.evaluation.readme_results)."""

import sys

from shapegrasp_env.evaluation.readme_results import main

if __name__ == "__main__":
    sys.exit(main())
