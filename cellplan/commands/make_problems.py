"""Generate MotionBenchMaker-style problems for a cellplan robot (default the IRB140).

    python scripts/make_problems.py --family bookshelf_small --problems 100 --seed 0 --out problems/bookshelf_small
    python scripts/make_problems.py --scene box/scene_box.yaml --variation box/variation_box.yaml \\
        --queries box/easy_queries_box.yaml --placement "-0.1 0 -0.8 0" --problems 50 --seed 1 --out problems/box_easy

--family picks a shipped family's scene, variation and queries files (bookshelf_small, bookshelf_tall,
bookshelf_thin, box, table_pick, table_under_pick) and its documented IRB140 placement; --scene,
--variation, --queries (paths, or relative to the shipped scenes/data/motionbenchmaker) override them.
--placement is "x y z yaw_deg" of the scene frame in the robot base frame, or a family name whose
placement to reuse. --start queries (goal-only query files) starts at another goal query instead of
the ready pose: from in front of one can to in front of another. Writes one YAML file per problem and manifest.json (seed, files' hashes, skipped
problems by reason, content hash) into --out.

--processes N draws the problems over N worker processes (default: the machine's cores; at most one
per 50 problems), the same problems for any N. Each problem is written as it is drawn: an interrupted
run (Ctrl-C, SIGTERM, a crash) is resumed by running the same command again. Prints the rate in
problems per second and per core-second.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from collections import Counter

from tqdm import tqdm

from cellplan.common import Parser, fail, out_dir_or_fail, prog

from envs import BACKENDS, Robot, make_checker
from planners.problem_files import ProblemSetError, ProblemSetWriter
from planners.problem_generation import draw, processes_for
from planners.problem_sets import START_MODES, ProblemSpec, parse_placement
from scenes import SceneFileError, mbm


def _published(args) -> int:
    """--mbm: one family's published problems, split by --split and --seed, as a problem set."""
    from planners.mbm_problems import MbmError, family_folders, family_name, read_folder
    from planners.problem_files import write_published_set

    if args.family is None or args.split is None or args.seed not in (0, 1) or args.split < 1:
        fail("--mbm needs --family, --split N (at least 1) and --seed 0 (the first N problems) or 1 (the rest)")
    out_dir_or_fail(args.out, "--out")
    try:
        robot = Robot.load(args.robot)
        folders = [f for f in family_folders(args.mbm) if family_name(f) == args.family]
        if not folders:
            fail(f"{args.mbm}: no problems of family {args.family!r}")
        problems = [p for folder in folders for p in read_folder(folder, robot)]
        problems.sort(key=lambda p: p.index)
        chosen = problems[:args.split] if args.seed == 0 else problems[args.split:]
        if not chosen:
            fail(f"{args.family}: --split {args.split} leaves no problem for seed {args.seed} "
                 f"(the family has {len(problems)})")
        manifest = write_published_set(args.out, chosen, args.family, args.seed, f"{args.mbm} (split {args.split})",
                                       robot.name, len(chosen))
    except (ValueError, MbmError, OSError) as exc:
        fail(str(exc))
    print(f"{args.out}: {manifest['written']} published {args.family} problems for {robot.name} (seed {args.seed} "
          f"of split {args.split}); hash {manifest['hash'][:12]}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", default=None, help=f"shipped family: {', '.join(mbm.FAMILIES)}")
    parser.add_argument("--scene", default=None, help="MoveIt PlanningScene YAML of the scene")
    parser.add_argument("--variation", default=None, help="MotionBenchMaker variation YAML")
    parser.add_argument("--queries", default=None, help="MotionBenchMaker queries YAML")
    parser.add_argument("--placement", default=None, help="'x y z yaw_deg' (m, degrees) or a family name")
    parser.add_argument("--start", default="ready", choices=START_MODES,
                        help="goal-only query files: start at the robot's ready pose, or at another goal query")
    parser.add_argument("--problems", type=int, default=None, help="problems to draw (skipped ones are counted)")
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--robot", default="irb140")
    parser.add_argument("--checker", "--backend", dest="backend", default="fast", choices=BACKENDS, help="collision checker")
    parser.add_argument("--processes", type=int, default=None,
                        help="worker processes (default: the machine's cores; at most one per 50 problems)")
    parser.add_argument("--mbm", default=None, metavar="SOURCE",
                        help="published MotionBenchMaker problems (a folder, an archive, or 'published') instead of drawing")
    parser.add_argument("--split", type=int, default=None,
                        help="(--mbm) seed 0: the family's first N problems; seed 1: the rest")
    parser.add_argument("--out", required=True, help="output folder")
    args = parser.parse_args(argv)
    if args.mbm is not None:
        return _published(args)
    if args.problems is None:
        fail("give --problems (how many to draw), or --mbm to write published problems")
    if args.problems < 1 or args.seed < 0 or (args.processes is not None and args.processes < 1):
        fail("--problems and --processes must be at least 1 and --seed non-negative")
    out_dir_or_fail(args.out, "--out")
    if args.family is None:
        missing = [flag for flag, given in (("--scene", args.scene), ("--variation", args.variation),
                                            ("--queries", args.queries)) if not given]
        if missing:
            fail(f"without --family, give --scene, --variation and --queries (missing {', '.join(missing)}); "
                 f"or --family, one of {', '.join(mbm.FAMILIES)}")
    family = args.family or Path(args.scene).stem
    try:
        placement = parse_placement(args.placement) if args.placement else None
        spec = ProblemSpec.for_family(family, placement, args.scene, args.variation, args.queries, args.start)
        robot = Robot.load(args.robot)
        make_checker(robot, backend=args.backend).close()  # a robot the backend cannot take: one sentence now
        writer = ProblemSetWriter(args.out, spec, args.seed, robot.name)
    except (ValueError, SceneFileError, OSError) as exc:
        fail(str(exc))
    todo = [i for i in range(args.problems) if i not in writer.done]
    processes = processes_for(len(todo), args.processes)
    if writer.done:
        print(f"{args.out}: resuming, {args.problems - len(todo)} of {args.problems} problems already drawn")
    t0 = time.perf_counter()
    try:
        with tqdm(total=len(todo), desc=f"problems {family}", unit="problem") as bar:
            for index, result in draw(spec, robot, args.backend, args.seed, todo, processes):
                writer.add(index, result)
                bar.update()
        wall = time.perf_counter() - t0
        if not any(why is None for i, why in writer.done.items() if i < args.problems):
            skipped = Counter(why for i, why in writer.done.items() if i < args.problems)
            writer.discard()
            why = "; ".join(f"{n} {reason}" for reason, n in sorted(skipped.items())) or "no reason recorded"
            fail(f"none of the {args.problems} {family} problems has a valid IK start and goal at placement "
                 f"{spec.placement.text()} (skipped: {why}); nothing written to {args.out}")
        manifest = writer.finish(args.problems)
    except (ValueError, SceneFileError, ProblemSetError, OSError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        kept = len(writer.done)
        print(f"\n{prog()}: interrupted; {kept} of {args.problems} problems drawn are kept in {args.out}: run the "
              "same command again to resume", file=sys.stderr)
        return 130
    reasons = "; ".join(f"{n} {why}" for why, n in manifest["skipped"].items()) or "none"
    print(f"{args.out}: {manifest['written']} of {args.problems} {family} problems with a valid IK start and goal "
          f"({manifest['valid_fraction']:.0%}), placement {spec.placement.text()}; skipped: {reasons}; "
          f"hash {manifest['hash'][:12]}")
    if todo:
        print(f"drew {len(todo)} problems in {wall:.1f} s with {processes} process{'es' if processes > 1 else ''}: "
              f"{len(todo) / wall:.1f} problems/s, {len(todo) / (wall * processes):.1f} per core-second "
              f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0

