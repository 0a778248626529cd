#!/usr/bin/env python
"""Collision-checking speed of ``World.is_valid`` per standard scene, and memory growth when building
many random worlds. Prints a table and writes JSON.

    python scripts/bench_world.py [--checks 20000] [--worlds 1000] [--out out/bench_world.json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import fail, write_json  # noqa: E402

from envs.benchmarks import bench_checks, bench_world_memory, machine_info  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checks", type=int, default=20000, help="random configurations per scene")
    parser.add_argument("--worlds", type=int, default=1000, help="random worlds to build for the memory check")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/bench_world.json", help="JSON file to write")
    args = parser.parse_args()
    if args.checks < 1 or args.worlds < 2:
        fail("--checks must be at least 1 and --worlds at least 2")
    rows = bench_checks(args.checks, args.seed)
    print(f"{'scene':<12}{'checks/s':>12}{'us/check':>10}{'valid':>8}")
    for row in rows:
        print(f"{row['scene']:<12}{row['checks_per_s']:>12,.0f}{row['us_per_check']:>10.1f}{row['valid_fraction']:>8.2f}")
    memory = bench_world_memory(args.worlds)
    print(
        f"\n{memory['worlds']} random worlds (new World each): {memory['ms_per_world']:.1f} ms each, "
        f"memory growth {memory['growth_mb']:+.1f} MB after the first {memory['warmup']} "
        f"(target: under 20 MB)"
    )
    write_json(args.out, {"machine": machine_info(), "checks": rows, "memory": memory})
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
