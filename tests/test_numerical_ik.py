"""Numerical inverse kinematics (envs/robot/numerical_ik.py) for robots without an analytic solver: the
Panda's random reachable poses solved inside its limits, an unreachable pose refused in one sentence,
the dispatch (analytic for the IRB140, numerical for the Panda) and a Panda pose goal planned."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import Robot
from envs.robot import IKError
from envs.robot import chain_kernels, numerical_ik


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.load("panda")


def test_random_reachable_panda_poses_are_solved_inside_the_limits(panda):
    rng = np.random.default_rng(3)
    for k in range(20):
        T = panda.fk(rng.uniform(panda.lower, panda.upper))
        q = numerical_ik.solve(panda, T, seed=k)
        assert panda.within_limits(q)
        got = panda.fk(q)
        assert np.linalg.norm(got[:3, 3] - T[:3, 3]) < 1e-6
        assert np.linalg.norm(numerical_ik.pose_error(panda, q, T)[3:]) < 1e-6
        cos = (np.trace(got[:3, :3].T @ T[:3, :3]) - 1) / 2
        assert math.acos(min(1.0, cos)) < 1e-6


def test_solutions_are_distinct_and_the_near_one_comes_first(panda):
    q_true = np.array([0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.5])
    found = numerical_ik.pose_solutions(panda, panda.fk(q_true), near=q_true, count=4)
    assert 2 <= len(found) <= 4
    assert np.max(np.abs(found[0] - q_true)) < 1e-6  # the attempt from near converges where it starts
    gaps = [np.max(np.abs(a - b)) for i, a in enumerate(found) for b in found[i + 1:]]
    assert min(gaps) > 1e-3


def test_an_unreachable_pose_is_refused_in_one_sentence(panda):
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]  # 2 m out: the Panda reaches about 0.86 m
    with pytest.raises(IKError, match=r"no configuration .* in 5 attempts \(closest: [0-9.]+ mm") as info:
        numerical_ik.solve(panda, T, restarts=5)
    assert "\n" not in str(info.value)


def test_rotation_vector_of_half_and_small_turns():
    for angle in (1e-9, 0.3, math.pi - 1e-6, math.pi):
        axis = np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        v = np.empty(3)
        chain_kernels.rotation_vector(R, v)
        assert abs(np.linalg.norm(v) - angle) < 1e-6
        if angle < math.pi - 1e-3:
            assert np.allclose(v, angle * axis, atol=1e-9)


def test_dispatch_analytic_for_the_irb140_numerical_for_the_panda(robot, panda):
    assert numerical_ik.has_analytic_ik(robot) and not numerical_ik.has_analytic_ik(panda)
    q = np.array([0.2, 0.3, -0.4, 0.5, 0.6, 0.7])
    rows = numerical_ik.pose_solutions(robot, robot.fk(q), near=q)
    assert len(rows) > 2 and np.max(np.abs(rows[0] - q)) < 1e-9  # every analytic branch, nearest first


def test_a_panda_pose_goal_is_planned_with_the_fast_backend(panda):
    import planners
    import scenes
    from envs.collision.factory import make_checker

    goal_q = np.array([0.5, 0.2, 0.0, -1.5, 0.0, 1.9, 0.8])
    T = panda.fk(goal_q)
    with make_checker(panda, scenes.Scene("empty", ()), backend="fast") as checker:
        result = planners.plan(checker, panda.home, goal_pose=T, time_limit=2.0, seed=1)
    assert result.solved
    end = panda.fk(result.path[-1])
    assert np.linalg.norm(end[:3, 3] - T[:3, 3]) < 1e-6


@pytest.mark.parametrize("name", ["panda", "irb140"])
def test_the_compiled_chain_equals_the_robots_fk_and_jacobian(name):
    robot = Robot.load(name)
    chain = numerical_ik.chain_arrays(robot)
    R, p, J = np.empty((3, 3)), np.empty(3), np.empty((6, robot.dof))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(robot.lower, robot.upper)
        chain_kernels.pose_jacobian(q, *chain, R, p, J)
        T = robot.fk(q)
        assert np.allclose(R, T[:3, :3], atol=1e-12) and np.allclose(p, T[:3, 3], atol=1e-12)
        assert np.allclose(J, robot.jacobian(q), atol=1e-12)


def test_cellplan_plan_takes_a_panda_pose_goal(tmp_path, capsys):
    from cellplan.cli import run
    from planners.io import read_path_csv

    (tmp_path / "start").write_text("0 -0.785 0 -2.356 0 1.571 0.785\n")
    goal = ["0.4", "0.2", "0.7", "3.14159", "0", "0"]
    out = tmp_path / "p.csv"
    assert run("plan", ["--robot", "panda", "--checker", "fast", "--scene", "table", "--start", str(tmp_path / "start"),
                        "--goal-pose", *goal, "--out", str(out), "--seed", "1"]) == 0
    T = Robot.load("panda").fk(read_path_csv(str(out), n=7)[-1])
    assert np.allclose(T[:3, 3], [0.4, 0.2, 0.7], atol=1e-6)
    far = ["--goal-pose", "2", "0.2", "0.4", "3.14159", "0", "0"]
    assert run("plan", ["--robot", "panda", "--checker", "fast", "--scene", "table", "--start", str(tmp_path / "start"),
                        *far, "--out", str(tmp_path / "q.csv")]) == 1
    assert "numerical IK for robot 'panda' found no configuration" in capsys.readouterr().err
    assert not (tmp_path / "q.csv").exists()


def test_bench_ik_writes_its_table_and_json_and_refuses_zero_poses(tmp_path, capsys):
    import json

    from cellplan.cli import run

    out = tmp_path / "ik.json"
    assert run("bench-ik", ["--poses", "5", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["robot"] == "panda" and data["solved"] == 5 and data["success_rate"] == 1.0
    assert data["position_error_m"]["max"] <= 1e-6 and data["orientation_error_rad"]["max"] <= 1e-6
    assert "5/5" in capsys.readouterr().out
    assert run("bench-ik", ["--poses", "0", "--out", str(tmp_path / "no.json")]) == 1
    err = capsys.readouterr().err.strip()
    assert "--poses" in err and "\n" not in err and not (tmp_path / "no.json").exists()
