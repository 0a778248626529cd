"""Planning problems in random scenes: a collision-free start and goal whose straight segment is
blocked, drawn with a seed, and solved by a classical planner.

Scene seeds of the training and the evaluation split come from disjoint ranges (``scene_seed``), so
a model is never evaluated in a scene it was trained in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import scenes
from envs import World

#: Scene seeds: problem ``i`` of split ``train`` uses ``base + i``, of ``eval`` ``base + EVAL_OFFSET + i``.
EVAL_OFFSET = 10_000_000
SEED_STRIDE = 100_000_000

#: The classical planner that labels the data, and its budget per problem (s).
LABEL_PLANNER = "RRTConnect"
LABEL_TIME = 2.0

#: Motion-check resolution (rad) used to decide that a straight segment is blocked.
BLOCKED_RESOLUTION = np.radians(0.5)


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
    world: World, rng: np.random.Generator, blocked: bool = True, min_distance: float = 1.0, tries: int = 2000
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


def make_problem(family: str, seed: int, world: World, tries_per_scene: int = 2000) -> Problem | None:
    """A blocked problem in ``random_scene(family, seed)`` (the world is switched to that scene), or
    None when the scene has no blocked query within the tries."""
    world.set_scene(scenes.random_scene(family, seed))
    rng = np.random.default_rng([seed, 7])
    query = sample_query(world, rng, blocked=True, tries=tries_per_scene)
    if query is None:
        return None
    return Problem(family, seed, query[0], query[1])
