"""Learned against classical planning on held-out problems of one scene family.

    python scripts/compare.py --family pillars --sampler models/pillars/sampler.pt \\
        [--policy models/policy/model.zip] --problems 20 --seed 1 --time 2 --json out/compare.json

Classical: uniform PRM, BKPIECE1, RRTConnect, BIT*. Learned: CVAE-PRM (lambda = 0.5), CVAE+RRTConnect
(a lazy roadmap over CVAE samples, RRTConnect when it finds no chain), and with --policy (a joint-goal
v0 or position-goal v1 policy): the rollout alone (a path only if it and the straight segment from its
last state onto the goal pass the dense re-check), policy+RRTConnect and policy+PRM (the rollout when
it is a path, else the planner seeded by its states). The same problems for every method, from
scene seeds of the evaluation range.

    python scripts/compare.py --problem-set problems/box_test --sampler models/box/sampler.pt \\
        --problems 50 --time 5 --json out/box.json

On a problem set (make_problems.py): RRTConnect, BIT*, PRM, and with --sampler CVAE-PRM, the lazy
roadmap over uniform samples (uniform+RRTConnect, the ablation) and over CVAE samples (CVAE+RRTConnect,
the learned hybrid), with --library (train_retrieval.py) the uniform lazy roadmap and experience retrieval
(retrieval+RRTConnect); the set must not overlap the sampler's or the library's training set.
Prints a table and writes JSON and a plot (PNG beside the JSON).

    python scripts/compare.py --problem-set problems/small_test --holdout-family \
        --sampler models/others/sampler.pt --library models/others/library.npz --problems 50 --time 2 --json out/unseen.json

--holdout-family: the sampler and library were trained on other families (train_sampler.py and
train_retrieval.py with several --problem-set) and the set's family must be none of them.
"""

from __future__ import annotations

import os
import sys

from cellplan.common import Parser, fail, one_blas_thread, out_json_or_fail, prog, write_json

from envs import BACKENDS, Robot, make_checker
from learning.compare import CLASSICAL, compare, plot, table, to_json
from learning.cvae import LearnedSampler, SamplerFileError
from learning.policy import Policy, PolicyFileError
from learning.problem_set_learning import SET_CLASSICAL, compare_set, set_json
from learning.retrieval import ExperienceLibrary, LibraryFileError
from planners.problem_files import ProblemSetError, load_problem_set


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)  # small batches on a shared machine: one thread is fastest and steadiest
    one_blas_thread()  # and numpy: its idle BLAS threads would slow the next method timed
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", default=None, help="random scene family (or give --problem-set)")
    parser.add_argument("--problem-set", default=None, metavar="DIR",
                        help="a folder from make_problems.py: compare on its first --problems problems")
    parser.add_argument("--checker", "--backend", dest="checker", default="bullet", choices=(*BACKENDS, "both"),
                        help="collision backend; both: every method with each, rows marked [bullet] / [fast]")
    parser.add_argument("--sampler", default=None, help="sampler model (.pt) from train_sampler.py")
    parser.add_argument("--policy", default=None, help="SB3 policy (.zip) from train_policy.py")
    parser.add_argument("--library", default=None,
                        help="(--problem-set) experience library (.npz) from train_retrieval.py")
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--queries", default="blocked", choices=("blocked", "reach-in"),
                        help="blocked: random start/goal with a blocked straight segment; reach-in (shelf): "
                             "flange inside two shelf compartments")
    parser.add_argument("--seed", type=int, default=1, help="held-out problem seed")
    parser.add_argument("--time", type=float, default=2.0, help="time limit per query, s")
    parser.add_argument("--planners", default=None,
                        help=f"classical planners to compare (default {','.join(CLASSICAL)}; "
                             f"with --problem-set {','.join(SET_CLASSICAL)})")
    parser.add_argument("--json", required=True, help="JSON file to write (the plot goes beside it)")
    parser.add_argument("--on-mismatch", choices=("refuse", "warn"), default="refuse",
                        help="a sampler trained on another family or query kind: refuse it (default) or warn and "
                             "compare anyway")
    parser.add_argument("--holdout-family", action="store_true",
                        help="(--problem-set) the sampler and library were trained on other families only: test on "
                             "one they never saw (refused if they saw it)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars on stderr")
    args = parser.parse_args(argv)
    if args.problems < 1 or not args.time > 0:
        fail("--problems must be at least 1 and --time positive")
    if (args.family is None) == (args.problem_set is None):
        fail("give one of --family or --problem-set")
    if (args.library or args.holdout_family) and args.problem_set is None:
        fail("--library and --holdout-family need --problem-set (experience libraries are made from problem sets)")
    out_json_or_fail(args.json, "--json")
    try:
        return _run(args)
    except KeyboardInterrupt:
        newline = "" if args.quiet else "\n"  # end the progress bar's line
        print(f"{newline}{prog()}: interrupted; nothing written to {args.json}", file=sys.stderr)
        return 130


