"""Evaluate a policy: ``python scripts/evaluate.py --help`` (logic in shapegrasp_env.evaluation)."""

import sys

from shapegrasp_env.evaluation.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
