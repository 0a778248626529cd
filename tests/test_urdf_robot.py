"""The URDF + SRDF reader (envs/robot/urdf_reader.py) and the chain kinematics of a robot read from it:
a small hand-written URDF with every joint kind and every geometry, the SRDF's group and pairs, the
shipped Panda against Pinocchio and PyBullet, and the IRB140 written as URDF and read back."""

from __future__ import annotations

import numpy as np
import pytest

from envs import Robot
from envs.robot import RobotFileError

CUBE_OBJ = "\n".join(
    [f"v {x} {y} {z}" for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]
    + ["v 0 0 0"]  # an interior point: not a hull vertex
    + ["f 1 2 3"]
) + "\n"

URDF = """<?xml version="1.0"?>
<robot name="toy">
  <link name="base"><collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision>
    <inertial><mass value="2"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><collision><origin xyz="0 0 0.1" rpy="0.1 0 0"/><geometry><cylinder radius="0.04" length="0.2"/></geometry></collision>
    <inertial><origin xyz="0 0 0.1"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="l2b"><collision><origin xyz="0.1 0 0"/><geometry><mesh filename="package://toypkg/meshes/cube.obj"/></geometry></collision></link>
  <link name="l3"><collision><geometry><mesh filename="meshes/cube.obj" scale="0.5 1 1"/></geometry></collision></link>
  <link name="finger"><collision><origin xyz="0 0.02 0"/><geometry><box size="0.02 0.02 0.06"/></geometry></collision></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.05" rpy="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2" upper="2.5" effort="50" velocity="1.5"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.01 0.2" rpy="0.2 -0.1 0.4"/><axis xyz="0 2 0"/><limit effort="20" velocity="2"/></joint>
  <joint name="f2" type="fixed"><parent link="l2"/><child link="l2b"/><origin xyz="0 0 0.05" rpy="0 0.5 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2b"/><child link="l3"/>
    <origin xyz="0.2 0 0" rpy="0 0 -0.7"/><axis xyz="1 1 0"/><limit lower="-0.1" upper="0.3" effort="100" velocity="0.5"/></joint>
  <joint name="grip" type="revolute"><parent link="l3"/><child link="finger"/>
    <origin xyz="0.05 0 0"/><axis xyz="1 0 0"/><limit lower="0.1" upper="0.8" effort="5" velocity="1"/></joint>
  <joint name="tipj" type="fixed"><parent link="l3"/><child link="tip"/><origin xyz="0.1 0 0" rpy="0 1.5707963 0"/></joint>
</robot>
"""

SRDF = """<?xml version="1.0"?>
<robot name="toy">
  <group name="arm"><chain base_link="base" tip_link="tip"/></group>
  <group name="two"><joint name="j1"/><joint name="j2"/></group>
  <group_state group="arm" name="ready"><joint name="j1" value="0.5"/><joint name="j2" value="-0.2"/><joint name="j3" value="0.1"/></group_state>
  <disable_collisions link1="base" link2="l2" reason="Never"/>
  <disable_collisions link1="l1" link2="l3" reason="Never"/>
</robot>
"""


@pytest.fixture()
def toy(tmp_path):
    """The toy URDF in a ROS-like layout: ``toypkg/meshes/cube.obj`` beside the URDF's folder contents."""
    (tmp_path / "toypkg" / "meshes").mkdir(parents=True)
    (tmp_path / "toypkg" / "meshes" / "cube.obj").write_text(CUBE_OBJ)
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "cube.obj").write_text(CUBE_OBJ)
    (tmp_path / "toy.urdf").write_text(URDF)
    (tmp_path / "toy.srdf").write_text(SRDF)
    return tmp_path


def test_every_joint_kind_limits_held_joint_and_group(toy):
    robot = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf", group="arm", hold={"grip": 0.4})
    assert robot.joint_names == ("j1", "j2", "j3")
    assert [j.kind for j in robot.tree.joints] == ["revolute", "continuous", "prismatic"]
    np.testing.assert_allclose(robot.lower, [-2.0, -np.pi, -0.1])
    np.testing.assert_allclose(robot.upper, [2.5, np.pi, 0.3])
    np.testing.assert_allclose(robot.max_velocity, [1.5, 2.0, 0.5])
    np.testing.assert_allclose(robot.max_torque, [50.0, 20.0, 100.0])
    np.testing.assert_allclose(robot.tree.joints[1].axis, [0.0, 1.0, 0.0])  # normalised
    np.testing.assert_allclose(robot.tree.joints[2].axis, [2 ** -0.5, 2 ** -0.5, 0.0])
    assert robot.tree.held == {"grip": 0.4}
    assert robot.tree.tip == "tip"
    np.testing.assert_allclose(robot.home, [0.5, -0.2, 0.1])  # the SRDF's group state
    # Bodies: l2b rides on l2 (fixed joint), the finger on l3 (held joint).
    assert [link.name for link in robot.links] == ["base", "l1", "l2", "l3"]
    assert {s.link for s in robot.links[2].shapes} == {"l2", "l2b"}
    assert {s.link for s in robot.links[3].shapes} == {"l3", "finger"}
    # Without hold, a held joint whose range excludes 0 sits at its lower limit.
    assert Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf").tree.held == {"grip": 0.1}
    two = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf", group="two")
    assert two.joint_names == ("j1", "j2") and "j3" in two.tree.held
    named = Robot.load(toy / "toy.urdf", group=["j1", "j2"])
    assert named.joint_names == ("j1", "j2")


