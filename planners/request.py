"""``PlanRequest``: one checked planning query, everything ``plan`` was asked, in one frozen object that
the solving (``planners.planning``) and post-processing (``planners.postprocess``) steps read.

``make_request`` turns ``plan``'s arguments into a request, refusing bad input before any planning with
one sentence: ``InvalidQuery`` for the start and goal (wrong length, NaN, outside the joint limits, in
collision, an unreachable or fully blocked pose goal), ``ValueError`` for the other arguments. The
checker is any ``envs.CollisionChecker``; nothing else of a world is used, and nothing is built here.

``verifier_for`` decides who re-checks the returned paths (a checker given, a backend named, or the
one the checker's ``abilities.verify_with`` asks for) and owns what it builds for that: the verifier
it made through ``envs.collision.factory.make_verifier`` is closed when its block ends.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Iterator, Mapping

import numpy as np

from envs.robot.errors import IKError
from envs.robot.kinematics import check_pose, why_unreachable
from envs.robot.numerical_ik import pose_solutions
from planners.errors import InvalidQuery
from envs.collision.factory import make_verifier
from envs.collision.protocol import CollisionChecker
from planners.ompl_setup import check_planner_name
from planners.resolutions import PLANNING_RESOLUTION, VERIFY_RESOLUTION

if TYPE_CHECKING:
    from planners.seeding import Sampler

#: ``simplify`` values ``plan`` takes ("thesis" is the same as True).
SIMPLIFY_CHOICES = (True, False, "thesis", "ompl")


@dataclass(frozen=True, eq=False)
class PlanRequest:
    """A checked query (angles in rad, times in s).

    ``checker``: the collision checker OMPL plans with. ``start`` (n,); ``goals``: the joint goals
    (one, or every collision-free IK solution of a pose goal). ``planner``: an OMPL planner name;
    ``params``: its parameters by OMPL's names. ``time_limit``: s given to ``solve``. ``seed``: OMPL's
    seed or None. ``simplify``: True/"thesis", "ompl" or False. ``min_states``: states after
    interpolation. ``resolution``: OMPL's motion-check step (rad of joint-space distance).
    ``optimize``: optimizing planners use the whole time limit. ``verify_resolution``: per-joint step of
    the dense re-check of the returned path. ``verifier``: the checker of that re-check (None: the
    planning checker itself), e.g. PyBullet re-verifying a path planned with a faster backend.
    ``sampler``: seeds the planner (``planners.seeding``). ``depth``: repair nesting (0 for a user's
    query; segment repairs are depth 1 and 2, and do not repair again beyond that).
    """

    checker: "CollisionChecker"
    start: np.ndarray
    goals: tuple[np.ndarray, ...]
    planner: str = "RRTConnect"
    time_limit: float = 5.0
    seed: int | None = None
    simplify: bool | str = True
    min_states: int = 20
    resolution: float = PLANNING_RESOLUTION
    optimize: bool = False
    verify_resolution: float = VERIFY_RESOLUTION
    params: Mapping[str, object] = field(default_factory=lambda: MappingProxyType({}))
    verifier: "CollisionChecker | None" = None
    sampler: "Sampler | None" = None
    depth: int = 0

    @property
    def dense_checker(self) -> "CollisionChecker":
        """The checker of the dense re-check: ``verifier`` when given, else ``checker``."""
        return self.checker if self.verifier is None else self.verifier

    @property
    def verifier_name(self) -> str:
        """Who runs the dense re-check, in words: the backend name its abilities declare ("fast",
        "bullet"), else the checker's class name."""
        return checker_name(self.dense_checker)

    def checks(self) -> int:
        """Checks made so far by the checkers of this request (the planning checker's, plus the
        verifier's when it is another object); differences of this count are what ``Plan`` reports."""
        total = self.checker.checks
        if self.verifier is not None and self.verifier is not self.checker:
            total += self.verifier.checks
        return total

    def replace(self, **changes) -> "PlanRequest":
        """A copy with ``changes`` (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def segment(self, a: np.ndarray, b: np.ndarray, *, time_limit: float, seed: int | None, resolution: float,
                verify_resolution: float, verifier: "CollisionChecker | None", depth: int) -> "PlanRequest":
        """A plain RRTConnect sub-query ``a -> b`` (no simplification, two states, no parameters, no
        sampler), as waypoint chains and segment repairs use."""
        return PlanRequest(
            checker=self.checker, start=a, goals=(b,), planner="RRTConnect", time_limit=time_limit, seed=seed,
            simplify=False, min_states=2, resolution=resolution, optimize=False, verify_resolution=verify_resolution,
            verifier=verifier, depth=depth,
        )


#: The longest planning time limit (s) accepted: a week (OMPL's clock overflows far beyond it).
MAX_TIME_LIMIT = 7 * 24 * 3600.0


def make_request(checker, start, goal=None, *, planner: str = "RRTConnect", time_limit: float = 5.0,
                 seed: int | None = None, simplify: bool | str = True, min_states: int = 20,
                 resolution: float = PLANNING_RESOLUTION,
                 goal_pose=None, optimize: bool = False,
                 verify_resolution: float = VERIFY_RESOLUTION,
                 verifier=None, sampler=None, params: Mapping[str, object] | None = None) -> PlanRequest:
    """``plan``'s arguments checked and gathered into a ``PlanRequest`` (see ``plan`` for each).
    ``verifier``: None (the planning checker re-checks its own paths) or a ``CollisionChecker`` of the
    same robot (``verifier_for`` turns ``plan``'s other choices into one)."""
    name = check_planner_name(planner)
    time_limit = _positive("time_limit", time_limit, "seconds")
    if time_limit > MAX_TIME_LIMIT:
        # OMPL adds the limit to the clock's time point, which overflows: it would time out at once
        raise ValueError(f"time_limit must be at most {MAX_TIME_LIMIT:g} s (a week), got {time_limit:g}")
    resolution = _positive("resolution", resolution, "radians")
    verify_resolution = _positive("verify_resolution", verify_resolution, "radians")
    if isinstance(min_states, bool) or not isinstance(min_states, (int, np.integer)) or min_states < 2:
        raise ValueError(f"min_states must be an integer >= 2, got {min_states!r}")
    if simplify not in SIMPLIFY_CHOICES:
        raise ValueError(f"simplify must be True, False, 'thesis' or 'ompl', got {simplify!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise ValueError(f"seed must be an integer or None, got {seed!r}")
    if sampler is not None and not callable(getattr(sampler, "draw", None)):
        raise ValueError(f"sampler must have a draw(n) method returning (n, 6) configurations, got {sampler!r}")
    if verifier is not None and not isinstance(verifier, CollisionChecker):
        raise ValueError(f"verifier must be a collision checker (envs.CollisionChecker) or a backend name, "
                         f"got {verifier!r}")
    if verifier is not None and verifier.robot.dof != checker.robot.dof:
        raise ValueError(f"the verifier checks a {verifier.robot.dof}-joint robot, the planning checker a "
                         f"{checker.robot.dof}-joint one")
    start_q = check_configuration(checker, start, "start")
    goals = goal_configurations(checker, goal, goal_pose, start_q)
    return PlanRequest(
        checker=checker, start=start_q, goals=tuple(goals), planner=name, time_limit=time_limit,
        seed=None if seed is None else int(seed), simplify=simplify, min_states=int(min_states),
        resolution=resolution, optimize=bool(optimize), verify_resolution=verify_resolution,
        params=MappingProxyType(dict(params or {})), verifier=verifier, sampler=sampler,
    )


def checker_name(checker: "CollisionChecker") -> str:
    """A checker in words: its declared backend ("fast", "bullet"), else its class name."""
    return checker.abilities.backend or type(checker).__name__


@contextlib.contextmanager
def verifier_for(checker: "CollisionChecker", verifier: "CollisionChecker | str | None") -> Iterator:
    """The checker that re-checks ``checker``'s paths, for the length of the block: ``verifier`` itself
    when it is a checker (the caller's: not closed here); for a backend name ("bullet", "fast"), None
    (the planning checker itself) when ``checker`` is of that backend, else a new checker of it for the
    same cell (``make_verifier``); for None, a new checker of the backend ``checker.abilities.verify_with``
    names, or None when it names none. What this builds is closed when the block ends."""
    if isinstance(verifier, str):
        backend = verifier
    elif verifier is None:
        backend = checker.abilities.verify_with
    else:
        yield verifier
        return
    if backend is None or backend == checker.abilities.backend:
        yield None
        return
    with make_verifier(checker, backend) as built:
        yield built


def check_configuration(checker, q, which: str) -> np.ndarray:
    """``q`` as a float (n,) array if it is a valid configuration for ``checker``, else ``InvalidQuery``
    saying what is wrong with the ``which`` ("start"/"goal") configuration."""
    n = checker.robot.dof
    try:
        arr = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise InvalidQuery(which, f"{which} must be {n} numbers (rad), got {q!r}") from None
    if arr.shape != (n,):
        got = f"{arr.size} values" if arr.ndim == 1 else f"shape {arr.shape}"
        raise InvalidQuery(which, f"{which} must have {n} joint values (rad), got {got}")
    if not np.all(np.isfinite(arr)):
        bad = [i + 1 for i in range(n) if not math.isfinite(arr[i])]
        raise InvalidQuery(which, f"{which} joint {bad[0]} is {arr[bad[0] - 1]} (NaN or infinite)")
    if checker.is_valid(arr):  # one check; the sentence only for an invalid configuration
        return arr
    reason = checker.why_invalid(arr) or "the checker calls it invalid"
    raise InvalidQuery(which, f"{which} configuration is invalid: {reason}")


def goal_configurations(checker, goal, goal_pose, start_q: np.ndarray) -> list[np.ndarray]:
    """The joint goals of a query: ``goal`` checked, or every valid IK solution of the pose ``goal``
    (a 4x4 matrix, m) or ``goal_pose``, nearest to ``start_q`` first (``envs.robot.numerical_ik.
    pose_solutions``: the analytic IK's solutions, or up to 8 numerical ones for a robot without one)."""
    if goal is not None and goal_pose is not None:
        raise ValueError("give either goal (joint values or a 4x4 pose) or goal_pose, not both")
    if goal is None and goal_pose is None:
        raise ValueError("a goal is needed: goal (joint values or a 4x4 pose) or goal_pose")
    if goal_pose is None and not _is_pose(goal):
        return [check_configuration(checker, goal, "goal")]
    pose = goal if goal_pose is None else goal_pose
    robot = checker.robot
    try:
        T = check_pose(pose)
        solutions = pose_solutions(robot, T, near=start_q)  # analytic IK where the robot has one, else numerical
    except IKError as exc:
        raise InvalidQuery("goal", f"goal pose: {exc}") from None
    if len(solutions) == 0:
        raise InvalidQuery("goal", f"goal pose is unreachable: {why_unreachable(robot, T)}")
    valid = [q for q in solutions if checker.why_invalid(q) is None]
    if not valid:
        raise InvalidQuery(
            "goal",
            f"goal pose: all {len(solutions)} inverse-kinematics solutions are invalid "
            f"(the closest to the start: {checker.why_invalid(solutions[0])})",
        )
    return valid


def _positive(name: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not (
        math.isfinite(value) and value > 0
    ):
        raise ValueError(f"{name} must be a positive number of {unit}, got {value!r}")
    return float(value)


def _is_pose(goal) -> bool:
    try:
        return np.shape(goal) == (4, 4)
    except Exception:  # ragged input: not a pose
        return False


__all__ = ["PlanRequest", "SIMPLIFY_CHOICES", "check_configuration", "checker_name", "goal_configurations",
           "make_request", "verifier_for"]
