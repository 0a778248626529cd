"""Stress the retimer: seeded random planner-like paths retimed with every limit set, each result
sampled at 1 kHz and checked against its limits; prints a table and writes JSON.

    cellplan stress-retime [--count 300] [--seed 0] [--jerk-every 25] [--jerk 200] [--workers 1]
                                    [--limits v+a v+a+tau tau v+a+jerk] [--robot irb140]
                                    [--out out/stress_retime.json]

Paths (2 to 500 states, the family and the count drawn per path): smooth (a spline through random
waypoints, sampled), kinked (straight segments between random waypoints), rests (a kinked path with
repeated states and joints that stay put), and reversals (out and back through the same states, e.g.
home -> pick -> home, with cusps where q'(s) = 0). Limit sets: velocity + acceleration, + torque (the
robot's dynamics), torque only, and + jerk (--jerk rad/s^3 on every joint, only on every --jerk-every-th
path); --limits runs a subset of them. A violation is a sampled |value| / limit above 1.005 (velocity,
acceleration, torque, jerk); a failure is an exception: an explained one names a grid index or a place
on the path (s = ...), anything else is unexplained; a path whose states all coincide is refused as input
(counted apart). Times are of the whole ``trajopt.retime`` call.
"""

from __future__ import annotations

import os
import platform
import signal
import sys
import time

import numpy as np

from cellplan.common import Parser, fail, out_json_or_fail, write_json

from envs import Robot
from trajopt import Limits, retime

FAMILIES = ("smooth", "kinked", "rests", "reversals")
LIMIT_SETS = ("v+a", "v+a+tau", "tau", "v+a+jerk")
TOLERANCE = 1.005


