"""Adversarial search of the collision contract on both backends: obstacles with random sizes and
orientations put against the robot's rims, sides, end faces and capsules at q = 0 and at random
configurations, presenting box corners, edges and faces, cylinder rims, sides and ends, mesh hulls
and spheres; each backend's flip gap found by bisection and its last valid state judged by exact
signed distances (coal, with a support-function bound: ``envs.collision.exact``); then random
joint-space segments bisected on each backend's self-collision boundary. Prints a table of the
deepest overlap each backend accepts per contact kind, writes JSON, and exits 1 if the fast backend
accepts an overlap deeper than 0.01 mm.

    cellplan search-contract [--probes 600] [--self 100] [--seed 0] [--out out/search_contract.json]
"""

from __future__ import annotations

import sys

import numpy as np

from cellplan.common import Parser, fail, out_json_or_fail, write_json

#: The contract's tolerance (m): the fast backend accepts no overlap deeper than this.
CONTRACT = 1e-5


def _table(findings: list, names: tuple[str, ...]) -> tuple[str, dict]:
    groups: dict[str, list] = {}
    for f in findings:
        groups.setdefault(f.label, []).append(f)
    head = f"{'contact':<44}{'probes':>7}" + "".join(f"{n + ' flip, median':>20}{n + ' deepest':>17}" for n in names)
    lines, summary = [head], {}
    for key in sorted(groups):
        rows = groups[key]
        line = f"{key:<44}{len(rows):>7}"
        summary[key] = {"probes": len(rows)}
        for n in names:
            flips = [f.flips[n] for f in rows if f.flips.get(n) is not None]
            depths = [f.verdicts[n].depth for f in rows if n in f.verdicts]
            median = f"{np.median(flips) * 1000:+.4f} mm" if flips else "-"
            deepest = f"{max(depths) * 1000:.4f} mm" if depths else "-"
            line += f"{median:>20}{deepest:>17}"
            summary[key][n] = {"median_flip_m": float(np.median(flips)) if flips else None,
                               "deepest_accepted_m": max(depths) if depths else None, "judged": len(depths)}
        lines.append(line)
    return "\n".join(lines), summary


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--probes", type=int, default=600, help="obstacle probes (cycling through every contact kind)")
    parser.add_argument("--self", type=int, default=100, dest="self_segments",
                        help="joint-space segments per backend bisected on its self-collision boundary")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/search_contract.json", help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.probes < 0 or args.self_segments < 0 or args.probes + args.self_segments == 0:
        fail("--probes and --self must be at least 0, and one of them positive")
    try:
        import coal  # noqa: F401  (the judge; comes with the test extras through Pinocchio)
    except ImportError:
        fail("coal is not installed: pip install -e '.[test]' (it comes with Pinocchio)")

    from envs.collision.bullet.world import World
    from envs.collision.fast import FastChecker
    from envs.collision.search import search_probes, search_self
    from envs.robot import Robot

    robot = Robot.load()
    rng = np.random.default_rng(args.seed)
    with World(robot) as world, FastChecker(robot) as fast:
        checkers = {"fast": fast, "pybullet": world}
        findings = search_probes(robot, checkers, args.probes, rng)
        findings += search_self(robot, checkers, args.self_segments, rng)
    names = tuple(checkers)
    table, summary = _table(findings, names)
    print(f"{len(findings)} contacts judged (flip: the gap where a backend starts calling the probe valid; "
          f"deepest: the deepest overlap of the file's exact shapes it accepts, an upper bound)")
    print(table)
    worst = {n: max((f.verdicts[n].depth for f in findings if n in f.verdicts), default=0.0) for n in names}
    disagree = max((abs(v.distance - v.bound) for f in findings for v in f.verdicts.values()
                    if np.isfinite(v.distance) and v.distance < 0), default=0.0)
    for n in names:
        print(f"{n}: deepest accepted overlap {worst[n] * 1000:.4f} mm")
    print(f"coal's depth against the support bound, largest difference where coal finds an overlap: "
          f"{disagree * 1000:.6f} mm")
    write_json(args.out, {"seed": args.seed, "probes": args.probes, "self_segments": args.self_segments,
                          "deepest_accepted_m": worst, "coal_support_max_difference_m": disagree,
                          "by_contact": summary, "findings": [f.to_json() for f in findings]})
    print(f"wrote {args.out}")
    if worst["fast"] > CONTRACT:
        print(f"search_contract.py: error: the fast backend accepts an overlap of {worst['fast'] * 1000:.4f} mm "
              f"(the contract allows {CONTRACT * 1000:g} mm)", file=sys.stderr)
        return 1
    return 0

