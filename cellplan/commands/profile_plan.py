"""Where a ``plan()`` call's time goes (OMPL, the collision kernels, Python), on the thesis' query
(joint 1 from -pi to pi in the ``benchmark`` cell) or any scene; prints the profile and writes JSON.
Logic in ``planners.profiling``.

    cellplan profile-plan [--checker fast|bullet] [--scene benchmark] [--planner RRTConnect]
                          [--runs 100] [--verifier bullet] [--out out/profile_plan.json]
"""

from __future__ import annotations

import math

from cellplan.common import Parser, fail, out_json_or_fail, write_json


def main(argv=None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checker", choices=("fast", "bullet"), default="fast")
    parser.add_argument("--scene", default="benchmark")
    parser.add_argument("--planner", default="RRTConnect")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--verifier", choices=("fast", "bullet"), default=None,
                        help="re-check with this backend instead of the checker's own dense check")
    parser.add_argument("--out", default="out/profile_plan.json")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.runs < 1:
        fail(f"--runs must be at least 1, got {args.runs}")
    import envs
    import planners
    from planners.profiling import profile_plan, table

    try:
        planners.check_planner_name(args.planner)
        checker = envs.make_checker("irb140", args.scene, backend=args.checker)
    except (ValueError, OSError, KeyError) as exc:
        fail(" ".join(str(exc).split()))
    start, goal = [-math.pi, 0, 0, 0, 0, 0], [math.pi, 0, 0, 0, 0, 0]
    with checker:
        try:
            result = profile_plan(checker, start, goal, runs=args.runs, planner=args.planner, verifier=args.verifier)
        except ValueError as exc:
            fail(" ".join(str(exc).split()))
    result["scene"] = args.scene
    print(table(result))
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0

