"""Planning problems in random scenes: a collision-free start and goal whose straight segment is
blocked, drawn with a seed, and solved by a classical planner.

Scene seeds of the training and the evaluation split come from disjoint ranges (``scene_seed``), so
a model is never evaluated in a scene it was trained in.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

import scenes
from envs import CollisionChecker
from scenes import quaternion_matrix

#: Scene seeds: problem ``i`` of split ``train`` uses ``base + i``, of ``eval`` ``base + EVAL_OFFSET + i``.
EVAL_OFFSET = 10_000_000
SEED_STRIDE = 100_000_000

#: The classical planner that labels the data, and its budget per problem (s).
LABEL_PLANNER = "RRTConnect"
LABEL_TIME = 2.0


@dataclass(frozen=True)
class Labelling:
    """How blocked training problems are labelled: ``planner`` (an OMPL planner name) for up to
    ``seeds`` runs of ``time_limit`` s each (planner seeds s, s + 1, ... from the problem's own seed s;
    the first exact solution is kept)."""

    planner: str = LABEL_PLANNER
    time_limit: float = LABEL_TIME
    seeds: int = 1

    def __post_init__(self):
        if not self.time_limit > 0 or self.seeds < 1:
            raise ValueError(f"the labelling time ({self.time_limit} s) must be positive and the seeds "
                             f"({self.seeds}) at least 1")


#: Motion-check resolution (rad) used to decide that a straight segment is blocked.
BLOCKED_RESOLUTION = np.radians(0.5)

#: Kinds of queries: "blocked" (random valid start and goal whose straight segment is blocked, any
#: family) and "reach-in" (MotionBenchMaker-style, shelf family only: start and goal with the flange
#: inside two different shelf compartments, pointing in, solved by inverse kinematics: the arm must
#: leave one narrow opening and enter another).
QUERY_KINDS = ("blocked", "reach-in")


def scene_seed(seed: int, split: str, index: int) -> int:
    """The scene seed of problem ``index`` of ``split`` ('train' or 'eval') for dataset seed ``seed``."""
    if split not in ("train", "eval"):
        raise ValueError(f"split must be 'train' or 'eval', got {split!r}")
    return seed * SEED_STRIDE + (EVAL_OFFSET if split == "eval" else 0) + index


@dataclass(frozen=True)
class Problem:
    """A query in a random scene: the scene's family and seed (the scene is regenerated from them),
    start and goal (6,) rad."""

    family: str
    scene_seed: int
    start: np.ndarray
    goal: np.ndarray

    def scene(self) -> scenes.Scene:
        """The problem's scene."""
        return scenes.random_scene(self.family, self.scene_seed)


def sample_query(
    world: CollisionChecker, rng: np.random.Generator, blocked: bool = True, min_distance: float = 1.0, tries: int = 2000
) -> tuple[np.ndarray, np.ndarray] | None:
    """A valid start and goal at least ``min_distance`` rad apart (Euclidean, joint space) whose
    straight segment is blocked (when ``blocked``), or None after ``tries`` draws."""
    robot = world.robot
    valid: list[np.ndarray] = []
    for _ in range(tries):
        q = rng.uniform(robot.lower, robot.upper)
        if not world.is_valid(q):
            continue
        for other in valid:
            if np.linalg.norm(q - other) < min_distance:
                continue
            if not blocked or not world.motion_valid(other, q, resolution=BLOCKED_RESOLUTION):
                return other, q
        valid.append(q)
        if len(valid) > 8:
            valid.pop(0)
    return None


def make_problem(family: str, seed: int, world: CollisionChecker, tries_per_scene: int = 2000,
                 kind: str = "blocked") -> Problem | None:
    """A problem of ``kind`` (``QUERY_KINDS``) in ``random_scene(family, seed)`` (the world is switched
    to that scene), or None when the scene has none within the tries."""
    if kind not in QUERY_KINDS:
        raise ValueError(f"query kind must be one of {', '.join(QUERY_KINDS)}, got {kind!r}")
    if kind == "reach-in" and family != "shelf":
        raise ValueError(f"reach-in queries need the shelf family, not {family!r}")
    world.set_scene(scenes.random_scene(family, seed))
    rng = np.random.default_rng([seed, 7])
    if kind == "reach-in":
        query = reach_in_query(world, rng)
    else:
        query = sample_query(world, rng, blocked=True, tries=tries_per_scene)
    if query is None:
        return None
    return Problem(family, seed, query[0], query[1])


def shelf_compartments(scene: scenes.Scene) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """The compartments of a random shelf cell, from its panels: per compartment the centre of its
    opening (3,) m, the inward direction (3,) (horizontal, into the shelf), the horizontal direction
    along the boards (3,), and the clear height (m)."""
    try:
        back = scene["shelf_back"]
        left = scene["shelf_left"]
    except KeyError:
        return []
    rot = quaternion_matrix(back.orientation)
    inward, along = rot[:, 0], rot[:, 1]
    depth = left.size[0]
    front = np.array(back.position) - inward * (depth - back.size[0] / 2)
    height = back.size[2]
    boards = sorted(o.position[2] for o in scene.objects if o.name.startswith("shelf_board"))
    levels = [0.0, *boards, height]
    out = []
    for lo, hi in zip(levels[:-1], levels[1:]):
        centre = front.copy()
        centre[2] = 0.5 * (lo + hi)
        out.append((centre, inward, along, hi - lo))
    return out


def reach_in_query(world: CollisionChecker, rng: np.random.Generator, tries: int = 60,
                   depth: tuple[float, float] = (0.04, 0.14)) -> tuple[np.ndarray, np.ndarray] | None:
    """A valid start and goal with the flange ``depth`` (m) inside two different compartments of the
    world's shelf, the tool axis pointing in (any roll), found by inverse kinematics; None if the
    shelf's compartments are out of reach within ``tries`` poses each."""
    from envs.robot.kinematics import ik

    robot = world.robot
    compartments = [c for c in shelf_compartments(world.scene) if c[3] > 0.15]
    chosen = []
    for k in rng.permutation(len(compartments)):
        centre, inward, along, clear = compartments[k]
        for _ in range(tries):
            point = (centre + inward * rng.uniform(*depth) + along * rng.uniform(-0.25, 0.25)
                     + np.array([0.0, 0.0, rng.uniform(-0.25, 0.25) * (clear - 0.1)]))
            z = inward
            x = np.cross(along, z)
            roll = rng.uniform(-math.pi, math.pi)
            x, y = math.cos(roll) * x + math.sin(roll) * along, -math.sin(roll) * x + math.cos(roll) * along
            pose = np.eye(4)
            pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, point
            solutions = [q for q in ik(robot, pose) if world.is_valid(q)]
            if solutions:
                chosen.append(solutions[int(rng.integers(len(solutions)))])
                break
        if len(chosen) == 2:
            return chosen[0], chosen[1]
    return None
