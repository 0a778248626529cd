"""How many problems of a MotionBenchMaker family have a valid IK start and goal, per robot placement
(scene frame at x, z in the robot base frame, y = 0, yaw from --yaw): the survey behind the documented
placements (planners.problem_sets.PLACEMENTS), and the first step for a family the kit does not ship.
Prints a table, the best placement with the make-problems command that uses it, and writes JSON.

    python scripts/survey_placements.py --family box --x=-0.2,-0.1,0 --z=-1,-0.9,-0.8 --problems 60 --json out/survey_box.json

A new family: name it and give its MotionBenchMaker files; --label also labels the blocked problems
drawn at the best placement (--label-planner, --label-time, --label-seeds) and reports how many could
be labelled, so a placement that gives problems no planner solves shows before any training:

    python scripts/survey_placements.py --family cage --scene cage/scene_cage.yaml --variation cage/variation_cage.yaml \\
        --queries cage/queries_cage.yaml --x=-0.4,-0.2,0 --z=-0.8,-0.4,0 --problems 30 --label --json out/survey_cage.json
"""

from __future__ import annotations

import itertools
import math

from cellplan.common import Parser, add_labelling_arguments, fail, labelling_or_fail, out_json_or_fail, write_json

from envs import BACKENDS, Robot, make_checker
from planners import plan
from planners.ompl_setup import DEFAULT_RESOLUTION
from planners.problem_sets import PLACEMENTS, Placement, ProblemSpec, generate
from scenes import SceneFileError, mbm


def _floats(text: str, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v]
    except ValueError:
        fail(f"{name} {text!r} must be comma-separated numbers (m)")
    if not all(math.isfinite(v) for v in values):
        fail(f"{name} {text!r} must be finite numbers (m)")
    return values


def label_yield(problems, checker, labelling) -> dict:
    """The blocked problems among ``problems`` (straight segment in collision) and how many the
    labelling planner solves (up to ``labelling.seeds`` runs of ``labelling.time_limit`` s each)."""
    blocked = solved = 0
    unsolved = []
    for problem in problems:
        checker.set_scene(problem.scene)
        if checker.motion_valid(problem.start, problem.goal, DEFAULT_RESOLUTION / math.sqrt(6)):
            continue
        blocked += 1
        for run in range(labelling.seeds):
            result = plan(checker, problem.start, problem.goal, planner=labelling.planner,
                          time_limit=labelling.time_limit, seed=problem.index * 1000 + run)
            if result.solved and result.exact:
                solved += 1
                break
        else:
            unsolved.append(problem.index)
    return {"blocked": blocked, "labelled": solved, "unlabelled": unsolved, "planner": labelling.planner,
            "time_limit": labelling.time_limit, "seeds": labelling.seeds}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", required=True,
                        help=f"a shipped family ({', '.join(mbm.FAMILIES)}) or a new one's name with --scene, --variation, --queries")
    parser.add_argument("--scene", default=None, help="MoveIt PlanningScene YAML of the scene (a new family)")
    parser.add_argument("--variation", default=None, help="MotionBenchMaker variation YAML")
    parser.add_argument("--queries", default=None, help="MotionBenchMaker queries YAML")
    parser.add_argument("--x", default="-0.1,0,0.1,0.2", help="scene x offsets, m")
    parser.add_argument("--z", default="-0.8,-0.6,-0.4,-0.2,0", help="scene z offsets, m")
    parser.add_argument("--yaw", default="0", help="scene headings about the vertical, degrees")
    parser.add_argument("--problems", type=int, default=60)
    parser.add_argument("--seed", type=int, default=100, help="a seed no training or test set uses")
    parser.add_argument("--backend", "--checker", dest="backend", default="bullet", choices=BACKENDS)
    parser.add_argument("--label", action="store_true",
                        help="label the blocked problems drawn at the best placement and report the labelled share")
    add_labelling_arguments(parser)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if args.json is not None:
        out_json_or_fail(args.json, "--json")
    xs, zs, yaws = _floats(args.x, "--x"), _floats(args.z, "--z"), _floats(args.yaw, "--yaw")
    if not xs or not zs or not yaws or args.problems < 1:
        fail("--x, --z and --yaw need at least one value and --problems must be positive")
    labelling = labelling_or_fail(args)
    robot = Robot.load()
    rows = []
    documented = PLACEMENTS.get(args.family)
    print(f"{args.family}: documented placement {documented.text() if documented else 'none (a new family)'}")
    print(f"{'x':>6}{'z':>7}{'yaw':>6}{'valid':>7}  skipped")
    best = None
    try:
        with make_checker(robot, backend=args.backend) as checker:
            for x, z, yaw in itertools.product(xs, zs, yaws):
                spec = ProblemSpec.for_family(args.family, Placement(x, 0.0, z, math.radians(yaw)), args.scene,
                                              args.variation, args.queries)
                problems, skipped = generate(spec, robot, checker, args.problems, args.seed)
                rows.append({"x": x, "z": z, "yaw_deg": yaw, "valid_fraction": len(problems) / args.problems,
                             "skipped": dict(skipped)})
                print(f"{x:>6.2f}{z:>7.2f}{yaw:>6.0f}{len(problems) / args.problems:>7.0%}  {dict(skipped) or ''}")
                if best is None or len(problems) > len(best[1]):
                    best = (spec, problems, rows[-1])
            spec, problems, row = best
            print(f"best placement \"{spec.placement.text()}\": {row['valid_fraction']:.0%} of {args.problems} drawn "
                  "with a valid IK start and goal")
            if args.label and problems:
                row["labelling"] = label_yield(problems, checker, labelling)
                got = row["labelling"]
                print(f"  {got['blocked']} of {len(problems)} blocked; {labelling.planner} ({labelling.seeds} x "
                      f"{labelling.time_limit:g} s) labelled {got['labelled']} of them"
                      + (f"; not labelled: problems {got['unlabelled']}" if got["unlabelled"] else ""))
    except (ValueError, SceneFileError, OSError) as exc:
        fail(str(exc))
    files = "" if documented and not args.scene else f" --scene {spec.scene} --variation {spec.variation} --queries {spec.queries}"
    print(f"make the set: cellplan make-problems --family {args.family}{files} --placement \"{spec.placement.text()}\" "
          "--problems N --seed 0 --out DIR")
    if args.json:
        write_json(args.json, {"family": args.family, "problems": args.problems, "seed": args.seed, "rows": rows,
                               "best": {"placement": spec.placement.text(), **row}})
    return 0
