"""Evaluate a trained policy deterministically on held-out seeds and write the result as JSON.

    python scripts/evaluate_policy.py --model models/tqc --episodes 100 --seed 1000000 --json out/eval.json
    python scripts/evaluate_policy.py --model models/tqc --env-id cellplan/IRB140ReachObstacles-v1 \\
        --env-kw goal_radius=0.2 --episodes 100 --seed 5 --json out/eval_obstacles.json
    python scripts/evaluate_policy.py --baseline straight --env-id cellplan/IRB140ReachAnywhere-v2 \\
        --episodes 100 --seed 2000000 --json out/straight.json

``--model`` is a training folder of ``scripts/train_policy.py`` (its best model, else its last). The
env is the one trained on (with the trained arguments) unless ``--env-id`` says otherwise; ``--env-kw
key=value`` sets env arguments on top. ``--baseline random|straight`` (with ``--env-id``) evaluates a
uniformly random policy, or the controller that moves the flange straight at the goal, instead.
Episode i is reset with seed S + i. The JSON holds
``success`` (share of episodes ending in success), ``refused`` (share of steps refused for a
collision), ``mean_return``, ``episodes``, and ``clipped``, ``mean_length``, the env id and arguments.
"""

from __future__ import annotations

from pathlib import Path

from cellplan.common import fail, out_json_or_fail, write_json
from cellplan.commands.train_policy import _Parser, _positive_int, env_kw


def main(argv=None) -> int:
    parser = _Parser(description=__doc__.split("\n\n")[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--model", help="a training folder (model.zip / best_model.zip, config.json)")
    which.add_argument("--baseline", choices=("random", "straight"),
                       help="evaluate a baseline on --env-id instead: random actions, or straight at the goal")
    parser.add_argument("--env-id", help="evaluate on this registered id instead of the one trained on")
    parser.add_argument("--env-kw", type=env_kw, action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--episodes", type=_positive_int, required=True)
    parser.add_argument("--seed", type=int, required=True, help="episode i is reset with seed + i")
    parser.add_argument("--json", required=True, help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.json, "--json")
    if args.model is not None and not Path(args.model).is_dir():
        fail(f"--model {args.model}: no such training folder")
    if args.baseline is not None and args.env_id is None:
        fail("--baseline needs --env-id (the env to run it on)")
    from learning.training import TrainingError, evaluate_baseline, evaluate_folder

    try:
        if args.baseline is not None:
            result = evaluate_baseline(args.baseline, args.env_id, args.episodes, args.seed, dict(args.env_kw))
        else:
            result = evaluate_folder(args.model, args.episodes, args.seed, args.env_id, dict(args.env_kw))
    except (TrainingError, ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    result["env_kwargs"] = {k: (repr(v) if not isinstance(v, (int, float, str, bool, type(None), list, dict)) else v)
                            for k, v in result["env_kwargs"].items()}
    write_json(args.json, result)
    print(f"{result['env_id']}: success {result['success']:.2f}, refused {result['refused']:.3f}, mean return "
          f"{result['mean_return']:.2f} over {result['episodes']} episodes; wrote {args.json}")
    return 0

