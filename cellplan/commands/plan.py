"""``cellplan plan`` (``scripts/plan.py``): plan a path from a start file to a goal file (or
``--goal-pose``) and write it as CSV (validPath.csv)::

    cellplan plan --scene benchmark --start start --goal goal --out validPath.csv
    cellplan plan ... --planner PRM --sampler models/pillars/sampler.pt     # learned samples
    cellplan plan ... --policy models/policy/model.zip                       # RL-seeded

The query options (``--scene``, ``--start``, ``--robot``, ...) are shared with ``cellplan benchmark``.
"""

from __future__ import annotations

import argparse
import math
import sys

from cellplan.common import MAX_COUNT, Parser, UserError, check_out_file, check_range, one_line, progress_line, prog


def add_query_options(parser: argparse.ArgumentParser, checker: str = "bullet") -> None:
    parser.add_argument("--scene", required=True, help="scene name (%s) or a scene file path" % _scene_names())
    parser.add_argument("--start", required=True, metavar="FILE", help="start file: six joint values")
    parser.add_argument("--robot", default="irb140", help="robot name, TOML or URDF path (default irb140)")
    parser.add_argument("--degrees", action="store_true",
                        help="start/goal files (and --goal-pose angles) are in degrees instead of radians")
    parser.add_argument("--resolution", type=float, default=None, metavar="RAD",
                        help="motion-check step in rad of joint-space distance (default 0.05)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: none for plan, 1 for benchmark)")
    parser.add_argument("--checker", choices=("bullet", "fast"), default=checker,
                        help=f"collision checker: PyBullet or the compiled fast backend (default {checker})")


def _scene_names() -> str:
    try:
        import scenes

        return ", ".join(scenes.names())
    except Exception:  # listing is only for the help text
        return "see scenes.names()"


def load_robot(args):
    """The ``--robot`` as a ``Robot`` (``UserError`` naming what is wrong with it)."""
    from envs import Robot

    try:
        return Robot.load(args.robot)
    except (ValueError, OSError) as exc:
        raise UserError(f"robot: {one_line(exc)}") from None


def load_checker(args, robot=None):
    """A checker of ``--checker`` for ``robot`` (default: ``--robot``) in ``--scene``."""
    import scenes
    from envs import make_checker

    robot = load_robot(args) if robot is None else robot
    try:
        scene = scenes.load(args.scene)
    except (ValueError, OSError, KeyError) as exc:
        raise UserError(f"scene: {one_line(exc)}") from None
    try:
        return make_checker(robot, scene, backend=args.checker)
    except ValueError as exc:
        raise UserError(one_line(exc)) from None


