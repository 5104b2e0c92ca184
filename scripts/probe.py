"""State-restore trial probe: ``python scripts/probe.py --help``
(logic in shapegrasp_env.evaluation.collect_cli and probe_summary)."""

import sys

from shapegrasp_env.evaluation.collect_cli import probe_main

if __name__ == "__main__":
    sys.exit(probe_main())
