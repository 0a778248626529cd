"""Median time to solution of RRTConnect, the uniform lazy roadmap, CVAE+RRTConnect and experience
retrieval against the cost of one validity check, on the blocked test problems of each family.

    python scripts/check_cost.py --bench out/mbm --families box,table_pick --costs 0,1,10,100,1000 \\
        --blocked 12 --time 5 --json out/check_cost.json

--bench is a bench_problem_sets.py output folder (per family FAMILY/test, FAMILY/model/sampler.pt and
FAMILY/model/library.npz). Each cost is the fast backend with that many microseconds of busy wait
added per state checked (``envs.collision.costly``); --bullet adds PyBullet as a real point. Prints a
table, the best learned method's speed-up per point, and writes the JSON and a plot beside it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from cellplan.common import Parser, fail, one_blas_thread, out_json_or_fail, prog, write_json

from envs import Robot
from envs.collision.benchmarks import machine_info
from learning.check_cost import plot, speedups, sweep, text_table
from learning.cvae import LearnedSampler, SamplerFileError
from learning.retrieval import ExperienceLibrary, LibraryFileError
from planners.problem_files import ProblemSetError, load_problem_set


def _costs(text: str) -> list[float]:
    try:
        costs = [float(v) for v in text.split(",") if v]
    except ValueError:
        costs = []
    if not costs or any(not c >= 0 for c in costs):
        fail(f"--costs must be non-negative microseconds separated by commas, got {text!r}")
    return costs


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    one_blas_thread()  # and numpy: its idle BLAS threads would slow the next method timed
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bench", required=True, metavar="DIR", help="a bench_problem_sets.py output folder")
    parser.add_argument("--families", required=True, help="families of DIR, comma-separated")
    parser.add_argument("--costs", default="0,1,10,100,1000", help="added us per check, comma-separated")
    parser.add_argument("--bullet", action="store_true", help="also plan with PyBullet (a real point)")
    parser.add_argument("--problems", type=int, default=None, help="the first N test problems (default all)")
    parser.add_argument("--blocked", type=int, default=None,
                        help="at most N blocked problems per family (the first; default all)")
    parser.add_argument("--time", type=float, default=5.0, help="time limit per query, s")
    parser.add_argument("--json", required=True, help="JSON file to write (the plot goes beside it)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars on stderr")
    args = parser.parse_args(argv)
    costs = _costs(args.costs)
    if any(n is not None and n < 1 for n in (args.problems, args.blocked)) or not args.time > 0:
        fail("--problems and --blocked must be at least 1 and --time positive")
    out_json_or_fail(args.json, "--json")
    records = []
    try:
        for family in [f for f in args.families.split(",") if f]:
            folder = Path(args.bench) / family
            problem_set = load_problem_set(folder / "test")
            robot = Robot.load(problem_set.manifest["robot"])
            learned = LearnedSampler.load(folder / "model" / "sampler.pt", robot)
            library = ExperienceLibrary.load(folder / "model" / "library.npz", robot)
            records += sweep(problem_set, robot, learned, library, costs, args.problems, args.time, args.bullet,
                             progress=not args.quiet, blocked=args.blocked)
    except (ValueError, SamplerFileError, LibraryFileError, ProblemSetError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        print(f"\n{prog()}: interrupted; nothing written to {args.json}", file=sys.stderr)
        return 130
    print(text_table(records))
    gains = speedups(records)
    print("\nbest learned method against RRTConnect and the uniform lazy roadmap (median time ratio, >1 = faster):")
    for g in gains:
        print(f"{g['family']:<18}{g['checker']:<16}{g['measured_us']:>9.1f} us  {g['best_learned']:<22}"
              f"x{g['vs_rrtconnect']:.2f} vs RRTConnect  x{g['vs_lazy_roadmap']:.2f} vs lazy roadmap"
              f"{'' if g['success_at_least'] else '  (lower success)'}")
    settings = {k: getattr(args, k) for k in ("bench", "families", "bullet", "problems", "blocked", "time")}
    settings["costs"] = costs
    write_json(args.json, {"settings": settings, "machine": machine_info(), "records": records, "speedups": gains})
    picture = plot(records, os.path.splitext(args.json)[0] + ".png")
    print(f"wrote {args.json} and {picture}")
    return 0
