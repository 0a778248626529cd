"""The compiled forward kinematics (``envs.robot.kernels``): ``Robot.dh_frames``, ``fk`` and ``jacobian``
give what the per-joint numpy product and a finite-difference Jacobian give, and the Cartesian step is
the damped least squares it says, for every shipped robot file with a DH table."""

from __future__ import annotations

import numpy as np
import pytest

from envs.robot import Robot, kernels
from envs.robot.transforms import dh


def _numpy_frames(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The reference: DH frames 0..n by the numpy product frames[i] = frames[i-1] @ dh(...)."""
    frames = np.empty(q.shape[:-1] + (robot.dof + 1, 4, 4))
    current = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4)).copy()
    frames[..., 0, :, :] = current
    for i in range(robot.dof):
        current = current @ dh(q[..., i] + robot.offset[i], robot.d[i], robot.a[i], robot.alpha[i])
        frames[..., i + 1, :, :] = current
    return frames


def _numpy_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    frames = _numpy_frames(robot, q)
    axes, origins = frames[:-1, :3, 2], frames[:-1, :3, 3]
    return np.vstack([np.cross(axes, frames[-1, :3, 3] - origins).T, axes.T])


@pytest.mark.parametrize("name", ["irb140", "irb140-thesis"])
def test_compiled_frames_fk_and_jacobian_equal_the_numpy_formulas_to_1e_12(name, rng):
    robot = Robot.load(name)
    q = rng.uniform(robot.lower, robot.upper, (4, 50, robot.dof))  # leading axes are kept
    frames = robot.dh_frames(q)
    assert frames.shape == (4, 50, robot.dof + 1, 4, 4)
    np.testing.assert_allclose(frames, _numpy_frames(robot, q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.fk(q), _numpy_frames(robot, q)[..., -1, :, :], rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.fk(q[0, 0]), _numpy_frames(robot, q[0, 0])[-1], rtol=0, atol=1e-12)
    for row in q[0, :10]:
        np.testing.assert_allclose(robot.jacobian(row), _numpy_jacobian(robot, row), rtol=0, atol=1e-12)
    # ... and the Jacobian is the derivative of the flange position (central differences, h = 1e-6 rad).
    row, h = q[1, 0], 1e-6
    numeric = np.stack([(robot.fk(row + h * e)[:3, 3] - robot.fk(row - h * e)[:3, 3]) / (2 * h)
                        for e in np.eye(robot.dof)], axis=1)
    np.testing.assert_allclose(robot.jacobian(row)[:3], numeric, atol=1e-8)
    with pytest.raises(ValueError, match="joint vector must have 6 values"):
        robot.fk(np.zeros(5))


def test_the_cartesian_step_is_damped_least_squares_scaled_to_the_joint_bound(robot, rng):
    max_step = robot.max_velocity * 0.05
    for _ in range(20):
        q = rng.uniform(robot.lower / 2, robot.upper / 2)
        dx = rng.uniform(-0.05, 0.05, 3)
        out = np.empty(6)
        kernels.cartesian_target(q, dx, robot.dh_table, max_step, 0.02, 2, out, np.empty((7, 4, 4)), np.empty((6, 6)))
        # the numpy formula of envs.gym.actions.CartesianAction before it was compiled
        goal, current = robot.fk(q)[:3, 3] + dx, q.copy()
        for _ in range(2):
            jac = _numpy_jacobian(robot, current)[:3]
            current = current + jac.T @ np.linalg.solve(jac @ jac.T + 0.02**2 * np.eye(3), goal - robot.fk(current)[:3, 3])
        over = float(np.max(np.abs(current - q) / max_step))
        expected = q + (current - q) / over if over > 1.0 else current
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
        assert np.all(np.abs(out - q) <= max_step + 1e-12)
    batch_q, batch_dx = rng.uniform(robot.lower / 2, robot.upper / 2, (8, 6)), rng.uniform(-0.05, 0.05, (8, 3))
    batched = np.empty((8, 6))
    kernels.cartesian_targets(batch_q, batch_dx, robot.dh_table, max_step, 0.02, 2, batched)
    for k in range(8):
        one = np.empty(6)
        kernels.cartesian_target(batch_q[k], batch_dx[k], robot.dh_table, max_step, 0.02, 2, one, np.empty((7, 4, 4)),
                                 np.empty((6, 6)))
        np.testing.assert_array_equal(batched[k], one)  # the batch is the single call, bit for bit
    positions = np.empty((8, 3))
    kernels.flange_positions(batch_q, robot.dh_table, positions)
    np.testing.assert_array_equal(positions, robot.fk(batch_q)[:, :3, 3])
