"""The collision contract, on analytic cases: an obstacle placed at a known gap from a link whose
geometry the robot file states. "Touching allowed, penetration not" holds to 0.01 mm for every pair
with a box, sphere or capsule, and to 0.05 mm between two cylinders (GJK on two implicit cylinders);
``clearance`` reports the gap to 0.01 mm. Before, the robot's URDF cylinders were loaded as convex
hulls with a 1 mm margin: link_6 collided with anything within 1 mm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import World
from scenes import Scene, SceneObject, quaternion_from_rpy

# The IRB140 at q = 0 (envs/robot/data/irb140.toml, base frame): link_6 is a cylinder of radius 0.032 m
# along x from x = 0.500 to 0.515 m at z = 0.712 m (its end face is the flange); link_4 is a capsule
# of radius 0.055 m along x from 0.23 to 0.37 m at z = 0.712 m, the arm's highest part there.
FACE_X, AXIS_Z = 0.515, 0.712
RIM_BOTTOM = AXIS_Z - 0.032
CAPSULE_TOP = AXIS_Z + 0.055
ALONG_X, ALONG_Y = quaternion_from_rpy(0.0, math.pi / 2, 0.0), quaternion_from_rpy(math.pi / 2, 0.0, 0.0)

#: name -> (object at gap g metres, tolerance m)
CASES = {
    "box against link_6's end face": (
        lambda g: SceneObject("o", "box", (0.1, 0.3, 0.3), position=(FACE_X + g + 0.05, 0.0, AXIS_Z)), 1e-5),
    "sphere against link_6's end face": (
        lambda g: SceneObject("o", "sphere", (0.05,), position=(FACE_X + g + 0.05, 0.0, AXIS_Z)), 1e-5),
    "cylinder side against link_6's end face": (
        lambda g: SceneObject("o", "cylinder", (0.05, 0.3), position=(FACE_X + g + 0.05, 0.0, AXIS_Z)), 5e-5),
    "box under link_6's rim": (
        lambda g: SceneObject("o", "box", (0.011, 0.2, 0.02), position=(0.5075, 0.0, RIM_BOTTOM - g - 0.01)), 1e-5),
    "parallel cylinder under link_6's rim": (
        lambda g: SceneObject("o", "cylinder", (0.02, 0.011), position=(0.5075, 0.0, RIM_BOTTOM - g - 0.02),
                              orientation=ALONG_X), 5e-5),
    "crossed cylinder under link_6's rim": (
        lambda g: SceneObject("o", "cylinder", (0.005, 0.2), position=(0.5075, 0.0, RIM_BOTTOM - g - 0.005),
                              orientation=ALONG_Y), 5e-5),
    "box on link_4's capsule": (
        lambda g: SceneObject("o", "box", (0.11, 0.2, 0.1), position=(0.305, 0.0, CAPSULE_TOP + g + 0.05)), 1e-5),
    "sphere on link_4's capsule": (
        lambda g: SceneObject("o", "sphere", (0.05,), position=(0.305, 0.0, CAPSULE_TOP + g + 0.05)), 1e-5),
    "cylinder on link_4's capsule": (
        lambda g: SceneObject("o", "cylinder", (0.05, 0.1), position=(0.305, 0.0, CAPSULE_TOP + g + 0.05),
                              orientation=ALONG_Y), 1e-5),
}
Q0 = np.zeros(6)


@pytest.fixture(scope="module")
def world(robot):
    with World(robot, None) as w:
        yield w


@pytest.mark.parametrize("case", list(CASES))
def test_touching_is_allowed_and_penetration_is_not(world, case):
    make, tol = CASES[case]
    link = "link_4" if "link_4" in case else "link_6"
    world.set_scene(Scene("gap", (make(tol),)))
    assert world.is_valid(Q0), f"{case}: a gap of {tol * 1000:g} mm counts as a collision"
    assert world.why_invalid(Q0) is None
    world.set_scene(Scene("gap", (make(-tol),)))
    assert not world.is_valid(Q0), f"{case}: a penetration of {tol * 1000:g} mm is not seen"
    assert world.why_invalid(Q0).startswith(f"collision: {link} touches o")
    for gap in (0.002, 0.02):
        world.set_scene(Scene("gap", (make(gap),)))
        assert world.clearance(Q0) == pytest.approx(gap, abs=tol)


@pytest.mark.parametrize("case", ["box against link_6's end face", "sphere on link_4's capsule",
                                  "parallel cylinder under link_6's rim"])
def test_a_margin_moves_the_contract_outwards(robot, case):
    """Before, a positive margin was silently ignored: PyBullet's contact points do not report pairs
    a few millimetres apart, so a box 1 mm from the flange was valid with a 5 mm margin."""
    make, tol = CASES[case]
    link = "link_4" if "link_4" in case else "link_6"
    with World(robot, None, margin=0.005) as world:
        for gap, valid in ((0.02, True), (0.005 + tol, True), (0.005 - tol, False), (0.001, False), (-0.001, False)):
            world.set_scene(Scene("gap", (make(gap),)))
            assert world.is_valid(Q0) == valid, (gap, valid)
            assert world.is_valid_batch(Q0[None])[0] == valid
        world.set_scene(Scene("gap", (make(0.002),)))
        assert world.why_invalid(Q0) == f"collision: {link} is 2.0 mm from o, closer than the margin of 5.0 mm"
        assert not world.motion_valid(Q0, Q0)


def test_a_margin_applies_to_self_collision_too(robot):
    """q5 folds the flange towards the forearm: with a margin, configurations that are valid without
    one but closer than the margin to self-contact are refused, and nothing refused without a margin
    becomes valid with one."""
    rng = np.random.default_rng(7)
    Q = rng.uniform(robot.lower, robot.upper, (400, 6))
    with World(robot, None) as plain, World(robot, None, margin=0.01) as careful:
        a = plain.is_valid_batch(Q)
        b = careful.is_valid_batch(Q)
    assert not np.any(b & ~a)
    assert np.sum(a & ~b) >= 1
