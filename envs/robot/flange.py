"""The flange's compiled kinematics for any robot, as the envs call them: a DH robot's run on
``envs.robot.kernels`` (its DH table), a URDF robot's on ``envs.robot.chain_kernels`` (its joint chain,
``numerical_ik.chain_arrays``); both equal ``robot.fk`` and ``robot.jacobian`` to rounding."""

from __future__ import annotations

from typing import Callable

import numpy as np

from envs.robot import chain_kernels, kernels


def flange_positions(robot) -> Callable[[np.ndarray, np.ndarray], None]:
    """A function ``f(Q, out)``: the flange origins ``out`` ((m, 3) m, base frame) of the rows of ``Q``
    ((m, n) rad, C-contiguous float64)."""
    if robot.tree is None:
        dh = robot.dh_table
        return lambda Q, out: kernels.flange_positions(Q, dh, out)
    from envs.robot.numerical_ik import chain_arrays

    chain = chain_arrays(robot)
    return lambda Q, out: chain_kernels.flange_positions(Q, *chain, out)


def cartesian_step(robot) -> Callable[..., None]:
    """A function ``f(q, dx, max_step, damping, iterations, out)``: the configuration ``out`` ((n,))
    that moves the flange origin by ``dx`` ((3,) m) from ``q`` by damped least squares on the position
    Jacobian, no joint moving more than ``max_step`` ((n,) rad) (``kernels.cartesian_target``)."""
    n = robot.dof
    if robot.tree is None:
        dh, frames, jac = robot.dh_table, np.empty((n + 1, 4, 4)), np.empty((6, n))
        return lambda q, dx, max_step, damping, iterations, out: kernels.cartesian_target(
            q, dx, dh, max_step, damping, iterations, out, frames, jac)
    from envs.robot.numerical_ik import chain_arrays

    chain = chain_arrays(robot)
    return lambda q, dx, max_step, damping, iterations, out: chain_kernels.cartesian_target(
        q, dx, *chain, max_step, damping, iterations, out)
