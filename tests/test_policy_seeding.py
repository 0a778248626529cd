"""Policy seeding with a position-goal (v1) policy: a rollout toward a joint goal heads for the goal's
flange position, is joined to the goal configuration by a straight segment only when that segment is
valid, and ``compare`` counts a rollout as a solution only when it passed the dense re-check."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs import Robot, World

ROOT = Path(__file__).resolve().parents[1]
DENSE = np.radians(0.2)


@pytest.fixture(scope="module")
def robot():
    return Robot.load()


@pytest.fixture(scope="module")
def position_policy(reach_policy):
    """conftest's SAC + HER model of the v1 reach id (position goals, Cartesian action, 50-step episodes)."""
    return reach_policy / "model.zip"


@pytest.fixture(scope="module")
def shelf_problems(robot):
    from learning.compare import held_out_problems

    with World(robot) as world:
        return held_out_problems("shelf", 2, 1, world)


@pytest.mark.slow
def test_a_position_goal_rollout_heads_for_the_goals_flange_and_joins_only_validly(position_policy, robot,
                                                                                    shelf_problems):
    from learning.policy import Policy

    policy = Policy(position_policy, robot)
    assert policy.goal_kind == "position" and policy.max_steps == 50 and not policy.flat
    with World(robot) as world:
        for problem in shelf_problems:
            world.set_scene(problem.scene())
            rollout = policy.rollout(world.scene, problem.start, problem.goal)
            assert rollout.goal_kind == "position" and 2 <= len(rollout.states) <= 51
            np.testing.assert_allclose(rollout.states[0], problem.start)
            assert all(world.is_valid(q) for q in rollout.states)
            # reached is the flange tolerance (5 cm) about the goal configuration's flange position
            gap = np.linalg.norm(robot.fk(rollout.states[-1])[:3, 3] - robot.fk(problem.goal)[:3, 3])
            assert rollout.reached == (gap < 0.05)
            assert rollout.joined == world.motion_valid(rollout.states[-1], problem.goal, DENSE)
            assert rollout.checks > 0
            if rollout.is_path:
                path = rollout.path
                np.testing.assert_array_equal(path[-1], problem.goal)
                assert all(world.motion_valid(a, b, DENSE) for a, b in zip(path[:-1], path[1:]))


@pytest.mark.slow
def test_a_rollout_that_cannot_join_is_no_path_and_compare_then_plans(position_policy, robot, shelf_problems):
    from learning.compare import methods
    from learning.policy import Policy

    policy = Policy(position_policy, robot)
    problem = shelf_problems[0]
    with World(robot) as world:
        world.set_scene(problem.scene())
        # no steps: the join is the start-goal segment, blocked by construction of the held-out queries
        still = policy.rollout(world.scene, problem.start, problem.goal, max_steps=0)
        assert len(still.states) == 1 and not still.joined and still.valid is None and not still.is_path
        rollout = policy.rollout(world.scene, problem.start, problem.goal)
        table = methods(None, policy, classical=())
        alone, _ = table["policy alone"](world, problem, 1, 2.0)
        assert alone.solved == rollout.is_path  # the rollout alone solves exactly when it passed the re-check
        seeded, note = table["policy+RRTConnect"](world, problem, 1, 3.0)
        assert f"joined {rollout.joined}" in note
        if seeded.solved:
            assert all(world.motion_valid(a, b, DENSE) for a, b in zip(seeded.path[:-1], seeded.path[1:]))
            np.testing.assert_allclose(seeded.path[0], problem.start)
            np.testing.assert_allclose(seeded.path[-1], problem.goal)
        if rollout.is_path:
            assert seeded.planner == "policy" and seeded.solved
        else:  # the planner's checks count the rollout's too
            assert seeded.checks_by_step["rollout"] == rollout.checks
            assert seeded.checks_by_step["planning"] >= rollout.checks


@pytest.mark.slow
def test_rollout_control_writes_the_three_rollouts_and_refuses_a_missing_policy(position_policy, tmp_path):
    import json

    script = ROOT / "scripts" / "rollout_control.py"
    out = tmp_path / "control.json"
    run = subprocess.run([sys.executable, str(script), "--policy", str(position_policy), "--problems", "2",
                          "--json", str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    rows = json.loads(out.read_text())["rows"]
    start, control = rows["policy from the start"], rows["random actions from the start"]
    assert start["problems"] == control["problems"] == 2
    assert {start["reached"], start["path"], control["reached"], control["path"]} <= {0.0, 0.5, 1.0}  # shares of 2
    assert start["gap_start_median"] == control["gap_start_median"] > 0.05  # the same held-out problems
    missing = subprocess.run([sys.executable, str(script), "--policy", str(tmp_path / "none.zip"), "--json",
                              str(tmp_path / "x.json")], capture_output=True, text=True, timeout=600)
    assert missing.returncode == 1 and "does not exist" in missing.stderr and "Traceback" not in missing.stderr
    assert not (tmp_path / "x.json").exists()


def test_the_race_answers_position_queries_with_densely_valid_motions_that_end_at_the_goal(position_policy, robot):
    """The race's three methods on a held-out position-goal query in the benchmark cell: every motion
    starts at the query's start, passes PyBullet's dense re-check, and ends at the goal position (the
    policy within its 5 cm, the planners to within a millimetre); the measured outcomes say so too."""
    from learning.policy import Policy
    from learning.race import METHODS, measure, race_env, race_query

    policy = Policy(position_policy, robot)
    env = race_env(policy, "benchmark")
    try:
        obs, _ = env.reset(seed=2_000_000)
        start = env.unwrapped.configuration
        goal = robot.fk(env.unwrapped.goal_configuration)[:3, 3]
        answers = race_query(policy, env, obs, 1.0, 1)
        with World(robot, env.unwrapped.world.scene) as world:
            outcomes = {m: measure(m, 0, answers[m], goal, world, env.unwrapped.world) for m in METHODS}
            for method, (path, seconds, _) in answers.items():
                assert outcomes[method].solved == (path is not None) and seconds > 0
                if path is None:
                    continue
                assert np.array_equal(path[0], start)
                assert all(world.motion_valid(a, b, DENSE) for a, b in zip(path[:-1], path[1:])), method
                gap = np.linalg.norm(robot.fk(path[-1])[:3, 3] - goal)
                assert gap < (0.05 if method == "policy alone" else 1e-3), (method, gap)
                assert outcomes[method].goal_error == pytest.approx(gap) and outcomes[method].length > 0
    finally:
        env.close()
    assert outcomes["RRTConnect"].solved and outcomes["RRTConnect"].retimed
    assert outcomes["RRTConnect"].duration > 0


def test_cellplan_race_writes_the_three_rows_on_the_seeded_queries(position_policy, tmp_path):
    import json

    from cellplan.commands.race import main

    out = tmp_path / "race.json"
    assert main(["--policy", str(position_policy), "--cells", "benchmark", "--queries", "1", "--time", "0.5",
                 "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert [r["method"] for r in data["rows"]] == ["policy alone", "policy+RRTConnect", "RRTConnect"]
    assert data["queries"][0]["seed"] == 2_000_000 and data["rows"][2]["success"] == 1.0
    assert all(o["verified"] for r in data["rows"] for o in r["outcomes"] if o["solved"])
