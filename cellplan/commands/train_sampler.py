"""Train the conditional-VAE sampler on a dataset (made here, or reused when it exists).

    python scripts/train_sampler.py --family shelf --problems 200 --epochs 30 --out models/shelf

Writes DIR/sampler.pt (the model, its config, the robot, the scene encoding and the dataset's hash),
TensorBoard logs in DIR/tb (``tensorboard --logdir DIR/tb``), and uses the dataset in DIR/dataset
unless --dataset names another folder.

    python scripts/train_sampler.py --problem-set problems/box_train --problems 100 --epochs 30 --out models/box

With --problem-set (a make_problems.py folder) the first --problems problems are labelled by RRTConnect
(2 s each; --label-planner, --label-time, --label-seeds) into OUT/dataset, and what could not be labelled
is printed and listed in its dataset.json; test on a set made with another seed (compare.py refuses an
overlap). --problem-set again (sets of other families): one sampler over all of them, each labelled
into OUT/dataset-FAMILY, for a family none of them is (compare.py --holdout-family).
"""

from __future__ import annotations

import sys
from pathlib import Path

from cellplan.common import Parser, add_labelling_arguments, fail, labelling_or_fail, prog

from envs import BACKENDS, Robot, make_checker
from learning.cvae import CVAEConfig, SamplerFileError, train
from learning.dataset import DatasetConfig, DatasetError, load_dataset, make_dataset
from learning.problem_set_learning import labelling_report, make_set_dataset, merge_datasets
from planners.problem_files import ProblemSetError, load_problem_set


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)  # a shared machine: one thread is steadier (and little slower for this model)
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", default=None, help="random scene family (or give --problem-set)")
    parser.add_argument("--problem-set", default=None, metavar="DIR", action="append",
                        help="train on the first --problems problems of this make_problems.py folder (again: "
                             "several families)")
    parser.add_argument("--checker", "--backend", dest="backend", default="fast", choices=BACKENDS, help="collision checker (--problem-set)")
    parser.add_argument("--object-poses", action="store_true",
                        help="(--problem-set) condition on the family's object poses beside the occupancy grid")
    parser.add_argument("--problems", type=int, required=True)
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--dataset", default=None, help="dataset folder (default OUT/dataset)")
    parser.add_argument("--queries", default="blocked", choices=("blocked", "reach-in"),
                        help="blocked: random start/goal with a blocked straight segment; reach-in (shelf): "
                             "flange inside two shelf compartments")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--latent", type=int, default=4)
    parser.add_argument("--workers", type=int, default=None)
    add_labelling_arguments(parser)
    args = parser.parse_args(argv)
    out = Path(args.out)
    folder = Path(args.dataset) if args.dataset else out / "dataset"
    if (args.family is None) == (args.problem_set is None):
        fail("give one of --family or --problem-set")
    labelling = labelling_or_fail(args)
    try:
        if args.problem_set is not None:
            sets = [load_problem_set(f, limit=args.problems) for f in args.problem_set]
            if len(sets) > 1 and (args.dataset or args.object_poses):
                fail("with several --problem-set, each is labelled into OUT/dataset-FAMILY and object poses are "
                     "not read (their objects differ): leave out --dataset and --object-poses")
            if len({s.family for s in sets}) < len(sets):
                fail("give one --problem-set per family")
            folders = [folder] if len(sets) == 1 else [out / f"dataset-{s.family}" for s in sets]
            robot_name = sets[0].manifest["robot"]
            with make_checker(robot_name, backend=args.backend) as checker:
                for problem_set, where in zip(sets, folders):
                    make_set_dataset(problem_set, where, checker, count=args.problems, object_poses=args.object_poses,
                                     planner=labelling.planner, time_limit=labelling.time_limit, seeds=labelling.seeds)
                    print(labelling_report(where))
            dataset = merge_datasets([load_dataset(f) for f in folders])
        else:
            config = DatasetConfig(family=args.family, problems=args.problems, seed=args.seed, queries=args.queries)
            make_dataset(folder, config, workers=args.workers)
            robot_name = config.robot
            dataset = load_dataset(folder)
        result = train(dataset, Robot.load(robot_name), epochs=args.epochs, batch=args.batch, lr=args.lr,
                       config=CVAEConfig(latent=args.latent), seed=args.seed, log_dir=out / "tb")
        result.sampler.save(out / "sampler.pt")
    except (ValueError, DatasetError, SamplerFileError, ProblemSetError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        print(f"\n{prog()}: interrupted; the dataset written so far is kept and no model was saved", file=sys.stderr)
        return 130
    print(f"trained on {len(dataset.states)} states of {len(dataset.starts)} solved problems in "
          f"{result.seconds:.1f} s; final loss {result.losses[-1]:.4f}; wrote {out / 'sampler.pt'}")
    return 0