def random_path(robot: Robot, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    """(family, (N, n) states) with N in 2..500."""
    family = FAMILIES[int(rng.integers(len(FAMILIES)))]
    n_states = int(rng.integers(2, 501))
    lo, hi = robot.lower, robot.upper
    mid, half = (lo + hi) / 2, np.minimum((hi - lo) / 2, np.pi) * 0.6
    n_way = int(rng.integers(2, 9))
    way = mid + half * rng.uniform(-1, 1, (n_way, len(lo)))
    if family == "reversals":  # out and back: home -> pick -> home (-> pick ...)
        way = np.vstack([way[:2]] * int(rng.integers(1, 3)) + [way[:1]])
    if family == "smooth" and n_way >= 2:
        from trajopt import Path

        return family, Path(way).q(np.linspace(0.0, 1.0, max(n_states, 2)))
    seg = np.linalg.norm(np.diff(way, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    s = np.union1d(np.linspace(0.0, 1.0, max(n_states - len(way), 2)), u)[:max(n_states, 2)]
    s[-1] = 1.0
    states = np.column_stack([np.interp(s, u, way[:, j]) for j in range(way.shape[1])])
    if family == "rests":
        still = rng.random(len(lo)) < 0.5
        states[:, still] = states[:1, still]  # these joints never move
        rep = rng.integers(0, len(states), size=max(1, len(states) // 20))
        states = np.insert(states, rep, states[rep], axis=0)  # repeated states: zero-length segments
    return family, states


def limit_sets(robot: Robot, jerk: float) -> dict:
    v, a, tau = robot.max_velocity, robot.max_acceleration, robot.max_torque
    return {"v+a": Limits(v, a), "v+a+tau": Limits(v, a, tau), "tau": Limits(torque=tau),
            "v+a+jerk": Limits(v, a, jerk=np.full(robot.dof, jerk))}


def worst(samples, lim: Limits, ID) -> dict:
    """Largest sampled |value| / limit per kind (the side's bound)."""
    out = {}
    tau = ID(samples.q, samples.qd, samples.qdd) if lim.torque is not None else None
    for kind, values, bound in (("velocity", samples.qd, lim.velocity), ("acceleration", samples.qdd, lim.acceleration),
                                ("torque", tau, lim.torque), ("jerk", samples.qddd, lim.jerk)):
        if bound is not None and values is not None:
            out[kind] = float(np.max(np.where(values >= 0, values / bound[1], values / bound[0])))
    return out


def explained(msg: str) -> bool:
    """A failure that names where: a grid index or a place on the path."""
    return "grid index" in msg or "s = " in msg


def refused(msg: str) -> bool:
    """An input the retimer refuses before retiming: a path whose states all coincide (the rests and
    reversals families draw a few: every joint still, or two states out and back)."""
    return msg.startswith("path has zero length")


_ROBOT, _SETS = None, None


def _init(robot_name: str, jerk: float, names: tuple = tuple(LIMIT_SETS)) -> None:
    """A worker's set-up: the robot and limit sets, compiled code loaded. The worker dies quietly when the
    run ends (pool.terminate sends SIGTERM; the command's handler, inherited by the fork, raised in every
    idle worker and printed its traceback) and leaves Ctrl-C to the parent, which reports the paths done."""
    global _ROBOT, _SETS
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _ROBOT = Robot.load(robot_name)
    _SETS = {k: v for k, v in limit_sets(_ROBOT, jerk).items() if k in names}
    home = _ROBOT.home
    for lim in _SETS.values():  # load the compiled code
        retime(np.array([home, home + 0.1, home + 0.3]), lim, _ROBOT.inverse_dynamics)


def one_path(task: tuple[int, int, int]) -> list[dict]:
    """Retime path `i` (its own seed: (seed, i)) with every limit set; one record per run."""
    i, seed, jerk_every = task
    robot, ID = _ROBOT, _ROBOT.inverse_dynamics
    family, states = random_path(robot, np.random.default_rng([seed, i]))
    out = []
    for name, lim in _SETS.items():
        if name == "v+a+jerk" and i % jerk_every:
            continue
        rec = dict(path=i, family=family, states=len(states), limits=name)
        t0 = time.perf_counter()
        try:
            traj = retime(states, lim, ID if lim.torque is not None else None, batched=True)
        except (ValueError, RuntimeError) as exc:
            rec.update(error=str(exc), explained=explained(str(exc)))
            out.append(rec)
            continue
        rec.update(ms=1e3 * (time.perf_counter() - t0), grid=len(traj.s), duration=traj.duration,
                   worst=worst(traj.sample(1e-3, with_torque=False), lim, ID), note=traj.grid_note, solver=traj.solver)
        out.append(rec)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = Parser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=300, help="random paths (the README's run: 10000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jerk-every", type=int, default=25, help="the jerk limit set on every k-th path only")
    ap.add_argument("--jerk", type=float, default=200.0, help="jerk limit of every joint, rad/s^3")
    ap.add_argument("--robot", default="irb140")
    ap.add_argument("--limits", nargs="+", default=list(LIMIT_SETS), choices=LIMIT_SETS, help="the limit sets to run")
    ap.add_argument("--workers", type=int, default=1, help="processes (each path has its own seed: same result)")
    ap.add_argument("--out", default="out/stress_retime.json")
    args = ap.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.count < 1 or args.jerk_every < 1 or args.workers < 1 or not args.jerk > 0:
        fail("--count, --jerk-every and --workers must be >= 1 and --jerk positive")
    try:
        robot = Robot.load(args.robot)
    except (ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    from multiprocessing import Pool

    from tqdm import tqdm

    sets = {k: v for k, v in limit_sets(robot, args.jerk).items() if k in args.limits}
    tasks = [(i, args.seed, args.jerk_every) for i in range(args.count)]
    records, n_done = [], 0
    pool = Pool(args.workers, initializer=_init, initargs=(args.robot, args.jerk, tuple(args.limits)))
    try:  # Ctrl-C stops the run and reports the paths done so far
        for recs in tqdm(pool.imap(one_path, tasks, chunksize=8), total=args.count, desc="stress_retime",
                         unit="path", disable=None):
            records += recs
            n_done += 1
            if n_done % 500 == 0:
                print(f"stress_retime: {n_done} of {args.count} paths", file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        print(f"\nstress_retime: interrupted after {n_done} of {args.count} paths; reporting those", file=sys.stderr)
    finally:
        pool.terminate()
    failures = [r for r in records if "error" in r]
    done = [r for r in records if "error" not in r]
    violations = [r for r in done if max(r["worst"].values()) > TOLERANCE]
    times = {k: [r["ms"] for r in done if r["limits"] == k] for k in sets}
    print(f"robot {robot.name}; {n_done} paths (seed {args.seed}), jerk {args.jerk:g} rad/s^3 on every "
          f"{args.jerk_every}th path; a violation: sampled (1 kHz) |value| / limit > {TOLERANCE}")
    print(f"{'limits':<10}{'runs':>7}{'refused':>8}{'failed':>8}{'unexpl.':>8}{'viol.':>7}{'worst':>8}{'median ms':>11}"
          f"{'p90 ms':>9}{'p99 ms':>9}{'max ms':>9}")
    table = {}
    for name in sets:
        t = np.array(times[name])
        every = [x for x in failures if x["limits"] == name]
        f = [x for x in every if not refused(x["error"])]
        recs = [r for r in done if r["limits"] == name]
        top = max((max(r["worst"].values()) for r in recs), default=float("nan"))
        row = dict(runs=len(t) + len(every), refused=len(every) - len(f), failed=len(f),
                   unexplained=sum(not x["explained"] for x in f),
                   violations=sum(v["limits"] == name for v in violations), worst=top,
                   **{k: float(np.percentile(t, p)) if t.size else float("nan")
                      for k, p in (("median_ms", 50), ("p90_ms", 90), ("p99_ms", 99), ("max_ms", 100))})
        table[name] = row
        print(f"{name:<10}{row['runs']:>7}{row['refused']:>8}{row['failed']:>8}{row['unexplained']:>8}{row['violations']:>7}"
              f"{row['worst']:>8.4f}{row['median_ms']:>11.2f}{row['p90_ms']:>9.2f}{row['p99_ms']:>9.2f}{row['max_ms']:>9.1f}")
    for x in [x for x in failures if not refused(x["error"])][:10]:
        print(f"failed: path {x['path']} ({x['family']}, {x['states']} states), {x['limits']}: {x['error']}")
    fellback = [r for r in done if r.get("solver", "").startswith("clarabel (after")]
    if "v+a+jerk" in sets:
        print(f"jerk runs where the compiled method gave way to the Clarabel reference: {len(fellback)}")
    for x in fellback[:10]:
        print(f"fallback: path {x['path']} ({x['family']}, {x['states']} states): {x['solver']}")
    for v in violations[:10]:
        print(f"violation: path {v['path']} ({v['family']}, {v['states']} states), {v['limits']}: {v['worst']}")
    write_json(args.out, dict(robot=robot.name, count=n_done, asked=args.count, seed=args.seed, jerk=args.jerk,
                              jerk_every=args.jerk_every, tolerance=TOLERANCE, table=table, failures=failures,
                              violations=violations, times_ms=times, jerk_fallbacks=len(fellback),
                              machine=dict(python=platform.python_version(), cpu_count=os.cpu_count(),
                                           platform=platform.platform())))
    print(f"wrote {args.out}")
    return 0

