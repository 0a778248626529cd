"""The reach task: bring the arm from a start to a goal configuration (or flange position) without
collision. Draws problems (start, goal, whether their straight segment is blocked), says what the
achieved and desired goals are, and owns the one reward function that ``step`` and HER's
``compute_reward`` both use. See ``envs.ArmReachEnv`` for the user-facing description.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from envs.collision.protocol import CollisionChecker, bisection_order
from envs.gym.arguments import choice, integer, number
from envs.gym.tasks.protocol import Problem
from envs.robot import Robot
from envs.robot.flange import flange_positions
from scenes import Scene

GOALS = ("joint", "position")
STARTS = ("random", "home")
REWARDS = ("dense", "sparse")

#: Bound (m) of flange positions in goal-position mode (the IRB140 reaches 0.81 m from its shoulder).
POSITION_BOUND = 2.0

#: Drawing problems: joint step (rad) and number of the interior probes of a start-goal segment, and
#: goals drawn per start.
_COARSE_RESOLUTION = 0.5
_PROBES = 3
_GOALS_PER_START = 8
#: ... after this many pairs a wanted blocked segment is built across a configuration in an obstacle
#: (the witness: found among _WITNESS_BATCH random configurations whose flange or wrist lies in an
#: obstacle's bounding box, at most _WITNESS_BATCHES batches, each witness tried _USES_PER_WITNESS
#: times), the far end _ACROSS_MIN.._ACROSS_MAX times as far again.
_REJECT_PAIRS = 8
_WITNESS_BATCH = 64
_WITNESS_BATCHES = 8
_USES_PER_WITNESS = 6
_ACROSS_MIN, _ACROSS_MAX = 0.2, 1.0
#: With a goal radius (m) goal configurations are drawn within radius / _LEVER rad of the start on
#: every joint (a joint moves the flange by about its angle times a lever of this many metres).
_LEVER = 0.5
#: ``draw_batch`` checks this many goal candidates per problem at once (then rewinds the generator).
_BATCH_CANDIDATES = 16
#: ... and recomputes a candidate's start-goal distance one by one when the batch's lies this close (m
#: or rad) to a bound of ``_distance_fits`` (the batched norm may round differently in the last bit).
_EDGE = 1e-9
#: PCG64's period: advancing a generator by ``_PERIOD - m`` draws takes it back ``m`` draws (one per double).
_PERIOD = 2**128


class ReachTask:
    """Problems, goals, success and reward of the reach task (arguments as ``ArmReachEnv``'s; the
    defaults live here only). A ``envs.gym.tasks.CurriculumTask``."""

    def __init__(
        self,
        robot: Robot,
        goal: str = "joint",
        reward: str = "dense",
        blocked_fraction: float = 0.5,
        min_goal_distance: float | None = None,
        goal_tolerance: float | None = None,
        collision_penalty: float = 0.5,
        success_bonus: float = 1.0,
        blocked_resolution: float = 0.1,
        max_tries: int = 200,
        goal_radius: float | None = None,
        start: str = "random",
    ):
        choice("goal", goal, GOALS)
        choice("reward", reward, REWARDS)
        choice("start", start, STARTS)
        number("blocked_fraction", blocked_fraction, lo=0.0, hi=1.0)
        number("blocked_resolution", blocked_resolution, lo=0.0, lo_open=True)
        number("collision_penalty", collision_penalty, lo=0.0)
        number("success_bonus", success_bonus, lo=0.0)
        integer("max_tries", max_tries, 1)
        if goal_tolerance is None:
            goal_tolerance = 0.1 if goal == "joint" else 0.02
        number("goal_tolerance", goal_tolerance, lo=0.0, lo_open=True)
        if min_goal_distance is None:
            min_goal_distance = 1.0 if goal == "joint" else 0.3
        number("min_goal_distance", min_goal_distance, lo=0.0)
        if goal_radius is not None:
            number("goal_radius", goal_radius, lo=float(min_goal_distance), lo_open=True)
        self.robot = robot
        self.goal_mode, self.reward_mode = goal, reward
        self.blocked_fraction = float(blocked_fraction)
        self.blocked_resolution = float(blocked_resolution)
        self.max_tries = int(max_tries)
        self.goal_tolerance = float(goal_tolerance)
        self.min_goal_distance = float(min_goal_distance)
        #: Goals lie at most this far from the start (m of flange travel, or rad); None: anywhere.
        self.goal_radius = None if goal_radius is None else float(goal_radius)
        #: Where episodes start: "random" (uniform, collision-free) or "home" (the robot's q = 0).
        self.start_mode = start
        self.collision_penalty = float(collision_penalty)
        self.success_bonus = float(success_bonus)
        self.progress_weight = 1.0 if goal == "joint" else 10.0
        #: Length and bound of the goal vectors: normalised joints (n, in [-1, 1]) or a position (3, m).
        self.goal_dim = robot.dof if goal == "joint" else 3
        self.goal_bound = 1.0 if goal == "joint" else POSITION_BOUND
        self._lower, self._upper = robot.lower.astype(float), robot.upper.astype(float)
        self._half_range = (self._upper - self._lower) / 2.0
        self._mid = (self._upper + self._lower) / 2.0
        self._frames = [robot.frame_index("wrist"), robot.frame_index("tool0")]
        self._flange = flange_positions(robot)  # compiled: the DH kernel, or a URDF robot's chain
        self._boxes = np.zeros((0, 2, 3))
        self._warned_fallback = False

    def set_curriculum(self, goal_radius: float | None = None, blocked_fraction: float | None = None) -> None:
        """Change the goal radius and/or the blocked share from the next ``draw`` on (a curriculum's
        knob); each is checked as the constructor checks it, None leaves it as it is."""
        if goal_radius is not None:
            number("goal_radius", goal_radius, lo=self.min_goal_distance, lo_open=True)
            self.goal_radius = float(goal_radius)
        if blocked_fraction is not None:
            number("blocked_fraction", blocked_fraction, lo=0.0, hi=1.0)
            self.blocked_fraction = float(blocked_fraction)

    # ------------------------------------------------------------------ goals and reward
    def set_scene(self, scene: Scene) -> None:
        """Note the bounding boxes of the scene's obstacles (the floor left out), where witnesses of
        blocked segments are looked for."""
        self._boxes = np.array([obj.aabb() for obj in scene.objects if obj.role != "floor"]).reshape(-1, 2, 3)

    def achieved_goal(self, q: np.ndarray) -> np.ndarray:
        """The goal vector (float32) the arm achieves at ``q`` ((n,) rad): the normalised joints, or the
        flange position (m; compiled, ``envs.robot.flange.flange_positions``, equal to ``robot.fk``'s)."""
        if self.goal_mode == "joint":
            return ((q - self._mid) / self._half_range).astype(np.float32)
        out = np.empty((1, 3))
        self._flange(np.ascontiguousarray(q, dtype=np.float64).reshape(1, -1), out)
        return out[0].astype(np.float32)

    desired_goal = achieved_goal  # the goal vector of a goal configuration

    def distance(self, ag: np.ndarray, dg: np.ndarray) -> np.ndarray:
        """Distances (B,) between goals (B, g): rad for joint goals (normalised), m for positions."""
        diff = ag.astype(np.float64) - dg.astype(np.float64)
        if self.goal_mode == "joint":
            diff = diff * self._half_range
        return np.sqrt(np.add.reduce(diff * diff, axis=-1))

    def reward_terms(self, d_prev, d, refused) -> dict:
        """The terms of the reward of a step from distance ``d_prev`` to ``d`` (refused or not), floats
        or (B,) float64 arrays alike. Sparse: ``success`` (0 on success, -1 otherwise). Dense:
        ``progress`` (``progress_weight * (d_prev - d)``), ``collision`` (``-collision_penalty`` if
        refused) and ``success`` (``success_bonus`` on success)."""
        if isinstance(d, float):
            success = float(d < self.goal_tolerance)
        else:
            success = (np.asarray(d) < self.goal_tolerance).astype(np.float64)
        if self.reward_mode == "sparse":
            return {"success": success - 1.0}
        return {
            "progress": self.progress_weight * (d_prev - d),
            "collision": -(self.collision_penalty * refused),
            "success": self.success_bonus * success,
        }

    def reward(self, d_prev, d, refused):
        """The reward: the sum of ``reward_terms`` (the one reward function of ``step`` and HER)."""
        terms = self.reward_terms(d_prev, d, refused)
        if self.reward_mode == "sparse":
            return terms["success"]
        return terms["progress"] + terms["collision"] + terms["success"]

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, for one step
        (goals of shape (g,), ``info`` a dict; returns a float) or a batch (goals (B, g); ``info`` a
        list or array of B dicts, or a dict of arrays; returns (B,) float64). The dense reward needs
        ``info["previous_achieved_goal"]`` and ``info["refused"]`` (as ``step`` returns them)."""
        ag = np.asarray(achieved_goal, dtype=np.float64)
        dg = np.asarray(desired_goal, dtype=np.float64)
        single = ag.ndim == 1
        ag, dg = ag.reshape(-1, self.goal_dim), dg.reshape(-1, self.goal_dim)
        if dg.shape != ag.shape:
            raise ValueError(f"achieved_goal and desired_goal must have the same shape; got {ag.shape} and {dg.shape}")
        d = self.distance(ag, dg)
        if self.reward_mode == "sparse":
            r = self.reward(d, d, np.zeros_like(d))
        else:
            prev, refused = _info_arrays(info, ag.shape[0], self.goal_dim)
            r = self.reward(self.distance(prev, dg), d, refused)
        return float(r[0]) if single else r

    # ------------------------------------------------------------------ problems
    def draw(self, world: CollisionChecker, rng: np.random.Generator, start=None, goal=None) -> Problem:
        """A problem in ``world``'s scene drawn with ``rng``; ``start`` / ``goal`` (rad) fix either end.
        Draws at most ``max_tries`` configurations; RuntimeError when no valid pair is found."""
        if start is None and self.start_mode == "home":
            start = self.robot.home.astype(float)
        start = None if start is None else self._given(world, "start", start)
        goal = None if goal is None else self._given(world, "goal", goal)
        want_blocked = bool(rng.random() < self.blocked_fraction)
        if start is not None and goal is not None:
            return Problem(start, goal, not world.motion_valid(start, goal, self.blocked_resolution), "")
        found = self._search(world, rng, start, goal, want_blocked)
        if isinstance(found, Problem):
            return found
        if found is None:
            raise RuntimeError(
                f"scene {world.scene.name!r}: no collision-free start and goal at least {self.min_goal_distance} "
                f"{'' if self.goal_radius is None else f'and at most {self.goal_radius} '}apart found in {self.max_tries} tries; the scene may be too cluttered (raise max_tries or "
                "lower min_goal_distance)"
            )
        q0, q1, blocked = found
        if blocked is None:
            blocked = not world.motion_valid(q0, q1, self.blocked_resolution)
        kind = "blocked" if want_blocked else "free"
        why = (
            f"no start-goal pair with a {kind} straight segment in {self.max_tries} tries in scene "
            f"{world.scene.name!r}; using one whose segment is {'blocked' if blocked else 'free'}"
        )
        if not self._warned_fallback:
            gym.logger.warn(why + " (warned once per env; info['fallback'] tells every time)")
            self._warned_fallback = True
        return Problem(q0, q1, blocked, why)

    def draw_batch(self, world: CollisionChecker, rngs: list[np.random.Generator]) -> list[Problem]:
        """``[self.draw(world, rng) for rng in rngs]``: the same problems, and each generator left in the
        same state. With a fixed start (``start="home"``) and free segments only (``blocked_fraction =
        0``: v1's presets), the goal candidates of all problems are drawn ahead (``_BATCH_CANDIDATES``
        each) and checked in one compiled batch, then each generator (a PCG64, as Gymnasium's and numpy's
        default ones are) is taken back to what ``draw`` consumes; the batch checks more configurations
        than ``draw`` would (``world.checks``)."""
        if self.start_mode != "home" or self.blocked_fraction != 0.0 or not rngs or \
                not all(isinstance(rng.bit_generator, np.random.PCG64) for rng in rngs):
            return [self.draw(world, rng) for rng in rngs]
        start = self._given(world, "start", self.robot.home.astype(float))
        k, n = min(_BATCH_CANDIDATES, self.max_tries), self.robot.dof
        candidates = []
        for rng in rngs:
            rng.random()  # draw's want_blocked (never true here)
            candidates.append(self._draw_goals(rng, start, k))
        goals = np.concatenate(candidates)
        good = (world.is_valid_batch(goals) & self._fitting(start, goals)).reshape(len(rngs), k)
        # Each problem's first valid candidate at a fitting distance, its probes checked in one batch too.
        found = good.any(axis=1)
        first = np.where(found, np.argmax(good, axis=1) + k * np.arange(len(rngs)), -1)
        probed_free = np.ones(len(rngs), bool)
        probed_free[found] = self._probes_free(world, start, goals[first[found]])
        good = good.reshape(-1)
        out = []
        for i, rng in enumerate(rngs):
            chosen, j = None, int(first[i])
            if j >= 0 and probed_free[i] and world.motion_valid(start, goals[j], self.blocked_resolution):
                chosen = j
            elif j >= 0:  # that one is blocked: go on one by one, as draw does
                for j in range(j + 1, (i + 1) * k):
                    if good[j] and not self._probe(world, start, goals[j]) \
                            and world.motion_valid(start, goals[j], self.blocked_resolution):
                        chosen = j
                        break
            if chosen is None:  # none of the first k: back to where draw starts, and draw
                rng.bit_generator.advance(_PERIOD - (k * n + 1))
                out.append(self.draw(world, rng))
                continue
            unused = (i + 1) * k - chosen - 1  # candidates draw would not have drawn
            if unused:
                rng.bit_generator.advance(_PERIOD - unused * n)
            out.append(Problem(start.copy(), goals[chosen].copy(), False, ""))
        return out

    def _draw_goals(self, rng: np.random.Generator, q0: np.ndarray, count: int) -> np.ndarray:
        """``count`` goal candidates (count, n) from ``q0``: the same numbers as ``count`` calls of
        ``_draw_goal`` (numpy fills the rows in order)."""
        if self.goal_radius is None:
            return rng.uniform(self._lower, self._upper, (count, self.robot.dof))
        spread = self.goal_radius if self.goal_mode == "joint" else self.goal_radius / _LEVER
        return q0 + rng.uniform(-spread, spread, (count, self.robot.dof))

    def _distances(self, q0: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """``_problem_distance(q0, g)`` for each row g of ``goals`` (m, n), batched (to rounding)."""
        if self.goal_mode == "joint":
            return np.linalg.norm(goals - q0, axis=1)
        x = np.empty((len(goals) + 1, 3))
        self._flange(np.ascontiguousarray(np.vstack([q0[None], goals]), dtype=np.float64), x)
        return np.linalg.norm(x[1:] - x[0], axis=1)

    def _fitting(self, q0: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """``_distance_fits(_problem_distance(q0, g))`` for each row g of ``goals`` (m, n), (m,) bool:
        batched, and pair by pair where the batched distance lies within ``_EDGE`` of a bound (there the
        pair's own ``_problem_distance`` decides, as in ``draw``)."""
        distance = self._distances(q0, goals)
        fits = distance >= self.min_goal_distance
        near = np.abs(distance - self.min_goal_distance) < _EDGE
        if self.goal_radius is not None:
            fits &= distance <= self.goal_radius
            near |= np.abs(distance - self.goal_radius) < _EDGE
        for j in np.flatnonzero(near):
            fits[j] = self._distance_fits(self._problem_distance(q0, goals[j]))
        return fits

    def _probes_free(self, world: CollisionChecker, q0: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """``not _probe(world, q0, g)`` for each row g of ``goals`` (m, n), (m,) bool: the same probe
        configurations, all checked in one batch."""
        steps = np.minimum(_PROBES + 1, np.maximum(2, np.ceil(np.max(np.abs(goals - q0), axis=1) / _COARSE_RESOLUTION)))
        free = np.ones(len(goals), bool)
        for count in np.unique(steps).astype(int):
            rows = np.flatnonzero(steps == count)
            delta = (goals[rows] - q0) / count
            order = bisection_order(count)[2:]
            points = np.stack([q0 + delta * t for t in order], axis=1)  # (rows, probes, n)
            ok = world.is_valid_batch(points.reshape(-1, len(q0))).reshape(len(rows), len(order))
            free[rows] = ok.all(axis=1)
        return free

    def _search(self, world: CollisionChecker, rng: np.random.Generator, start, goal, want_blocked: bool):
        """Rejection sampling (and, for wanted blocked segments, building across a witness): a
        ``Problem`` of the wanted kind, else the first valid pair (q0, q1, blocked or None if unknown),
        else None."""
        valid = world.is_valid
        first = None
        q0, goals_for_start, tries, pairs = start, 0, 0, 0
        witness, witness_uses, batches = None, 0, 0
        while tries < self.max_tries:
            if want_blocked and pairs >= _REJECT_PAIRS and (witness is not None or batches < _WITNESS_BATCHES):
                # Blocked segments are rare in open cells (about 5 % of random pairs in a table cell):
                # build one across an invalid configuration (the witness) instead of waiting for it.
                if witness is None or witness_uses >= _USES_PER_WITNESS:
                    witness = None
                    if batches >= _WITNESS_BATCHES:
                        continue  # no more witnesses: back to drawing pairs
                    witness, used = self._draw_witness(world, rng)
                    witness_uses, tries, batches = 0, tries + used, batches + 1
                    if witness is None:
                        continue
                witness_uses += 1
                pair, used = self._across(world, rng, witness, start, goal)
                tries += used
                if pair is not None and self._distance_fits(self._problem_distance(*pair)):
                    return Problem(pair[0], pair[1], True, "")
                continue
            if q0 is None or (start is None and goals_for_start >= _GOALS_PER_START):
                q0, goals_for_start, tries = rng.uniform(self._lower, self._upper), 0, tries + 1
                if not valid(q0):
                    q0 = None
                    continue
            q1 = goal
            if q1 is None:
                q1, tries = self._draw_goal(rng, q0), tries + 1
                if not valid(q1):
                    continue
            goals_for_start = goals_for_start + 1 if goal is None else _GOALS_PER_START
            if not self._distance_fits(self._problem_distance(q0, q1)):
                continue
            pairs += 1
            # Probe a few interior configurations first: an invalid one proves the segment blocked.
            # Only a segment wanted free gets the full check at blocked_resolution.
            if self._probe(world, q0, q1):
                blocked = True
            elif want_blocked:
                blocked = None  # not known: a full check would cost a hundred checks for a 2 % chance
            else:
                blocked = not world.motion_valid(q0, q1, self.blocked_resolution)
            if blocked is want_blocked:
                return Problem(q0, q1, blocked, "")
            if first is None:
                first = (q0, q1, blocked)
        return first

    def _draw_goal(self, rng: np.random.Generator, q0: np.ndarray) -> np.ndarray:
        """A goal configuration candidate: uniform within the limits, or with a goal radius, the start
        moved by up to ``goal_radius`` rad (joint goals) or ``goal_radius / _LEVER`` rad (position
        goals) on every joint (the caller keeps it only if it is valid and ``_distance_fits``)."""
        if self.goal_radius is None:
            return rng.uniform(self._lower, self._upper)
        spread = self.goal_radius if self.goal_mode == "joint" else self.goal_radius / _LEVER
        return q0 + rng.uniform(-spread, spread, self.robot.dof)

    def _distance_fits(self, distance: float) -> bool:
        return distance >= self.min_goal_distance and (self.goal_radius is None or distance <= self.goal_radius)

    def _probe(self, world: CollisionChecker, q0: np.ndarray, q1: np.ndarray) -> bool:
        """Whether one of at most ``_PROBES`` interior configurations of the segment, about
        ``_COARSE_RESOLUTION`` rad apart, is invalid (then the segment is blocked)."""
        steps = min(_PROBES + 1, max(2, int(math.ceil(float(np.max(np.abs(q1 - q0))) / _COARSE_RESOLUTION))))
        delta = (q1 - q0) / steps
        for t in bisection_order(steps)[2:]:
            if not world.is_valid(q0 + delta * t):
                return True
        return False

    def _draw_witness(self, world: CollisionChecker, rng: np.random.Generator) -> tuple[np.ndarray | None, int]:
        """An invalid random configuration whose wrist centre or flange lies in a scene object's
        bounding box (not the floor's), or None; and the number of configurations checked (at least 1,
        so that drawing stays bounded)."""
        if not self._boxes.size:
            return None, 1
        q = rng.uniform(self._lower, self._upper, (_WITNESS_BATCH, self.robot.dof))
        points = self.robot.frames(q, ("wrist", "tool0"))[..., :3, 3]  # (batch, 2, 3)
        lo, hi = self._boxes[:, 0], self._boxes[:, 1]
        inside = np.any(np.all((points[:, :, None] >= lo) & (points[:, :, None] <= hi), axis=-1), axis=(1, 2))
        checked = 0
        for candidate in q[inside]:
            checked += 1
            if not world.is_valid(candidate):
                return candidate, checked
            if checked >= 4:
                break
        return None, max(1, checked)

    def _across(self, world: CollisionChecker, rng: np.random.Generator, witness: np.ndarray, start, goal):
        """A valid pair (start, goal) whose segment passes through ``witness`` (an invalid
        configuration), so it is blocked: one end is drawn uniformly (or is the given start or goal),
        the other lies beyond the witness, 0.2 to 1 times as far again. None when that fails; and the
        number of configurations drawn."""
        fixed = start if start is not None else goal
        used = 0
        if fixed is None:
            near, used = rng.uniform(self._lower, self._upper), 1
            if not world.is_valid(near):
                return None, used
        else:
            near = fixed
        d = witness - near
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d > 0, (self._upper - witness) / d, np.where(d < 0, (self._lower - witness) / d, np.inf))
        top = min(float(room.min()), _ACROSS_MAX)
        if top < _ACROSS_MIN:
            return None, used
        far = witness + rng.uniform(_ACROSS_MIN, top) * d
        if not world.is_valid(far):
            return None, used
        return ((far, near) if start is None and goal is not None else (near, far)), used

    def _given(self, world: CollisionChecker, name: str, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"reset option {name!r} must be {self.robot.dof} finite joint values (rad); got {q.tolist()}")
        why = world.why_invalid(q)
        if why is not None:
            raise ValueError(f"reset option {name!r} is not a valid configuration: {why}")
        return q

    def _problem_distance(self, q0: np.ndarray, q1: np.ndarray) -> float:
        if self.goal_mode == "joint":
            return float(np.linalg.norm(q1 - q0))
        x = np.empty((2, 3))
        self._flange(np.stack([q0, q1]).astype(np.float64), x)  # robot.fk's, compiled
        return float(np.linalg.norm(x[1] - x[0]))


def _info_arrays(info: Any, n: int, goal_dim: int) -> tuple[np.ndarray, np.ndarray]:
    """(previous achieved goals (n, g), refused flags (n,) float) from one info dict, a dict of batched
    arrays, or a sequence / object array of n dicts."""
    try:
        if isinstance(info, dict):
            prev = np.asarray(info["previous_achieved_goal"], dtype=np.float64).reshape(-1, goal_dim)
            refused = np.asarray(info["refused"], dtype=np.float64).reshape(-1)
        else:
            items = list(np.asarray(info, dtype=object).reshape(-1))
            prev = np.array([it["previous_achieved_goal"] for it in items], dtype=np.float64).reshape(-1, goal_dim)
            refused = np.array([it["refused"] for it in items], dtype=np.float64)
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(
            "the dense reward needs info['previous_achieved_goal'] and info['refused'] as step() returns them "
            f"(a dict, or a list of dicts for a batch), got a {type(info).__name__} without {exc}; with SB3's "
            "HerReplayBuffer pass replay_buffer_kwargs=dict(copy_info_dict=True), or use reward='sparse'"
        ) from None
    if prev.shape[0] == 1 and n > 1:
        prev, refused = np.repeat(prev, n, axis=0), np.repeat(refused, n)
    if prev.shape[0] != n or refused.shape[0] != n:
        raise ValueError(f"info holds {prev.shape[0]} entries for a batch of {n} goals")
    return prev, refused
