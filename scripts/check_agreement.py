#!/usr/bin/env python
"""Agreement of the compiled fast backend with PyBullet on uniformly random configurations over the
standard scenes and random scenes of every family, and on configurations bisected to within 1e-4 rad
of PyBullet's collision boundary: misses (fast valid, PyBullet penetrating) with
PyBullet's depth, false alarms (fast invalid, PyBullet valid) with the fast backend's depth. Prints
tables, writes JSON, and exits 1 if any miss is deeper than 1 mm.

    python scripts/check_agreement.py [--configs 8000] [--random-per-family 5] [--boundary 200]
                                      [--out out/agreement.json]

Any robot (``--robot panda`` or a URDF path) and MotionBenchMaker's published scenes instead of the
standard ones (``--mbm DIR``: every scene of the folder, ``--configs`` in each; ``--mbm-limit N``: the
first N per family). ``--miss-depth`` (mm, default 1) sets the depth that fails the run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import fail, write_json  # noqa: E402

from envs.collision.agreement import MISS_DEPTH, run_agreement  # noqa: E402
from envs import Robot  # noqa: E402
from envs.collision.benchmarks import machine_info  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", type=int, default=8000, help="random configurations per scene")
    parser.add_argument("--random-per-family", type=int, default=5, help="random scenes per family (seeds 0..k-1)")
    parser.add_argument("--boundary", type=int, default=200,
                        help="segments per scene bisected to PyBullet's collision boundary (2 configurations each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/agreement.json", help="JSON file to write")
    parser.add_argument("--robot", default="irb140", help="robot name or URDF path (default irb140)")
    parser.add_argument("--mbm", default=None, help="a MotionBenchMaker problem folder: check in its scenes")
    parser.add_argument("--mbm-limit", type=int, default=None, help="with --mbm: the first N scenes per family")
    parser.add_argument("--miss-depth", type=float, default=MISS_DEPTH * 1000,
                        help="PyBullet penetration (mm) of a fast-valid configuration that fails the run")
    args = parser.parse_args()
    if args.configs < 1 or args.random_per_family < 0 or args.boundary < 0 or not args.miss_depth >= 0:
        fail("--configs must be at least 1, --random-per-family, --boundary and --miss-depth at least 0")
    try:
        robot = Robot.load(args.robot)
        scene_list = None
        if args.mbm is not None:
            from planners.mbm_problems import MbmError, read_folder

            try:
                scene_list = [p.scene for p in read_folder(args.mbm, robot, limit=args.mbm_limit)]
            except MbmError as exc:
                fail(str(exc))
    except (ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    uniform, boundary = run_agreement(args.configs, args.random_per_family, args.seed, args.boundary, robot=robot,
                                      scene_list=scene_list)
    print(f"{'scene':<14}{'configs':>9}{'valid':>8}{'misses':>8}{'false alarms':>14}"
          f"{'boundary':>10}{'misses':>8}{'false alarms':>14}")
    for row, near in zip(uniform.rows, boundary.rows or [None] * len(uniform.rows)):
        line = f"{row['scene']:<14}{row['configs']:>9}{row['valid']:>8}{row['misses']:>8}{row['false_alarms']:>14}"
        if near is not None:
            line += f"{near['configs']:>10}{near['misses']:>8}{near['false_alarms']:>14}"
        print(line)
    for title, result in (("uniform", uniform), ("near the boundary", boundary)):
        if not result.configs:
            continue
        print(f"\n{title}: {result.configs:,} configurations in {len(result.rows)} scenes: {result.both_valid:,} valid "
              f"and {result.both_invalid:,} invalid for both; {result.misses} misses ({result.deep_misses} deeper than "
              f"{MISS_DEPTH * 1000:g} mm); {result.false_alarms} false alarms "
              f"({100 * result.false_alarm_share:.3f}% of the configurations PyBullet calls valid)")
        for which, label in (("misses", "misses by PyBullet's depth"), ("false_alarms", "false alarms by the fast depth")):
            print("  " + label + ": " + ", ".join(f"{k} {v}" for k, v in result.histogram(which)))
    write_json(args.out, {"machine": machine_info(), "robot": robot.name, "mbm": args.mbm, "miss_depth_mm": args.miss_depth,
                          "uniform": uniform.to_json(), "boundary": boundary.to_json()})
    print(f"wrote {args.out}")
    limit = args.miss_depth / 1000
    deep = sum(d > limit for d in uniform.miss_depths + boundary.miss_depths)
    print(f"misses deeper than {args.miss_depth:g} mm: {deep}")
    if deep:
        print(f"check_agreement.py: error: {deep} configurations valid for the fast backend "
              f"penetrate deeper than {args.miss_depth:g} mm in PyBullet", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
