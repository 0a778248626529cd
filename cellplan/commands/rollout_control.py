"""What a policy's rollout does on the held-out problems ``compare.py --policy`` uses, against controls.

    python scripts/rollout_control.py --policy models/shelf/best_model.zip --family shelf --problems 20 \\
        --seed 1 --json out/rollout_control.json

Rows: the policy from each problem's start (what ``compare.py`` rolls out), the policy from the home
pose toward the same goals (the start its training drew), and uniform random actions from the problem's
start in the same env (a control for the straight join onto the goal). Columns: how often the flange
came within the policy's goal tolerance of the goal configuration's flange position (``reached``), how
often the rollout plus the straight joint segment onto the goal passed the dense 0.2 deg re-check (a
path by itself), and the flange's distance to the goal at the start and at the end (medians, m).
"""

from __future__ import annotations


import numpy as np

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs import Robot, make_checker
from learning.compare import held_out_problems
from learning.policy import Policy, PolicyFileError

VARIANTS = ("policy from the start", "policy from home", "random actions from the start")


def measure(policy: Policy, problems: list, robot: Robot, seed: int) -> dict[str, dict]:
    """Per variant: problems tried, reached share, path share, median flange gap (m) before and after."""
    rng = np.random.default_rng(seed)
    runs: dict[str, list] = {name: [] for name in VARIANTS}
    with make_checker(robot) as world:
        for problem in problems:
            scene = problem.scene()
            world.set_scene(scene)
            starts = {VARIANTS[0]: (problem.start, None), VARIANTS[2]: (problem.start, rng)}
            if world.is_valid(robot.home):
                starts[VARIANTS[1]] = (robot.home.astype(float), None)
            for name, (start, actions) in starts.items():
                rollout = policy.rollout(scene, start, problem.goal, random_actions=actions)
                runs[name].append((rollout, _flange_gap(robot, start, problem.goal),
                                   _flange_gap(robot, rollout.states[-1], problem.goal)))
    return {name: _summary(found) for name, found in runs.items()}


def _flange_gap(robot: Robot, q: np.ndarray, goal: np.ndarray) -> float:
    return float(np.linalg.norm(robot.fk(q)[:3, 3] - robot.fk(goal)[:3, 3]))


def _summary(found: list) -> dict:
    if not found:
        return {"problems": 0}
    return {
        "problems": len(found),
        "reached": float(np.mean([r.reached for r, _, _ in found])),
        "path": float(np.mean([r.is_path for r, _, _ in found])),
        "gap_start_median": float(np.median([g for _, g, _ in found])),
        "gap_end_median": float(np.median([g for _, _, g in found])),
    }


def table(rows: dict[str, dict]) -> str:
    """The measurement as a fixed-width text table."""
    lines = [f"{'rollout':<32}{'problems':>9}{'reached':>9}{'path':>7}{'gap start m':>12}{'gap end m':>11}"]
    for name, r in rows.items():
        if r["problems"]:
            lines.append(f"{name:<32}{r['problems']:>9}{r['reached']:>9.0%}{r['path']:>7.0%}"
                         f"{r['gap_start_median']:>12.3f}{r['gap_end_median']:>11.3f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="SB3 policy (.zip) from train_policy.py")
    parser.add_argument("--family", default="shelf", help="random scene family (default shelf)")
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1, help="held-out problem seed (the random actions' too)")
    parser.add_argument("--json", required=True, help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.json, "--json")
    if args.problems < 1:
        fail("--problems must be at least 1")
    robot = Robot.load()
    try:
        policy = Policy(args.policy, robot)
        with make_checker(robot) as world:
            problems = held_out_problems(args.family, args.problems, args.seed, world)
        if not problems:
            fail(f"no blocked problem found in {4 * args.problems} held-out {args.family!r} scenes")
        rows = measure(policy, problems, robot, args.seed)
    except (ValueError, PolicyFileError) as exc:
        fail(str(exc))
    print(table(rows))
    write_json(args.json, {"settings": vars(args), "goal_kind": policy.goal_kind, "rows": rows})
    print(f"wrote {args.json}")
    return 0

