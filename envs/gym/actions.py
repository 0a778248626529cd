"""What an arm env's action means: a normalised joint step, or a flange displacement solved through the
Jacobian (damped least squares). Each maps the current configuration and a clipped action in [-1, 1]
to a target configuration (rad); the env then clips or refuses limits and checks collisions."""

from __future__ import annotations

import numpy as np

from envs.robot import Robot, kernels
from envs.robot.flange import cartesian_step

ACTIONS = ("joint", "cartesian")


class JointAction:
    """Action ``a`` ((n,) in [-1, 1]) moves the joints by ``a * max_step`` (rad)."""

    def __init__(self, robot: Robot, max_step: np.ndarray):
        self.dim = robot.dof
        self.max_step = max_step

    def target(self, q: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The configuration (rad) the action asks for from ``q``."""
        return q + a * self.max_step


class CartesianAction:
    """Action ``a`` ((3,) in [-1, 1]) moves the flange (tool0) origin by ``a * step`` metres in the base
    frame, its orientation free. The joint step is solved by damped least squares,
    ``dq = J^T (J J^T + damping^2 I)^-1 dx`` with J the flange's (3, n) position Jacobian, re-linearised
    ``iterations`` times at the new configuration (two make a 5 cm step exact to well under a
    millimetre away from singularities), then scaled down as a whole, if need be, so that no joint moves
    more than its ``max_step`` (rad). Joints that do not move the flange (the last one) stay put.

    ``lock_limits`` (v2; DH robots): a joint the step would take past its limit is set to the limit
    and locked, and the displacement is solved again with the other joints
    (``kernels.cartesian_target_locked``), instead of the env clipping that joint afterwards and the
    flange falling short of the command.

    ``residual`` (goal envs with position goals): the action corrects the straight-line command
    instead of being the command: the flange moves by ``clip(toward + 2 a, -1, 1) * step`` with
    ``toward = clip((desired - achieved) / step, -1, 1)`` (``command``), so that ``a = 0`` heads
    straight at the goal and any displacement of up to ``step`` per axis stays within reach of ``a``
    (residual policy learning, Johannink et al. 2019; Silver et al. 2018)."""

    dim = 3
    #: How far the residual action reaches, in units of the straight-line command.
    RESIDUAL_GAIN = 2.0

    def __init__(self, robot: Robot, step: float, max_step: np.ndarray, damping: float = 0.02, iterations: int = 2,
                 lock_limits: bool = False, residual: bool = False):
        self.residual = bool(residual)
        self.robot, self.step, self.max_step = robot, float(step), np.ascontiguousarray(max_step, dtype=float)
        self.damping, self.iterations = float(damping), int(iterations)
        self.lock_limits = bool(lock_limits)
        if self.lock_limits and robot.tree is not None:
            raise ValueError(f"lock_limits=True runs on DH kernels; robot {robot.name!r} comes from a URDF "
                             "(use lock_limits=False with limits='clip')")
        if self.lock_limits:
            dh, n = robot.dh_table, robot.dof
            lower, upper = robot.lower.astype(float), robot.upper.astype(float)
            frames, jac = np.empty((n + 1, 4, 4)), np.empty((6, n))
            self._step = lambda q, dx, max_step, damping, iterations, out: kernels.cartesian_target_locked(
                q, dx, dh, lower, upper, max_step, damping, iterations, out, frames, jac)
        else:
            self._step = cartesian_step(robot)  # the DH kernel, or the joint chain's for a URDF robot

    def command(self, a: np.ndarray, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """The displacement command in [-1, 1] (units of ``step``) of actions ``a`` ((3,) or (m, 3)) at
        flange positions ``achieved`` toward ``desired`` (m, same shapes): ``a`` itself, or with
        ``residual`` the straight-line command corrected by ``RESIDUAL_GAIN * a``."""
        if not self.residual:
            return a
        toward = np.clip((np.asarray(desired, np.float64) - achieved) / self.step, -1.0, 1.0)
        return np.clip(toward + self.RESIDUAL_GAIN * a, -1.0, 1.0)

    def target(self, q: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The configuration (rad) that moves the flange by ``a * step`` from ``q``, as far as
        ``max_step`` allows (one compiled call: ``envs.robot.flange.cartesian_step``)."""
        out = np.empty(self.robot.dof)
        self._step(np.ascontiguousarray(q, dtype=float), np.asarray(a, dtype=float) * self.step, self.max_step,
                   self.damping, self.iterations, out)
        return out
