"""MotionBenchMaker-style planning problems for any cellplan robot: perturb a scene as its variation
file says, place it in front of the robot, and turn the object-relative end-effector queries into a
joint-space start and goal by analytic inverse kinematics (collision-free, within the query's tolerance).

Frames. The scene (MotionBenchMaker's ``base_link`` frame) is placed in the robot's base frame by a
``Placement`` (x, y, z, yaw: the scene frame's origin and heading in the robot base frame). The
variation's ``World`` offset is applied after it, in the robot base frame, so its yaw turns the scene
about the robot's vertical axis 1 (MotionBenchMaker turns it about the scene origin, which sits near
its robots' bases). The scene's ground (z = 0 of the scene frame) gets a floor; when it lies below
the robot's base plane the robot stands on a pedestal (both have role "floor").

End effector. MotionBenchMaker's end-effector frame has x as the approach direction; cellplan's flange
(tool0) has z. ``EE_OFFSET`` = Ry(-90 deg) maps one to the other (at q = 0 the IRB140's end-effector
frame is then the identity orientation: tool pointing along +x, up is +z); no tool length, the
end-effector point is the flange centre.

Start. From the queries file's ``start_queries`` when it has them (table under-pick); otherwise, with
``start="ready"`` (the default), the robot's ready configuration (``READY`` for the IRB140: arm folded
over the base, flange down), the fixed start MotionBenchMaker uses for goal-only query files; with
``start="queries"``, a goal query too, at another object than the goal's where the query lists
several (the bookshelves: from in front of one can to in front of another).

A problem is drawn from ``numpy.random.default_rng([seed, index])``: the same seed gives the same
problems, and sets of different seeds share none. A problem whose scene hits the robot's base, whose
start is in collision, or whose goal has no collision-free IK solution within tolerance (after
``IK_TRIES`` poses per query) is skipped and its reason counted.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

import scenes
from scenes import mbm
from envs.robot.kinematics import ik

#: Flange (tool0) -> MotionBenchMaker end-effector frame: Ry(-90 deg), no translation.
EE_OFFSET = np.array([[0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

#: The IRB140's start for goal-only query files (rad): upper arm 30 deg back, forearm 30 deg down,
#: wrist bent 60 deg, so the flange (0.30 m out, 0.61 m up) points down over the base.
READY = {"irb140": np.radians([0.0, -30.0, 30.0, 0.0, 60.0, 0.0])}

#: Where a goal-only query file's start comes from (see the module docstring).
START_MODES = ("ready", "queries")

#: Poses drawn within a query's tolerance (and objects of its list) before a goal counts as unreachable.
IK_TRIES = 24


@dataclass(frozen=True)
class Placement:
    """The scene frame in the robot base frame: origin (m) and yaw (rad) about the vertical."""

    x: float
    y: float
    z: float
    yaw: float = 0.0

    def matrix(self) -> np.ndarray:
        """(4, 4) transform robot base <- scene."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0, self.x], [s, c, 0, self.y], [0, 0, 1, self.z], [0, 0, 0, 1.0]])

    def text(self) -> str:
        """``x y z yaw_deg`` as ``--placement`` takes it."""
        return f"{self.x:g} {self.y:g} {self.z:g} {math.degrees(self.yaw):g}"


#: Documented IRB140 placements, chosen by a survey of placements (x, z on a 0.1 m grid, 60 problems
#: each; docs/motionbenchmaker.md): the middle of the region where the most problems have a valid IK
#: start and goal. Negative z: the robot stands on a pedestal that high above the scene's ground.
PLACEMENTS: dict[str, Placement] = {
    "bookshelf_small": Placement(0.10, 0.0, -0.70),
    "bookshelf_tall": Placement(0.10, 0.0, -0.40),
    "bookshelf_thin": Placement(0.00, 0.0, -0.40),
    "box": Placement(-0.10, 0.0, -0.80),
    "table_pick": Placement(0.00, 0.0, -0.20),
    "table_under_pick": Placement(0.00, 0.0, -0.20),
}


