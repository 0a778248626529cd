"""The per-joint limits: velocity (rad/s), acceleration (rad/s^2) and torque (N m), one class each."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .base import Evaluation, LimitSpec, RowLimit, Rows, SpeedLimit, joint_bounds

__all__ = ["JointVelocity", "JointAcceleration", "JointTorque"]


class _PerJoint:
    """A (2, n) [lower; upper] bound per joint, parsed by :func:`joint_bounds`."""

    zero_inside = True

    def __init__(self, bounds: LimitSpec) -> None:
        self.bounds: NDArray[np.float64] = joint_bounds(self.name, self.unit, bounds, self.zero_inside)
        if self.bounds is None:
            raise ValueError(f"{self.name} limits must be given (an array of n numbers or a (lower, upper) pair)")
        self.n_dof = int(self.bounds.shape[1])

    @property
    def joints(self) -> NDArray[np.int64]:
        return np.arange(self.n_dof)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(lower={self.bounds[0].tolist()}, upper={self.bounds[1].tolist()})"


class JointVelocity(_PerJoint, SpeedLimit):
    """lower_i <= qd_i = q'_i(s) s' <= upper_i (rad/s), lower < 0 < upper; bounds (n,) or a pair."""

    name, unit = "velocity", "rad/s"

    def speed_bound(self, q, dq):
        from ..velocity import velocity_bound

        return velocity_bound(dq, self.bounds)

    def sampled(self, ev: Evaluation):
        return ev.qd, self.bounds[0], self.bounds[1]


class JointAcceleration(_PerJoint, RowLimit):
    """lower_i <= qdd_i = q'_i(s) s'' + q''_i(s) s'^2 <= upper_i (rad/s^2), lower < 0 < upper."""

    name, unit = "acceleration", "rad/s^2"

    def rows(self, pd) -> Rows:
        return Rows(pd.dq, pd.ddq, np.zeros_like(pd.dq), self.bounds[0], self.bounds[1])

    def sampled(self, ev: Evaluation):
        return ev.qdd, self.bounds[0], self.bounds[1]


class JointTorque(_PerJoint, RowLimit):
    """lower_i <= tau_i = m_i(s) s'' + c_i(s) s'^2 + g_i(s) <= upper_i (N m), lower < upper; needs
    inverse dynamics (m, c, g: :func:`trajopt.dynamics.path_dynamics`)."""

    name, unit, rest_name = "torque", "N m", "gravity torque"
    needs_dynamics = True
    zero_inside = False

    def rows(self, pd) -> Rows:
        if pd.m is None:
            raise ValueError("torque limits need inverse_dynamics")
        return Rows(pd.m, pd.c, pd.g, self.bounds[0], self.bounds[1])

    def sampled(self, ev: Evaluation):
        return ev.tau, self.bounds[0], self.bounds[1]

    def scale(self) -> NDArray[np.float64]:
        """(n,) max(|lower|, |upper|) (N m), used to normalise torques in the energy term."""
        return np.max(np.abs(self.bounds), axis=0)
