"""Build an experience library for retrieval planning from a problem set (``learning.retrieval``).

    python scripts/train_retrieval.py --problem-set problems/box_train --problems 200 --out models/box

The first --problems problems are labelled by RRTConnect (2 s each; only those whose straight
segment is blocked) into OUT/dataset, unless --dataset names a folder already labelled from this set
(train_sampler.py's OUT/dataset, say); each solved one becomes an experience (start, goal, object
poses, the path's corners) and the similarity's weights are fitted on them. Writes OUT/library.npz;
compare.py --library uses it (on a set made with another seed). Labelling: --label-planner,
--label-time, --label-seeds; what could not be labelled is printed and listed in the dataset's
dataset.json. --problem-set again (sets of other families, with a --dataset each or none): one library
over all of them for a family none of them is (compare.py --holdout-family): the similarity is then
over start and goal only, and a gate is fitted beyond which a query retrieves nothing.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from cellplan.common import Parser, add_labelling_arguments, fail, labelling_or_fail, out_dir_or_fail, prog

from envs import BACKENDS, make_checker
from learning.dataset import DatasetError
from learning.problem_set_learning import labelling_report, make_set_dataset, make_set_library
from learning.retrieval import NEAREST
from planners.problem_files import ProblemSetError, load_problem_set


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem-set", required=True, metavar="DIR", action="append",
                        help="a make_problems.py folder (again: several families)")
    parser.add_argument("--problems", type=int, required=True, help="use its first N problems")
    parser.add_argument("--dataset", default=None, metavar="DIR", action="append",
                        help="a dataset already labelled from this set, one per --problem-set (default: label into "
                             "OUT/dataset, or OUT/dataset-FAMILY for several sets)")
    parser.add_argument("--checker", "--backend", dest="backend", default="fast", choices=BACKENDS)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bars on stderr")
    add_labelling_arguments(parser)
    args = parser.parse_args(argv)
    if args.problems < 1:
        fail("--problems must be at least 1")
    if args.dataset is not None and len(args.dataset) != len(args.problem_set):
        fail(f"give one --dataset per --problem-set ({len(args.dataset)} for {len(args.problem_set)}), or none")
    out_dir_or_fail(args.out, "--out")
    labelling = labelling_or_fail(args)
    out = Path(args.out)
    try:
        sets = [load_problem_set(f) for f in args.problem_set]
        with make_checker(sets[0].manifest["robot"], backend=args.backend) as checker:
            t0 = time.perf_counter()
            if args.dataset is not None:
                folders = [Path(f) for f in args.dataset]
            else:
                folders = [out / "dataset"] if len(sets) == 1 else [out / f"dataset-{s.family}" for s in sets]
                for problem_set, folder in zip(sets, folders):
                    make_set_dataset(problem_set, folder, checker, count=args.problems, progress=not args.quiet,
                                     planner=labelling.planner, time_limit=labelling.time_limit, seeds=labelling.seeds)
            for folder in folders:
                print(labelling_report(folder))
            labelled = time.perf_counter() - t0
            library = make_set_library(sets, folders, checker, progress=not args.quiet)
        out.mkdir(parents=True, exist_ok=True)
        library.save(out / "library.npz")
    except (ValueError, DatasetError, ProblemSetError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        print(f"\n{prog()}: interrupted; no library was written", file=sys.stderr)
        return 130
    report = library.fit_report
    fitted = (f"on {report['held_out']} held-out training problems one of the {NEAREST} nearest experiences' paths is valid as is for "
              f"{report['nearest_valid_equal_weights']:.0%} with equal weights, {report['nearest_valid_fitted']:.0%} "
              f"fitted; kept {report['kept']}" if report.get("fitted")
              else "weights not fitted (too few problems with both valid and invalid neighbours): equal weights")
    gate = report.get("gate")
    if gate:
        fitted += (f"; gate {gate['distance']:.3g}: as if unseen, {gate['under_gate_share']:.0%} of training problems retrieve "
                   f"(a valid chain for {gate['under_gate_hit_share']:.0%} of them; {gate['other_family_hit_share']:.0%} of all "
                   "with the other families' nearest)")
    print(f"{len(library)} experiences ({library.family}); labelling {labelled:.1f} s, fit {report['seconds']:.1f} s "
          f"on {report['pairs']} pairs ({report['valid_share']:.0%} valid); {fitted}; wrote {out / 'library.npz'}")
    return 0