def parse_placement(text: str) -> Placement:
    """``"x y z yaw_deg"`` (m, m, m, degrees) or a family name of ``PLACEMENTS``."""
    if text in PLACEMENTS:
        return PLACEMENTS[text]
    fields = text.replace(",", " ").split()
    try:
        values = [float(v) for v in fields]
    except ValueError:
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"placement {text!r} must be four numbers 'x y z yaw_deg' (m, degrees) or a family "
                         f"name: {', '.join(PLACEMENTS)}")
    return Placement(values[0], values[1], values[2], math.radians(values[3]))


@dataclass(frozen=True)
class ProblemSpec:
    """What a problem set is made of: family name (a label), the three config files, the placement."""

    family: str
    scene: str
    variation: str
    queries: str
    placement: Placement
    start: str = "ready"

    def __post_init__(self) -> None:
        if self.start not in START_MODES:
            raise ValueError(f"start must be one of {', '.join(START_MODES)}, got {self.start!r}")

    @classmethod
    def for_family(cls, family: str, placement: Placement | None = None, scene=None, variation=None, queries=None,
                   start: str = "ready"):
        """A family's shipped files (each overridable) and its documented placement (or ``placement``)."""
        defaults = mbm.FAMILIES.get(family)
        if defaults is None and None in (scene, variation, queries):
            raise ValueError(f"family {family!r} is not one of {', '.join(mbm.FAMILIES)}: give --scene, "
                             "--variation and --queries")
        if placement is None:
            if family not in PLACEMENTS:
                raise ValueError(f"family {family!r} has no documented placement; give --placement 'x y z yaw_deg'")
            placement = PLACEMENTS[family]
        files = [str(mbm.resolve(given or default)) for given, default in
                 zip((scene, variation, queries), defaults or (None, None, None))]
        return cls(family, *files, placement, start)


@dataclass
class Problem:
    """One generated problem. ``scene`` is in the robot base frame (floor included); ``start``/``goal``
    (dof,) rad; ``*_query``: the tag, object, target pose (4, 4) of the end-effector frame and the
    tolerances, or None for the ready start."""

    family: str
    index: int
    seed: int
    scene: scenes.Scene
    start: np.ndarray
    goal: np.ndarray
    goal_query: dict
    start_query: dict | None = None
    world_offset: np.ndarray = field(default_factory=lambda: np.eye(4))

    @property
    def tag(self) -> str:
        """``start_tag->goal_tag`` (``ready`` for the ready start)."""
        start = self.start_query["tag"] if self.start_query else "ready"
        return f"{start}->{self.goal_query['tag']}"


#: The IRB140 base's footprint (m): the pedestal under it has this size (x, y) and centre offset x.
PEDESTAL_FOOTPRINT = (0.40, 0.32, -0.03)


def ground(z: float) -> list[scenes.SceneObject]:
    """The floor at the scene's ground level ``z`` (m, robot base frame; the base plane when ``z >= 0``)
    and, when the ground lies lower, a pedestal from it up to the robot's base (both role "floor")."""
    top = min(0.0, z)
    floor = scenes.floor()
    objects = [scenes.SceneObject("floor", "box", floor.size, (0.0, 0.0, top - floor.size[2] / 2), role="floor")]
    if top < -1e-3:
        lx, ly, cx = PEDESTAL_FOOTPRINT
        objects.append(scenes.SceneObject("pedestal", "box", (lx, ly, -top), (cx, 0.0, top / 2), role="floor"))
    return objects


