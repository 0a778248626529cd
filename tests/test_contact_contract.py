"""The collision contract, on analytic cases: an obstacle placed at a known gap from a link whose
geometry the robot file states.

Faces (``CASES``, both backends): "touching allowed, penetration not" holds to 0.01 mm for every pair
with a box, sphere or capsule, and to 0.05 mm between two cylinders in PyBullet (GJK on two implicit
cylinders); ``clearance`` reports the gap to 0.01 mm. Before, the robot's URDF cylinders were loaded as
convex hulls with a 1 mm margin: link_6 collided with anything within 1 mm.

Edges, rims and corners (``EDGE_CASES``): a box corner or edge, a cylinder rim, a mesh hull or a sphere
against link_6's rim, link_4's capsule or a box flange, placed with ``envs.collision.search.Obstacle``
so that the plane through the two touching points separates them: the exact signed distance is the
gap (checked with coal). The fast backend flips there to 0.01 mm; PyBullet, whose boxes and cylinders
have edges rounded by Bullet's 1 mm margin and whose meshes are swept 1 mm outward, flips up to
1.15 mm inside at edges and 1 mm outside at meshes (closed forms below; exact between two boxes).
Before, the fast backend imitated PyBullet's rounding (a box corner on the flange's rim was valid
0.94 mm deep)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pathlib import Path

import envs.robot
from envs import Robot, World
from envs.collision.exact import coal_distance, robot_solids, scene_solids, support_distance
from envs.collision.fast import FastChecker
from envs.collision.search import Obstacle, flip_gap, rotation_taking, search_probes, search_self, support_point
from scenes import Scene, SceneObject, quaternion_from_rpy

# The IRB140 at q = 0 (envs/robot/data/irb140.toml, base frame): link_6 is a cylinder of radius 0.032 m
# along x from x = 0.488 to 0.515 m at z = 0.712 m (its end face is the flange); link_4 is a capsule
# of radius 0.055 m along x from 0.23 to 0.345 m at z = 0.712 m, the arm's highest part there.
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


# ---------------------------------------------------------------------- edges, rims and corners
def _unit(*v: float) -> np.ndarray:
    return np.array(v, dtype=float) / np.linalg.norm(v)


def _facing(local: np.ndarray, n: np.ndarray, axis: np.ndarray | None = None, along: np.ndarray | None = None):
    """A rotation taking the obstacle's local direction ``local`` onto -n, spun about n so that its local
    ``axis`` (an edge's direction) lies along ``along`` (perpendicular to n)."""
    R = rotation_taking(_unit(*local), -n)
    if axis is not None:
        now = R @ axis
        angle = math.atan2(float(np.dot(n, np.cross(now, along))), float(np.dot(now, along)))
        c, s = math.cos(angle), math.sin(angle)
        K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
        R = (np.eye(3) + s * K + (1 - c) * K @ K) @ R
    return R


RIM = _unit(1, 0, -1)  # link_6's rim, lowest point: between its axis (+x) and its radial (-z) direction
UP, CAP = _unit(0, 0, 1), _unit(1, 0, 1)  # link_4's capsule: its top line, its end cap
CORNER, EDGE, Z = (1, 1, 1), (1, 1, 0), np.array([0.0, 0.0, 1.0])  # a box corner, an edge along local z
TANGENT = np.array([0.0, 1.0, 0.0])  # the rim's (and the capsule top line's crossing) direction
BOX_FLANGE = '{ type = "box", center = [0.5015, 0.0, 0.712], size = [0.027, 0.05, 0.05] }'

# PyBullet's flips in closed form: Bullet's margin m rounds a box edge or cylinder rim so that its surface
# lies (sqrt(2) - 1) m inside the sharp edge along the diagonal normal, a box corner (sqrt(3) - 1) m; it
# sweeps a mesh hull m outward; between two boxes its box-box collider is exact.
M = 1e-3
E, C = (math.sqrt(2) - 1) * M, (math.sqrt(3) - 1) * M


def _near(x: float) -> tuple[float, float]:
    return x - 5e-6, x + 5e-6


#: name -> (robot: "irb140" or "box flange", robot shape index, n, obstacle, PyBullet's flip (m, a band))
EDGE_CASES = {
    "box corner on link_6's rim": (
        "irb140", 8, RIM, Obstacle("box", (0.03, 0.03, 0.03), _facing(CORNER, RIM)), _near(-(C + E))),
    "box edge along link_6's rim": (
        "irb140", 8, RIM, Obstacle("box", (0.03, 0.03, 0.03), _facing(EDGE, RIM, Z, TANGENT)), _near(-2 * E)),
    "box edge across link_6's rim": (
        "irb140", 8, RIM, Obstacle("box", (0.03, 0.03, 0.03), _facing(EDGE, RIM, Z, np.cross(RIM, TANGENT))),
        (-(C + E), -2 * E)),
    "cylinder rim on link_6's rim": (
        "irb140", 8, RIM, Obstacle("cylinder", (0.02, 0.03), _facing((1, 0, 1), RIM)), _near(-2 * E)),
    "sphere on link_6's rim": ("irb140", 8, RIM, Obstacle("sphere", (0.02,), np.eye(3)), _near(-E)),
    "mesh corner on link_6's rim": (
        "irb140", 8, RIM, Obstacle("mesh", (0.03, 0.03, 0.03), _facing(CORNER, RIM)), _near(M - E)),
    "box corner on link_4's capsule": (
        "irb140", 6, UP, Obstacle("box", (0.03, 0.03, 0.03), _facing(CORNER, UP)), _near(-C)),
    "box edge across link_4's capsule": (
        "irb140", 6, UP, Obstacle("box", (0.03, 0.03, 0.03), _facing(EDGE, UP, Z, TANGENT)), _near(-E)),
    "box corner on link_4's end cap": (
        "irb140", 6, CAP, Obstacle("box", (0.03, 0.03, 0.03), _facing(CORNER, CAP)), _near(-C)),
    "mesh face on link_4's capsule": (
        "irb140", 6, UP, Obstacle("mesh", (0.03, 0.03, 0.03), _facing((0, 0, 1), UP)), _near(M)),
    "box corner on a box flange's corner": (
        "box flange", 8, _unit(1, 1, 1), Obstacle("box", (0.03, 0.03, 0.03), _facing(CORNER, _unit(1, 1, 1))),
        _near(0.0)),
    "box edge across a box flange's edge": (
        "box flange", 8, _unit(1, 1, 0),
        Obstacle("box", (0.03, 0.03, 0.03), _facing(EDGE, _unit(1, 1, 0), Z, np.cross(_unit(1, 1, 0), Z))),
        _near(0.0)),
    "cylinder rim on a box flange's edge": (
        "box flange", 8, _unit(1, 1, 0), Obstacle("cylinder", (0.02, 0.03), _facing((1, 0, 1), _unit(1, 1, 0))),
        _near(-2 * E)),
    "mesh corner on a box flange's face": (
        "box flange", 8, _unit(0, 0, 1), Obstacle("mesh", (0.03, 0.03, 0.03), _facing(CORNER, _unit(0, 0, 1))),
        _near(M)),
}


@pytest.fixture(scope="module")
def robots(robot, tmp_path_factory):
    """The IRB140, and the IRB140 with a 27 x 50 x 50 mm box for a flange (box against box)."""
    text = (Path(envs.robot.__file__).parent / "data" / "irb140.toml").read_text()
    flange = '{ type = "cylinder", from = [0.488, 0.0, 0.712], to = [0.515, 0.0, 0.712], radius = 0.032 }'
    assert flange in text
    path = tmp_path_factory.mktemp("robots") / "irb140-box-flange.toml"
    path.write_text(text.replace(flange, BOX_FLANGE).replace('name = "irb140"', 'name = "irb140-box-flange"', 1))
    return {"irb140": robot, "box flange": Robot.load(str(path))}


def _probe(robots, case: str):
    which, shape, n, obstacle, band = EDGE_CASES[case]
    robot = robots[which]
    _, solid = robot_solids(robot, Q0)[shape]
    point = support_point(solid, n)
    return robot, solid, lambda gap: Scene("gap", (obstacle.placed(point, n, gap),)), band


@pytest.mark.parametrize("case", list(EDGE_CASES))
def test_the_exact_signed_distance_of_each_edge_case_is_its_gap(robots, case):
    """The closed form the cases rely on, checked by coal and by the support-function bound."""
    robot, solid, make, _ = _probe(robots, case)
    for gap in (5e-4, 1e-5):
        obstacle = scene_solids(make(gap))[0]
        assert coal_distance(solid, obstacle) == pytest.approx(gap, abs=1e-7)
        assert support_distance(solid, obstacle) == pytest.approx(gap, abs=1e-8)
    assert coal_distance(solid, scene_solids(make(-1e-4))[0]) < 0


def _flip(checker, make, low: float = -2e-3, high: float = 2e-3) -> float:
    """The gap (m) where ``checker`` starts calling the case valid, to 1e-8 m."""
    def valid(gap: float) -> bool:
        checker.set_scene(make(gap))
        return checker.is_valid(Q0)

    found = flip_gap(valid, low, high, tolerance=1e-8)
    assert found is not None, f"the case does not bracket a flip between {low * 1000:g} and {high * 1000:g} mm"
    return found


@pytest.mark.parametrize("case", list(EDGE_CASES))
def test_the_fast_backend_flips_at_the_exact_contact_at_edges_and_corners(robots, case):
    """No overlap deeper than 0.01 mm is valid, and a gap of 0.01 mm is; clearance is the gap."""
    robot, solid, make, _ = _probe(robots, case)
    fast = FastChecker(robot, make(0.01))
    flip = _flip(fast, make)
    assert -1e-5 <= flip <= 1e-5, f"{case}: flips at {flip * 1000:+.4f} mm"
    fast.set_scene(make(-1e-4))
    assert fast.why_invalid(Q0).startswith(f"collision: {solid.name} touches o")
    fast.set_scene(make(0.002))
    assert fast.clearance(Q0) == pytest.approx(0.002, abs=1e-6)


@pytest.mark.parametrize("case", list(EDGE_CASES))
def test_pybullet_flips_inside_edges_and_outside_meshes_by_its_margin(robots, case):
    """PyBullet, the simulator, is left as it is: it flips where its 1 mm margin says (edges, rims and
    corners rounded: up to 1.15 mm inside; meshes 1 mm fatter; two boxes exact)."""
    robot, _, make, (low, high) = _probe(robots, case)
    with World(robot, make(0.01)) as world:
        flip = _flip(world, make)
    assert low <= flip <= high, f"{case}: PyBullet flips at {flip * 1000:+.4f} mm"


def test_a_margin_moves_the_contract_outwards_at_a_corner_too(robots):
    robot, _, make, _ = _probe(robots, "box corner on link_6's rim")
    fast = FastChecker(robot, make(0.01), margin=0.005)
    assert 0.005 - 1e-5 <= _flip(fast, make, 0.003, 0.007) <= 0.005 + 1e-5
    fast.set_scene(make(0.002))
    assert fast.why_invalid(Q0) == "collision: link_6 is 2.0 mm from o, closer than the margin of 5.0 mm"


# ---------------------------------------------------------------------- the README's figures
README = Path(__file__).resolve().parents[1] / "README.md"
#: A README example line whose comment starts with the value it returns: code  # 'text' | True | False
CLAIM = re.compile(r"^(?P<indent>\s*)(?P<code>\S.*?)\s+#\s*(?P<literal>'[^']*'|True|False)(?![\w'])")


def _python_blocks(title: str) -> list[str]:
    text = README.read_text()
    start = text.index(f"\n{title}\n")
    end = text.find("\n## ", start + 1)
    return re.findall(r"```python\n(.*?)```", text[start:end if end > 0 else None], re.S)


@pytest.mark.parametrize("title", ["## The world (`envs.World`)", "## Fast collision checking (`envs.collision.fast`)"])
def test_the_readmes_example_outputs_are_what_the_code_returns(title):
    """Each example line commented with a value (a sentence, True, False) returns that value."""
    claims: list[tuple[str, object, object]] = []
    blocks = _python_blocks(title)
    assert blocks, f"no python example under {title}"
    for block in blocks:
        lines = [f"{m['indent']}_claim({m['code']!r}, {m['code']}, {m['literal']})"
                 if (m := CLAIM.match(line)) else line for line in block.splitlines()]
        exec(compile("\n".join(lines), str(README), "exec"),
             {"_claim": lambda code, got, said: claims.append((code, got, said))})
    assert len(claims) >= 2
    for code, got, said in claims:
        assert got == said, f"README, {title}: {code} returns {got!r}, the README says {said!r}"


def test_the_readmes_wrist_gap_is_the_exact_one(robot):
    """The robot section's "link 4 and flange keep X mm apart over the whole +-115 deg of axis 5": the
    exact (coal) distance of the two shapes, smallest over a sweep of q5 (q4 and q6 do not change it)."""
    stated = float(re.search(r"its shapes keep ([0-9.]+) mm apart", README.read_text())[1])
    sweep = np.linspace(robot.lower[4], robot.upper[4], 461)
    closest = min(coal_distance(solids[6][1], solids[8][1])
                  for solids in (robot_solids(robot, np.array([0, 0, 0, 0, q5, 0])) for q5 in sweep))
    assert (solids := robot_solids(robot, Q0))[6][1].name == "link_4" and solids[8][1].name == "link_6"
    assert stated == pytest.approx(closest * 1000, abs=0.005)


def test_a_small_adversarial_search_finds_no_overlap_the_fast_backend_accepts(robot):
    """``scripts/search_contract.py`` in small: random obstacles against rims, sides and capsules and
    random self-collision segments, judged by coal and the support bound: the fast backend accepts no
    overlap of the exact shapes beyond 0.01 mm, and flips no deeper."""
    rng = np.random.default_rng(3)
    with World(robot) as world, FastChecker(robot) as fast:
        checkers = {"fast": fast, "pybullet": world}
        findings = search_probes(robot, checkers, 6, rng) + search_self(robot, checkers, 2, rng)
    assert len(findings) >= 8
    assert max(f.verdicts["fast"].depth for f in findings if "fast" in f.verdicts) <= 1e-5
    flips = [f.flips["fast"] for f in findings if f.flips.get("fast") is not None]
    assert flips and min(flips) >= -1e-5
