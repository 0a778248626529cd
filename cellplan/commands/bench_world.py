"""Collision-checking speed of both backends side by side per standard scene (PyBullet ``World`` and
the compiled ``FastChecker``: single calls, batches, motion checks), and memory growth when building
many random worlds. Prints tables and writes JSON.

    python scripts/bench_world.py [--checks 20000] [--batch 1000] [--motions 500] [--worlds 1000]
                                  [--out out/bench_world.json]
"""

from __future__ import annotations


from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs.collision.benchmarks import bench_backends, bench_world_memory, machine_info


def _table(rows: list[dict], batch: int, total: int) -> str:
    lines = [f"{'scene':<11}{'backend':<8}{'single/s':>11}{f'batch {batch}/s':>14}{f'batch {total}/s':>15}"
             f"{'all threads':>13}{'motions/s':>11}{'states/motion':>15}{'valid':>7}{'differ':>8}"]
    for row in rows:
        big = f"{row['big_batch_per_s']:>15,.0f}" if "big_batch_per_s" in row else f"{'-':>15}"
        threads = f"{row['big_batch_per_s_threads']:>13,.0f}" if "big_batch_per_s_threads" in row else f"{'-':>13}"
        differ = f"{row['disagree_configs']:>8}" if "disagree_configs" in row else f"{'':>8}"
        lines.append(
            f"{row['scene']:<11}{row['backend']:<8}{row['single_per_s']:>11,.0f}{row['batch_per_s']:>14,.0f}{big}{threads}"
            f"{row['motions_per_s']:>11,.0f}{row['states_per_motion']:>15.1f}{row['valid_fraction']:>7.2f}{differ}"
        )
    return "\n".join(lines)


def _ratios(rows: list[dict]) -> str:
    lines = [f"{'scene':<11}{'single':>8}{'batch':>16}{'motions':>9}"]
    for bullet, fast in zip(rows[0::2], rows[1::2]):
        lines.append(
            f"{bullet['scene']:<11}{fast['single_per_s'] / bullet['single_per_s']:>7.1f}x"
            f"{fast['batch_per_s'] / bullet['batch_per_s']:>15.1f}x{fast['motions_per_s'] / bullet['motions_per_s']:>8.1f}x"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checks", type=int, default=20000, help="random configurations per scene")
    parser.add_argument("--batch", type=int, default=1000, help="configurations per is_valid_batch call")
    parser.add_argument("--motions", type=int, default=500, help="motion checks per scene (0.5 rad edges)")
    parser.add_argument("--worlds", type=int, default=1000, help="random worlds to build for the memory check")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/bench_world.json", help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.checks < 1 or args.batch < 1 or args.motions < 1 or args.worlds < 2:
        fail("--checks, --batch and --motions must be at least 1 and --worlds at least 2")
    rows = bench_backends(args.checks, args.batch, args.motions, seed=args.seed)
    print(f"{args.checks} random configurations per scene (single calls with input checks; batches of {args.batch}); "
          f"{args.motions} motions of 0.5 rad at 0.01 rad per joint; rates per second of CPU time, one thread (all threads: wall clock); 'differ': configurations the backends answer "
          "differently")
    print(_table(rows, args.batch, args.checks))
    print("\nfast / bullet")
    print(_ratios(rows))
    memory = bench_world_memory(args.worlds)
    print(
        f"\n{memory['worlds']} random worlds (new World each): {memory['ms_per_world']:.1f} ms each, "
        f"memory growth {memory['growth_mb']:+.1f} MB after the first {memory['warmup']} "
        f"(target: under 20 MB)"
    )
    write_json(args.out, {"machine": machine_info(), "backends": rows, "memory": memory})
    print(f"wrote {args.out}")
    return 0

