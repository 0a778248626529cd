"""The second half of the thesis' framework for one world: a planned path -> a time-optimal
trajectory under the robot's limits, re-checked for collision.

``trajopt`` knows nothing of robots or worlds; this module hands it the robot's limits, the world's
inverse dynamics (optionally with a payload) and the world's validity check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import trajopt
from envs import World

#: Joint-space resolution (rad) at which the spline and the sampled trajectory are re-checked.
CHECK_RESOLUTION = np.radians(0.2)


@dataclass
class Retimed:
    """A retimed path: the trajectory, its samples (every ``dt`` s, torques recomputed from the
    sampled states), whether the sampled trajectory is collision-free, and which limits are active."""

    trajectory: trajopt.Trajectory
    samples: trajopt.Samples
    collision_free: bool
    active: dict[str, float]

    def summary(self) -> str:
        t = self.trajectory
        active = ", ".join(f"{k} {v:.0%}" for k, v in self.active.items())
        return (
            f"duration {t.duration:.3f} s, solver {t.status} in {t.solve_time * 1e3:.1f} ms "
            f"({t.iterations} iterations, {len(t.s)} grid points), spline deviation "
            f"{t.path.max_deviation:.3f} rad, collision-free when sampled: {self.collision_free}; "
            f"time with a limit active (within 1%): {active}"
        )


def robot_limits(world: World, velocity_scale: float = 1.0, torque: bool = True) -> trajopt.Limits:
    """The world's robot's velocity, acceleration and (optionally) torque limits."""
    robot = world.robot
    return trajopt.Limits(
        velocity=robot.max_velocity, acceleration=robot.max_acceleration,
        torque=robot.max_torque if torque else None, velocity_scale=velocity_scale,
    )


def retime_path(
    world: World,
    states: np.ndarray,
    gamma: float = 0.0,
    velocity_scale: float = 1.0,
    grid: int | None = None,
    torque: bool = True,
    dt: float = 1e-3,
) -> Retimed:
    """Fit a spline through the planned ``states`` (N, n) that is collision-free in ``world`` (long
    segments are split until it is), retime it under the robot's limits with the world's inverse
    dynamics, sample it every ``dt`` s and re-check the samples densely for collision."""
    path = trajopt.fit_checked_path(states, world.is_valid, resolution=CHECK_RESOLUTION)
    limits = robot_limits(world, velocity_scale, torque)
    traj = trajopt.retime(path, limits, inverse_dynamics=world.inverse_dynamics if torque or gamma > 0 else None,
                          gamma=gamma, grid=grid)
    samples = traj.sample(dt)
    ok, _ = trajopt.check_trajectory(traj, world.is_valid, dt=dt, resolution=CHECK_RESOLUTION)
    return Retimed(traj, samples, ok, active_limits(samples, limits))


def active_limits(samples: trajopt.Samples, limits: trajopt.Limits, tolerance: float = 0.01) -> dict[str, float]:
    """Fraction of the samples at which some velocity / acceleration / torque limit is within
    ``tolerance`` (relative) of its bound, and at which any of them is."""
    out: dict[str, float] = {}
    any_active = np.zeros(len(samples.t), dtype=bool)
    for name, values, bound in (
        ("velocity", samples.qd, limits.velocity),
        ("acceleration", samples.qdd, limits.acceleration),
        ("torque", samples.tau, limits.torque),
    ):
        if bound is None or values is None:
            continue
        lo, hi = bound  # trajopt.Limits holds (2, n) arrays [lower; upper]
        near = np.any((values >= hi - tolerance * np.abs(hi)) | (values <= lo + tolerance * np.abs(lo)), axis=1)
        out[name] = float(near.mean())
        any_active |= near
    out["any"] = float(any_active.mean())
    return out
