"""Reproduce the paper's experiments: ``python scripts/reproduce_paper.py --help`` (logic in
shapegrasp_env.evaluation.reproduce)."""

import sys

from shapegrasp_env.evaluation.reproduce_cli import main

if __name__ == "__main__":
    sys.exit(main())
