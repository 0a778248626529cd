"""The reach env with a URDF robot (``robot="panda"``): Gymnasium's own checker passes, goals are the
flange positions of FK (the chain kernels equal ``robot.fk``), and the Cartesian action's joint step is
the damped-least-squares step through ``robot.jacobian``."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from envs import Robot
from envs.gym.actions import CartesianAction
from envs.gym.reach_env import ArmReachEnv
from envs.robot.flange import flange_positions


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.load("panda")


@pytest.mark.parametrize("options", [{}, {"goal": "position", "action": "cartesian", "limits": "clip"}])
def test_check_env_passes_for_the_panda_in_an_empty_scene(options):
    env = ArmReachEnv(robot="panda", backend="fast", scene="empty", **options)
    try:
        check_env(env, skip_render_check=True)
        assert env.action_space.shape == ((7,) if not options else (3,))
    finally:
        env.close()


def test_position_goals_are_the_flange_positions_of_fk(panda):
    env = ArmReachEnv(robot="panda", backend="fast", scene="empty", goal="position")
    try:
        for seed in range(3):
            obs, info = env.reset(seed=seed)
            assert np.allclose(obs["desired_goal"], panda.fk(info["goal"])[:3, 3], atol=1e-6)
            assert np.allclose(obs["achieved_goal"], panda.fk(info["start"])[:3, 3], atol=1e-6)
    finally:
        env.close()
    Q = np.random.default_rng(0).uniform(panda.lower, panda.upper, (20, 7))
    out = np.empty((20, 3))
    flange_positions(panda)(Q, out)
    assert np.abs(out - panda.fk(Q)[:, :3, 3]).max() < 1e-12


def dls_reference(robot: Robot, q: np.ndarray, dx: np.ndarray, max_step: np.ndarray, damping: float,
                  iterations: int) -> np.ndarray:
    """CartesianAction's step in numpy on robot.fk and robot.jacobian."""
    goal = robot.fk(q)[:3, 3] + dx
    out = q.copy()
    for _ in range(iterations):
        J = robot.jacobian(out)[:3]
        out = out + J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(3), goal - robot.fk(out)[:3, 3])
    over = np.max(np.abs(out - q) / max_step)
    return q + (out - q) / over if over > 1 else out


def test_the_cartesian_action_steps_through_the_robots_jacobian(panda):
    max_step = np.full(7, 0.2)
    action = CartesianAction(panda, step=0.05, max_step=max_step)
    rng = np.random.default_rng(1)
    q = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.8, 0.8])
    for _ in range(5):
        a = rng.uniform(-1, 1, 3)
        target = action.target(q, a)
        assert np.abs(target - dls_reference(panda, q, a * 0.05, max_step, 0.02, 2)).max() < 1e-10
        moved = panda.fk(target)[:3, 3] - panda.fk(q)[:3, 3]
        assert np.linalg.norm(moved - a * 0.05) < 1e-3  # a 5 cm step lands within a millimetre
        q = target


def test_the_batched_env_refuses_a_urdf_robot_in_one_sentence():
    from envs.gym.vector_env import ArmReachVectorEnv

    with pytest.raises(ValueError, match="robot 'panda' comes from a URDF and the batched env runs on DH kernels"):
        ArmReachVectorEnv(num_envs=2, robot="panda", scene="empty")
