"""Every MotionBenchMaker family for the IRB140 in one run: generate a training set (seed 0) and a
held-out test set (seed 1), train a CVAE sampler on the training set, compare every method on the test
set. Prints a table per family and writes OUT/summary.json (and each step's files under OUT/FAMILY).

    python scripts/bench_problem_sets.py --train 100 --test 30 --time 5 --out out/mbm

The same as running make_problems.py, train_sampler.py --problem-set and compare.py --problem-set per
family (the README's commands), with the IK success rate of each set beside the table.

    python scripts/bench_problem_sets.py --holdout bookshelf_small,table_under_pick --train 100 --test 30 --out out/unseen

--holdout: after the per-family runs, each named family in turn is held out: a CVAE and an
experience library are trained on the labelled training sets of every other family of --families and
compared on the held-out family's test set (a family never seen in training; compare.py
--holdout-family). The models and comparison of each held-out family go to OUT/holdout-FAMILY.
"""

from __future__ import annotations

from pathlib import Path

from cellplan.common import Parser, add_labelling_arguments, fail, labelling_or_fail, one_blas_thread, write_json

from envs import BACKENDS, Robot, make_checker
from envs.collision.benchmarks import machine_info
from learning.compare import table
from learning.cvae import train
from learning.dataset import load_dataset
from learning.problem_set_learning import (compare_set, labelling_report, make_set_dataset, make_set_library,
                                           merge_datasets, set_json)
from planners.problem_files import load_problem_set, write_problem_set
from planners.problem_sets import START_MODES, ProblemSpec, generate
from scenes import mbm


def make_sets(family: str, args, robot, checker) -> dict:
    """The family's training (seed 0) and test (seed 1) sets under OUT/FAMILY."""
    spec = ProblemSpec.for_family(family, start=args.start)
    folder = Path(args.out) / family
    sets = {}
    for name, seed, count in (("train", 0, args.train), ("test", 1, args.test)):
        problems, skipped = generate(spec, robot, checker, count, seed, progress=True)
        write_problem_set(folder / name, problems, skipped, spec, seed, count, robot.name)
        sets[name] = load_problem_set(folder / name)
    return sets


def label(sets: dict, where: Path, args, checker) -> Path:
    """Label the training set into ``where`` (--label-* settings) and print what could not be labelled."""
    make_set_dataset(sets["train"], where, checker, object_poses=args.object_poses, planner=args.labelling.planner,
                     time_limit=args.labelling.time_limit, seeds=args.labelling.seeds)
    print(labelling_report(where))
    return where


def run_family(family: str, args, robot, checker, made: dict, labelled: dict) -> dict:
    """The family's sets, labels, models and comparison (its sets and dataset folder also go into
    ``made`` and ``labelled``, for --holdout)."""
    spec = ProblemSpec.for_family(family, start=args.start)
    folder = Path(args.out) / family
    sets = made[family] = make_sets(family, args, robot, checker)
    labelled[family] = label(sets, folder / "model" / "dataset", args, checker)
    dataset = load_dataset(folder / "model" / "dataset")
    trained = train(dataset, robot, epochs=args.epochs, seed=0)
    learned = trained.sampler
    learned.save(folder / "model" / "sampler.pt")
    library = make_set_library(sets["train"], folder / "model" / "dataset", checker)
    library.save(folder / "model" / "library.npz")
    rows, blocked = compare_set(sets["test"], checker, args.time, learned, library=library)
    print(f"\n{family}: IK-valid start and goal {sets['train'].manifest['valid_fraction']:.0%} (train, "
          f"{args.train} drawn), {sets['test'].manifest['valid_fraction']:.0%} (test, {args.test} drawn); "
          f"placement {spec.placement.text()}; trained on {len(dataset.starts)} solved problems "
          f"(CVAE {trained.seconds:.1f} s, retrieval fit {library.fit_report['seconds']:.1f} s)")
    print(table(rows))
    if blocked:
        print(f"the {blocked[0].problems} test problems whose straight segment is blocked:")
        print(table(blocked))
    result = set_json(rows, blocked, sets["test"], {"time": args.time, "train": args.train, "test": args.test,
                                            "epochs": args.epochs, "backend": args.backend,
                                            "object_poses": args.object_poses, "start": args.start})
    result["training_seconds"] = {"cvae": trained.seconds, "retrieval_fit": library.fit_report["seconds"]}
    result["retrieval_fit"] = library.fit_report
    result["train_set"] = {k: sets["train"].manifest[k] for k in ("asked", "written", "skipped", "valid_fraction")}
    result["test_set"] = {k: sets["test"].manifest[k] for k in ("asked", "written", "skipped", "valid_fraction")}
    write_json(str(folder / "compare.json"), result)
    return result


