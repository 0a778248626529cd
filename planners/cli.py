"""Command-line front ends (``scripts/plan.py``, ``scripts/benchmark.py``): argument parsing and
user-facing errors. A user mistake exits with status 1 and one sentence on stderr, never a
traceback; no output file is written unless the run succeeded.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import threading
import time


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr and exit status 1."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(1, f"{self.prog}: error: {message} (see --help)\n")


class UserError(Exception):
    """A mistake in the command line or its files: printed as one line, exit 1."""


def _one_line(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def _common(parser: argparse.ArgumentParser, checker: str = "bullet") -> None:
    parser.add_argument("--scene", required=True, help="scene name (%s) or a scene file path" % _scene_names())
    parser.add_argument("--start", required=True, metavar="FILE", help="start file: six joint values")
    parser.add_argument("--robot", default="irb140", help="robot name or TOML path (default irb140)")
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


def _load_world(args):
    import scenes
    from envs import Robot, make_checker

    try:
        robot = Robot.load(args.robot)
    except (ValueError, OSError) as exc:
        raise UserError(f"robot: {_one_line(exc)}") from None
    try:
        scene = scenes.load(args.scene)
    except (ValueError, OSError, KeyError) as exc:
        raise UserError(f"scene: {_one_line(exc)}") from None
    try:
        return make_checker(robot, scene, backend=args.checker)
    except ValueError as exc:
        raise UserError(_one_line(exc)) from None


def _params(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise UserError(f"--param must look like NAME=VALUE, got {pair!r}")
        key, value = pair.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def check_out_file(path: str, option: str, example: str = "validPath.csv") -> None:
    """``UserError`` unless ``path`` can become an output file: not an existing folder, in a folder
    that exists. Checked before any work, so that a mistake costs nothing and writes nothing."""
    if os.path.isdir(path):
        raise UserError(f"{option} {path} is a folder; name a file in it, e.g. {os.path.join(path, example)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UserError(f"{option} {path}: the folder {folder} does not exist")


@contextlib.contextmanager
def progress_line(label: str, seconds: float | None, enabled: bool = True, every: float = 0.5):
    """While the block runs, a progress line on stderr: a bar of the ``seconds`` a planner may use, or,
    with ``seconds=None``, the seconds spent so far (a thread updates it every ``every`` s; OMPL's solve
    and the retiming let Python threads run)."""
    if not enabled:
        yield
        return
    from tqdm import tqdm

    done, started = threading.Event(), time.monotonic()
    if seconds is None:
        bar = tqdm(total=None, desc=label, unit="s", file=sys.stderr, bar_format="{desc} ... {n:.1f} s")
    else:
        bar = tqdm(total=round(seconds, 1), desc=label, unit="s", file=sys.stderr,
                   bar_format="{desc}: {bar} {n:.1f}/{total:.1f} s")

    def elapsed() -> float:
        spent = time.monotonic() - started
        return round(spent if seconds is None else min(spent, seconds), 1)

    def tick():
        while not done.wait(every):
            bar.n = elapsed()
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    try:
        thread.start()
        yield
    finally:
        done.set()
        if thread.is_alive():
            thread.join()
        bar.n = elapsed()
        bar.close()


# ---------------------------------------------------------------------- plan.py
def plan_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="plan.py",
        description="Plan a collision-free path from a start to a goal (the thesis' start/goal -> validPath "
                    "workflow) and write it as CSV (header q1..q6, radians).",
    )
    _common(parser, checker="fast")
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


def plan_main(argv=None, seeder=None) -> int:
    """``scripts/plan.py``: returns the exit status (0 solved, 1 bad input or no exact solution).
    ``seeder(world, start, goal, planner, sampler_path, policy_path, lam, seed)`` builds the sampler for
    ``--sampler``/``--policy`` (``learning.seeding.query_sampler``; planners cannot import learning)."""
    parser = plan_parser()
    args = parser.parse_args(argv)
    args.seeder = seeder
    try:
        return _plan(args)
    except UserError as exc:
        print(f"plan.py: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except ValueError as exc:  # planners' errors (InvalidQuery, UnknownPlanner, ...) are ValueErrors
        print(f"plan.py: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        newline = "\n" if args.optimize and not args.quiet else ""  # end the progress bar's line
        print(f"{newline}plan.py: interrupted; nothing written to {args.out}", file=sys.stderr)
        return 130


def _plan(args) -> int:
    import planners
    from planners.io import read_joint_file, write_path_csv

    check_out_file(args.out, "--out")
    if not (math.isfinite(args.time) and args.time > 0):
        raise UserError(f"--time must be a positive number of seconds, got {args.time}")
    start = read_joint_file(args.start, degrees=args.degrees)
    goal = goal_pose = None
    if args.goal is not None:
        goal = read_joint_file(args.goal, degrees=args.degrees)
    else:
        try:
            v = [float(x) for x in args.goal_pose]
        except ValueError:
            raise UserError(f"--goal-pose needs six numbers, got {' '.join(args.goal_pose)}") from None
        if not all(math.isfinite(x) for x in v):
            raise UserError(f"--goal-pose values must be finite, got {' '.join(args.goal_pose)}")
        angles = [math.radians(a) for a in v[3:]] if args.degrees else v[3:]
        goal_pose = planners.pose_matrix(*v[:3], *angles)
    params = _params(args.param)
    planners.check_planner_name(args.planner)  # before the (slower) world is built
    kw = {} if args.resolution is None else {"resolution": args.resolution}
    seeded = args.sampler is not None or args.policy is not None
    if seeded and goal is None:
        raise UserError("--sampler and --policy need a joint-space --goal file, not --goal-pose")
    if seeded and args.seeder is None:
        raise UserError("--sampler and --policy are available through scripts/plan.py")
    world = _load_world(args)
    try:
        sampler = None
        if seeded:
            sampler = args.seeder(world, start, goal, args.planner, args.sampler, args.policy, args.lam,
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
            f"plan.py: error: no exact solution: {args.planner} reported {result.status!r} within {args.time:g} s; "
            f"nothing written to {args.out}",
            file=sys.stderr,
        )
        return 1
    write_path_csv(args.out, result.path)
    print(f"wrote {args.out} ({len(result.path)} states, radians)")
    return 0


# ---------------------------------------------------------------------- benchmark.py
def benchmark_parser() -> argparse.ArgumentParser:
    from planners.benchmark import THESIS_PLANNERS

    parser = _Parser(
        prog="benchmark.py",
        description="Benchmark OMPL planners on one query with ompl.tools.Benchmark (OMPL's .log and the Planner "
                    "Arena database) and a planners.plan loop; prints the thesis' Tables 4.1 and 3.3 and writes "
                    "JSON and a box plot of the times.",
    )
    _common(parser)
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


def benchmark_main(argv=None) -> int:
    """``scripts/benchmark.py``: returns the exit status."""
    parser = benchmark_parser()
    args = parser.parse_args(argv)
    try:
        return _benchmark(args)
    except (UserError, ValueError) as exc:
        print(f"benchmark.py: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("benchmark.py: interrupted; nothing more written", file=sys.stderr)
        return 130


def _benchmark(args) -> int:
    from planners.benchmark import check_out_dir, run_benchmark
    from planners.io import read_joint_file

    if args.runs < 1:
        raise UserError(f"--runs must be at least 1, got {args.runs}")
    if not (math.isfinite(args.time) and args.time > 0):
        raise UserError(f"--time must be a positive number of seconds, got {args.time}")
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
    start = read_joint_file(args.start, degrees=args.degrees)
    goal = read_joint_file(args.goal, degrees=args.degrees)
    recheck = args.recheck or ("bullet" if args.checker == "fast" else "none")
    world = _load_world(args)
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


__all__ = ["benchmark_main", "benchmark_parser", "plan_main", "plan_parser"]
