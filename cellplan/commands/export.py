"""Take a trajectory CSV (retime.py, plan.py --retime or demo.py) to a controller:

    python scripts/export.py out/trajectory.csv --rapid out/traj.mod     # ABB RAPID module (IRC5, RobotStudio)
    python scripts/export.py out/trajectory.csv --ros out/traj.yaml      # ROS 2 trajectory_msgs/JointTrajectory
    python scripts/export.py out/trajectory.csv --csv out/checked.csv    # the same CSV format, checked

The trajectory is refused (one sentence, exit 1, nothing written) when --rapid is asked for a robot that
is not an ABB arm (--ros takes any robot, with its URDF's joint names), when it has another robot's number of
joints, leaves the robot's joint ranges, or exceeds its velocity, acceleration or torque limits by more
than --limit-tolerance, in its columns or in its motion: the positions and times must move within the
velocity limits, the velocities change within the acceleration limits, the qd column must belong to
the positions, and the torques are recomputed from q, qd, qdd with the robot's dynamics (with
--payload, as retime.py) and must be within the torque limits and agree with a tau column
(trajopt.motion_check). RAPID and ROS get the samples that keep joint-space linear interpolation within
--tolerance-deg of the trajectory; the RAPID module moves through them with MoveAbsJ \\T (see trajopt.export).
"""

from __future__ import annotations

import math
import os

import numpy as np

from cellplan.common import Parser, UserError, check_out_file, fail

from envs import Robot
from trajopt import load_csv, save_csv
from trajopt.export import check_against_limits, rapid_module, ros_trajectory, ros_trajectory_yaml, select_samples
from trajopt.motion_check import check_motion
from cellio import atomic_write_text


def tcp_deviation(robot: Robot, t: np.ndarray, q: np.ndarray, keep: np.ndarray) -> float:
    """Largest distance (m) between the flange along the dense samples and along the joint-space linear
    interpolation of the kept samples."""
    interp = np.column_stack([np.interp(t, t[keep], q[keep, j]) for j in range(q.shape[1])])
    return float(np.linalg.norm(robot.fk(q)[:, :3, 3] - robot.fk(interp)[:, :3, 3], axis=1).max())


def is_abb(robot: Robot) -> bool:
    """Whether ``robot`` is an ABB arm (RAPID's robots): its name starts with "irb" or "abb", or its
    description names ABB (the shipped IRB140 files say "ABB IRB140 ...")."""
    return robot.name.lower().startswith(("irb", "abb")) or "ABB" in robot.description.split()