def run_holdout(held: str, families: list[str], sets: dict, datasets: dict, args, robot, checker) -> dict:
    """Train on every family of ``families`` but ``held`` (their labelled ``datasets``), compare on
    ``held``'s test set; files under OUT/holdout-HELD."""
    others = [f for f in families if f != held]
    folder = Path(args.out) / f"holdout-{held}"
    folder.mkdir(parents=True, exist_ok=True)
    trained = train(merge_datasets([load_dataset(datasets[f]) for f in others]), robot, epochs=args.epochs, seed=0)
    trained.sampler.save(folder / "sampler.pt")
    library = make_set_library([sets[f]["train"] for f in others], [datasets[f] for f in others], checker)
    library.save(folder / "library.npz")
    rows, blocked = compare_set(sets[held]["test"], checker, args.time, trained.sampler, library=library,
                                holdout_family=True)
    gate = library.fit_report.get("gate", {})
    print(f"\n{held} held out: trained on {', '.join(others)} ({len(library)} experiences; CVAE {trained.seconds:.1f} s, retrieval fit {library.fit_report['seconds']:.1f} s, gate "
          f"{gate.get('distance', float('inf')):.3g} admitting {gate.get('under_gate_share', 1.0):.0%} of training problems as if unseen)")
    print(table(rows))
    if blocked:
        print(f"the {blocked[0].problems} test problems whose straight segment is blocked:")
        print(table(blocked))
    result = set_json(rows, blocked, sets[held]["test"], {"time": args.time, "train": args.train, "test": args.test,
                                                         "epochs": args.epochs, "backend": args.backend,
                                                         "trained_on": others, "holdout_family": held})
    result["training_seconds"] = {"cvae": trained.seconds, "retrieval_fit": library.fit_report["seconds"]}
    result["retrieval_fit"] = library.fit_report
    result["experiences"] = len(library)
    write_json(str(folder / "compare.json"), result)
    return result


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)  # small batches on a shared machine: one thread is fastest and steadiest
    one_blas_thread()  # and numpy: its idle BLAS threads would slow the next method timed
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--families", default=",".join(mbm.FAMILIES))
    parser.add_argument("--train", type=int, default=100, help="training problems drawn per family (seed 0)")
    parser.add_argument("--test", type=int, default=30, help="test problems drawn per family (seed 1)")
    parser.add_argument("--time", type=float, default=5.0, help="time limit per query, s")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--checker", "--backend", dest="backend", default="fast", choices=BACKENDS)
    parser.add_argument("--start", default="ready", choices=START_MODES,
                        help="goal-only query files: start at the ready pose or at another goal query")
    parser.add_argument("--object-poses", action="store_true",
                        help="the sampler also reads the family's object poses (the ablation; same problem sets)")
    parser.add_argument("--holdout", default=None, metavar="FAMILIES",
                        help="hold each of these families out in turn: train on the other --families, test on it")
    parser.add_argument("--out", default="out/mbm")
    add_labelling_arguments(parser)
    args = parser.parse_args(argv)
    families = [f for f in args.families.split(",") if f]
    held = [f for f in (args.holdout or "").split(",") if f]
    unknown = [f for f in families + held if f not in mbm.FAMILIES]
    if unknown or args.train < 1 or args.test < 1 or not args.time > 0:
        fail(f"families must be among {', '.join(mbm.FAMILIES)} and --train, --test, --time positive")
    if held and (args.object_poses or not set(held) <= set(families) or len(families) < 2):
        fail("--holdout names families of --families (at least two of them) and reads no object poses")
    args.labelling = labelling_or_fail(args)
    robot = Robot.load()
    summary = {"machine": machine_info(), "families": {}, "holdout": {}}
    sets, datasets = {}, {}
    with make_checker(robot, backend=args.backend) as checker:
        for family in families:
            summary["families"][family] = run_family(family, args, robot, checker, sets, datasets)
            write_json(str(Path(args.out) / "summary.json"), summary)
        for family in held:
            summary["holdout"][family] = run_holdout(family, families, sets, datasets, args, robot, checker)
            write_json(str(Path(args.out) / "summary.json"), summary)
    print(f"wrote {Path(args.out) / 'summary.json'}")
    return 0

