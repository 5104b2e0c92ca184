#!/usr/bin/env python
"""Benchmarks: ``python scripts/benchmark.py {sensor,perception,trial,env,bigmesh,replay}
[--json]``."""

import sys

from shapegrasp_env.cli import bench_main

if __name__ == "__main__":
    sys.exit(bench_main())