def check_outputs(trajectory: str, outputs: dict[str, str]) -> None:
    """One sentence (exit 1) unless every output (option -> path) can be written, before any work: a
    file in an existing, writable folder, not the input trajectory, and no two options naming one file."""
    seen: dict[str, str] = {}
    source = os.path.realpath(trajectory)
    for option, path in outputs.items():
        try:
            check_out_file(path, option, "traj.mod")
        except UserError as exc:
            fail(str(exc))
        real = os.path.realpath(path)
        if real == source:
            fail(f"{option} {path} is the input trajectory; name another file")
        if real in seen:
            fail(f"{seen[real]} and {option} both name {path}; give each output its own file")
        seen[real] = option


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("trajectory", help="trajectory CSV: t,q1..q6,qd1..qd6,qdd1..qdd6[,tau1..tau6]")
    parser.add_argument("--rapid", help="write an ABB RAPID module (.mod)")
    parser.add_argument("--ros", help="write a ROS 2 JointTrajectory message (.yaml)")
    parser.add_argument("--csv", help="write the checked trajectory in the same CSV format")
    parser.add_argument("--robot", default="irb140", help="robot name, .toml or .urdf file whose limits apply")
    parser.add_argument("--payload", type=float, default=0.0,
                        help="payload mass, kg, 0.08 m past the flange, as given to retime (for the torque check)")
    parser.add_argument("--tolerance-deg", type=float, default=0.05,
                        help="largest joint-space deviation of the exported samples' interpolation, deg")
    parser.add_argument("--limit-tolerance", type=float, default=0.01,
                        help="allowed relative excess over the velocity, acceleration and torque limits")
    parser.add_argument("--module", default="CellplanTrajectory", help="RAPID module name")
    parser.add_argument("--proc", default="RunTrajectory", help="RAPID procedure name")
    args = parser.parse_args(argv)
    named = {option: path for option, path in (("--rapid", args.rapid), ("--ros", args.ros), ("--csv", args.csv)) if path}
    outputs = list(named.values())
    if not outputs:
        fail("give at least one of --rapid FILE, --ros FILE, --csv FILE")
    check_outputs(args.trajectory, named)
    if not (math.isfinite(args.payload) and args.payload >= 0):
        fail(f"--payload must be a mass >= 0 kg, got {args.payload}")
    if not (math.isfinite(args.tolerance_deg) and args.tolerance_deg > 0):
        fail(f"--tolerance-deg must be a positive number of degrees, got {args.tolerance_deg}")
    if not (math.isfinite(args.limit_tolerance) and args.limit_tolerance >= 0):
        fail(f"--limit-tolerance must be a number >= 0, got {args.limit_tolerance}")
    try:
        robot = Robot.load(args.robot)
        if args.rapid and not is_abb(robot):
            raise ValueError(f"--rapid writes ABB RAPID, and robot {robot.name!r} ({robot.description.split('(')[0].strip()}) "
                             "is not an ABB arm: export it with --ros or --csv")
        if args.payload > 0:
            robot = robot.with_payload(args.payload)
        samples = load_csv(args.trajectory)
        source = f"{args.trajectory} ({robot.name})"
        check_against_limits(
            samples.t, samples.q, robot.lower, robot.upper, qd=samples.qd, qdd=samples.qdd, tau=samples.tau,
            max_velocity=robot.max_velocity, max_acceleration=robot.max_acceleration, max_torque=robot.max_torque,
            tolerance=args.limit_tolerance, source=source,
        )
        check_motion(samples.t, samples.q, samples.qd, samples.qdd, tau=samples.tau, max_velocity=robot.max_velocity,
                     max_acceleration=robot.max_acceleration, max_torque=robot.max_torque,
                     inverse_dynamics=robot.inverse_dynamics, tolerance=args.limit_tolerance, source=source)
        keep, deviation = select_samples(samples.t, samples.q, math.radians(args.tolerance_deg))
        tcp = tcp_deviation(robot, samples.t, samples.q, keep)
        t, q = samples.t[keep], samples.q[keep]
        notes = [f"From {os.path.basename(args.trajectory)} ({len(samples.t)} samples) for robot {robot.name}.",
                 f"Joint-space linear interpolation of the targets stays within {math.degrees(deviation):.4f} deg "
                 f"(asked {args.tolerance_deg:g}) and the flange within {tcp * 1e3:.2f} mm of the trajectory."]
        texts = {}
        if args.rapid:
            texts[args.rapid] = rapid_module(t, q, module=args.module, proc=args.proc, notes=notes,
                                            lower=robot.lower, upper=robot.upper)
        if args.ros:
            texts[args.ros] = ros_trajectory_yaml(ros_trajectory(t, q, samples.qd[keep], samples.qdd[keep],
                                                                 robot.joint_names))
    except (ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    for path, text in texts.items():
        atomic_write_text(path, text, encoding="ascii")
    if args.csv:
        save_csv(samples, args.csv)
    gaps = np.diff(t)
    print(f"{len(samples.t)} samples, duration {samples.t[-1]:.4f} s, within {robot.name}'s limits "
          f"(tolerance {args.limit_tolerance:.1%}); exported {len(t)} samples: joint deviation "
          f"{math.degrees(deviation):.4f} deg, flange deviation {tcp * 1e3:.2f} mm, moves {gaps.min() * 1e3:.1f}"
          f"-{gaps.max() * 1e3:.1f} ms")
    print("wrote " + ", ".join(outputs))
    return 0

