"""Retiming speed and quality: trajopt's compiled reachability solver (method "fast") and its SOCP
(Clarabel) beside toppra 0.6, on the same random path, grid and limits, for several grid sizes, with
and without torque limits; the dynamics are the robot file's (``envs.Robot.inverse_dynamics``, compiled
Newton-Euler) for all three. Prints a table and the cost per grid point, writes JSON. A second table times the public call
``trajopt.retime(states, limits, ...)`` from the planner's states (path fit, grid, solve, and the
sampled check and refinement when on) on planner-like paths (50-300 states, kinked: straight segments
between random waypoints; smooth: sampled from a spline), beside its solver stage and toppra on the
same spline and grid.

    cellplan bench-retime [--grids 100 200 500 1000] [--repeat 7] [--robot irb140]
                                   [--torque-scales 1.0 0.3] [--gamma 0.1] [--seed 0] [--waypoints 6]
                                   [--public-states 50 150 300] [--public-grids 200 1000] [--no-solver-table]
                                   [--jerk 50 200] [--jerk-grids 1000] [--jerk-reference-grids 200]
                                   [--out out/bench_retime.json]

With --jerk J ... a third table times the jerk-limited retiming (every joint's jerk limited to J rad/s^3,
velocity and acceleration limits as above, on exactly --jerk-grids points) by the default compiled
interior-point method, and on --jerk-reference-grids also the Clarabel reference (method "jerk-socp"):
its time, re-linearisations and iterations, its gap to the optimum without a jerk limit, and the worst
sampled ratios, beside COPP's published 312 ms (7 joints, 1,000 intervals).

Times are medians over --repeat runs ("best": the fastest of them, for the fast method) of the whole call (path dynamics, problem build, solve; for toppra:
constraint set-up, TOPP-RA and its ConstAccel parametrisation, with the robot's dynamics called per
point as toppra's JointTorqueConstraint does). Both trajopt methods solve on exactly the given grid
(refine=False), so all three see the same discretisation points. "socp gamma" is the time-energy
SOCP (gamma > 0). Violations: worst ratio |x| / limit over the trajectory sampled every 1 ms (torques
recomputed from the sampled q, qd, qdd); 1.000 = at the limit.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import time

import numpy as np

from cellplan.common import Parser, fail, out_json_or_fail, write_json

import trajopt
from envs import Robot
from trajopt import Limits, Path, retime
from trajopt.crosscheck import toppra_retime


def random_states(robot: Robot, k: int, seed: int) -> np.ndarray:
    """k random states in the middle 60% of each joint's range (at most +-0.6 pi around its centre)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    mid, half = (lo + hi) / 2, np.minimum((hi - lo) / 2, np.pi) * 0.6
    return mid + half * rng.uniform(-1, 1, (k, len(lo)))


def violations(samples, lim: Limits, inverse_dynamics) -> dict:
    out = {"velocity": float(np.max(np.abs(samples.qd) / lim.velocity[1])),
           "acceleration": float(np.max(np.abs(samples.qdd) / lim.acceleration[1]))}
    if lim.torque is not None:
        tau = inverse_dynamics(samples.q, samples.qd, samples.qdd)
        out["torque"] = float(np.max(np.abs(tau) / lim.torque[1]))
    return out


