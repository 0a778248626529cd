"""Reach from anywhere (``cellplan/IRB140ReachAnywhere-v2``, ``...AnywhereShelf-v2``): starts are random
valid configurations, goals lie anywhere, the same seed poses the same episode, and the Cartesian
action locks a joint at its limit instead of stalling the flange. (Both ids pass Gymnasium's and SB3's
checkers in ``tests/test_env_v1.py``, which runs them over every registered id.)"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.gym.registration import ANYWHERE, PRESETS, V2
from envs.robot import Robot, kernels

V2_ID = "cellplan/IRB140ReachAnywhere-v2"


def test_v2_presets_are_registered_over_the_v2_defaults():
    assert list(ANYWHERE) == ["anywhere", "anywhere-shelf"]
    for name, (env_id, kwargs, steps) in ANYWHERE.items():
        spec = gym.spec(env_id)
        assert spec.kwargs == {**V2, **kwargs} == PRESETS[name][1] and spec.max_episode_steps == steps
    assert V2["start"] == "random" and V2["goal_radius"] is None and V2["lock_limits"] is True


@pytest.mark.parametrize("env_id", [V2_ID, "cellplan/IRB140ReachAnywhereShelf-v2"])
def test_starts_are_random_valid_configurations_and_goals_lie_anywhere(env_id):
    env = gym.make(env_id, backend="fast")
    u = env.unwrapped
    try:
        starts, reach = [], []
        for seed in range(12):
            _, info = env.reset(seed=seed)
            assert u.world.is_valid(info["start"]) and u.world.is_valid(info["goal"])
            assert np.all(info["start"] >= u.robot.lower) and np.all(info["start"] <= u.robot.upper)
            starts.append(info["start"])
            reach.append(info["distance"])
        starts = np.array(starts)
        # random: no two starts alike, none at home, spread over much of each joint's range
        assert len({tuple(np.round(s, 6)) for s in starts}) == len(starts)
        assert np.all(np.linalg.norm(starts, axis=1) > 0.1)
        assert np.all(np.ptp(starts[:, :5], axis=0) > 0.3 * (u.robot.upper - u.robot.lower)[:5])
        assert min(reach) >= 0.1 and max(reach) > 0.6  # goals anywhere, not within v1's 15 cm
    finally:
        env.close()


def test_the_same_seed_poses_the_same_episode():
    runs = []
    for _ in range(2):
        env = gym.make(V2_ID, backend="fast")
        obs, info = env.reset(seed=7)
        env.action_space.seed(3)
        rows = [(info["start"], info["goal"])]
        for _ in range(20):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            rows.append((obs["observation"], obs["achieved_goal"], reward, info["refused"]))
            if terminated or truncated:
                break
        env.close()
        runs.append(rows)
    for a, b in zip(*runs, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    other = gym.make(V2_ID, backend="fast")
    assert not np.allclose(other.reset(seed=8)[1]["start"], runs[0][0][0])
    other.close()


def test_the_locked_step_keeps_moving_the_flange_where_a_clipped_step_stalls():
    robot = Robot.load("irb140")
    lower, upper, dh = robot.lower.astype(float), robot.upper.astype(float), robot.dh_table
    max_step = robot.max_velocity * 0.05
    F, J = np.empty((7, 4, 4)), np.empty((6, 6))
    rng = np.random.default_rng(0)
    # away from the limits the locked step is the plain one, bit for bit
    for _ in range(10):
        q, dx = rng.uniform(lower / 3, upper / 3), rng.uniform(-0.02, 0.02, 3)
        plain, locked = np.empty(6), np.empty(6)
        kernels.cartesian_target(q, dx, dh, max_step, 0.02, 2, plain, F, J)
        kernels.cartesian_target_locked(q, dx, dh, lower, upper, max_step, 0.02, 2, locked, F, J)
        np.testing.assert_array_equal(plain, locked)
    # at a limit: the plain step asks to go past it (clipped, the flange falls short); the locked one
    # stays within every limit and lands the flange nearer the commanded point
    gains, tried = [], 0
    while len(gains) < 10 and tried < 2000:
        tried += 1
        q = rng.uniform(lower, upper)
        k = int(rng.integers(0, 3))
        q[k] = upper[k] if rng.random() < 0.5 else lower[k]
        dx = rng.uniform(-0.03, 0.03, 3)
        plain, locked = np.empty(6), np.empty(6)
        kernels.cartesian_target(q, dx, dh, max_step, 0.02, 2, plain, F, J)
        if lower[k] <= plain[k] <= upper[k] or np.max(np.abs(plain - q) / max_step) > 0.999:
            continue  # not pushed past the limit, or scaled down by the joint bound: not this case
        kernels.cartesian_target_locked(q, dx, dh, lower, upper, max_step, 0.02, 2, locked, F, J)
        assert np.all(locked >= lower) and np.all(locked <= upper) and locked[k] == q[k]
        goal = robot.fk(q)[:3, 3] + dx
        clipped = np.clip(plain, lower, upper)
        gains.append(np.linalg.norm(robot.fk(clipped)[:3, 3] - goal) - np.linalg.norm(robot.fk(locked)[:3, 3] - goal))
    assert len(gains) == 10
    assert np.median(gains) > 0.002 and min(gains) > -1e-4  # metres nearer the command


def test_lock_limits_is_refused_for_a_joint_action_with_one_sentence():
    with pytest.raises(ValueError, match="lock_limits=True shapes the Cartesian action"):
        gym.make(V2_ID, action="joint", goal="position")


def test_the_observation_ends_with_the_previous_steps_refused_flag():
    env = gym.make(V2_ID, backend="fast")
    try:
        obs, _ = env.reset(seed=1)
        assert obs["observation"][-1] == 0.0
        rng, seen = np.random.default_rng(0), set()
        for _ in range(300):
            obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3))
            assert obs["observation"][-1] == float(info["refused"])
            seen.add(bool(info["refused"]))
            if terminated or truncated:
                obs, _ = env.reset()
                assert obs["observation"][-1] == 0.0
        assert seen == {True, False}  # both kinds of step happened
    finally:
        env.close()


def test_the_residual_action_corrects_the_straight_line_command():
    from learning.evaluation import straight_line_predictor

    plain = gym.make(V2_ID, backend="fast")
    residual = gym.make(V2_ID, backend="fast", residual=True)
    try:
        straight = straight_line_predictor(plain)
        for seed in (0, 1, 2):
            obs, _ = plain.reset(seed=seed)
            r_obs, _ = residual.reset(seed=seed)
            for _ in range(40):  # a = 0 heads straight at the goal: the straight-line controller's steps
                obs, _, done, cut, info = plain.step(straight(obs))
                r_obs, _, r_done, r_cut, r_info = residual.step(np.zeros(3, np.float32))
                np.testing.assert_array_equal(obs["achieved_goal"], r_obs["achieved_goal"])
                assert info["refused"] == r_info["refused"] and done == r_done
                if done or cut:
                    break
        # a = -toward / 2 cancels it: the arm stays where it is
        r_obs, _ = residual.reset(seed=5)
        toward = np.clip((r_obs["desired_goal"] - r_obs["achieved_goal"]) / 0.05, -1, 1)
        after, *_ = residual.step(-toward / 2)
        np.testing.assert_allclose(after["achieved_goal"], r_obs["achieved_goal"], atol=1e-6)
    finally:
        plain.close()
        residual.close()
