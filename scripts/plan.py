#!/usr/bin/env python3
"""Plan a path from a start file to a goal file (or --goal-pose) and write it as CSV (validPath.csv).

    python scripts/plan.py --scene benchmark --start start --goal goal --out validPath.csv

Logic and errors live in ``planners.cli``; see ``--help``.
"""

import sys

from planners.cli import plan_main

if __name__ == "__main__":
    sys.exit(plan_main())
