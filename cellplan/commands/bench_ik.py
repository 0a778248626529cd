"""Numerical inverse kinematics on random reachable poses: success rate, position and orientation error
and time per pose (``envs.robot.numerical_ik.solve``, damped least squares with random restarts).

    cellplan bench-ik [--robot panda] [--poses 1000] [--restarts 200] [--seed 0] [--out out/bench_ik.json]

The poses are the flange poses (``robot.fk``) of uniform random configurations inside the joint limits,
so every one is reachable; each is solved from random starts only (no hint), seeded per pose. Errors
are measured on the returned configuration with ``robot.fk``: position in metres, orientation as the
angle of the rotation between the poses. Prints a table and writes JSON.
"""

from __future__ import annotations

import math
import platform
import time

import numpy as np

from cellplan.common import MAX_COUNT, Parser, check_range, fail, out_json_or_fail, write_json
from cellplan.common import UserError


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="panda", help="robot name, .toml or .urdf file")
    parser.add_argument("--poses", type=int, default=1000, help="random reachable poses")
    parser.add_argument("--restarts", type=int, default=None, help="attempts per pose (random starts; default numerical_ik.RESTARTS, 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="out/bench_ik.json")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    try:
        check_range(args.poses, "--poses", 1, MAX_COUNT)
        from envs.robot import Robot
        from envs.robot import numerical_ik

        if args.restarts is None:
            args.restarts = numerical_ik.RESTARTS
        check_range(args.restarts, "--restarts", 1, 10_000)

        robot = Robot.load(args.robot)
    except (UserError, ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    rng = np.random.default_rng(args.seed)
    targets = robot.fk(rng.uniform(robot.lower, robot.upper, (args.poses, robot.dof)))
    numerical_ik.solve(robot, targets[0], seed=args.seed)  # load the compiled kernels before timing
    solved, pos, ang, times = 0, [], [], []
    for k, T in enumerate(targets):
        start = time.perf_counter()
        try:
            q = numerical_ik.solve(robot, T, seed=args.seed * 1_000_003 + k, restarts=args.restarts)
        except ValueError:
            times.append(time.perf_counter() - start)
            continue
        times.append(time.perf_counter() - start)
        solved += 1
        got = robot.fk(q)
        pos.append(float(np.linalg.norm(got[:3, 3] - T[:3, 3])))
        cos = (np.trace(got[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        ang.append(math.acos(max(-1.0, min(1.0, cos))))
    summary = {
        "robot": robot.name, "poses": args.poses, "restarts": args.restarts, "seed": args.seed,
        "solved": solved, "success_rate": solved / args.poses,
        "position_error_m": {"median": float(np.median(pos)) if pos else None, "max": max(pos, default=None)},
        "orientation_error_rad": {"median": float(np.median(ang)) if ang else None, "max": max(ang, default=None)},
        "time_s": {"median": float(np.median(times)), "mean": float(np.mean(times)),
                   "p95": float(np.percentile(times, 95)), "max": float(np.max(times))},
        "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
    }
    print(f"numerical IK, robot {robot.name}: {args.poses} random reachable poses, up to {args.restarts} attempts each")
    print(f"{'solved':>12} {'pos err median':>15} {'pos err max':>12} {'ori err max':>12} {'time median':>12} "
          f"{'time p95':>9} {'time max':>9}")
    p, o, t = summary["position_error_m"], summary["orientation_error_rad"], summary["time_s"]
    fmt = lambda v, scale, unit: "-" if v is None else f"{v * scale:.2g} {unit}"  # noqa: E731
    print(f"{solved:>5}/{args.poses:<6} {fmt(p['median'], 1.0, 'm'):>15} {fmt(p['max'], 1.0, 'm'):>12} "
          f"{fmt(o['max'], 1.0, 'rad'):>12} {t['median'] * 1e3:>9.1f} ms {t['p95'] * 1e3:>6.0f} ms {t['max'] * 1e3:>6.0f} ms")
    write_json(args.out, summary)
    print(f"wrote {args.out}")
    return 0