def planner_params(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise UserError(f"--param must look like NAME=VALUE, got {pair!r}")
        key, value = pair.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def plan_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog=prog(),
        description="Plan a collision-free path from a start to a goal (the thesis' start/goal -> validPath "
                    "workflow) and write it as CSV (header q1..q6, radians).",
    )
    add_query_options(parser, checker="fast")
    goal = parser.add_mutually_exclusive_group(required=True)
    goal.add_argument("--goal", metavar="FILE", help="goal file: six joint values")
    goal.add_argument("--goal-pose", nargs=6, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                      help="flange goal pose: position in metres, roll pitch yaw (R = Rz Ry Rx) in radians "
                           "(degrees with --degrees)")
    parser.add_argument("--planner", default="RRTConnect", help="OMPL planner (default RRTConnect)")
    parser.add_argument("--time", type=float, default=5.0, metavar="S", help="planning time limit, s (default 5)")
    parser.add_argument("--min-states", type=int, default=20, help="interpolate to at least this many states")
    parser.add_argument("--no-simplify", action="store_true", help="skip the thesis' path simplification")
    parser.add_argument("--optimize", action="store_true",
                        help="optimizing planners (RRTstar, BITstar, ...) use the whole time limit")
    parser.add_argument("--param", action="append", metavar="NAME=VALUE",
                        help="planner parameter by OMPL's name, e.g. range=1.0 (repeatable)")
    parser.add_argument("--out", default="validPath.csv", help="output path CSV (default validPath.csv)")
    parser.add_argument("--verifier", choices=("bullet", "fast"), default=None,
                        help="backend that re-checks the path at 0.2 deg before it is returned (default: the "
                             "checker's own dense re-check, or the backend the checker asks for)")
    parser.add_argument("--verbose", action="store_true", help="show OMPL's info messages")
    parser.add_argument("--quiet", action="store_true", help="no progress line on stderr (shown with --optimize)")
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument("--sampler", metavar="MODEL.pt", help="seed the planner with a learned sampler (train_sampler.py)")
    seeds.add_argument("--policy", metavar="MODEL.zip", help="seed the planner with an RL policy (train_policy.py)")
    parser.add_argument("--lam", type=float, default=0.5,
                        help="share of learned samples for PRM/PRMstar/BKPIECE1 with --sampler/--policy (default 0.5)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """``cellplan plan``: returns the exit status (0 solved, 1 bad input or no exact solution, 130
    interrupted)."""
    parser = plan_parser()
    args = parser.parse_args(argv)
    try:
        return _plan(args)
    except (UserError, ValueError) as exc:  # planners' errors (InvalidQuery, UnknownPlanner, ...) are ValueErrors
        print(f"{prog()}: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        newline = "\n" if args.optimize and not args.quiet else ""  # end the progress bar's line
        print(f"{newline}{prog()}: interrupted; nothing written to {args.out}", file=sys.stderr)
        return 130


def _plan(args) -> int:
    import planners
    from planners.io import read_joint_file, write_path_csv

    check_out_file(args.out, "--out")
    if not (math.isfinite(args.time) and args.time > 0):
        raise UserError(f"--time must be a positive number of seconds, got {args.time}")
    check_range(args.min_states, "--min-states", 2, MAX_COUNT)
    if args.resolution is not None:
        check_range(args.resolution, "--resolution", 1e-4, 1.0, " rad")
    robot = load_robot(args)
    start = read_joint_file(args.start, n=robot.dof, degrees=args.degrees)
    goal = goal_pose = None
    if args.goal is not None:
        goal = read_joint_file(args.goal, n=robot.dof, degrees=args.degrees)
    else:
        try:
            v = [float(x) for x in args.goal_pose]
        except ValueError:
            raise UserError(f"--goal-pose needs six numbers, got {' '.join(args.goal_pose)}") from None
        if not all(math.isfinite(x) for x in v):
            raise UserError(f"--goal-pose values must be finite, got {' '.join(args.goal_pose)}")
        angles = [math.radians(a) for a in v[3:]] if args.degrees else v[3:]
        goal_pose = planners.pose_matrix(*v[:3], *angles)
    params = planner_params(args.param)
    planners.check_planner_name(args.planner)  # before the (slower) world is built
    kw = {} if args.resolution is None else {"resolution": args.resolution}
    seeded = args.sampler is not None or args.policy is not None
    if seeded and goal is None:
        raise UserError("--sampler and --policy need a joint-space --goal file, not --goal-pose")
    world = load_checker(args, robot)
    try:
        sampler = None
        if seeded:
            from learning.seeding import query_sampler

            sampler = query_sampler(world, start, goal, args.planner, args.sampler, args.policy, args.lam,
                                    args.seed or 0)
        with progress_line(f"{args.planner} optimizing", args.time, enabled=args.optimize and not args.quiet):
            result = planners.plan(
                world, start, goal, planner=args.planner, time_limit=args.time, seed=args.seed,
                simplify=not args.no_simplify, min_states=args.min_states, goal_pose=goal_pose,
                optimize=args.optimize, verbose=args.verbose, sampler=sampler, verifier=args.verifier,
                **kw, **params,
            )
    finally:
        world.close()
    print(result.report())
    if not result.solved:
        print(
            f"{prog()}: error: no exact solution: {args.planner} reported {result.status!r} within {args.time:g} s; "
            f"nothing written to {args.out}",
            file=sys.stderr,
        )
        return 1
    write_path_csv(args.out, result.path)
    print(f"wrote {args.out} ({len(result.path)} states, radians)")
    return 0