def _run(args) -> int:
    if args.problem_set is not None:
        return compare_on_set(args)
    robot = Robot.load()
    try:
        learned = LearnedSampler.load(args.sampler, robot) if args.sampler else None
        mismatch = learned.mismatch(args.family, args.queries) if learned is not None else None
        if mismatch is not None and args.on_mismatch == "refuse" and learned.family is not None:
            fail(f"{args.sampler}: {mismatch}; train one on them, or pass --on-mismatch warn to compare anyway")
        if mismatch is not None:
            print(f"compare.py: warning: {args.sampler}: {mismatch}; compared anyway", file=sys.stderr)
        policy = Policy(args.policy, robot) if args.policy else None
        rows = []
        for backend in _backends(args.checker):
            found, problems = compare(args.family, args.problems, args.seed, args.time, learned, policy, robot,
                                      classical=_planners(args.planners, CLASSICAL), kind=args.queries,
                                      progress=not args.quiet, allow_mismatch=args.on_mismatch == "warn",
                                      backend=backend)
            rows += _marked(found, backend, args.checker)
    except (ValueError, SamplerFileError, PolicyFileError) as exc:
        fail(str(exc))
    print(table(rows))
    settings = {k: getattr(args, k) for k in ("family", "queries", "sampler", "policy", "problems", "seed", "time",
                                              "checker")}
    if learned is not None:
        settings["sampler_trained_on"] = {"family": learned.family, "queries": learned.queries}
    write_json(args.json, to_json(rows, problems, settings))
    picture = plot(rows, os.path.splitext(args.json)[0] + ".png")
    print(f"wrote {args.json} and {picture}")
    return 0


def _backends(choice: str) -> tuple[str, ...]:
    return tuple(BACKENDS) if choice == "both" else (choice,)


def _marked(rows: list, backend: str, choice: str) -> list:
    """``rows`` with the backend in their method names when both backends are compared."""
    if choice != "both":
        return rows
    for row in rows:
        row.method = f"{row.method} [{backend}]"
        for outcome in row.outcomes:
            outcome.method = row.method
    return rows


def _planners(text: str | None, default: tuple[str, ...]) -> tuple[str, ...]:
    return default if text is None else tuple(p for p in text.split(",") if p)


def compare_on_set(args) -> int:
    """--problem-set: classical planners, and the learned ones with --sampler; a table for the set's family."""
    if args.policy:
        fail("--policy is not supported with --problem-set")
    try:
        problem_set = load_problem_set(args.problem_set)
        robot = Robot.load(problem_set.manifest["robot"])
        learned = LearnedSampler.load(args.sampler, robot) if args.sampler else None
        library = ExperienceLibrary.load(args.library, robot) if args.library else None
        mismatch = learned.mismatch(problem_set.family, "problem-set") if learned is not None else None
        if args.holdout_family:
            mismatch = None  # compare_set refuses a family the models saw
        if mismatch is not None and args.on_mismatch == "refuse" and learned.family is not None:
            fail(f"{args.sampler}: {mismatch}; train one on such a set, or pass --on-mismatch warn to compare anyway")
        if mismatch is not None:
            print(f"compare.py: warning: {args.sampler}: {mismatch}; compared anyway", file=sys.stderr)
        rows, blocked = [], []
        for backend in _backends(args.checker):
            with make_checker(robot, backend=backend) as checker:
                found, found_blocked = compare_set(problem_set, checker, args.time, learned, count=args.problems,
                                                   classical=_planners(args.planners, SET_CLASSICAL),
                                                   library=library, progress=not args.quiet,
                                                   holdout_family=args.holdout_family)
            rows += _marked(found, backend, args.checker)
            blocked += _marked(found_blocked, backend, args.checker)
    except (ValueError, SamplerFileError, ProblemSetError, LibraryFileError) as exc:
        fail(str(exc))
    count = min(args.problems, len(problem_set.problems))
    print(f"{problem_set.family}: {count} problems of {args.problem_set} (seed {problem_set.manifest['seed']}), "
          f"{args.time:g} s each, checker {args.checker}")
    if args.holdout_family:
        seen = sorted({f for m in (learned, library) if m is not None for f in (m.family or "").split("+")})
        print(f"a family never seen in training: the models were trained on {', '.join(seen) or 'nothing'}")
    print(table(rows))
    if blocked:
        print(f"\nthe {blocked[0].problems} of them whose straight segment is blocked:")
        print(table(blocked))
    settings = {"problem_set": args.problem_set, "sampler": args.sampler, "library": args.library, "problems": count, "time": args.time,
                "checker": args.checker, "holdout_family": args.holdout_family}
    write_json(args.json, set_json(rows, blocked, problem_set, settings))
    picture = plot(rows, os.path.splitext(args.json)[0] + ".png")
    print(f"wrote {args.json} and {picture}")
    return 0

