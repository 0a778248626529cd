"""The race of a from-anywhere policy with planning on the same held-out position-goal queries.

    python scripts/race.py --policy models/anywhere/best_model.zip --cells benchmark --queries 100 \\
        --seed 2000000 --json out/race_benchmark.json
    python scripts/race.py --policy models/anywhere-shelf/best_model.zip --cells shelf --queries 100 \\
        --seed 2000000 --json out/race_shelf.json

Query i is the policy's own task reset with seed S + i (random start, goal position anywhere; in the
``benchmark`` cell or a new random shelf cell). Rows: the policy alone, the policy seeding RRTConnect,
and RRTConnect to the analytic IK's branch nearest the start (``learning.race`` says how each is
timed). Columns: success (a motion that passed the dense 0.2 deg re-check, and PyBullet's too), time to
that motion (median, p95; s), joint-space length (rad), the trajectory's duration after retiming under
the robot's default limits (s) and the flange's distance to the goal position at the end (mm), medians
over each method's successes. ``--json`` holds every query and outcome and the head-to-head counts.
"""

from __future__ import annotations

from cellplan.common import Parser, fail, out_json_or_fail, write_json


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, help="a position-goal SB3 policy (.zip) from train-policy")
    parser.add_argument("--cells", choices=("benchmark", "shelf"), required=True,
                        help="the benchmark cell, or a new random shelf cell per query")
    parser.add_argument("--queries", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2_000_000, help="query i is the env reset with seed + i")
    parser.add_argument("--time", type=float, default=2.0, help="planning time limit per query (s)")
    parser.add_argument("--checker", choices=("fast", "bullet"), default="fast",
                        help="collision backend of every method (PyBullet re-verifies every motion either way)")
    parser.add_argument("--json", required=True, help="JSON file to write")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    out_json_or_fail(args.json, "--json")
    if args.queries < 1:
        fail(f"--queries must be at least 1, got {args.queries}")
    if not args.time > 0:
        fail(f"--time must be positive, got {args.time}")
    import torch

    from envs import Robot
    from learning.policy import Policy, PolicyFileError
    from learning.race import head_to_head, race, table, to_json

    torch.set_num_threads(1)
    try:
        policy = Policy(args.policy, Robot.load())
        rows, queries = race(policy, args.cells, args.queries, args.seed, args.time, backend=args.checker,
                             progress=not args.quiet)
    except (ValueError, PolicyFileError) as exc:
        fail(str(exc))
    print(table(rows))
    h = head_to_head(rows)
    if h["both_solved"]:
        print(f"both the policy and RRTConnect solved {h['both_solved']}: the policy faster in {h['faster']:.0%}, "
              f"shorter in joint space in {h['shorter']:.0%}; both retimed {h['both_retimed']}"
              + (f": the policy's trajectory quicker in {h['quicker_trajectory']:.0%}" if h["both_retimed"] else ""))
    print(f"only the policy solved {h['only_policy alone']}, only RRTConnect {h['only_RRTConnect']}")
    write_json(args.json, to_json(rows, queries, vars(args)))
    print(f"wrote {args.json}")
    return 0
