"""The PyBullet world as a collision checker and a dynamics model."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scenes
from envs import Robot, World
from scenes import Scene, SceneObject

HOME = np.zeros(6)


@pytest.mark.parametrize("name", scenes.names())
def test_home_pose_is_valid_in_every_standard_scene(make_world, name):
    world = make_world(name)
    assert world.is_valid(HOME), world.why_invalid(HOME)
    assert world.why_invalid(HOME) is None


def test_home_pose_is_valid_in_random_scenes(make_world):
    world = make_world(Scene("empty", ()))
    for family in scenes.families():
        for seed in range(25):
            world.set_scene(scenes.random_scene(family, seed))
            assert world.is_valid(HOME), (family, seed, world.why_invalid(HOME))


def test_a_link_pushed_into_the_table_is_invalid(make_world):
    world = make_world("table")
    # Shoulder forward 60 deg, forearm slightly up: the flange ends 0.19 m high, under the 0.30 m top.
    q = np.radians([0, 60, -10, 0, 0, 0])
    flange = world.robot.fk(q)[:3, 3]
    assert 0.45 < flange[0] < 1.15 and flange[2] < 0.25
    assert not world.is_valid(q)
    assert "table_top" in world.why_invalid(q)
    # The same configuration without the table is fine.
    assert make_world(Scene("empty", ())).is_valid(q)


def test_a_configuration_folded_onto_itself_is_invalid(make_world):
    world = make_world(Scene("empty", ()))
    # Upper arm swung back, elbow folded fully over: the wrist comes down onto the base.
    q = np.radians([0, -90, -230, 0, 0, 0])
    assert not world.is_valid(q)
    assert "self-collision" in world.why_invalid(q)
    # Upper arm forward and down, elbow folded fully under: the wrist folds back into the base.
    q2 = np.radians([0, 110, 50, 0, 0, 0])
    assert not world.is_valid(q2)
    assert "self-collision" in world.why_invalid(q2)


def test_joint_limits_are_inclusive_and_named(make_world):
    world = make_world("table")
    edge = HOME.copy()
    edge[0] = math.pi  # joint 1 at its +180 deg limit: the thesis' benchmark goal
    assert world.is_valid(edge)
    beyond = HOME.copy()
    beyond[1] = math.radians(111)
    assert not world.is_valid(beyond)
    assert world.why_invalid(beyond).startswith("joint 2 = ")


@pytest.mark.parametrize(
    "q, message",
    [
        ([0, 0, math.nan, 0, 0, 0], "finite"),
        ([0, 0, 0, 0, 0], "6 joint values"),
        (np.zeros((2, 6)), "6 joint values"),
        (["a"] * 6, "numeric"),
    ],
)
def test_bad_input_raises_never_valid(make_world, q, message):
    world = make_world("table")
    with pytest.raises(ValueError, match=message):
        world.is_valid(q)
    with pytest.raises(ValueError, match=message):
        world.motion_valid(q, HOME)


def test_motion_valid_finds_a_thin_obstacle_the_endpoints_miss(make_world):
    # A 1 cm radial plate across the sweep of the stretched arm at joint 1 = 45 deg.
    c = math.cos(math.radians(45))
    plate = SceneObject(
        name="plate", type="box", size=(0.4, 0.01, 0.2), position=(0.45 * c, 0.45 * c, 0.71),
        orientation=scenes.quaternion_from_rpy(0, 0, math.radians(45)),
    )
    world = make_world(Scene("plate", (scenes.floor(), plate)))
    q0, q1 = HOME.copy(), HOME.copy()
    q1[0] = math.radians(90)
    assert world.is_valid(q0) and world.is_valid(q1)
    assert not world.motion_valid(q0, q1, resolution=math.radians(0.5))
    # Checked only at the ends (one step), the plate is missed: the resolution is what finds it.
    assert world.motion_valid(q0, q1, resolution=math.radians(90))


def test_the_benchmark_query_is_not_solvable_by_the_straight_segment(make_world):
    world = make_world("benchmark")
    start, goal = HOME.copy(), HOME.copy()
    start[0], goal[0] = -math.pi, math.pi
    assert world.is_valid(start) and world.is_valid(goal)
    assert not world.motion_valid(start, goal, resolution=math.radians(0.2))
    # In the table-only cell (the thesis' Figure 5.3) the same sweep is free.
    assert make_world("table").motion_valid(start, goal, resolution=math.radians(0.2))


def test_checks_counts_validity_calls(make_world):
    world = make_world("table")
    before = world.checks
    world.is_valid(HOME)
    world.is_valid(HOME)
    assert world.checks == before + 2
    q1 = HOME.copy()
    q1[0] = 0.1
    world.motion_valid(HOME, q1, resolution=0.01)
    assert world.checks == before + 2 + 11  # 0.1 rad in 0.01 rad steps, both ends included


def test_clearance_is_the_distance_to_the_scene(make_world):
    ball = SceneObject(name="ball", type="sphere", size=(0.05,), position=(0.515 + 0.20 + 0.05, 0.0, 0.712))
    world = make_world(Scene("ball", (ball,)))
    # The flange face (x = 0.515 m at home) is 0.20 m from the ball's surface.
    assert world.clearance(HOME) == pytest.approx(0.20, abs=2e-3)
    assert world.clearance(HOME, max_distance=0.1) == pytest.approx(0.1)


def test_clearance_is_negative_in_penetration(make_world):
    world = make_world("table")
    q = np.radians([0, 60, -10, 0, 0, 0])
    assert world.clearance(q) < -0.02


def test_an_object_in_the_base_is_refused(robot):
    block = SceneObject(name="block", type="box", size=(0.2, 0.2, 0.2), position=(0.0, 0.0, 0.1))
    with pytest.raises(ValueError, match="object 'block' intersects the robot's base"):
        World(robot, Scene("bad", (scenes.floor(), block)))


def test_inverse_dynamics_gravity_and_batches(make_world):
    world = make_world("table")
    zeros = np.zeros(6)
    tau_home = world.inverse_dynamics(HOME, zeros, zeros)
    assert abs(tau_home[0]) < 1e-6  # joint 1's axis is vertical: no gravity torque
    # Home: the upper arm stands upright, so joint 2 holds little; stretched forward it holds the
    # whole arm (the reference's gravity maximum on J2 is about 122 N m).
    stretched = np.radians([0, 90, -90, 0, 0, 0])
    tau_stretched = world.inverse_dynamics(stretched, zeros, zeros)
    assert abs(tau_home[1]) < 30
    assert 100 < abs(tau_stretched[1]) < 140
    q = np.random.default_rng(0).uniform(world.robot.lower, world.robot.upper, (5, 6))
    qd, qdd = np.full((5, 6), 0.3), np.full((5, 6), -0.7)
    batch = world.inverse_dynamics(q, qd, qdd)
    assert batch.shape == (5, 6)
    np.testing.assert_allclose(batch[3], world.inverse_dynamics(q[3], qd[3], qdd[3]))
    # Linear in acceleration: tau(qdd) - tau(0) = M(q) qdd, and M is symmetric positive definite.
    M = np.column_stack([world.inverse_dynamics(q[0], zeros, e) - world.inverse_dynamics(q[0], zeros, zeros) for e in np.eye(6)])
    np.testing.assert_allclose(M, M.T, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_world_is_a_context_manager_and_close_is_idempotent(robot):
    with World(robot, scenes.load("table")) as world:
        assert world.is_valid(HOME)
    world.close()


def test_separate_worlds_do_not_share_scenes(robot):
    with World(robot, scenes.load("benchmark")) as a, World(robot, scenes.load("table")) as b:
        start = HOME.copy()
        start[0] = math.radians(90)  # stretched into the left pillar
        assert not a.is_valid(start)
        assert b.is_valid(start)


def test_thesis_robot_builds_a_world():
    with World(Robot.load("irb140-thesis"), scenes.load("table")) as world:
        assert world.is_valid(HOME)