def median_ms(fn, repeat: int, best: bool = False):
    """(median wall time in ms over `repeat` calls, [the fastest call in ms,] the last result)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    if best:
        return 1e3 * statistics.median(times), 1e3 * min(times), out
    return 1e3 * statistics.median(times), out


def toppra_samples(jt, dt=1e-3):
    t = np.append(np.arange(0.0, jt.duration, dt), jt.duration)
    return trajopt.Samples(t=t, q=jt(t), qd=jt(t, 1), qdd=jt(t, 2))


def one_row(path, lim, ID, grid, torque, gamma, repeat) -> dict:
    """Time the three solvers (and the time-energy SOCP) on one grid and limit set."""
    idf = ID if torque else None
    common = dict(grid=grid, refine=False, batched=True)
    fast_ms, fast_best, fast = median_ms(lambda: retime(path, lim, idf, method="fast", **common), repeat, best=True)
    socp_ms, socp = median_ms(lambda: retime(path, lim, idf, method="socp", **common), repeat)
    top_ms, jt = median_ms(lambda: toppra_retime(path, lim, grid, idf), repeat)
    row = dict(points=len(grid), torque=torque, fast_ms=fast_ms, fast_best_ms=fast_best,
               fast_solve_ms=1e3 * fast.solve_time,
               socp_ms=socp_ms, socp_iterations=socp.iterations, socp_status=socp.status, toppra_ms=top_ms,
               fast_duration=fast.duration, socp_duration=socp.duration,
               fast_violation=violations(fast.sample(1e-3, with_torque=False), lim, ID),
               socp_violation=violations(socp.sample(1e-3, with_torque=False), lim, ID))
    row["speedup_vs_toppra"] = top_ms / fast_ms
    row["fast_vs_socp_duration"] = fast.duration / socp.duration - 1.0
    if torque and gamma > 0:
        row["socp_gamma_ms"], _ = median_ms(lambda: retime(path, lim, ID, gamma=gamma, **common), repeat)
    if jt is not None:
        row.update(toppra_duration=float(jt.duration), toppra_violation=violations(toppra_samples(jt), lim, ID))
    else:
        row.update(toppra_duration=None, toppra_violation=None)
    return row


def planner_like(robot: Robot, states: int, kind: str, seed: int) -> np.ndarray:
    """A planner-like path of `states` states: "kinked" runs straight between 6 random waypoints (states
    spread by length, corners at the waypoints), "smooth" samples a spline through them."""
    way = random_states(robot, 6, seed)
    if kind == "smooth":
        return Path(way).q(np.linspace(0.0, 1.0, states))
    seg = np.linalg.norm(np.diff(way, axis=0), axis=1)
    u = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    s = np.union1d(np.linspace(0.0, 1.0, states - len(way) + 2), u)
    return np.column_stack([np.interp(s, u, way[:, j]) for j in range(way.shape[1])])


def public_row(robot: Robot, n_states: int, kind: str, N: int, torque: bool, repeat: int, seed: int) -> dict:
    """Time the public call (no refinement, and the default refinement) on one planner-like path, beside
    its solver stage and toppra on the same spline and grid."""
    states = planner_like(robot, n_states, kind, seed)
    ID = robot.inverse_dynamics if torque else None
    lim = Limits(velocity=robot.max_velocity, acceleration=robot.max_acceleration,
                 torque=robot.max_torque if torque else None)
    plain_ms, plain_best, traj = median_ms(lambda: retime(states, lim, ID, grid=N, refine=False), repeat, best=True)
    ref_ms, ref_best, refined = median_ms(lambda: retime(states, lim, ID, grid=N), repeat, best=True)
    top_ms, top_best, jt = median_ms(lambda: toppra_retime(traj.path, lim, traj.s, ID), repeat, best=True)
    return dict(states=n_states, path=kind, N=N, limits="v+a+tau" if torque else "v+a", public_ms=plain_ms,
                public_best_ms=plain_best, refined_ms=ref_ms, refined_best_ms=ref_best,
                refined_points=len(refined.s), solver_ms=1e3 * traj.solve_time, toppra_ms=top_ms, toppra_best_ms=top_best,
                toppra_over_public=top_ms / plain_ms, refined_over_public=ref_ms / plain_ms,
                duration=traj.duration, refined_duration=refined.duration,
                toppra_duration=None if jt is None else float(jt.duration),
                violation=violations(refined.sample(1e-3, with_torque=False), lim, robot.inverse_dynamics))


#: COPP's published jerk-limited SOCP (TOPP3-SOCP, Rust + Clarabel, 7 joints, 1,000 intervals; field-anchors.md)
COPP_JERK_MS = 312.0


def jerk_row(path, robot: Robot, J: float, N: int, repeat: int, method: str = "jerk") -> dict:
    """Time the jerk-limited retiming (`method`: "jerk", the compiled interior point, or "jerk-socp",
    the Clarabel reference) on exactly N points (refine=False) and check it at 1 kHz."""
    lim = Limits(velocity=robot.max_velocity, acceleration=robot.max_acceleration, jerk=np.full(robot.dof, J))
    grid = trajopt.make_grid(N, path.knots)
    ms, best, traj = median_ms(lambda: retime(path, lim, grid=grid, refine=False, method=method), repeat, best=True)
    sm = traj.sample(1e-3, with_torque=False)
    worst = violations(sm, lim, robot.inverse_dynamics)
    worst["jerk"] = float(np.max(np.abs(sm.qddd) / J))
    return dict(jerk=J, N=N, method=method, solver=traj.solver, ms=ms, best_ms=best, rounds=traj.jerk.rounds,
                iterations=traj.iterations, solver_ms=1e3 * traj.solve_time, duration=traj.duration,
                lower_bound=traj.jerk.lower_bound, gap=traj.optimality_gap, history=traj.jerk.history,
                status=traj.status, violation=worst)


def slopes(rows: list[dict]) -> dict:
    """Least-squares line fast_ms = a + b * points per (limit set, torque scale): b in ms per 1000 points."""
    out = {}
    for key in sorted({(r["limits"], r["torque_scale"]) for r in rows}):
        sel = [r for r in rows if (r["limits"], r["torque_scale"]) == key]
        if len(sel) < 2:
            continue
        x = np.array([r["points"] for r in sel], float)
        for name in ("fast_ms", "fast_best_ms", "socp_ms", "toppra_ms"):
            y = np.array([r[name] for r in sel])
            b, a = np.polyfit(x, y, 1)
            fit = a + b * x
            r2 = 1 - np.sum((y - fit) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300)
            out[f"{key[0]} x{key[1]:g} {name}"] = dict(ms_per_1000_points=1e3 * b, intercept_ms=a, r2=r2)
    return out


def fmt(v):
    return "/".join(f"{v[k]:.3f}" for k in ("velocity", "acceleration", "torque") if k in v) if v else "failed"


def main(argv: list[str] | None = None) -> int:
    ap = Parser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grids", type=int, nargs="+", default=[100, 200, 500, 1000])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--robot", default="irb140")
    ap.add_argument("--torque-scales", type=float, nargs="+", default=[1.0, 0.3],
                    help="multiply the robot's torque limits (its estimates are rarely reached on free paths)")
    ap.add_argument("--gamma", type=float, default=0.1, help="time-energy weight for the 'socp gamma' column; 0: skip")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--waypoints", type=int, default=6)
    ap.add_argument("--public-states", type=int, nargs="*", default=[50, 150, 300],
                    help="states of the planner-like paths of the public-call table (none: skip it)")
    ap.add_argument("--public-grids", type=int, nargs="+", default=[200, 1000])
    ap.add_argument("--no-solver-table", action="store_true", help="only the public-call table")
    ap.add_argument("--jerk", type=float, nargs="*", default=[], help="jerk limits (rad/s^3) of the jerk table")
    ap.add_argument("--jerk-grids", type=int, nargs="+", default=[1000])
    ap.add_argument("--jerk-reference-grids", type=int, nargs="*", default=[200],
                    help="grids on which the jerk table also times the Clarabel reference (method jerk-socp)")
    ap.add_argument("--out", default="out/bench_retime.json")
    args = ap.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.repeat < 1 or not min(args.torque_scales) > 0 or not (math.isfinite(args.gamma) and args.gamma >= 0):
        fail("--repeat must be >= 1, every --torque-scales value positive and --gamma >= 0")
    import toppra as ta

    ta.setup_logging("WARNING")
    try:
        robot = Robot.load(args.robot)
    except (ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    ID = robot.inverse_dynamics
    path = Path(random_states(robot, args.waypoints, args.seed))
    try:
        grids = {N: trajopt.make_grid(N, path.knots) for N in args.grids}
    except ValueError as exc:
        fail(str(exc))
    retime(path, Limits(velocity=robot.max_velocity), grid=grids[args.grids[0]], refine=False)  # compile once
    print(f"robot {robot.name} (dynamics: envs.Robot.inverse_dynamics, compiled RNEA); path: {len(path.states)} "
          f"states, {path.length:.3f} rad, spline deviation {path.max_deviation:.3f} rad; median of {args.repeat}")
    print(f"{'N':>5} {'limits':<8}{'tau x':>6}{'fast ms':>9}{'best':>7}{'socp ms':>9}{'toppra ms':>10}{'speedup':>8}"
          f"{'gamma ms':>9}{'T fast':>9}{'T socp':>9}{'T toppra':>9}{'dT fast':>9}  worst v/a/tau fast | toppra")
    rows = []
    for scale in [] if args.no_solver_table else args.torque_scales:
        lim_va = Limits(velocity=robot.max_velocity, acceleration=robot.max_acceleration)
        lim_all = Limits(velocity=robot.max_velocity, acceleration=robot.max_acceleration,
                         torque=robot.max_torque * scale)
        for N in args.grids:
            for torque in ((False, True) if scale == args.torque_scales[0] else (True,)):
                row = one_row(path, lim_all if torque else lim_va, ID, grids[N], torque, args.gamma, args.repeat)
                row.update(N=N, limits="v+a+tau" if torque else "v+a", torque_scale=scale)
                rows.append(row)
                print(f"{N:>5} {row['limits']:<8}{scale:>6g}{row['fast_ms']:>9.3f}{row['fast_best_ms']:>7.3f}"
                      f"{row['socp_ms']:>9.2f}"
                      f"{row['toppra_ms']:>10.2f}{row['speedup_vs_toppra']:>8.1f}"
                      f"{row.get('socp_gamma_ms', float('nan')):>9.2f}{row['fast_duration']:>9.4f}"
                      f"{row['socp_duration']:>9.4f}{(row['toppra_duration'] or float('nan')):>9.4f}"
                      f"{row['fast_vs_socp_duration']:>+9.1e}  {fmt(row['fast_violation'])} | "
                      f"{fmt(row['toppra_violation'])}", flush=True)
    lines = slopes(rows)
    for name, fit in lines.items():
        print(f"cost per grid point, {name}: {fit['ms_per_1000_points']:.3f} ms per 1000 points "
              f"+ {fit['intercept_ms']:.3f} ms (r^2 {fit['r2']:.4f})")
    public = []
    if args.public_states:
        print(f"\nthe public call trajopt.retime(states, limits, grid=N) from the planner's states, median of {args.repeat} "
              f"(best); refined: the default refine=True; toppra on the same spline and grid")
        print(f"{'states':>6} {'path':<7}{'N':>5} {'limits':<8}{'public ms':>10}{'best':>7}{'solver':>8}{'refined':>9}"
              f"{'best':>7}{'points':>7}{'toppra':>8}{'toppra/pub':>11}{'ref/pub':>8}  worst v/a/tau (refined)")
    for n_states in args.public_states:
        for kind in ("smooth", "kinked"):
            for N in args.public_grids:
                if N < n_states + 2 * trajopt.grid.END_LEVELS:
                    continue  # a grid must hold the path's states (trajopt.make_grid)
                for torque in (False, True):
                    row = public_row(robot, n_states, kind, N, torque, args.repeat, args.seed)
                    public.append(row)
                    print(f"{n_states:>6} {kind:<7}{N:>5} {row['limits']:<8}{row['public_ms']:>10.3f}"
                          f"{row['public_best_ms']:>7.3f}{row['solver_ms']:>8.3f}{row['refined_ms']:>9.3f}"
                          f"{row['refined_best_ms']:>7.3f}{row['refined_points']:>7}{row['toppra_ms']:>8.2f}"
                          f"{row['toppra_over_public']:>11.1f}{row['refined_over_public']:>8.2f}  {fmt(row['violation'])}",
                          flush=True)
    jerk = []
    if args.jerk:
        print(f"\njerk-limited retiming on the same path ({robot.dof} joints), v + a + jerk, median of {args.repeat} "
              f"(best); COPP's published TOPP3-SOCP: {COPP_JERK_MS:g} ms (7 joints, 1,000 intervals)")
        print(f"{'J':>6}{'N':>6} {'method':<10}{'ms':>10}{'best':>10}{'relin':>7}{'iters':>7}{'T s':>9}{'T no-jerk':>10}"
              f"{'gap':>8}  worst v/a/jerk")
    for J in args.jerk:
        for N in sorted(set(args.jerk_grids) | set(args.jerk_reference_grids)):
            for method in ("jerk", "jerk-socp") if N in args.jerk_reference_grids else ("jerk",):
                if method == "jerk" and N not in args.jerk_grids:
                    continue
                row = jerk_row(path, robot, J, N, args.repeat, method)
                jerk.append(row)
                w = row["violation"]
                print(f"{J:>6g}{N:>6} {method:<10}{row['ms']:>10.1f}{row['best_ms']:>10.1f}{row['rounds']:>7}"
                      f"{row['iterations']:>7}{row['duration']:>9.4f}{row['lower_bound']:>10.4f}{row['gap']:>8.2%}  "
                      f"{w['velocity']:.4f}/{w['acceleration']:.4f}/{w['jerk']:.4f}", flush=True)
    write_json(args.out, dict(
        robot=robot.name, dynamics="envs.Robot.inverse_dynamics (compiled recursive Newton-Euler)",
        seed=args.seed, waypoints=args.waypoints, repeat=args.repeat, gamma=args.gamma,
        path_length_rad=path.length, spline_max_deviation_rad=path.max_deviation,
        toppra="0.6 TOPPRA, ParametrizeConstAccel, default constraint discretisation, same grid and spline",
        machine=dict(python=platform.python_version(), cpu_count=os.cpu_count(), platform=platform.platform()),
        rows=rows, slopes=lines, public=public, jerk=jerk, copp_jerk_published_ms=COPP_JERK_MS,
    ))
    print(f"wrote {args.out}")
    return 0

