"""``cellplan benchmark`` (``scripts/benchmark.py``): OMPL planners on one query, the thesis' Table
4.1 protocol (``ompl.tools.Benchmark`` and a ``planners.plan`` loop); see ``--help``."""

from __future__ import annotations

import argparse
import math
import re
import sys

from cellplan.commands.plan import add_query_options, load_checker, load_robot
from cellplan import common
from cellplan.common import Parser, UserError, one_line, prog


def benchmark_parser() -> argparse.ArgumentParser:
    from planners.benchmark import THESIS_PLANNERS

    parser = Parser(
        prog=prog(),
        description="Benchmark OMPL planners on one query with ompl.tools.Benchmark (OMPL's .log and the Planner "
                    "Arena database) and a planners.plan loop; prints the thesis' Tables 4.1 and 3.3 and writes "
                    "JSON and a box plot of the times.",
    )
    add_query_options(parser)
    parser.add_argument("--goal", required=True, metavar="FILE", help="goal file: six joint values")
    parser.add_argument("--planners", default=",".join(THESIS_PLANNERS),
                        help="comma-separated planner names (default: the thesis' Table 4.1 planners)")
    parser.add_argument("--runs", type=int, default=100, help="runs per planner (default 100)")
    parser.add_argument("--runs-for", action="append", metavar="PLANNER=N",
                        help="a different run count for one planner, e.g. KPIECE1=20 (repeatable)")
    parser.add_argument("--time", type=float, default=5.0, metavar="S", help="time limit per run, s (default 5)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--name", default="cellplan", help="experiment name: file names <name>.log/.db/.json/_times.png")
    parser.add_argument("--no-ompl", action="store_true", help="skip ompl.tools.Benchmark (own loop only)")
    parser.add_argument("--no-own", action="store_true", help="skip the planners.plan loop (OMPL Benchmark only)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--recheck", choices=("bullet", "fast", "none"), default=None,
                        help="after the runs, re-check every returned path with this backend at 0.2 deg in a "
                             "separate pass (default: bullet when --checker is fast, else none)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``cellplan benchmark``: returns the exit status (0 done, 1 bad input, 130 interrupted)."""
    parser = benchmark_parser()
    args = parser.parse_args(argv)
    try:
        return _benchmark(args)
    except (UserError, ValueError) as exc:
        print(f"{prog()}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog()}: interrupted; nothing more written", file=sys.stderr)
        return 130


def _benchmark(args) -> int:
    from planners.benchmark import check_out_dir, run_benchmark
    from planners.io import read_joint_file

    if args.runs < 1:
        raise UserError(f"--runs must be at least 1, got {args.runs}")
    if not (math.isfinite(args.time) and args.time > 0):
        raise UserError(f"--time must be a positive number of seconds, got {args.time}")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", args.name):
        raise UserError(f"--name {args.name!r} must be a plain file name: letters, digits, '_', '.', '-', "
                        "starting with a letter or digit")
    if args.no_ompl and args.no_own:
        raise UserError("--no-ompl and --no-own together leave nothing to run")
    names = [n.strip() for n in args.planners.split(",") if n.strip()]
    runs_for = {}
    for pair in args.runs_for or []:
        key, sep, value = pair.partition("=")
        try:
            runs_for[key.strip()] = int(value)
        except ValueError:
            raise UserError(f"--runs-for must look like PLANNER=N, got {pair!r}") from None
        if not sep:
            raise UserError(f"--runs-for must look like PLANNER=N, got {pair!r}")
    try:
        check_out_dir(args.out)
    except ValueError as exc:
        raise UserError(f"--out: {exc}") from None
    common.check_out_dir(args.out, "--out")  # and that it can be written in
    robot = load_robot(args)
    start = read_joint_file(args.start, n=robot.dof, degrees=args.degrees)
    goal = read_joint_file(args.goal, n=robot.dof, degrees=args.degrees)
    recheck = args.recheck or ("bullet" if args.checker == "fast" else "none")
    world = load_checker(args, robot)
    kw = {} if args.resolution is None else {"resolution": args.resolution}
    try:
        result = run_benchmark(
            world, start, goal, names, runs=args.runs, time_limit=args.time, out_dir=args.out,
            seed=1 if args.seed is None else args.seed, name=args.name, runs_for=runs_for,
            use_ompl=not args.no_ompl, use_own=not args.no_own, progress=not args.quiet,
            scene_name=args.scene, recheck=None if recheck == "none" else recheck, **kw,
        )
    finally:
        world.close()
    print(result.tables())
    print()
    for kind, path in result.files.items():
        print(f"{kind}: {path}")
    return 0

