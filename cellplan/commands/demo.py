"""The whole job on the default scene, end to end: load the `benchmark` cell, plan the thesis' query
(joint 1 from -pi to pi, the other joints at 0), simplify, retime time-optimally under the robot's
limits, re-check the trajectory densely for collision, and write the results:

    out/validPath.csv        the planned path (q1..q6, rad)
    out/trajectory.csv       t, q, qd, qdd, tau every 1 ms
    out/plots/*.png          the thesis' Figures 5.4-5.9
    out/run.gif, out/run_sheet.png   the robot moving in its cell, and a contact sheet of it
    out/scene_<name>.png     a picture of every standard scene
    out/summary.json         the numbers printed at the end

    python scripts/demo.py [--out out] [--planner RRTConnect] [--seed 1] [--time 5] [--checker fast] [--jerk J]

Planning uses the compiled fast collision checker by default (``--checker bullet`` for PyBullet); the
path is verified by PyBullet before it is used, and PyBullet retimes, re-checks and renders it.

With --thesis it reproduces the thesis' retiming experiment instead (section 5.5; planners.thesis):
the full turn of joint 1 over the `table` and a planned path through the `clouded` cell, retimed under
torque limits only, with the six-joint dynamics and the thesis' three-link model, and writes

    out/thesis/fig5_<n>_*.png    Figures 5.4-5.9 and 5.11-5.16, the two models side by side
    out/thesis/sheet_<scene>.png all six figures of a scene on one sheet
    out/thesis/fig5_3_path.png, fig5_10_path.png   the two paths in their cells (six frames each)
    out/thesis/jerk_<cell>.png   joint accelerations and jerks: torque only beside torque + a jerk limit
    out/thesis/summary.json, summary.txt   the measured numbers, and which limit binds on the demo
                                 path in `benchmark` without and with the 6 kg payload

    python scripts/demo.py --thesis [--out out] [--planner RRTConnect] [--seed 1] [--grid 1000]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import imageio.v3 as iio
import numpy as np

from cellplan.common import MAX_COUNT, Parser, UserError, check_range, fail, out_dir_or_fail, write_json

from cellio import atomic_write_text

import scenes
from envs import Robot, World, make_checker
from envs.show import playback
from envs.show.render import render
from planners import check_planner_name, plan
from planners.io import write_path_csv
from planners.retiming import retime_path


def scene_pictures(robot: Robot, out: str, samples: int, seed: int) -> list[dict]:
    """Per standard scene: the share of random configurations that are valid, and a picture."""
    q = np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(samples, robot.dof))
    rows = []
    print(f"{'scene':<12}{'objects':>8}{'valid':>14}  picture")
    for name in scenes.names():
        with World(robot, scenes.load(name)) as world:
            valid = sum(world.is_valid(row) for row in q)
            picture = os.path.join(out, f"scene_{name}.png")
            iio.imwrite(picture, render(world, robot.home, 640, 480))
            rows.append({"scene": name, "objects": len(world.scene), "valid": valid, "samples": samples})
        print(f"{name:<12}{rows[-1]['objects']:>8}{valid:>7}/{samples:<6}  {picture}")
    return rows


def thesis_main(args: argparse.Namespace) -> int:
    """The thesis mode (see the module docstring)."""
    from planners.thesis import (THESIS_JERK, binding_study, binding_text, jerk_record, retime_thesis_jerk,
                                 run_thesis, summary_text, thesis_path, thesis_summary)
    from planners.thesis_figures import contact_sheet, jerk_figure, path_pictures, scene_figures

    out = os.path.join(args.out, "thesis")
    os.makedirs(out, exist_ok=True)
    robot = Robot.load("irb140")
    print("retiming the thesis' paths under torque limits only (no velocity or acceleration limit)")
    try:
        runs = run_thesis(robot, planner=args.planner, seed=args.seed, time_limit=max(args.time, 30.0),
                          grid=args.grid)
    except (RuntimeError, ValueError) as exc:
        fail(str(exc))
    summary = thesis_summary(runs)
    print(summary_text(summary))
    files, jerk_rows = [], []
    for scene, by_model in runs.items():
        files += scene_figures(scene, by_model, out)
        files.append(contact_sheet(scene, by_model, os.path.join(out, f"sheet_{scene}.png")))
        with World(robot, scenes.load(scene)) as world:
            number = "5_3" if scene == "table" else "5_10"
            files.append(path_pictures(world, by_model["six-joint"], os.path.join(out, f"fig{number}_path.png")))
            traj, samples = retime_thesis_jerk(world, by_model["six-joint"])
        jerk_rows.append(jerk_record(by_model["six-joint"], traj, samples))
        files.append(jerk_figure(scene, by_model["six-joint"], traj, samples, os.path.join(out, f"jerk_{scene}.png")))
        r = jerk_rows[-1]
        print(f"{scene}: with a jerk limit of {THESIS_JERK:g} rad/s^3 the six-joint path takes {r['duration_s']:.3f} s "
              f"({r['longer_by']:+.1%}; torque-only peak jerk {r['torque_only_peak_jerk_rad_s3']:.3g} rad/s^3), "
              f"sampled torque {r['worst_torque_ratio']:.4f}x and jerk {r['worst_jerk_ratio']:.4f}x their limits")
    summary["jerk_limited"] = jerk_rows
    print(f"\nwhich limit binds in {args.scene!r} under all the robot's limits (payload 0.08 m past the flange):")
    with World(robot, scenes.load(args.scene)) as world:
        try:
            path = thesis_path(world, planner=args.planner, seed=args.seed, time_limit=max(args.time, 30.0))
        except RuntimeError as exc:
            fail(str(exc))
    rows = binding_study(robot, args.scene, path)
    print(binding_text(rows))
    summary["binding"] = rows
    summary["grid"] = args.grid
    write_json(os.path.join(out, "summary.json"), summary)
    atomic_write_text(os.path.join(out, "summary.txt"), summary_text(summary) + "\n\n" + binding_text(rows) + "\n")
    print(f"wrote {len(files)} figures, summary.json and summary.txt in {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="out", help="output folder")
    parser.add_argument("--scene", default="benchmark")
    parser.add_argument("--planner", default="RRTConnect")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--time", type=float, default=5.0, help="planning time limit, s")
    parser.add_argument("--samples", type=int, default=2000, help="random configurations per scene picture")
    parser.add_argument("--checker", choices=("bullet", "fast"), default="fast",
                        help="collision checker the planner uses (default fast; PyBullet verifies the path)")
    parser.add_argument("--thesis", action="store_true", help="reproduce the thesis' retiming experiment (5.5)")
    parser.add_argument("--grid", type=int, default=1000, help="retiming grid points in --thesis mode")
    parser.add_argument("--jerk", type=float, default=None, metavar="J",
                        help="also limit every joint's jerk to J rad/s^3 (a jerk-limited trajectory; plots/joint_jerks.png)")
    args = parser.parse_args(argv)
    out_dir_or_fail(args.out, "--out")
    try:
        check_range(args.grid, "--grid", 2, MAX_COUNT, " points")
        check_range(args.samples, "--samples", 1, MAX_COUNT)
        check_range(args.time, "--time", 1e-3, 3600.0, " s")
        check_planner_name(args.planner)
    except (UserError, ValueError) as exc:
        fail(str(exc))
    if args.jerk is not None and not (math.isfinite(args.jerk) and args.jerk > 0):
        fail(f"--jerk must be a positive number of rad/s^3, got {args.jerk}")
    if args.thesis:
        return thesis_main(args)
    started = time.perf_counter()
    os.makedirs(args.out, exist_ok=True)
    robot = Robot.load("irb140")
    summary: dict = {"scenes": scene_pictures(robot, args.out, args.samples, args.seed)}

    start, goal = robot.home.copy(), robot.home.copy()
    start[0], goal[0] = -math.pi, math.pi
    try:
        world = World(robot, scenes.load(args.scene))
        checker = world if args.checker == "bullet" else make_checker(robot, world.scene, backend=args.checker)
    except ValueError as exc:
        fail(str(exc))
    with world:
        print(f"\nplanning the thesis' query in {args.scene!r}: joint 1 from -pi to pi "
              f"({args.checker} collision checker, verified by PyBullet)")
        result = plan(checker, start, goal, planner=args.planner, time_limit=args.time, seed=args.seed, verifier=world)
        print(result.report())
        if not result.solved:
            fail(f"{args.planner} found no exact solution in {args.time:g} s; try --time or --seed")
        path_csv = write_path_csv(os.path.join(args.out, "validPath.csv"), result.path)

        print("\nretiming time-optimally under the velocity, acceleration and torque limits"
              + (f" and a jerk limit of {args.jerk:g} rad/s^3" if args.jerk else ""))
        retimed = retime_path(world, result.path, jerk=None if args.jerk is None else [args.jerk] * robot.dof)
        print(retimed.summary())
        if not retimed.collision_free:
            fail("the retimed trajectory collides; re-plan with another --seed")
        traj_csv = retimed.samples.save_csv(os.path.join(args.out, "trajectory.csv"))
        from trajopt.plots import plot_trajectory

        plots = plot_trajectory(retimed.trajectory, os.path.join(args.out, "plots"), samples=retimed.samples)
        # rendered from the sampled trajectory in memory (the CSV above is for the user, not for us)
        clip = playback.render_motion(world, retimed.samples, out=os.path.join(args.out, "run.gif"),
                                      sheet=os.path.join(args.out, "run_sheet.png"), fps=20, size=(480, 360))
        video = [clip.out, clip.sheet]

    t = retimed.trajectory
    summary.update({
        "scene": args.scene, "planner": args.planner, "seed": args.seed, "checker": args.checker,
        "planning_time_s": result.planning_time, "simplify_time_s": result.simplify_time,
        "checks": result.checks, "states_before_simplify": result.states_before_simplify,
        "states_after_simplify": result.states_after_simplify, "path_states": len(result.path),
        "path_length_rad": result.length, "duration_s": t.duration, "solver_status": t.status,
        "solve_time_s": t.solve_time, "grid_points": len(t.s), "active_limits": retimed.active,
        "collision_free": retimed.collision_free, "files": [path_csv, traj_csv, *plots, *video],
        "demo_seconds": time.perf_counter() - started,
    })
    write_json(os.path.join(args.out, "summary.json"), summary)
    print(f"\nsummary: {args.planner} planned in {result.planning_time * 1e3:.1f} ms with {result.checks} checks; "
          f"{len(result.path)} path states; trajectory {t.duration:.3f} s "
          f"(limits active {retimed.active['any']:.0%} of the time); demo took {summary['demo_seconds']:.1f} s")
    print(f"wrote {path_csv}, {traj_csv}, {len(plots)} plots in {os.path.join(args.out, 'plots')}"
          + (f", {', '.join(video)}" if video else ""))
    print(f"open the viewer: .venv/bin/cellplan view --scene {args.scene} {traj_csv}")
    return 0

