#!/usr/bin/env python3
"""Benchmark OMPL planners on one query: the thesis' Table 4.1 and Table 3.3.

    python scripts/benchmark.py --scene benchmark --start start --goal goal --runs 100 --time 5 --out out/bench

Writes <name>.log (OMPL's format), <name>.db (Planner Arena), <name>.json and <name>_times.png.
Logic lives in ``planners.benchmark`` and ``planners.cli``; see ``--help``.
"""

import sys

from planners.cli import benchmark_main

if __name__ == "__main__":
    sys.exit(benchmark_main())
