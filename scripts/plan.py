#!/usr/bin/env python3
"""Plan a path from a start file to a goal file (or --goal-pose) and write it as CSV (validPath.csv).

    python scripts/plan.py --scene benchmark --start start --goal goal --out validPath.csv
    python scripts/plan.py ... --planner PRM --sampler models/pillars/sampler.pt     # learned samples
    python scripts/plan.py ... --policy models/policy/model.zip                       # RL-seeded

Logic and errors live in ``planners.cli``; see ``--help``.
"""

import sys

from learning.seeding import query_sampler
from planners.cli import plan_main

if __name__ == "__main__":
    sys.exit(plan_main(seeder=query_sampler))
