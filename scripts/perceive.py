#!/usr/bin/env python
"""Perception on your own depth image: ``python scripts/perceive.py --help`` (logic in
shapegrasp_env.perception.perceive_cli)."""

import sys

from shapegrasp_env.perception.perceive_cli import main

if __name__ == "__main__":
    sys.exit(main())
