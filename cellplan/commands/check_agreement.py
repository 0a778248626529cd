"""Agreement of the compiled fast backend with PyBullet, and the measured difference between their
contracts, on uniformly random configurations over the standard scenes and random scenes of every
family, and on configurations bisected to within 1e-4 rad of each backend's collision boundary.
PyBullet's misses (it alone calls a configuration valid: the exact shapes overlap, at the edges its
1 mm margin rounds) with the exact depth; PyBullet's alarms (it alone calls a configuration invalid:
meshes it sweeps 1 mm outward) with its own depth; both by object type. Prints tables, writes JSON,
and exits 1 if the fast backend calls a configuration valid where PyBullet penetrates deeper than its
1 mm mesh sweep plus 0.01 mm (no difference between the contracts explains that).

Any robot (``--robot panda`` or a URDF path) and MotionBenchMaker's published scenes instead of the
standard ones (``--mbm DIR``: every scene of the folder, ``--configs`` in each; ``--mbm-limit N``: the
first N per family). ``--miss-depth`` (mm, default 1.01) sets the depth that fails the run.

    cellplan check-agreement [--configs 8000] [--random-per-family 5] [--boundary 200]
                             [--robot panda] [--mbm DIR] [--out out/agreement.json]
"""

from __future__ import annotations

import sys

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs.collision.agreement import MISS_DEPTH, run_agreement
from envs import Robot
from envs.collision.benchmarks import machine_info


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", type=int, default=8000, help="random configurations per scene")
    parser.add_argument("--random-per-family", type=int, default=5, help="random scenes per family (seeds 0..k-1)")
    parser.add_argument("--boundary", type=int, default=200,
                        help="segments per scene bisected to each backend's collision boundary (2 configurations each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/agreement.json", help="JSON file to write")
    parser.add_argument("--robot", default="irb140", help="robot name or URDF path (default irb140)")
    parser.add_argument("--mbm", default=None, help="a MotionBenchMaker problem folder: check in its scenes")
    parser.add_argument("--mbm-limit", type=int, default=None, help="with --mbm: the first N scenes per family")
    parser.add_argument("--miss-depth", type=float, default=MISS_DEPTH * 1000,
                        help="PyBullet penetration (mm) of a fast-valid configuration that fails the run")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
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
    print(f"{'scene':<14}{'configs':>9}{'valid':>8}{'PyBullet misses':>17}{'alarms':>8}"
          f"{'boundary':>10}{'misses':>8}{'alarms':>8}")
    for row, near in zip(uniform.rows, boundary.rows or [None] * len(uniform.rows)):
        line = (f"{row['scene']:<14}{row['configs']:>9}{row['valid']:>8}{row['bullet_misses']:>17}"
                f"{row['bullet_alarms']:>8}")
        if near is not None:
            line += f"{near['configs']:>10}{near['bullet_misses']:>8}{near['bullet_alarms']:>8}"
        print(line)
    for title, result in (("uniform", uniform), ("near the boundaries", boundary)):
        if not result.configs:
            continue
        print(f"\n{title}: {result.configs:,} configurations in {len(result.rows)} scenes: {result.both_valid:,} valid "
              f"and {result.both_invalid:,} invalid for both; PyBullet alone valid (its misses against the exact "
              f"shapes) {result.bullet_misses}, PyBullet alone invalid (its alarms) {result.bullet_alarms} "
              f"({100 * result.differ_share:.3f}% differ); fast valid where PyBullet is deeper than "
              f"{args.miss_depth:g} mm: {sum(d > args.miss_depth / 1000 for d in result.bullet_alarm_depths)}")
        for which, label in (("misses", "PyBullet's misses by exact depth"),
                             ("alarms", "PyBullet's alarms by its depth")):
            print("  " + label + ": " + ", ".join(f"{k} {v}" for k, v in result.histogram(which) if v)
                  + "; by object: " + (", ".join(f"{k} {v}" for k, v in result.kinds(which).items()) or "-"))
    write_json(args.out, {"machine": machine_info(), "robot": robot.name, "mbm": args.mbm, "miss_depth_mm": args.miss_depth,
                          "uniform": uniform.to_json(), "boundary": boundary.to_json()})
    print(f"wrote {args.out}")
    limit = args.miss_depth / 1000
    deep = sum(d > limit for d in uniform.bullet_alarm_depths + boundary.bullet_alarm_depths)
    if deep:
        print(f"check_agreement.py: error: {deep} configurations valid for the fast backend "
              f"penetrate deeper than {args.miss_depth:g} mm in PyBullet (more than its mesh sweep)", file=sys.stderr)
        return 1
    return 0

