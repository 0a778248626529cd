"""What a task of the arm envs must offer (``Task``), what it draws (``Problem``), and the optional
curriculum knob (``CurriculumTask``). ``envs.gym.arm_env.ArmEnv`` uses a task through these members
only, so a task is any object that has them (``ReachTask`` is the shipped one; the tests compose a tiny
one of their own).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from envs.collision.protocol import CollisionChecker
from scenes import Scene


@dataclass(frozen=True)
class Problem:
    """One episode's problem: start and goal (rad, (n,)), whether the straight joint-space segment
    between them is blocked, and "" or why the wanted kind of segment was not found."""

    start: np.ndarray
    goal: np.ndarray
    blocked: bool
    fallback: str


@runtime_checkable
class Task(Protocol):
    """An episode's question: which problem is posed, what the goal vectors are, when it is solved and
    what a step earns.

    - ``goal_dim`` / ``goal_bound``: length of the goal vectors and the bound of their box space,
    - ``goal_tolerance``: success is ``distance < goal_tolerance`` (the goal vectors' unit),
    - ``set_scene(scene)``: called when the checker's scene changes (before the next ``draw``),
    - ``draw(world, rng, start, goal) -> Problem``: a problem in ``world``'s scene (``start`` / ``goal``,
      rad or None, fix either end: ``reset(options=...)``),
    - ``achieved_goal(q)`` / ``desired_goal(q_goal)``: the goal vectors (float32, (goal_dim,)) of a
      configuration (rad) and of the problem's goal configuration,
    - ``distance(ag, dg)``: (B,) distances between (B, goal_dim) goal vectors,
    - ``reward_terms(d_prev, d, refused)`` / ``reward(...)``: a step's reward and its named terms
      (floats, or (B,) arrays alike; the terms sum to the reward),
    - ``compute_reward(ag, dg, info)``: HER's relabelling reward, the same function as ``reward``.
    """

    goal_dim: int
    goal_bound: float
    goal_tolerance: float

    def set_scene(self, scene: Scene) -> None: ...

    def draw(self, world: CollisionChecker, rng: np.random.Generator, start: np.ndarray | None = None,
             goal: np.ndarray | None = None) -> Problem: ...

    def achieved_goal(self, q: np.ndarray) -> np.ndarray: ...

    def desired_goal(self, q: np.ndarray) -> np.ndarray: ...

    def distance(self, ag: np.ndarray, dg: np.ndarray) -> np.ndarray: ...

    def reward_terms(self, d_prev: Any, d: Any, refused: Any) -> dict: ...

    def reward(self, d_prev: Any, d: Any, refused: Any) -> Any: ...

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray | float: ...


@runtime_checkable
class CurriculumTask(Task, Protocol):
    """A task whose difficulty can change between episodes (``ArmEnv.set_curriculum`` reaches it):
    the goal radius (None: anywhere) and the share of blocked problems."""

    goal_radius: float | None
    blocked_fraction: float

    def set_curriculum(self, goal_radius: float | None = None, blocked_fraction: float | None = None) -> None: ...
