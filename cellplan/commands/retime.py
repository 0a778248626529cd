"""Retime a planned path (validPath.csv) into a time-optimal trajectory under the robot's velocity,
acceleration and torque limits: the second half of the thesis' framework.

    python scripts/retime.py out/validPath.csv --out out/trajectory.csv --plots out/plots \\
        [--scene benchmark] [--gamma 0.0] [--scale 1.0] [--grid N] [--method auto] [--payload 0] [--robot irb140]
        [--jerk J [J ...]]

The spline through the path is re-checked for collision in --scene (the planner only checked the
straight segments) and refined until it is collision-free; without --scene only self-collision and the
joint limits are checked, and the output says so. Time-optimal retiming (--gamma 0) uses the compiled
reachability solver, --gamma > 0 the SOCP; the torques come from the robot file's own dynamics. The grid
(automatic, or --grid points with every path state among them) is refined until the sampled trajectory
meets its limits within 0.5%; the output says which grid was used and why. The trajectory CSV has the columns
t, q1..qn, qd1..qdn, qdd1..qddn, tau1..taun (s, rad, rad/s, rad/s^2, N m; with --jerk also qddd1..qdddn,
rad/s^3; n = the robot's joints: 6 for
the IRB140, 7 for the Panda, whose velocity and effort limits come from its URDF and acceleration limits
from the robot.toml beside it), sampled every --dt s.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from cellplan.common import Parser, fail

import scenes
from envs import Robot, World
from cellplan.common import MAX_COUNT, UserError, check_out_dir, check_out_file, check_range, progress_line, prog
from planners.io import read_path_csv
from planners.retiming import retime_path


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("path", help="path CSV (header q1..qn, radians)")
    parser.add_argument("--out", required=True, help="trajectory CSV to write")
    parser.add_argument("--plots", default=None, help="folder for the Figures 5.4-5.9 plots (PNG)")
    parser.add_argument("--scene", default=None, help="scene to re-check the spline in (name or file)")
    parser.add_argument("--robot", default="irb140", help="robot name, TOML or URDF path (default irb140)")
    parser.add_argument("--gamma", type=float, default=0.0, help="time-energy weight (thesis (5.14)); 0 = time-optimal")
    parser.add_argument("--scale", type=float, default=1.0, help="velocity-limit scale in (0, 1]")
    parser.add_argument("--grid", type=int, default=None,
                        help="grid points, every path state among them (default: automatic, from the path)")
    parser.add_argument("--jerk", type=float, nargs="+", default=None, metavar="J",
                        help="jerk limit, rad/s^3: one value for every joint or one per joint (a jerk-limited trajectory)")
    parser.add_argument("--method", choices=["auto", "fast", "socp", "jerk", "jerk-socp"], default="auto",
                        help="solver: auto = fast (reachability) for gamma 0, else socp; with --jerk: jerk (compiled interior point) for gamma 0, else jerk-socp (Clarabel)")
    parser.add_argument("--payload", type=float, default=0.0, help="payload mass, kg, 0.08 m past the flange (ABB's load diagram)")
    parser.add_argument("--no-torque", action="store_true", help="velocity and acceleration limits only")
    parser.add_argument("--dt", type=float, default=1e-3, help="sampling period of the CSV, s")
    parser.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    args = parser.parse_args(argv)
    try:
        return _retime(args)
    except KeyboardInterrupt:
        print(f"\n{prog()}: interrupted; nothing written to {args.out}", file=sys.stderr)
        return 130


def _retime(args: argparse.Namespace) -> int:
    try:
        check_out_file(args.out, "--out", example="trajectory.csv")
        if args.plots and os.path.exists(args.plots) and not os.path.isdir(args.plots):
            raise UserError(f"--plots {args.plots} is a file; name a folder for the plots")
        if args.plots:
            check_out_dir(args.plots, "--plots")
        if args.grid is not None:
            check_range(args.grid, "--grid", 2, MAX_COUNT, " points")
        if not (math.isfinite(args.scale) and args.scale >= 0.01):  # above 1: the library's own sentence
            raise UserError(f"--scale must be between 0.01 and 1, got {args.scale:g}")
        check_range(args.dt, "--dt", 1e-4, 1.0, " s")
        check_range(args.gamma, "--gamma", 0.0, 1e6)
        robot = Robot.load(args.robot).with_payload(args.payload)
        states = read_path_csv(args.path, n=robot.dof)
        jerk = None
        if args.jerk is not None:
            if len(args.jerk) not in (1, robot.dof):
                raise UserError(f"--jerk takes one value or {robot.dof} (one per joint), got {len(args.jerk)}")
            jerk = np.broadcast_to(np.asarray(args.jerk, dtype=float), (robot.dof,))
        scene = scenes.load(args.scene) if args.scene else scenes.Scene("empty", ())
        with World(robot, scene) as world:
            where = f"in scene {scene.name!r}" if args.scene else "(no cell given)"
            with progress_line(f"{prog()}: retiming {len(states)} states {where}", None, enabled=not args.quiet):
                result = retime_path(world, states, gamma=args.gamma, velocity_scale=args.scale, grid=args.grid,
                                     torque=not args.no_torque, dt=args.dt, method=args.method, jerk=jerk)
            if not result.collision_free:
                fail(f"the retimed trajectory collides in scene {scene.name!r}; re-plan with a finer resolution")
            plots = []
            if args.plots:  # the plots first: a failure there leaves no trajectory behind
                from trajopt.plots import plot_trajectory

                plots = plot_trajectory(result.trajectory, args.plots, samples=result.samples)
            result.samples.save_csv(args.out)
    except (UserError, ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    print(f"{args.path}: {len(states)} states -> {result.summary()}")
    print(f"wrote {args.out}" + (f" and {len(plots)} plots in {args.plots}" if plots else ""))
    return 0

