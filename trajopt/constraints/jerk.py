"""The per-joint jerk limit (rad/s^3), a third-order limit solved by :mod:`trajopt.jerk`."""

from __future__ import annotations

from .base import Constraint, Evaluation, LimitSpec
from .joints import _PerJoint

__all__ = ["JointJerk"]


class JointJerk(_PerJoint, Constraint):
    """lower_i <= dddq_i <= upper_i (rad/s^3), lower < 0 < upper, with the joint jerk
    dddq = q'(s) s''' + 3 q''(s) s' s'' + q'''(s) s'^3: not convex in the speed profile, so it has its
    own solvers (:mod:`trajopt.jerk`: a sequence of convex problems, by the compiled interior-point method of
    :mod:`trajopt.jerk_ipm` or by Clarabel)."""

    name, unit = "jerk", "rad/s^3"
    order = 3

    def __init__(self, bounds: LimitSpec) -> None:
        super().__init__(bounds)

    def sampled(self, ev: Evaluation):
        if ev.qddd is None:
            raise ValueError("jerk limits are checked on a jerk-limited trajectory (trajopt.jerk)")
        return ev.qddd, self.bounds[0], self.bounds[1]
