"""The Gymnasium environment: bring the IRB140 from a start to a goal configuration without collision.

Registered as ``cellplan/IRB140Reach-v0`` (goal-conditioned ``Dict`` observations, for HER) and
``cellplan/IRB140ReachFlat-v0`` (one ``Box``, for plain PPO/SAC) when ``envs`` is imported; see
``IRB140ReachEnv`` for the spaces, reward and episode end.
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import scenes
from envs.bullet import pybullet as p
from envs.robot import Robot
from envs.world import World, bisection_order
from scenes import Scene

#: Obstacle encodings are divided by this (m) and clipped to [-1, 1].
OBSTACLE_SCALE = 2.0
#: Bound (m) of flange positions in goal-position mode (the IRB140 reaches 0.81 m from its shoulder).
POSITION_BOUND = 2.0
#: PyBullet's default simulation time step (s), used in dynamic mode.
SIM_DT = 1.0 / 240.0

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

_GOALS = ("joint", "position")
_REWARDS = ("dense", "sparse")
_ON_COLLISION = ("refuse", "terminate")


class _ReachEnvBase(gym.Env):
    """The reach task; see ``IRB140ReachEnv`` (Dict observations) and ``IRB140ReachFlatEnv`` (Box)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}
    _flat = False

    def __init__(
        self,
        scene: str | Scene = "benchmark",
        family: str = "conveyor",
        robot: str | Robot = "irb140",
        goal: str = "joint",
        reward: str = "dense",
        on_collision: str = "refuse",
        blocked_fraction: float = 0.5,
        min_goal_distance: float | None = None,
        goal_tolerance: float | None = None,
        dt: float = 0.05,
        max_step: float | None = None,
        step_resolution: float | None = None,
        n_obstacles: int = 8,
        dynamic: bool = False,
        collision_penalty: float = 0.5,
        success_bonus: float = 1.0,
        terminate_on_success: bool = True,
        blocked_resolution: float = 0.1,
        max_tries: int = 200,
        margin: float = 0.0,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        camera=None,
    ):
        _choice("goal", goal, _GOALS)
        _choice("reward", reward, _REWARDS)
        _choice("on_collision", on_collision, _ON_COLLISION)
        if reward == "sparse" and on_collision == "terminate":
            raise ValueError(
                "reward='sparse' with on_collision='terminate' rewards crashing (an episode cut short collects "
                "fewer -1 rewards); use the dense reward or on_collision='refuse'"
            )
        if render_mode is not None:
            _choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        _number("blocked_fraction", blocked_fraction, lo=0.0, hi=1.0)
        _number("dt", dt, lo=0.0, lo_open=True)
        _number("blocked_resolution", blocked_resolution, lo=0.0, lo_open=True)
        _number("collision_penalty", collision_penalty, lo=0.0)
        _number("success_bonus", success_bonus, lo=0.0)
        for name, value in (("max_tries", max_tries), ("n_obstacles", n_obstacles)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (1 if name == "max_tries" else 0):
                raise ValueError(f"{name} must be a {'positive' if name == 'max_tries' else 'non-negative'} integer, got {value!r}")
        if not (isinstance(render_size, (tuple, list)) and len(render_size) == 2 and all(isinstance(v, int) and v > 0 for v in render_size)):
            raise ValueError(f"render_size must be (width, height) in pixels, got {render_size!r}")

        self.robot = robot if isinstance(robot, Robot) else Robot.load(robot)
        n = self.robot.dof
        self.goal_mode, self.reward_mode, self.on_collision = goal, reward, on_collision
        self.random_scene = isinstance(scene, str) and scene == "random"
        if self.random_scene and family not in scenes.families():
            raise ValueError(f"unknown scene family {family!r}; families: {', '.join(scenes.families())}")
        self.family = family
        self.blocked_fraction = float(blocked_fraction)
        self.blocked_resolution = float(blocked_resolution)
        self.max_tries = int(max_tries)
        self.dt = float(dt)
        self.dynamic = bool(dynamic)
        self.flat = self._flat
        self.terminate_on_success = bool(terminate_on_success)
        self.collision_penalty = float(collision_penalty)
        self.success_bonus = float(success_bonus)
        self.n_obstacles = int(n_obstacles)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.camera = camera
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.dt}

        self._lower, self._upper = self.robot.lower.astype(float), self.robot.upper.astype(float)
        self._half_range = (self._upper - self._lower) / 2.0
        self._mid = (self._upper + self._lower) / 2.0
        if max_step is None:
            self.max_step = self.robot.max_velocity * self.dt
        else:
            _number("max_step", max_step, lo=0.0, lo_open=True)
            self.max_step = np.full(n, float(max_step))
        if step_resolution is not None:
            _number("step_resolution", step_resolution, lo=0.0, lo_open=True)
        self.step_resolution = None if step_resolution is None else float(step_resolution)
        if goal_tolerance is None:
            goal_tolerance = 0.1 if goal == "joint" else 0.02
        _number("goal_tolerance", goal_tolerance, lo=0.0, lo_open=True)
        self.goal_tolerance = float(goal_tolerance)
        if min_goal_distance is None:
            min_goal_distance = 1.0 if goal == "joint" else 0.3
        _number("min_goal_distance", min_goal_distance, lo=0.0)
        self.min_goal_distance = float(min_goal_distance)
        self._progress_weight = 1.0 if goal == "joint" else 10.0
        self._substeps = max(1, int(round(self.dt / SIM_DT)))

        # Spaces.
        self._n = n
        obs_dim = self._obs_dim = 2 * n + 6 * self.n_obstacles + (n if self.dynamic else 0)
        self._goal_dim = n if goal == "joint" else 3
        gb = 1.0 if goal == "joint" else POSITION_BOUND
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        obs_space = spaces.Box(-1.0, 1.0, (obs_dim,), np.float32)
        goal_space = spaces.Box(-gb, gb, (self._goal_dim,), np.float32)
        if self.flat:
            low = np.concatenate([obs_space.low, goal_space.low, goal_space.low])
            self.observation_space = spaces.Box(low, -low, dtype=np.float32)
        else:
            self.observation_space = spaces.Dict(
                {"observation": obs_space, "achieved_goal": goal_space, "desired_goal": goal_space}
            )

        # The world: a fixed scene now, a random one at every reset.
        if self.random_scene:
            first = scenes.random_scene(family, 0)
        else:
            first = scenes.load(scene) if isinstance(scene, str) else scene
            if not isinstance(first, Scene):
                raise ValueError(f"scene must be 'random', a scene name or path, or a Scene; got {scene!r}")
        self.world = World(self.robot, first, margin=margin)
        self._fixed_scene = None if self.random_scene else first
        # Obstacles are ranked by their distance to the shoulder (DH frame 1, the centre of the reach).
        self._shoulder = np.asarray(self.robot.dh_frames(self.robot.home)[1][:3, 3], dtype=float)
        self._encode_scene()

        self._q = self.robot.home.astype(float)
        self._qd = np.zeros(n)
        self._goal_q = self.robot.home.astype(float)
        self._desired = np.zeros(self._goal_dim, dtype=np.float32)
        self._prev_action = np.zeros(n, dtype=np.float32)
        self._achieved = self._achieved_goal(self._q)
        self._d = 0.0
        self._warned_fallback = False
        self._viewer = None

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"start", "goal", "scene"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: start, goal, scene")
        checks0 = self.world.checks
        if "scene" in options:
            scene = options["scene"]
            self.world.set_scene(scenes.load(scene) if isinstance(scene, str) else scene)
            self._encode_scene()
        elif self.random_scene:
            scene_seed = int(self.np_random.integers(0, 2**31 - 1))
            self.world.set_scene(scenes.random_scene(self.family, scene_seed))
            self._encode_scene()
        elif self.world.scene is not self._fixed_scene:
            self.world.set_scene(self._fixed_scene)
            self._encode_scene()
        start, goal, blocked, fallback = self._draw_problem(options.get("start"), options.get("goal"))
        self._q = start
        self._qd = np.zeros_like(start)
        self._goal_q = goal
        self._prev_action = np.zeros(self.robot.dof, dtype=np.float32)
        if self.goal_mode == "joint":
            self._desired = self._normalise(goal).astype(np.float32)
        else:
            self._desired = self.robot.fk(goal)[:3, 3].astype(np.float32)
        self._achieved = self._achieved_goal(start)
        if self.dynamic:
            self._start_motors(start)
        obs = self._observation()
        checks = self.world.checks - checks0
        distance = self._d = float(self._distance(self._achieved[None], self._desired[None])[0])
        info = {
            "is_success": bool(distance < self.goal_tolerance),
            "collision": False,
            "refused": False,
            "distance": distance,
            "checks": checks,
            "previous_achieved_goal": self._achieved.copy(),
            "scene": self.world.scene.name,
            "start": start.copy(),
            "goal": goal.copy(),
            "blocked": bool(blocked),
            "fallback": fallback,
        }
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self._n,):
            a = a.reshape(-1)
            if a.shape != (self._n,):
                raise ValueError(f"an action must have {self._n} values; got shape {np.shape(action)}")
        if not np.isfinite(a).all():
            raise ValueError(f"an action must be finite; got {a.tolist()}")
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        world = self.world
        checks0 = world.checks
        target = self._q + a * self.max_step
        if self.dynamic:
            ok = self._within_limits(target) and self._dynamic_step(target)
        elif self.step_resolution is None:
            ok = world.is_valid_unchecked(target.tolist())  # also refuses a configuration outside the limits
        else:
            ok = self._within_limits(target) and world.motion_valid(self._q, target, self.step_resolution)
        refused = not ok
        collision = refused and self._within_limits(target)
        if refused:
            if self.dynamic:
                self._start_motors(self._q)  # back at rest where it was; motor targets too (bullet3 #3242)
        elif not self.dynamic:
            self._q = target
        previous, d_prev = self._achieved, self._d
        if refused and not self.dynamic:
            achieved, d = previous, d_prev
        else:
            achieved = self._achieved_goal(self._q)
            d = float(self._distance(achieved[None], self._desired[None])[0])
        self._achieved, self._d = achieved, d
        self._prev_action = a.astype(np.float32)
        success = d < self.goal_tolerance
        # The same arithmetic as _compute_reward (which HER calls on batches), on the same numbers.
        if self.reward_mode == "sparse":
            reward = float(np.float64(success) - 1.0)
        else:
            reward = float(
                self._progress_weight * (np.float64(d_prev) - np.float64(d))
                - self.collision_penalty * np.float64(refused)
                + self.success_bonus * np.float64(success)
            )
        checks = world.checks - checks0
        info = {
            "is_success": success,
            "collision": collision,
            "refused": refused,
            "distance": d,
            "checks": checks,
            "previous_achieved_goal": previous.copy(),
        }
        terminated = (success and self.terminate_on_success) or (refused and self.on_collision == "terminate")
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def _within_limits(self, q: np.ndarray) -> bool:
        return bool((q >= self._lower).all() and (q <= self._upper).all())

    def _compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, for one step
        (goals of shape (g,), ``info`` a dict; returns a float) or a batch (goals (B, g); ``info`` a
        list or array of B dicts, or a dict of arrays; returns (B,) float64). The dense reward needs
        ``info["previous_achieved_goal"]`` and ``info["refused"]`` (as ``step`` returns them)."""
        ag = np.asarray(achieved_goal, dtype=np.float64)
        dg = np.asarray(desired_goal, dtype=np.float64)
        single = ag.ndim == 1
        ag, dg = ag.reshape(-1, self._goal_dim), dg.reshape(-1, self._goal_dim)
        if dg.shape != ag.shape:
            raise ValueError(f"achieved_goal and desired_goal must have the same shape; got {ag.shape} and {dg.shape}")
        d = self._distance(ag, dg)
        success = (d < self.goal_tolerance).astype(np.float64)
        if self.reward_mode == "sparse":
            r = success - 1.0
        else:
            prev, refused = _info_arrays(info, ag.shape[0], self._goal_dim)
            d_prev = self._distance(prev, dg)
            r = self._progress_weight * (d_prev - d) - self.collision_penalty * refused + self.success_bonus * success
        return float(r[0]) if single else r

    def render(self):
        if self.render_mode == "rgb_array":
            from envs.render import render

            return render(self.world, self._q, self.render_size[0], self.render_size[1], self.camera)
        if self.render_mode == "human":
            if self._viewer is None:
                self._viewer = _HumanViewer(self.world)
            self._viewer.show(self.world, self._q)
            time.sleep(self.dt)
            return None
        return None

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if getattr(self, "world", None) is not None:
            self.world.close()

    # ------------------------------------------------------------------ problems
    @property
    def configuration(self) -> np.ndarray:
        """The arm's current joint configuration (rad), shape (6,)."""
        return self._q.copy()

    @property
    def goal_configuration(self) -> np.ndarray:
        """The episode's goal configuration (rad); in goal-position mode, one that reaches the goal."""
        return self._goal_q.copy()

    def _draw_problem(self, start, goal) -> tuple[np.ndarray, np.ndarray, bool, str]:
        """A start and a goal (rad), whether their straight segment is blocked, and "" or why the wanted
        kind of segment was not found. Draws at most ``max_tries`` configurations."""
        world, rng = self.world, self.np_random
        start = None if start is None else self._given("start", start)
        goal = None if goal is None else self._given("goal", goal)
        want_blocked = bool(rng.random() < self.blocked_fraction)
        if start is not None and goal is not None:
            return start, goal, not world.motion_valid(start, goal, self.blocked_resolution), ""
        valid = world.is_valid_unchecked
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
                    witness, witness_uses, used = self._draw_witness()
                    tries, batches = tries + used, batches + 1
                    if witness is None:
                        continue
                witness_uses += 1
                pair, used = self._across(witness, start, goal)
                tries += used
                if pair is not None and self._problem_distance(*pair) >= self.min_goal_distance:
                    return pair[0], pair[1], True, ""
                continue
            if q0 is None or (start is None and goals_for_start >= _GOALS_PER_START):
                q0, goals_for_start, tries = rng.uniform(self._lower, self._upper), 0, tries + 1
                if not valid(q0.tolist()):
                    q0 = None
                    continue
            q1 = goal
            if q1 is None:
                q1, tries = rng.uniform(self._lower, self._upper), tries + 1
                if not valid(q1.tolist()):
                    continue
            goals_for_start = goals_for_start + 1 if goal is None else _GOALS_PER_START
            if self._problem_distance(q0, q1) < self.min_goal_distance:
                continue
            pairs += 1
            # Probe a few interior configurations first: an invalid one proves the segment blocked.
            # Only a segment wanted free gets the full check at blocked_resolution.
            if self._probe(q0, q1):
                blocked = True
            elif want_blocked:
                blocked = None  # not known: a full check would cost a hundred checks for a 2 % chance
            else:
                blocked = not world.motion_valid(q0, q1, self.blocked_resolution)
            if blocked is want_blocked:
                return q0, q1, blocked, ""
            if first is None:
                first = (q0, q1, blocked)
        if first is not None:
            q0, q1, blocked = first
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
            return q0, q1, blocked, why
        raise RuntimeError(
            f"scene {world.scene.name!r}: no collision-free start and goal at least {self.min_goal_distance} "
            f"apart found in {self.max_tries} tries; the scene may be too cluttered (raise max_tries or "
            "lower min_goal_distance)"
        )

    def _probe(self, q0: np.ndarray, q1: np.ndarray) -> bool:
        """Whether one of at most ``_PROBES`` interior configurations of the segment, about
        ``_COARSE_RESOLUTION`` rad apart, is invalid (then the segment is blocked)."""
        steps = min(_PROBES + 1, max(2, int(math.ceil(float(np.max(np.abs(q1 - q0))) / _COARSE_RESOLUTION))))
        delta = (q1 - q0) / steps
        check = self.world.is_valid_unchecked
        for t in bisection_order(steps)[2:]:
            if not check((q0 + delta * t).tolist()):
                return True
        return False

    def _draw_witness(self) -> tuple[np.ndarray | None, int, int]:
        """A random configuration in a scene object (not the floor), or None; its use count (0) and the
        number of configurations checked (at least 1, so that drawing stays bounded)."""
        if not self._boxes.size:
            return None, 0, 1
        q = self.np_random.uniform(self._lower, self._upper, (_WITNESS_BATCH, self._n))
        frames = self.robot.dh_frames(q)  # wrist centre (DH frame 4) and flange (DH frame 6)
        points = frames[:, [4, 6]][..., :3, 3]  # (batch, 2, 3)
        lo, hi = self._boxes[:, 0], self._boxes[:, 1]
        inside = np.any(np.all((points[:, :, None] >= lo) & (points[:, :, None] <= hi), axis=-1), axis=(1, 2))
        checked = 0
        for candidate in q[inside]:
            checked += 1
            if not self.world.is_valid_unchecked(candidate.tolist()) and self._in_obstacle(candidate):
                return candidate, 0, checked
            if checked >= 4:
                break
        return None, 0, max(1, checked)

    def _in_obstacle(self, q: np.ndarray) -> bool:
        """Whether the (invalid) configuration ``q`` touches a scene object other than the floor."""
        obstacles = self._obstacle_names
        return any(c.b in obstacles for c in self.world.contacts(q))

    def _across(self, witness: np.ndarray, start, goal) -> tuple[tuple[np.ndarray, np.ndarray] | None, int]:
        """A valid pair (start, goal) whose segment passes through ``witness`` (an invalid
        configuration), so it is blocked: one end is drawn uniformly (or is the given start or goal),
        the other lies beyond the witness, 0.2 to 1 times as far again. None when that fails; and the
        number of configurations drawn."""
        rng, valid = self.np_random, self.world.is_valid_unchecked
        fixed = start if start is not None else goal
        used = 0
        if fixed is None:
            near, used = rng.uniform(self._lower, self._upper), 1
            if not valid(near.tolist()):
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
        if not valid(far.tolist()):
            return None, used
        return ((far, near) if start is None and goal is not None else (near, far)), used

    def _given(self, name: str, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"reset option {name!r} must be {self.robot.dof} finite joint values (rad); got {q.tolist()}")
        why = self.world.why_invalid(q)
        if why is not None:
            raise ValueError(f"reset option {name!r} is not a valid configuration: {why}")
        return q

    def _problem_distance(self, q0: np.ndarray, q1: np.ndarray) -> float:
        if self.goal_mode == "joint":
            return float(np.linalg.norm(q1 - q0))
        x = self.robot.fk(np.stack([q0, q1]))[:, :3, 3]
        return float(np.linalg.norm(x[1] - x[0]))

    # ------------------------------------------------------------------ observations and rewards
    def _normalise(self, q: np.ndarray) -> np.ndarray:
        return (q - self._mid) / self._half_range

    def _achieved_goal(self, q: np.ndarray) -> np.ndarray:
        if self.goal_mode == "joint":
            return self._normalise(q).astype(np.float32)
        return self.robot.fk(q)[:3, 3].astype(np.float32)

    def _observation(self):
        n = self._n
        obs = np.empty(self._obs_dim, dtype=np.float32)
        obs[:n] = np.minimum(np.maximum((self._q - self._mid) / self._half_range, -1.0), 1.0)
        obs[n : 2 * n] = self._prev_action
        obs[2 * n : 2 * n + self._obstacles.size] = self._obstacles
        if self.dynamic:
            obs[2 * n + self._obstacles.size :] = np.clip(self._qd / self.robot.max_velocity, -1.0, 1.0)
        if self.flat:
            return np.concatenate([obs, self._achieved, self._desired])
        return {"observation": obs, "achieved_goal": self._achieved.copy(), "desired_goal": self._desired.copy()}

    def _distance(self, ag: np.ndarray, dg: np.ndarray) -> np.ndarray:
        """Distances (B,) between goals (B, g): rad for joint goals (normalised), m for positions."""
        diff = ag.astype(np.float64) - dg.astype(np.float64)
        if self.goal_mode == "joint":
            diff = diff * self._half_range
        return np.sqrt(np.add.reduce(diff * diff, axis=-1))

    def _encode_scene(self) -> None:
        """The fixed-size obstacle encoding of the current scene (see the class docstring)."""
        k = self.n_obstacles
        enc = np.zeros((k, 6))
        shoulder = self._shoulder
        found, boxes = [], []
        for obj in self.world.scene.objects:
            if obj.role == "floor":
                continue
            lo, hi = obj.aabb()
            boxes.append((lo, hi))
            gap = np.maximum(0.0, np.maximum(lo - shoulder, shoulder - hi))
            found.append((float(np.linalg.norm(gap)), obj.name, (lo + hi) / 2.0, (hi - lo) / 2.0))
        found.sort(key=lambda item: (item[0], item[1]))
        for i, (_, _, centre, half) in enumerate(found[:k]):
            enc[i, :3], enc[i, 3:] = centre, half
        self._obstacles = np.clip(enc.reshape(-1) / OBSTACLE_SCALE, -1.0, 1.0).astype(np.float32)
        others = [obj for obj in self.world.scene.objects if obj.role != "floor"]
        self._obstacle_names = {obj.name for obj in others}
        self._boxes = np.array(boxes).reshape(-1, 2, 3)

    # ------------------------------------------------------------------ dynamic mode
    def _start_motors(self, q: np.ndarray) -> None:
        """Put the arm at rest at ``q`` with position control holding it (motor targets reset too)."""
        w, n = self.world, self.robot.dof
        p.resetJointStatesMultiDof(
            w.robot_id, list(range(n)), [[v] for v in q], targetVelocities=[[0.0]] * n, physicsClientId=w.client
        )
        self._qd = np.zeros(n)
        self._motor_targets(q)

    def _motor_targets(self, target: np.ndarray) -> None:
        w = self.world
        for j in range(self.robot.dof):
            p.setJointMotorControl2(
                w.robot_id, j, p.POSITION_CONTROL, targetPosition=float(target[j]), targetVelocity=0.0,
                force=float(self.robot.max_torque[j]), maxVelocity=float(self.robot.max_velocity[j]),
                physicsClientId=w.client,
            )

    def _dynamic_step(self, target: np.ndarray) -> bool:
        """Drive towards ``target`` for one control period; True (and the state kept) when the arm ends
        in a valid configuration, False (state untouched) otherwise."""
        w, n = self.world, self.robot.dof
        joints = list(range(n))
        # The world may have been used for checks since the last step (planners share it): restore.
        p.resetJointStatesMultiDof(
            w.robot_id, joints, [[v] for v in self._q], targetVelocities=[[v] for v in self._qd],
            physicsClientId=w.client,
        )
        self._motor_targets(target)
        for _ in range(self._substeps):
            p.stepSimulation(physicsClientId=w.client)
        states = p.getJointStates(w.robot_id, joints, physicsClientId=w.client)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        if not w.is_valid_unchecked(q.tolist()):
            return False
        # is_valid reset the joints at rest: give them their velocities back.
        p.resetJointStatesMultiDof(
            w.robot_id, joints, [[v] for v in q], targetVelocities=[[v] for v in qd], physicsClientId=w.client
        )
        self._q, self._qd = q, qd
        return True


