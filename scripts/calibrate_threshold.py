"""Calibrate the descriptor threshold on a trial collection: ``python
scripts/calibrate_threshold.py --help`` (logic in shapegrasp_env.evaluation.calibration)."""

import sys

from shapegrasp_env.evaluation.calibration import main

if __name__ == "__main__":
    sys.exit(main())