class Generator:
    """Draws the problems of one spec for one robot over one collision checker (``set_scene`` is called)."""

    def __init__(self, spec: ProblemSpec, robot, checker, ready=None):
        self.spec, self.robot, self.checker = spec, robot, checker
        self.base_scene = scenes.load(spec.scene)
        self.variations = mbm.read_variations(spec.variation)
        self.queries = mbm.read_queries(spec.queries)
        default_ready = READY.get(robot.name.split("-")[0], np.zeros(robot.dof))
        self.ready = np.asarray(default_ready if ready is None else ready, dtype=float)

    def problem(self, seed: int, index: int) -> Problem | str:
        """Problem ``index`` of seed ``seed``, or the reason it was skipped."""
        rng = np.random.default_rng([seed, index])
        drawn = mbm.perturb(self.base_scene, self.variations, rng, self.spec.variation)
        T = drawn.world @ self.spec.placement.matrix()
        scene = mbm.transformed(drawn.scene, T, name=f"{self.spec.family}-{seed}-{index}")
        scene = scene.with_objects(ground(float(T[2, 3])))
        try:
            self.checker.set_scene(scene)
        except ValueError:
            return "scene intersects the robot's base"
        if self.queries.starts or self.spec.start == "queries":
            start_query = self._solve(self.queries.starts or self.queries.goals, scene, rng, near=self.ready)
            if isinstance(start_query, str):
                return f"start: {start_query}"
            start = start_query.pop("q")
        else:
            start_query, start = None, self.ready
            if not self.checker.is_valid(start):
                return "ready start in collision"
        goal_query = self._solve(self.queries.goals, scene, rng, near=start,
                                 avoid=start_query["object"] if start_query else None)
        if isinstance(goal_query, str):
            return f"goal: {goal_query}"
        goal = goal_query.pop("q")
        return Problem(self.spec.family, index, seed, scene, np.array(start), goal, goal_query, start_query, drawn.world)

    def _solve(self, queries, scene, rng, near, avoid: str | None = None) -> dict | str:
        """A collision-free IK solution nearest ``near`` for a random (query, object, pose within
        tolerance), as a query record with ``q``; or why there is none. Object ``avoid`` is not drawn
        where the query lists others."""
        reached = False
        for _ in range(IK_TRIES):
            query = queries[int(rng.integers(len(queries)))]
            objects = [o for o in query.objects if o != avoid] or list(query.objects)
            obj = objects[int(rng.integers(len(objects)))]
            target = mbm.target_pose(scene, query, obj)  # the placed object's pose @ the offset
            pose = target @ _jitter(query, rng) @ np.linalg.inv(EE_OFFSET)
            solutions = ik(self.robot, pose)
            reached |= len(solutions) > 0
            valid = [q for q in solutions if self.checker.is_valid(q)]
            if valid:
                q = min(valid, key=lambda v: float(np.linalg.norm(v - near)))
                return {"tag": query.tag, "object": obj, "target": target, "q": q,
                        "position_tol": list(query.position_tol), "orientation_tol": list(query.orientation_tol)}
        return "IK solutions all in collision" if reached else "out of reach"


def _jitter(query: mbm.Query, rng: np.random.Generator) -> np.ndarray:
    """A pose offset within the query's tolerances: uniform position per axis and rotation-vector
    component (target frame)."""
    dp = rng.uniform(-1.0, 1.0, 3) * np.array(query.position_tol)
    dr = rng.uniform(-1.0, 1.0, 3) * np.array(query.orientation_tol)
    J = np.eye(4)
    J[:3, :3] = _rotvec_matrix(dr)
    J[:3, 3] = dp
    return J


def _rotvec_matrix(r: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(r))
    if angle < 1e-15:
        return np.eye(3)
    k = r / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def generate(spec: ProblemSpec, robot, checker, count: int, seed: int, progress: bool = False,
             ready=None) -> tuple[list[Problem], Counter]:
    """Problems ``0 .. count-1`` of ``seed``: the valid ones and a count of skip reasons."""
    from tqdm import tqdm

    gen = Generator(spec, robot, checker, ready)
    problems, skipped = [], Counter()
    for index in tqdm(range(count), desc=f"problems {spec.family}", unit="problem", disable=not progress):
        result = gen.problem(seed, index)
        if isinstance(result, str):
            skipped[result] += 1
        else:
            problems.append(result)
    return problems, skipped