class IRB140ReachEnv(_ReachEnvBase):
    """Bring a 6-DOF arm (ABB IRB140 by default) from a start to a goal without collision, in a work
    cell that is fixed or drawn anew at every reset.

    ## Action space
    ``Box(-1, 1, (6,), float32)``: a normalised joint step. Action ``a`` moves the joints by
    ``a * max_step`` (rad) in one control period ``dt`` (s). ``max_step`` defaults to
    ``robot.max_velocity * dt`` per joint (0.17-0.39 rad for the IRB140 at ``dt = 0.05``); a number
    gives the same step (rad) for every joint. Actions are clipped to [-1, 1]; NaN raises ValueError.

    *Kinematic* (default): the joints are set to ``q + a * max_step``. The step is checked at its end
    configuration only (one validity check per step, fast), or along the joint-space segment at
    ``step_resolution`` rad when that is given. *Dynamic* (``dynamic=True``): PyBullet's position
    control drives the joints to ``q + a * max_step`` with the robot's ``max_torque`` and
    ``max_velocity`` for ``dt`` (``dt / (1/240 s)`` simulation steps, gravity on). A step that would
    leave the joint limits or end in collision is *refused*: the arm stays where it was (in dynamic
    mode at rest) and the step is penalised, or the episode ends (``on_collision="terminate"``).

    ## Observation space
    ``Dict`` with (all float32):

    - ``observation``: joint positions normalised to [-1, 1] over the joint limits (6), the previous
      (clipped) action (6), then for the ``n_obstacles`` (default 8) scene objects nearest to the
      shoulder, nearest first, their axis-aligned bounding box as centre (3) and half-extents (3) in
      the base frame divided by 2 m and clipped to [-1, 1]; unused slots are zero (zero half-extents
      mark them). In dynamic mode the joint velocities divided by ``max_velocity`` (6) follow.
      Why boxes of the nearest objects: it has one size for any scene, costs nothing per step (the
      scene is static, so the encoding is computed at reset), keeps the geometry that matters within
      the arm's 0.81 m reach, and a bounding box over-approximates every object type (boxes, cylinders,
      spheres, meshes) with six numbers. It does not say where a rotated or concave object is free
      inside its box: the collision checker stays the judge of validity. The floor is left out.
    - ``achieved_goal`` / ``desired_goal``: the current / goal joint configuration normalised to
      [-1, 1] (6), or in goal-position mode (``goal="position"``) the current / goal flange (tool0)
      position in metres in the base frame (3), in [-2, 2].

    ``IRB140ReachFlatEnv`` (id ``cellplan/IRB140ReachFlat-v0``, same arguments) returns one ``Box``
    instead: the three parts above concatenated (``observation``, ``achieved_goal``, ``desired_goal``),
    for algorithms without HER (plain PPO). It has no ``compute_reward`` (SB3 would take it for a goal
    env and require a Dict).

    ## Rewards
    ``d`` is the distance to the goal: the Euclidean norm of the joint difference (rad), or of the
    flange position difference (m) in goal-position mode. Success is ``d < goal_tolerance`` (default
    0.1 rad, or 0.02 m).

    - ``reward="dense"`` (default): ``w * (d_prev - d) - collision_penalty * refused +
      success_bonus * success``, with ``w = 1 / rad`` (joint goals) or ``10 / m`` (position goals),
      ``collision_penalty = 0.5`` and ``success_bonus = 1``. The progress term telescopes, so an
      episode's reward sums to the distance covered (scaled) less the penalties.
    - ``reward="sparse"``: ``0`` on success, ``-1`` otherwise.

    ``compute_reward(achieved_goal, desired_goal, info)`` gives the same reward for a single step or a
    batch (HER relabelling); the dense progress term reads ``info["previous_achieved_goal"]`` and the
    penalty ``info["refused"]``, both of which ``step`` returns, so SB3's ``HerReplayBuffer`` needs
    ``copy_info_dict=True`` with the dense reward (it passes empty infos otherwise); the sparse reward
    reads no info. The sparse reward cannot be combined with ``on_collision="terminate"`` (ending the
    episode early would pay).

    ## Starting state
    In ``scene="random"`` mode a new scene of ``family`` (``scenes.families()``) is drawn at every reset
    from the env's ``np_random``; otherwise ``scene`` (a name, a path, or a ``Scene``) is fixed. Start and
    goal are drawn uniformly within the joint limits, collision-free, at least ``min_goal_distance``
    (default 1 rad, or 0.3 m of flange travel in position mode) apart; with probability
    ``blocked_fraction`` (default 0.5) the straight joint-space segment between them must be blocked,
    otherwise free (``World.motion_valid`` at ``blocked_resolution`` = 0.1 rad), so that the task is not
    solved by going straight. Pairs are drawn and tested (rejection sampling); blocked segments are
    rare in open cells (about 5 % of random pairs in the table and shelf families), so after 8 pairs a
    wanted blocked one is built instead: a uniformly drawn valid start, a random configuration in an
    obstacle (the witness), and the goal on the line from the start through the witness, 0.2 to 1 times as far
    again beyond it (so goals of built problems lie nearer obstacles than uniform ones). At most ``max_tries`` (default 200) configurations are
    drawn; if no pair has the wanted kind of segment, the first valid pair is used and
    ``info["fallback"]`` says so (a warning is also issued once per env); if no valid pair is found at
    all, reset raises RuntimeError.
    ``reset(options={"start": q0, "goal": q1})`` (radians) poses a given problem; ``options={"scene":
    scene}`` sets the scene for that episode.

    ## Episode end
    *Termination*: on success (``terminate_on_success=True``, default), or on a refused step when
    ``on_collision="terminate"``. *Truncation*: by the TimeLimit wrapper of ``gym.make``, after
    ``max_episode_steps`` (200 for the registered ids, i.e. 10 s at ``dt = 0.05``).

    ## Information
    ``is_success``, ``collision`` (the step was refused for a collision), ``refused`` (for a collision or
    a joint limit), ``distance`` (``d``), ``checks`` (validity checks made by this step or reset),
    ``previous_achieved_goal``; at reset also ``scene``, ``start``, ``goal`` (rad), ``blocked`` (whether
    the straight segment is blocked) and ``fallback`` ("" or why the wanted segment kind was not found).

    ## Rendering
    ``render_mode="rgb_array"``: PyBullet's TinyRenderer (headless) through a fixed camera showing the
    whole cell, ``render_size`` (width, height) default (320, 240). ``render_mode="human"``: a PyBullet
    GUI window (needs a display; one per process) mirroring the world, refreshed at every step.
    ``metadata["render_fps"]`` is ``1 / dt``.

    ``env.unwrapped.world`` is the ``World`` (collision checker) of the episode: planners and the env
    share it. Each env owns its own PyBullet client, so vectorised envs need one env per worker.
    """

    _flat = False

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, for one step
        (goals of shape (g,), ``info`` a dict; returns a float) or a batch (goals (B, g); ``info`` a
        list or array of B dicts, or a dict of arrays; returns (B,) float64). The dense reward needs
        ``info["previous_achieved_goal"]`` and ``info["refused"]`` (as ``step`` returns them)."""
        return self._compute_reward(achieved_goal, desired_goal, info)


class IRB140ReachFlatEnv(_ReachEnvBase):
    """``IRB140ReachEnv`` with one ``Box`` observation: ``observation``, ``achieved_goal`` and
    ``desired_goal`` concatenated (float32, length 12 + 6 * n_obstacles [+ 6 dynamic] + 2 * 6, or + 2 * 3
    with position goals). For algorithms without HER, e.g. plain PPO. Same arguments, reward, start
    state and episode end as ``IRB140ReachEnv``; no ``compute_reward``."""

    _flat = True


class _HumanViewer:
    """A PyBullet GUI client mirroring a world (created only for ``render_mode="human"``)."""

    def __init__(self, world: World):
        self._cid = p.connect(p.GUI)
        self._scene = None
        self._robot_id = None

    def show(self, world: World, q: np.ndarray) -> None:
        from envs.world import make_bodies

        cid = self._cid
        if self._scene is not world.scene:
            p.resetSimulation(physicsClientId=cid)
            self._robot_id = p.loadURDF(world.robot.urdf_path(), useFixedBase=True, physicsClientId=cid)
            for obj in world.scene.objects:
                make_bodies(obj, cid)
            self._scene = world.scene
        for j, v in enumerate(q):
            p.resetJointState(self._robot_id, j, float(v), physicsClientId=cid)

    def close(self) -> None:
        try:
            p.disconnect(physicsClientId=self._cid)
        except p.error:
            pass


# ---------------------------------------------------------------------- helpers
def _choice(name: str, value, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(repr(a) for a in allowed)}; got {value!r}")


def _number(name: str, value, lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> None:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        bound = ""
        if lo is not None:
            bound += f" {'>' if lo_open else '>='} {lo}"
        if hi is not None:
            bound += f"{' and' if lo is not None else ''} <= {hi}"
        raise ValueError(f"{name} must be a finite number{bound}; got {value!r}")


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
