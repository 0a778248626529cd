"""The second half of the thesis' framework for one robot: a planned path -> a time-optimal
trajectory under the robot's limits, re-checked for collision.

``trajopt`` knows nothing of robots or worlds; this module hands it the robot's limits and the robot's
own inverse dynamics (compiled Newton-Euler from the robot file, payload included: no PyBullet), and
a collision checker's validity test when one is given.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

import trajopt
from envs import CollisionChecker, Robot
from planners.resolutions import VERIFY_RESOLUTION

#: The spline and the sampled trajectory are re-checked at the planners' dense step (this name is kept
#: for callers: it is ``VERIFY_RESOLUTION``, 0.2 degrees).
CHECK_RESOLUTION = VERIFY_RESOLUTION


@dataclass
class Retimed:
    """A retimed path: the trajectory, its samples (every ``dt`` s, torques recomputed from the
    sampled states), whether the sampled trajectory is collision-free (None: nothing was checked),
    what was checked (``checked``, words), and which limits are active."""

    trajectory: trajopt.Trajectory
    samples: trajopt.Samples
    collision_free: Optional[bool]
    active: dict[str, float]
    checked: str = ""

    def summary(self) -> str:
        t = self.trajectory
        active = ", ".join(f"{k} {v:.0%}" for k, v in self.active.items())
        solver = (f"{t.method} solver ({t.solver}) in {t.solve_time * 1e3:.1f} ms"
                  + (f", {t.iterations} iterations" if t.method == "socp" else ""))
        checked = self.checked if self.collision_free is None else f"{self.checked}: {self.collision_free}"
        return (
            f"duration {t.duration:.3f} s, {solver}; {t.grid_note}; spline deviation "
            f"{t.path.max_deviation:.3f} rad; {checked}; "
            f"time with a limit active (within 1%): {active}"
        )


def robot_limits(robot: Robot | CollisionChecker, velocity_scale: float = 1.0, torque: bool = True) -> trajopt.Limits:
    """The robot's velocity, acceleration and (optionally) torque limits (a robot or a checker's)."""
    robot = robot if isinstance(robot, Robot) else robot.robot
    return trajopt.Limits(
        velocity=robot.max_velocity, acceleration=robot.max_acceleration,
        torque=robot.max_torque if torque else None, velocity_scale=velocity_scale,
    )


def _what_is_checked(world: Optional[CollisionChecker]) -> str:
    if world is None:
        return "no cell given: not checked for collision (the spline stays within the joint limits)"
    if not world.scene.objects:
        return "no cell given (empty scene): free of self-collision and within the joint limits when sampled"
    return f"collision-free in cell {world.scene.name!r} when sampled"


def _limit_reason(robot: Robot):
    """why_invalid for a bare robot: the first joint outside its limits, in words, or None."""

    def why(q: np.ndarray) -> str | None:
        for j in range(robot.dof):
            for bound, name, out in ((robot.lower[j], "lower", q[j] < robot.lower[j]),
                                     (robot.upper[j], "upper", q[j] > robot.upper[j])):
                if out:
                    return (f"joint {j + 1} = {q[j]:.4f} rad ({np.degrees(q[j]):.1f} deg) is beyond its {name} "
                            f"limit {bound:.4f} rad ({np.degrees(bound):.1f} deg)")
        return None

    return why


def retime_path(
    world: Robot | CollisionChecker,
    states: np.ndarray,
    gamma: float = 0.0,
    velocity_scale: float = 1.0,
    grid: int | None = None,
    torque: bool = True,
    dt: float = 1e-3,
    method: str = "auto",
    jerk=None,
) -> Retimed:
    """Retime the planned ``states`` (N, n) under the robot's limits with the robot's inverse dynamics.

    With a collision checker (``envs.World`` or any ``CollisionChecker``) the spline is fitted
    collision-free (long segments split until it is; a failure names the joint and limit, or the link
    and object in contact) and the samples are re-checked densely; with a bare ``Robot`` only the
    joint limits are checked (the spline refined the same way until it stays inside them) and
    ``collision_free`` is None. ``method``, ``grid``: see
    ``trajopt.retime`` (default: the fast solver for gamma = 0, an automatic grid refined until the
    sampled limits hold); ``jerk``: (n,) jerk limits (rad/s^3) for a jerk-limited trajectory."""
    checker = None if isinstance(world, Robot) else world
    robot = world if checker is None else checker.robot
    if checker is not None:
        path = trajopt.fit_checked_path(states, checker.is_valid, resolution=CHECK_RESOLUTION,
                                        why_invalid=checker.why_invalid)
    else:
        lo, hi = robot.lower, robot.upper  # as robot.within_limits, without its input checks per sample
        path = trajopt.fit_checked_path(states, lambda q: bool(np.all((q >= lo) & (q <= hi))),
                                        resolution=CHECK_RESOLUTION, why_invalid=_limit_reason(robot))
    limits = robot_limits(robot, velocity_scale, torque)
    if jerk is not None:
        limits = trajopt.Limits(limits.velocity, limits.acceleration, limits.torque, jerk=jerk)
    dynamics = robot.inverse_dynamics if torque or gamma > 0 else None
    traj = trajopt.retime(path, limits, inverse_dynamics=dynamics, gamma=gamma, grid=grid, method=method,
                          batched=True)
    samples = traj.sample(dt)
    ok = None
    if checker is not None:
        ok, _ = trajopt.check_trajectory(traj, checker.is_valid, dt=dt, resolution=CHECK_RESOLUTION)
    return Retimed(traj, samples, ok, active_limits(samples, limits), _what_is_checked(checker))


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
