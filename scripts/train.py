"""Train the learned policy: ``python scripts/train.py --help`` (logic in
shapegrasp_env.evaluation.training)."""

import sys

from shapegrasp_env.evaluation.train_cli import main

if __name__ == "__main__":
    sys.exit(main())
