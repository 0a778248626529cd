"""How many problems of a MotionBenchMaker family have a valid IK start and goal, per robot placement
(scene frame at x, z in the robot base frame, y = 0, yaw = 0): the survey behind the documented
placements (planners.problem_sets.PLACEMENTS). Prints a table and writes JSON.

    python scripts/survey_placements.py --family box --x=-0.2,-0.1,0 --z=-1,-0.9,-0.8 --problems 60 --json out/survey_box.json
"""

from __future__ import annotations

import itertools
import math

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs import BACKENDS, Robot, make_checker
from planners.problem_sets import PLACEMENTS, Placement, ProblemSpec, generate
from scenes import mbm


def _floats(text: str, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v]
    except ValueError:
        fail(f"{name} {text!r} must be comma-separated numbers (m)")
    if not all(math.isfinite(v) for v in values):
        fail(f"{name} {text!r} must be finite numbers (m)")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", required=True, choices=list(mbm.FAMILIES))
    parser.add_argument("--x", default="-0.1,0,0.1,0.2", help="scene x offsets, m")
    parser.add_argument("--z", default="-0.8,-0.6,-0.4,-0.2,0", help="scene z offsets, m")
    parser.add_argument("--problems", type=int, default=60)
    parser.add_argument("--seed", type=int, default=100, help="a seed no training or test set uses")
    parser.add_argument("--backend", default="bullet", choices=BACKENDS)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    out_json_or_fail(args.json, "--json")
    xs, zs = _floats(args.x, "--x"), _floats(args.z, "--z")
    if not xs or not zs or args.problems < 1:
        fail("--x and --z need at least one value and --problems must be positive")
    robot = Robot.load()
    rows = []
    print(f"{args.family}: documented placement {PLACEMENTS[args.family].text()}")
    print(f"{'x':>6}{'z':>7}{'valid':>7}  skipped")
    with make_checker(robot, backend=args.backend) as checker:
        for x, z in itertools.product(xs, zs):
            spec = ProblemSpec.for_family(args.family, Placement(x, 0.0, z))
            problems, skipped = generate(spec, robot, checker, args.problems, args.seed)
            rows.append({"x": x, "z": z, "valid_fraction": len(problems) / args.problems, "skipped": dict(skipped)})
            print(f"{x:>6.2f}{z:>7.2f}{len(problems) / args.problems:>7.0%}  {dict(skipped) or ''}")
    if args.json:
        write_json(args.json, {"family": args.family, "problems": args.problems, "seed": args.seed, "rows": rows})
    return 0

