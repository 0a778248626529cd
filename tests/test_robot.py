"""The robot model: DH forward kinematics, the generated URDF, and robot files."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from envs import Robot, RobotFileError
from envs.collision.bullet.client import pybullet as p


def test_fk_at_home_is_the_data_sheet_flange_position(robot):
    pose = robot.fk(np.zeros(6))
    np.testing.assert_allclose(pose[:3, 3], [0.515, 0.0, 0.712], atol=1e-12)
    # tool0's z axis points forward (base x) at the home pose.
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


def test_fk_is_batched_over_leading_axes(robot, rng):
    q = rng.uniform(robot.lower, robot.upper, size=(4, 3, 6))
    batched = robot.fk(q)
    assert batched.shape == (4, 3, 4, 4)
    np.testing.assert_allclose(batched[2, 1], robot.fk(q[2, 1]), atol=1e-14)
    assert robot.link_frames(q).shape == (4, 3, 7, 4, 4)


def test_reach_is_a1_plus_a2_plus_d4(robot, rng):
    q = rng.uniform(robot.lower, robot.upper, size=(20000, 6))
    wrist = robot.dh_frames(q)[:, 4, :3, 3]
    shoulder = np.array([0.070, 0.0, 0.352])
    radial = np.hypot(wrist[:, 0], wrist[:, 1])
    # distance from the shoulder circle never exceeds a2 + d4 = 0.74 (reach 0.81 = a1 + a2 + d4)
    dist = np.hypot(radial - 0.070, wrist[:, 2] - shoulder[2])
    assert dist.max() <= 0.360 + 0.380 + 1e-9


def _pybullet_robot(robot):
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(robot.urdf_path(), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    return cid, body


@pytest.mark.parametrize("name", ["irb140", "irb140-thesis"])
def test_fk_agrees_with_pybullet_link_states(name, rng):
    robot = Robot.load(name)
    cid, body = _pybullet_robot(robot)
    try:
        worst = 0.0
        for q in rng.uniform(robot.lower, robot.upper, size=(200, 6)):
            p.resetJointStatesMultiDof(body, list(range(6)), [[v] for v in q], physicsClientId=cid)
            frames = robot.link_frames(q)
            for link in range(6):
                state = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)
                worst = max(worst, np.abs(np.array(state[4]) - frames[link + 1, :3, 3]).max())
            flange = p.getLinkState(body, 6, computeForwardKinematics=True, physicsClientId=cid)
            pose = robot.fk(q)
            worst = max(worst, np.abs(np.array(flange[4]) - pose[:3, 3]).max())
            rot = np.array(p.getMatrixFromQuaternion(flange[5])).reshape(3, 3)
            assert np.abs(rot - pose[:3, :3]).max() < 1e-6
        assert worst < 1e-6
    finally:
        p.disconnect(physicsClientId=cid)


def test_urdf_carries_the_file_limits_and_inertials(robot):
    root = ET.fromstring(robot.urdf())
    joints = [j for j in root.iter("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in joints] == list(robot.joint_names)
    for k, joint in enumerate(joints):
        limit = joint.find("limit")
        assert float(limit.get("lower")) == pytest.approx(robot.lower[k], abs=1e-12)
        assert float(limit.get("upper")) == pytest.approx(robot.upper[k], abs=1e-12)
        assert float(limit.get("velocity")) == pytest.approx(robot.max_velocity[k], abs=1e-9)
        assert float(limit.get("effort")) == pytest.approx(robot.max_torque[k])
    masses = {link.get("name"): float(link.find("inertial/mass").get("value")) for link in root.iter("link")}
    assert sum(masses.values()) == pytest.approx(98.0, abs=0.1)  # the data-sheet mass
    # PyBullet reads the same limits back.
    cid, body = _pybullet_robot(robot)
    try:
        for k in range(6):
            info = p.getJointInfo(body, k, physicsClientId=cid)
            assert info[8] == pytest.approx(robot.lower[k], abs=1e-9)
            assert info[9] == pytest.approx(robot.upper[k], abs=1e-9)
            assert info[11] == pytest.approx(robot.max_velocity[k], abs=1e-9)
        assert p.getDynamicsInfo(body, 6, physicsClientId=cid)[0] < 1e-6  # tool0 has no phantom mass
    finally:
        p.disconnect(physicsClientId=cid)


def test_limits_are_the_data_sheet_figures(robot):
    np.testing.assert_allclose(np.degrees(robot.lower), [-180, -90, -230, -200, -115, -400])
    np.testing.assert_allclose(np.degrees(robot.upper), [180, 110, 50, 200, 115, 400])
    np.testing.assert_allclose(np.degrees(robot.max_velocity), [200, 200, 260, 360, 360, 450])
    assert np.all(robot.max_acceleration > 0) and np.all(robot.max_torque > 0)


def test_thesis_table_differs_only_off_q5_zero(rng):
    right, thesis = Robot.load("irb140"), Robot.load("irb140-thesis")
    q = rng.uniform(right.lower, right.upper, size=(500, 6))
    q[:, 4] = 0.0
    np.testing.assert_allclose(right.fk(q)[:, :3, 3], thesis.fk(q)[:, :3, 3], atol=1e-12)
    q[:, 4] = math.radians(90)
    gap = np.linalg.norm(right.fk(q)[:, :3, 3] - thesis.fk(q)[:, :3, 3], axis=1)
    np.testing.assert_allclose(gap, math.sqrt(2) * 0.065, atol=1e-9)  # the folded-in flange offset


def test_shipped_robots_are_listed():
    assert {"irb140", "irb140-thesis"} <= set(Robot.names())


def test_unknown_robot_names_the_shipped_ones():
    with pytest.raises(FileNotFoundError, match="irb140"):
        Robot.load("irb9999")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace("d = 0.352", 'd = "tall"'), r"joint 1 \(joint_1\): 'd' must be a finite number"),
        (lambda s: s.replace("upper_deg = 110", "upper_deg = -100"), r"joint 2 \(joint_2\): the lower limit lower_deg = -90 must be below the upper limit upper_deg = -100"),
        (lambda s: s.replace("mass = 15.99", "mass = -1.0"), "link 2 .*'mass' must be positive"),
        (lambda s: s.replace('type = "capsule"', 'type = "blob"', 1), "'type' must be one of"),
        (lambda s: s.replace("max_torque = 350.0", "max_torques = 350.0"), "unknown key"),
        (lambda s: s + "\n[[joint\n", "not valid TOML"),
    ],
)
def test_malformed_robot_file_names_file_and_key(tmp_path, edit, message):
    text = (Robot.load().source and open(Robot.load().source).read())
    bad = tmp_path / "bad.toml"
    bad.write_text(edit(text))
    with pytest.raises(RobotFileError, match=message) as info:
        Robot.load(str(bad))
    assert str(bad) in str(info.value)


def test_a_new_dh_robot_is_a_new_file(tmp_path):
    """A planar-ish 6R variant written as a file loads and gets a URDF, with no code."""
    text = open(Robot.load().source).read().replace('name = "irb140"', 'name = "longarm"').replace("a = 0.360", "a = 0.500")
    path = tmp_path / "longarm.toml"
    path.write_text(text)
    arm = Robot.load(str(path))
    assert arm.name == "longarm"
    np.testing.assert_allclose(arm.fk(np.zeros(6))[:3, 3], [0.515, 0.0, 0.852], atol=1e-12)
    assert "<robot name=\"longarm\">" in arm.urdf()


@pytest.mark.parametrize("q_deg", [[0, 90, -90, 0, 0, 0], [0, 0, 0, 0, 0, 0]])
def test_payload_adds_its_gravity_torque(q_deg):
    from envs import World

    robot = Robot.load()
    loaded = robot.with_payload(6.0)
    assert robot.with_payload(0.0) is robot
    # [0, 90, -90, ...]: upper arm forward, flange 0.875 m ahead, 0.352 m up; home: 0.515 m ahead, 0.712 m up
    q = np.radians(q_deg)
    zeros = np.zeros(6)
    with World(robot) as bare, World(loaded) as heavy:
        extra = heavy.inverse_dynamics(q, zeros, zeros) - bare.inverse_dynamics(q, zeros, zeros)
    # The 6 kg point 0.08 m past the flange (ABB's load diagram; it was 0.10 m, beyond it, while the
    # README's payload table used 0.08 m): its horizontal lever arm about joint 2 is its x offset from
    # the shoulder (the tool axis points forward, +x, in both poses: the offset adds 0.08 m to it).
    pose = robot.fk(q)
    point = pose[:3, 3] + 0.08 * pose[:3, 2]
    lever = point[0] - 0.070
    assert abs(extra[1]) == pytest.approx(6.0 * 9.81 * lever, rel=1e-3)
    with pytest.raises(ValueError, match="payload mass"):
        robot.with_payload(-1.0)


@pytest.mark.parametrize("offset", [(float("nan"), 0.0, 0.0), (0.0, float("inf"), 0.0), (0.0, 0.0), (0.0, 0.0, 1e9), "up"])
def test_a_payload_offset_that_is_not_three_finite_metres_is_refused(offset):
    # hostile report F7: a NaN offset was accepted and the inverse dynamics returned NaN
    with pytest.raises(ValueError, match="payload offset must be three finite numbers of m"):
        Robot.load("irb140").with_payload(1.0, offset)
