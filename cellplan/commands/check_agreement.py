"""Agreement of the compiled fast backend with PyBullet on uniformly random configurations over the
standard scenes and random scenes of every family, and on configurations bisected to within 1e-4 rad
of PyBullet's collision boundary: misses (fast valid, PyBullet penetrating) with
PyBullet's depth, false alarms (fast invalid, PyBullet valid) with the fast backend's depth. Prints
tables, writes JSON, and exits 1 if any miss is deeper than 1 mm.

    python scripts/check_agreement.py [--configs 8000] [--random-per-family 5] [--boundary 200]
                                      [--out out/agreement.json]
"""

from __future__ import annotations

import sys

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs.collision.agreement import MISS_DEPTH, run_agreement
from envs.collision.benchmarks import machine_info


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--configs", type=int, default=8000, help="random configurations per scene")
    parser.add_argument("--random-per-family", type=int, default=5, help="random scenes per family (seeds 0..k-1)")
    parser.add_argument("--boundary", type=int, default=200,
                        help="segments per scene bisected to PyBullet's collision boundary (2 configurations each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/agreement.json", help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.configs < 1 or args.random_per_family < 0 or args.boundary < 0:
        fail("--configs must be at least 1, --random-per-family and --boundary at least 0")
    uniform, boundary = run_agreement(args.configs, args.random_per_family, args.seed, args.boundary)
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
    write_json(args.out, {"machine": machine_info(), "uniform": uniform.to_json(), "boundary": boundary.to_json()})
    print(f"wrote {args.out}")
    deep = uniform.deep_misses + boundary.deep_misses
    if deep:
        print(f"check_agreement.py: error: {deep} configurations valid for the fast backend "
              f"penetrate deeper than {MISS_DEPTH * 1000:g} mm in PyBullet", file=sys.stderr)
        return 1
    return 0

