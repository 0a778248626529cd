"""Generate a dataset of solved planning problems in random scenes of one family (resumable).

    python scripts/make_dataset.py --family shelf --problems 200 --seed 0 --out data/shelf
    python scripts/make_dataset.py ... --ray            # a local Ray
    python scripts/make_dataset.py ... --ray HOST:6379  # an existing Ray cluster

Each problem: a random scene (scene seeds of the training split, disjoint from compare.py's held-out
ones), a collision-free start and goal whose straight segment is blocked, solved by RRTConnect within
2 s (simplified, at least 20 states). See learning/dataset.py for the file format.
"""

from __future__ import annotations

import sys

from cellplan.common import Parser, fail, out_dir_or_fail, prog

from learning.dataset import DatasetConfig, DatasetError, make_dataset
from learning.problems import LABEL_PLANNER, LABEL_TIME


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", required=True, help="scene family: table, conveyor, shelf, pillars")
    parser.add_argument("--problems", type=int, required=True, help="number of problems")
    parser.add_argument("--queries", default="blocked", choices=("blocked", "reach-in"),
                        help="blocked: random start/goal with a blocked straight segment; reach-in (shelf): "
                             "flange inside two shelf compartments")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (selects the scene-seed range)")
    parser.add_argument("--out", required=True, help="dataset folder (resumed when it exists)")
    parser.add_argument("--planner", default=LABEL_PLANNER, help=f"labelling planner (default {LABEL_PLANNER})")
    parser.add_argument("--time", type=float, default=LABEL_TIME, help=f"budget per problem, s (default {LABEL_TIME})")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    parser.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                        help="run on Ray: a local one, or the cluster at ADDRESS")
    parser.add_argument("--checker", choices=("fast", "bullet"), default="fast",
                        help="collision backend for drawing and labelling the problems (default fast)")
    args = parser.parse_args(argv)
    out_dir_or_fail(args.out, "--out")
    try:
        config = DatasetConfig(family=args.family, problems=args.problems, seed=args.seed, queries=args.queries,
                               planner=args.planner, time_limit=args.time, checker=args.checker)
        if args.workers is not None and args.workers < 1:
            raise ValueError("--workers must be at least 1")
        folder = make_dataset(args.out, config, workers=args.workers, ray_address=args.ray)
    except (ValueError, DatasetError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        print(f"\n{prog()}: interrupted; problems written so far are kept, run the same command to resume",
              file=sys.stderr)
        return 130
    import json

    manifest = json.loads((folder / "dataset.json").read_text())
    print(f"{folder}: {manifest['solved']} of {config.problems} problems solved by {config.planner} "
          f"({config.time_limit:g} s each), training scene seeds {manifest['train_scene_seeds']}, "
          f"hash {manifest['hash'][:12]}, {manifest['seconds']:.1f} s")
    return 0

