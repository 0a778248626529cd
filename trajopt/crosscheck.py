"""toppra (a test and benchmark dependency, imported only here and only when called) on the very same
spline, grid and limits as ``trajopt.retime``: the cross-check of the tests and of
``scripts/bench_retime.py``."""

from __future__ import annotations

from typing import Optional

import numpy as np
from numpy.typing import NDArray

from .dynamics import InverseDynamics
from .limits import Limits
from .path import Path

__all__ = ["toppra_path", "toppra_retime"]


def toppra_path(path: Path):
    """The trajopt spline seen as a toppra geometric path (same q(s) and derivatives)."""
    import toppra as ta

    class Geometric(ta.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            return path(s, order)

        @property
        def dof(self):
            return path.n_dof

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

    return Geometric()


def toppra_retime(path: Path, limits: Limits, grid: NDArray[np.float64],
                  inverse_dynamics: Optional[InverseDynamics] = None):
    """toppra's TOPP-RA (ParametrizeConstAccel) under the velocity and acceleration limits, and the
    torque limits when ``inverse_dynamics`` is given; returns toppra's trajectory or None."""
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    cons = [constraint.JointVelocityConstraint(limits.velocity.T.copy()),
            constraint.JointAccelerationConstraint(limits.acceleration.T.copy())]
    if inverse_dynamics is not None:
        def per_state(q, qd, qdd):
            return np.asarray(inverse_dynamics(q, qd, qdd), float).reshape(-1)

        cons.append(constraint.JointTorqueConstraint(per_state, limits.torque.T.copy(), np.zeros(path.n_dof)))
    inst = algo.TOPPRA(cons, toppra_path(path), gridpoints=grid, parametrizer="ParametrizeConstAccel")
    return inst.compute_trajectory(0, 0)
