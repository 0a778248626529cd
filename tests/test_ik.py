"""Analytic IK: fk(ik(T)) == T, the configuration that made T is among the solutions, limits,
unreachable poses, robots the solver must refuse."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import planners
from envs import Robot
from planners import IKError, ik, pose_matrix, why_unreachable


def _random_q(robot, rng, n):
    return rng.uniform(robot.lower, robot.upper, size=(n, robot.dof))


def _equivalent(a, b, tol=1e-7):
    d = (np.asarray(a) - np.asarray(b) + math.pi) % (2 * math.pi) - math.pi
    return bool(np.max(np.abs(d)) < tol)


@pytest.mark.parametrize("name", ["irb140", "irb140-thesis"])
def test_fk_of_every_solution_is_the_pose(name, rng):
    robot = Robot.load(name)
    for q in _random_q(robot, rng, 150):
        T = robot.fk(q)
        sols = ik(robot, T)
        assert len(sols) >= 1
        F = robot.fk(sols)
        assert np.max(np.abs(F[:, :3, 3] - T[:3, 3]), initial=0) < 1e-9
        assert np.max(np.abs(F[:, :3, :3] - T[:3, :3]), initial=0) < 1e-9
        assert np.all(sols >= robot.lower) and np.all(sols <= robot.upper)
        # the configuration that produced T is returned itself (all in-limit 2 pi forms are included)
        assert any(np.max(np.abs(s - q)) < 1e-7 for s in sols)


def test_equivalents_false_gives_at_most_eight_distinct_branches(robot, rng):
    for q in _random_q(robot, rng, 50):
        T = robot.fk(q)
        reps = ik(robot, T, equivalents=False, near=q)
        assert 1 <= len(reps) <= 8
        assert np.max(np.abs(reps[0] - q)) < 1e-7  # sorted by distance to `near`
        for i in range(len(reps)):
            for j in range(i):
                assert not _equivalent(reps[i], reps[j])
        every = ik(robot, T)
        # each full solution is a 2 pi form of one of the branches
        assert all(any(_equivalent(s, r) for r in reps) for s in every)


def test_wide_joints_get_their_2pi_forms(robot):
    q = np.array([0.3, 0.2, -0.4, 0.5, 0.7, 0.2])  # q4 +- 2 pi is outside +-200 deg; q6 +- 2 pi inside +-400 deg
    sols = ik(robot, robot.fk(q))
    for q6 in (q[5], q[5] + 2 * math.pi, q[5] - 2 * math.pi):
        target = q.copy()
        target[5] = q6
        assert any(np.max(np.abs(s - target)) < 1e-7 for s in sols)
    q4_values = {round(s[3], 6) for s in sols if np.max(np.abs(s[[0, 1, 2, 4]] - q[[0, 1, 2, 4]])) < 1e-7}
    assert q4_values == {round(q[3], 6)}  # 0.5 - 2 pi = -5.78 rad is outside -200 deg


def test_unreachable_pose_gives_no_solution_and_a_reason(robot):
    T = pose_matrix(2.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    assert ik(robot, T).shape == (0, 6)
    assert "out of reach" in why_unreachable(robot, T)
    assert why_unreachable(robot, robot.fk(np.zeros(6))) is None


def test_pose_reachable_only_outside_the_limits(robot):
    q = np.array([0.0, 0.3, -0.2, 0.0, 0.6, 0.0])
    narrow = dataclasses.replace(robot, lower=robot.lower.copy(), upper=robot.upper.copy())
    narrow.lower[4], narrow.upper[4] = -0.1, 0.1  # q5 = 0.6 and its flipped branch -0.6 are both outside
    T = robot.fk(q)
    assert ik(narrow, T).shape == (0, 6)
    assert "outside the joint limits" in why_unreachable(narrow, T)


def test_robot_without_spherical_wrist_is_refused(robot):
    a = robot.a.copy()
    a[4] = 0.05
    bent = dataclasses.replace(robot, a=a)
    with pytest.raises(IKError, match="a_5"):
        ik(bent, robot.fk(np.zeros(6)))
    d = robot.d.copy()
    d[4] = 0.02
    with pytest.raises(IKError, match="d_5"):
        planners.check_ik_structure(dataclasses.replace(robot, d=d))


@pytest.mark.parametrize(
    "T, match",
    [
        (np.eye(3), "4x4"),
        (np.full((4, 4), np.nan), "NaN"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "rotation"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "rotation"),
    ],
)
def test_malformed_pose_is_refused(robot, T, match):
    with pytest.raises(IKError, match=match):
        ik(robot, T)


def test_pose_matrix_matches_urdf_rpy():
    T = pose_matrix(0.1, 0.2, 0.3, 0.4, -0.5, 0.6)
    cr, sr, cp, sp, cy, sy = (math.cos(0.4), math.sin(0.4), math.cos(-0.5), math.sin(-0.5), math.cos(0.6),
                              math.sin(0.6))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    assert np.allclose(T[:3, :3], Rz @ Ry @ Rx, atol=1e-15)
    assert np.allclose(T[:3, 3], [0.1, 0.2, 0.3])