def test_mesh_paths_scale_and_hull(toy):
    robot = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf")
    meshes = {s.link: s for link in robot.links for s in link.shapes if s.kind == "mesh"}
    assert meshes["l2b"].mesh == str((toy / "toypkg" / "meshes" / "cube.obj").resolve())  # package://
    assert meshes["l3"].mesh == str((toy / "meshes" / "cube.obj").resolve())  # relative
    assert len(meshes["l2b"].vertices) == 8  # the interior point is not a hull vertex
    np.testing.assert_allclose(np.ptp(meshes["l3"].vertices, axis=0), [0.05, 0.1, 0.1])  # scale 0.5 1 1
    assert str(toy / "toypkg") in robot.urdf() and "package://" not in robot.urdf()


def test_fk_matches_pinocchio_and_pybullet_on_every_link(toy):
    import pinocchio
    import pybullet as p

    robot = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf", hold={"grip": 0.4})
    rng = np.random.default_rng(3)
    Q = rng.uniform(robot.lower, robot.upper, size=(50, robot.dof))
    links = list(robot.tree.bodies)
    F = robot.frames(Q, links)
    model = pinocchio.buildModelFromXML(robot.urdf())
    data = model.createData()
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(robot.urdf_path(), useFixedBase=True, physicsClientId=cid)
        info = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(p.getNumJoints(body, physicsClientId=cid))]
        joint_of = {row[1].decode(): row[0] for row in info}
        link_of = {row[12].decode(): row[0] for row in info}
        p.resetJointState(body, joint_of["grip"], 0.4, physicsClientId=cid)
        for k, q in enumerate(Q):
            values = dict(zip(robot.joint_names, q), grip=0.4)
            full = np.zeros(model.nq)
            for name, v in values.items():
                jm = model.joints[model.getJointId(name)]
                if jm.nq == 2:  # a continuous joint: cos, sin
                    full[jm.idx_q:jm.idx_q + 2] = np.cos(v), np.sin(v)
                else:
                    full[jm.idx_q] = v
                if name in robot.joint_names:
                    p.resetJointState(body, joint_of[name], v, physicsClientId=cid)
            pinocchio.framesForwardKinematics(model, data, full)
            for i, name in enumerate(links):
                M = data.oMf[model.getFrameId(name)]
                np.testing.assert_allclose(F[k, i, :3, 3], M.translation, atol=1e-12)
                np.testing.assert_allclose(F[k, i, :3, :3], M.rotation, atol=1e-12)
                if name in link_of:  # PyBullet computes link states in single precision
                    state = p.getLinkState(body, link_of[name], computeForwardKinematics=True, physicsClientId=cid)
                    np.testing.assert_allclose(F[k, i, :3, 3], state[4], atol=1e-6, err_msg=name)
    finally:
        p.disconnect(cid)
    np.testing.assert_allclose(robot.fk(Q), robot.frames(Q, ["tip"])[:, 0])


def test_jacobian_matches_finite_differences(toy):
    robot = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf")
    q = np.array([0.3, -1.1, 0.05])
    J = robot.jacobian(q)
    eps = 1e-7
    for i in range(robot.dof):
        dq = np.zeros(robot.dof)
        dq[i] = eps
        dp = (robot.fk(q + dq)[:3, 3] - robot.fk(q - dq)[:3, 3]) / (2 * eps)
        np.testing.assert_allclose(J[:3, i], dp, atol=1e-7)
    assert np.allclose(J[3:, 2], 0.0)  # the prismatic joint turns nothing


