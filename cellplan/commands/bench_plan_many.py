"""``planners.plan_many`` throughput: random valid start/goal pairs in one cell (fast backend,
RRTConnect, default verification), planned in this process and over 2..N worker processes; prints
queries per second, per process, and the speed-up over one process, and writes JSON.
Logic in ``planners.many``.

    cellplan bench-plan-many [--queries 1000] [--processes 1,2] [--scene benchmark]
                                 [--time 1] [--out out/bench_plan_many.json]
"""

from __future__ import annotations


from cellplan.common import Parser, fail, out_json_or_fail, write_json


def main(argv=None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--queries", type=int, default=1000)
    parser.add_argument("--processes", default="1,2", help="comma-separated process counts (default 1,2)")
    parser.add_argument("--scene", default="benchmark")
    parser.add_argument("--time", type=float, default=1.0, help="time limit per query, s (default 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/bench_plan_many.json")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    try:
        counts = [int(p) for p in args.processes.split(",")]
    except ValueError:
        fail(f"--processes must be comma-separated integers, got {args.processes!r}")
    if args.queries < 1 or not counts or min(counts) < 1:
        fail("--queries and every --processes count must be at least 1")
    import envs
    from planners.many import random_queries, throughput

    try:
        checker = envs.make_checker("irb140", args.scene, backend="fast")
    except (ValueError, OSError, KeyError) as exc:
        fail(" ".join(str(exc).split()))
    with checker:
        starts, goals = random_queries(checker, args.queries, seed=args.seed)
        rows = [throughput(checker, starts, goals, k, seed=args.seed, time_limit=args.time) for k in counts]
    base = rows[0]["per_s"]
    print(f"plan_many: {args.queries} random queries in {args.scene}, RRTConnect, fast backend, {args.time:g} s limit")
    print(f"{'processes':>10}{'solved':>8}{'wall (s)':>10}{'queries/s':>11}{'per process':>13}{'speed-up':>10}")
    for r in rows:
        print(f"{r['processes']:>10}{r['solved']:>8}{r['wall_s']:>10.2f}{r['per_s']:>11.1f}"
              f"{r['per_s_per_process']:>13.1f}{r['per_s'] / base:>9.2f}x")
    write_json(args.out, {"scene": args.scene, "queries": args.queries, "time_limit": args.time, "rows": rows})
    print(f"wrote {args.out}")
    return 0

