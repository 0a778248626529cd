"""Limits as objects: each limit is one class that produces its rows on the path's grid
(:mod:`trajopt.constraints.base`); the solvers consume any list of them. :class:`trajopt.Limits` builds
the list for the per-joint limits."""

from .base import Constraint, Evaluation, RowLimit, Rows, SpeedLimit, joint_bounds, row_label
from .jerk import JointJerk
from .joints import JointAcceleration, JointTorque, JointVelocity

__all__ = ["Constraint", "SpeedLimit", "RowLimit", "Rows", "Evaluation", "joint_bounds", "row_label",
           "JointVelocity", "JointAcceleration", "JointTorque", "JointJerk"]