def test_srdf_pairs_are_the_allowed_collisions(toy):
    from envs.collision.fast.geometry import robot_geometry

    robot = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf")
    assert set(robot.allowed_collisions) == {("base", "l2"), ("l1", "l3")}
    g = robot_geometry(robot)
    checked = {frozenset((g.names[s], g.names[t])) for s, t in g.self_pairs}
    # Not parent and child, not disabled: base-l2b, base-l3, base-finger, l1-l2b, l1-finger, l2-l3, l2-finger,
    # l2b-finger (l2b-l3 and l3-finger are parent and child; l2-l2b too).
    assert checked == {frozenset(p) for p in [("base", "l2b"), ("base", "l3"), ("base", "finger"), ("l1", "l2b"),
                                              ("l1", "finger"), ("l2", "l3"), ("l2", "finger"), ("l2b", "finger")]}


@pytest.mark.parametrize("change, message", [
    (("meshes/cube.obj", "meshes/nothere.obj"), "nothere.obj"),
    (('type="prismatic"', 'type="floating"'), "floating"),
    (('<child link="l3"/>', '<child link="l9"/>'), "l9"),
])
def test_malformed_urdf_names_what_is_wrong(toy, change, message):
    path = toy / "bad.urdf"
    path.write_text(URDF.replace(*change))
    with pytest.raises(RobotFileError, match=message):
        Robot.load(path)


def test_group_that_is_not_a_chain_is_refused(toy):
    with pytest.raises(RobotFileError, match="serial chain"):
        Robot.load(toy / "toy.urdf", group=["j1", "grip", "j3"])
    with pytest.raises(RobotFileError, match="no group 'legs'"):
        Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf", group="legs")
    with pytest.raises(ValueError, match="URDF robots only"):
        Robot.load("irb140", group="arm")


def test_panda_fk_equals_pinocchio_and_pybullet_on_1000_configurations():
    import pinocchio
    import pybullet as p

    robot = Robot.load("panda")
    assert robot.dof == 7 and robot.tree.tip == "panda_link8" and len(robot.allowed_collisions) == 34
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, size=(1000, 7))
    links = list(robot.tree.bodies)
    F = robot.frames(Q, links)
    model = pinocchio.buildModelFromXML(robot.urdf())
    data = model.createData()
    ids = [model.getFrameId(name) for name in links]
    index = [model.joints[model.getJointId(n)].idx_q for n in robot.joint_names]
    pin_err = 0.0
    for k, q in enumerate(Q):
        full = np.zeros(model.nq)
        full[index] = q
        pinocchio.framesForwardKinematics(model, data, full)
        for i, fid in enumerate(ids):
            pin_err = max(pin_err, np.abs(F[k, i, :3, 3] - data.oMf[fid].translation).max())
    assert pin_err < 1e-9
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(robot.urdf_path(), useFixedBase=True, physicsClientId=cid)
        info = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(p.getNumJoints(body, physicsClientId=cid))]
        joint_of = {row[1].decode(): row[0] for row in info}
        link_of = {row[12].decode(): row[0] for row in info}
        bullet_err = 0.0
        for k, q in enumerate(Q):
            for name, v in zip(robot.joint_names, q):
                p.resetJointState(body, joint_of[name], v, physicsClientId=cid)
            for i, name in enumerate(links):
                if name in link_of:
                    state = p.getLinkState(body, link_of[name], computeForwardKinematics=True, physicsClientId=cid)
                    bullet_err = max(bullet_err, np.abs(F[k, i, :3, 3] - state[4]).max())
    finally:
        p.disconnect(cid)
    # PyBullet's link states are single precision (0.333 m reads back as 0.33300000429): 1e-9 is out of its reach.
    assert bullet_err < 1e-6


def test_irb140_written_as_urdf_and_read_back_has_the_same_fk_and_collisions():
    import scenes
    from envs.collision.bullet.world import World
    from envs.collision.fast import FastChecker

    irb = Robot.load("irb140")
    back = Robot.load(irb.urdf_path())
    assert back.joint_names == irb.joint_names and back.tree.tip == "tool0"
    np.testing.assert_array_equal(back.lower, irb.lower)
    rng = np.random.default_rng(5)
    Q = rng.uniform(irb.lower, irb.upper, size=(400, 6))
    np.testing.assert_allclose(back.fk(Q), irb.fk(Q), atol=1e-12)
    np.testing.assert_allclose(back.link_frames(Q), irb.link_frames(Q), atol=1e-12)
    scene = scenes.load("table")
    fast = FastChecker(irb, scene).is_valid_batch(Q)
    assert 0.2 < fast.mean() < 0.95
    np.testing.assert_array_equal(FastChecker(back, scene).is_valid_batch(Q), fast)
    with World(irb, scene) as a, World(back, scene) as b:
        np.testing.assert_array_equal(b.is_valid_batch(Q), a.is_valid_batch(Q))
