"""MotionBenchMaker's published problems (request/scene YAML pairs, as VAMP ships them) planned one by
one, reported per family and overall in the columns of VAMP's evaluate_mbm: solved / valid / total,
planning time (min, 25%, median, mean, 75%, 95%, max), simplification time, the whole plan() call's
median and 95th percentile (what a user waits for) beside VAMP's published planning and
simplification medians, path length before and after simplification, checks, and how many returned
paths an independent PyBullet World accepts at 0.2 degrees. Problems whose start or goal is invalid
in either backend are listed with the reason.

    cellplan bench-mbm --mbm published --robot panda --checker fast [--time 1.0]
                                [--planner RRTConnect] [--param range=1.0] [--min-states 2] [--limit N] [--seed 0]
                                [--out out/mbm_fast.json]

``--mbm``: a folder of request/scene pairs or of such folders, an archive of them (.tar.bz2, .tar.gz),
or ``published``: the shipped archive of the six published Panda families (600 problems).
Prints the table and writes JSON (every problem's record, the summary, the machine and its load
average: the times are wall-clock, so a busy machine lengthens them).
"""

from __future__ import annotations

import os
import time

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs import BACKENDS, Robot, make_checker
from envs.collision.benchmarks import machine_info
from planners import mbm_bench
from planners.mbm_problems import MbmError, read_folder


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mbm", required=True, help="folder of request/scene pairs, of such folders (one per family), an archive of them, "
                             "or 'published' (the shipped Panda sets)")
    parser.add_argument("--robot", default="panda", help="robot name or URDF path (default panda)")
    parser.add_argument("--checker", choices=BACKENDS, default="fast", help="collision backend that plans")
    parser.add_argument("--planner", default="RRTConnect")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="an OMPL parameter of the planner (repeatable), e.g. range=1.0")
    parser.add_argument("--min-states", type=int, default=2,
                        help="interpolate returned paths to this many states (default 2: the verified waypoints)")
    parser.add_argument("--time", type=float, default=1.0, help="time limit per problem (s)")
    parser.add_argument("--limit", type=int, default=None, help="at most this many problems per family")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first problem (then +1 each)")
    parser.add_argument("--kernel-configs", type=int, default=20000,
                        help="random configurations timed in one batch for the kernel's time per check")
    parser.add_argument("--margin", type=float, default=2.0,
                        help="clearance (mm) the planning checker keeps (default 2: PyBullet, which re-checks, sweeps "
                             "each mesh by 1 mm, so two mesh links may touch there 2 mm before the exact hulls do)")
    parser.add_argument("--out", default=None, help="JSON file (default out/mbm_<checker>.json)")
    args = parser.parse_args(argv)
    out = args.out or f"out/mbm_{args.checker}.json"
    out_json_or_fail(out, "--out")
    if not args.time > 0 or (args.limit is not None and args.limit < 1) or args.min_states < 2 or not 0 <= args.margin <= 100:
        fail("--time must be positive, --limit at least 1, --min-states at least 2 and --margin 0..100 mm")
    params = {}
    for pair in args.param:
        if "=" not in pair:
            fail(f"--param must look like NAME=VALUE, got {pair!r}")
        name, value = pair.split("=", 1)
        params[name.strip()] = value.strip()
    try:
        robot = Robot.load(args.robot)
        problems = read_folder(args.mbm, robot, limit=args.limit)
    except (MbmError, ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    print(f"{len(problems)} problems from {args.mbm} for {robot.name} ({robot.dof} joints), planned with "
          f"{args.planner} {' '.join(args.param)} on the {args.checker} backend, {args.time:g} s each")
    load_before = os.getloadavg()
    done = []

    def progress(record: dict) -> None:
        done.append(record)
        if len(done) % 25 == 0 or len(done) == len(problems):
            solved = sum(r["solved"] for r in done)
            print(f"  {len(done)}/{len(problems)} done, {solved} solved", flush=True)

    t0 = time.perf_counter()
    try:
        records = mbm_bench.run(problems, robot, args.checker, args.planner, args.time, args.seed, progress, params,
                                args.min_states, margin=args.margin / 1000)
    except ValueError as exc:  # a planner or parameter name planners.plan refuses
        fail(str(exc))
    wall = time.perf_counter() - t0
    summary = mbm_bench.summarise(records)
    import numpy as np

    checker = make_checker(robot, problems[0].scene, backend=args.checker)
    kernel = mbm_bench.kernel_time_per_check(checker, [p.scene for p in problems[:: max(1, len(problems) // 60)]],
                                             args.kernel_configs if args.checker == "fast" else 2000,
                                             np.random.default_rng(args.seed))
    checker.close()
    print()
    print(mbm_bench.table(summary))
    overall = summary["all"]
    print(f"\nkernel (is_valid_batch, random configurations, fastest of 3): {1e6 * kernel:.1f} us per configuration; planning: "
          f"{1e6 * overall['time_per_check']['median']:.1f} us per check (median over problems), the rest OMPL and "
          f"Python; whole run {wall:.1f} s; load average {load_before[0]:.1f} before, {os.getloadavg()[0]:.1f} after "
          f"on {os.cpu_count()} cores")
    invalid = [r for r in records if not r["valid_both"]]
    if invalid:
        print(f"\n{len(invalid)} problems with a start or goal invalid in a backend:")
        for r in invalid:
            print(f"  {r['family']} {r['index']:04d}: " + "; ".join(r["reasons"]))
    unsolved = [r for r in records if r["valid"] and not r["solved"]]
    if unsolved:
        print(f"{len(unsolved)} valid problems not solved within {args.time:g} s: "
              + ", ".join(f"{r['family']} {r['index']:04d}" for r in unsolved))
    write_json(out, {"machine": machine_info(), "robot": robot.name, "checker": args.checker, "planner": args.planner,
                     "params": params, "min_states": args.min_states, "load_average": [load_before[0], os.getloadavg()[0]], "time_limit": args.time, "seed": args.seed, "kernel_seconds_per_check": kernel, "wall_seconds": wall,
                     "summary": summary, "problems": records})
    print(f"wrote {out}")
    return 0

