"""Dataset generation with both collision backends, the same problems, in one run: seconds per
problem (drawing the problem, labelling it with the planner, encoding the scene), on one worker.

    python scripts/bench_dataset.py --family shelf --problems 20 --out out/bench_dataset.json
"""

from __future__ import annotations

import tempfile
import time

from cellplan.common import Parser, fail, out_json_or_fail, write_json

import numpy as np

from learning.dataset import DatasetConfig, iter_problems, make_dataset


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", default="shelf")
    parser.add_argument("--problems", type=int, default=20)
    parser.add_argument("--queries", default="blocked", choices=("blocked", "reach-in"))
    parser.add_argument("--out", default=None, help="JSON file to write")
    args = parser.parse_args(argv)
    if args.out:
        out_json_or_fail(args.out, "--out")
    rows, found = {}, {}
    try:
        for checker in ("bullet", "fast"):
            config = DatasetConfig(family=args.family, problems=args.problems, queries=args.queries, checker=checker)
            with tempfile.TemporaryDirectory() as folder:
                make_dataset(folder, config, workers=1, progress=False)  # compiles/warms the backend
            with tempfile.TemporaryDirectory() as folder:
                t0 = time.perf_counter()
                make_dataset(folder, config, workers=1, progress=False)
                seconds = time.perf_counter() - t0
                records = list(iter_problems(folder))
            found[checker] = [(r["found"], np.round(r["start"], 9).tolist()) for r in records]
            rows[checker] = {"seconds": seconds, "per_problem_ms": 1e3 * seconds / args.problems,
                             "solved": sum(bool(r["solved"]) for r in records)}
    except ValueError as exc:
        fail(str(exc))
    same = sum(a == b for a, b in zip(found["bullet"], found["fast"]))
    ratio = rows["bullet"]["seconds"] / rows["fast"]["seconds"]
    print(f"dataset generation, {args.problems} {args.queries} problems of family {args.family!r}, one worker")
    print(f"{'checker':8} {'seconds':>8} {'ms/problem':>11} {'solved':>7}")
    for name, row in rows.items():
        print(f"{name:8} {row['seconds']:8.2f} {row['per_problem_ms']:11.1f} {row['solved']:7d}")
    print(f"fast is {ratio:.1f}x faster; the same problem drawn in {same} of {args.problems} cases")
    if args.out:
        write_json(args.out, {"family": args.family, "problems": args.problems, "queries": args.queries,
                              "backends": rows, "ratio": ratio, "same_problems": same})
    return 0

