"""The arm env machinery: a thin ``gymnasium.Env`` that composes a collision checker
(``envs.CollisionChecker``), a task (``envs.gym.tasks``), an action mapping (``envs.gym.actions``) and an
observation encoder (``envs.gym.observation``). The documented classes are in ``envs.gym.reach_env``
(``ArmReachEnv``: spaces, reward, start state, episode end, version history).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import scenes
from envs.gym.actions import ACTIONS, CartesianAction, JointAction
from envs.gym.arguments import choice, integer, number
from envs.collision.factory import make_checker
from envs.collision.protocol import CollisionChecker
from envs.gym.observation import ObservationEncoder
from envs.robot import Robot
from envs.gym.tasks.reach import ReachTask
from scenes import Scene

#: PyBullet's default simulation time step (s), used in dynamic mode.
SIM_DT = 1.0 / 240.0

ON_COLLISION = ("refuse", "terminate")
LIMITS = ("refuse", "clip")


class ArmEnv(gym.Env):
    """The env machinery shared by ``ArmReachEnv`` (Dict observations) and ``ArmReachFlatEnv`` (Box):
    scenes, actions, the world, the task and the encoder. ``task_class`` builds the task."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}
    flat = False
    task_class = ReachTask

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
        keep_out=None,
        backend: str = "bullet",
        action: str = "joint",
        cartesian_step: float = 0.05,
        limits: str = "refuse",
        goal_radius: float | None = None,
        start: str = "random",
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        camera=None,
    ):
        self._check_arguments(reward, on_collision, render_mode, dt, max_tries, n_obstacles, render_size)
        choice("action", action, ACTIONS)
        choice("limits", limits, LIMITS)
        if action == "cartesian" and goal != "position":
            raise ValueError("action='cartesian' moves the flange: it needs goal='position'")
        self.robot = robot if isinstance(robot, Robot) else Robot.load(robot)
        self.task = self.task_class(
            self.robot, goal=goal, reward=reward, blocked_fraction=blocked_fraction,
            min_goal_distance=min_goal_distance, goal_tolerance=goal_tolerance, collision_penalty=collision_penalty,
            success_bonus=success_bonus, blocked_resolution=blocked_resolution, max_tries=max_tries,
            goal_radius=goal_radius, start=start,
        )
        self.limits = limits
        self.on_collision = on_collision
        self.random_scene = isinstance(scene, str) and scene == "random"
        if family not in scenes.families():  # refused even when unused, so that a typo never goes unseen
            raise ValueError(f"unknown scene family {family!r}; families: {', '.join(scenes.families())}")
        self.family = family
        self.keep_out = self.robot.keep_out_boxes() if keep_out is None else keep_out
        self.dt = float(dt)
        self.dynamic = bool(dynamic)
        self.terminate_on_success = bool(terminate_on_success)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.camera = camera
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.dt}
        n = self.robot.dof
        self._lower, self._upper = self.robot.lower.astype(float), self.robot.upper.astype(float)
        self._build_actions(action, max_step, cartesian_step, step_resolution)

        self._n = n
        self.encoder = ObservationEncoder(self.robot, n_obstacles, self.dynamic, self.flat, self.task.goal_dim,
                                          self.task.goal_bound, self.actions.dim)
        self.n_obstacles = self.encoder.n_obstacles
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.actions.dim,), np.float32)
        self.observation_space = self.encoder.observation_space

        self.world: CollisionChecker = self._build_world(scene, backend, margin)

        self._q = self.robot.home.astype(float)
        self._episode_started = False  # step() before the first reset() is refused
        self._qd = np.zeros(n)
        self._goal_q = self.robot.home.astype(float)
        self._desired = np.zeros(self.task.goal_dim, dtype=np.float32)
        self._prev_action = np.zeros(self.actions.dim, dtype=np.float32)
        self._achieved = self.task.achieved_goal(self._q)
        self._d = 0.0
        self._episode_refused = self._episode_clipped = 0
        self._renderer = None

    # ------------------------------------------------------------------ what the task holds
    goal_mode = property(lambda self: self.task.goal_mode, doc="'joint' or 'position' goals.")
    reward_mode = property(lambda self: self.task.reward_mode, doc="'dense' or 'sparse'.")
    goal_tolerance = property(lambda self: self.task.goal_tolerance, doc="Success distance (rad or m).")
    min_goal_distance = property(lambda self: self.task.min_goal_distance, doc="Least start-goal distance.")
    blocked_fraction = property(lambda self: self.task.blocked_fraction, doc="Share of blocked problems.")
    blocked_resolution = property(lambda self: self.task.blocked_resolution, doc="Blocked-check step (rad).")
    collision_penalty = property(lambda self: self.task.collision_penalty, doc="Dense penalty of a refused step.")
    success_bonus = property(lambda self: self.task.success_bonus, doc="Dense reward of success.")
    goal_radius = property(lambda self: self.task.goal_radius, doc="Goals within this of the start, or None.")

    def set_curriculum(self, goal_radius: float | None = None, blocked_fraction: float | None = None) -> None:
        """Change the task's goal radius and/or blocked share from the next reset on (a curriculum's
        knob; ``VecEnv.env_method("set_curriculum", ...)`` reaches it in every worker)."""
        if goal_radius is not None:
            number("goal_radius", goal_radius, lo=self.task.min_goal_distance, lo_open=True)
            self.task.goal_radius = float(goal_radius)
        if blocked_fraction is not None:
            number("blocked_fraction", blocked_fraction, lo=0.0, hi=1.0)
            self.task.blocked_fraction = float(blocked_fraction)

    @property
    def configuration(self) -> np.ndarray:
        """The arm's current joint configuration (rad), shape (n,)."""
        return self._q.copy()

    @property
    def goal_configuration(self) -> np.ndarray:
        """The episode's goal configuration (rad); in goal-position mode, one that reaches the goal."""
        return self._goal_q.copy()

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"start", "goal", "scene"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: start, goal, scene")
        world = self.world
        checks0 = world.checks
        if "scene" in options:
            scene = options["scene"]
            world.set_scene(scenes.load(scene) if isinstance(scene, str) else scene)
            self._scene_changed()
        elif self.random_scene:
            scene_seed = int(self.np_random.integers(0, 2**31 - 1))
            world.set_scene(scenes.random_scene(self.family, scene_seed, keep_out=self.keep_out))
            self._scene_changed()
        elif world.scene is not self._fixed_scene:
            world.set_scene(self._fixed_scene)
            self._scene_changed()
        problem = self.task.draw(world, self.np_random, options.get("start"), options.get("goal"))
        start = problem.start
        self._q, self._qd, self._goal_q = start, np.zeros_like(start), problem.goal
        self._prev_action = np.zeros(self.actions.dim, dtype=np.float32)
        self._episode_refused = self._episode_clipped = 0
        self._desired = self.task.desired_goal(problem.goal)
        self._achieved = self.task.achieved_goal(start)
        if self.dynamic:
            world.start_motors(start)
        obs = self._observation()
        distance = self._d = float(self.task.distance(self._achieved[None], self._desired[None])[0])
        info = {
            "is_success": bool(distance < self.task.goal_tolerance),
            "collision": False,
            "refused": False,
            "distance": distance,
            "checks": world.checks - checks0,
            "previous_achieved_goal": self._achieved.copy(),
            "clipped": 0,
            "episode_refused": 0,
            "episode_clipped": 0,
            "reward_terms": {k: 0.0 for k in self.task.reward_terms(distance, distance, False)},
            "scene": world.scene.name,
            "start": start.copy(),
            "goal": problem.goal.copy(),
            "blocked": bool(problem.blocked),
            "fallback": problem.fallback,
        }
        if self.render_mode == "human":
            self.render()
        self._episode_started = True
        return obs, info

    def step(self, action):
        if not self._episode_started:
            raise RuntimeError("call reset() before step(): the episode has no start and goal yet")
        a = self._checked_action(action)
        world = self.world
        checks0 = world.checks
        target = self.actions.target(self._q, a)
        clipped = 0
        if self.limits == "clip":
            outside = (target < self._lower) | (target > self._upper)
            clipped = int(np.count_nonzero(outside))
            if clipped:
                target = np.minimum(np.maximum(target, self._lower), self._upper)
        within = bool((target >= self._lower).all() and (target <= self._upper).all())
        if self.dynamic:
            ok = within and self._dynamic_step(target)
        elif self.step_resolution is None:
            ok = world.is_valid(target)  # also refuses a configuration outside the limits
        else:
            ok = within and world.motion_valid(self._q, target, self.step_resolution)
        refused = not ok
        if refused and self.dynamic:
            world.start_motors(self._q)  # back at rest where it was
            self._qd = np.zeros(self._n)
        elif not refused and not self.dynamic:
            self._q = target
        previous, d_prev = self._achieved, self._d
        if not (refused and not self.dynamic):
            self._achieved = self.task.achieved_goal(self._q)
            self._d = float(self.task.distance(self._achieved[None], self._desired[None])[0])
        self._prev_action = a.astype(np.float32)
        d = self._d
        success = d < self.task.goal_tolerance
        terms = self.task.reward_terms(d_prev, d, refused)
        reward = float(self.task.reward(d_prev, d, refused))
        self._episode_refused += refused
        self._episode_clipped += clipped > 0
        info = {
            "is_success": success,
            "collision": refused and within,
            "refused": refused,
            "distance": d,
            "checks": world.checks - checks0,
            "previous_achieved_goal": previous.copy(),
            "clipped": clipped,
            "episode_refused": self._episode_refused,
            "episode_clipped": self._episode_clipped,
            "reward_terms": {k: float(v) for k, v in terms.items()},
        }
        terminated = (success and self.terminate_on_success) or (refused and self.on_collision == "terminate")
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def render(self):
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from envs.gym.render import EnvRenderer

            self._renderer = EnvRenderer(self.robot, self.render_mode, self.render_size, self.camera)
        frame = self._renderer.frame(self.world.scene, self._q)
        if self.render_mode == "human":
            time.sleep(self.dt)
        return frame

    def close(self):
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None
        if getattr(self, "world", None) is not None:
            self.world.close()

    # ------------------------------------------------------------------ building
    def _check_arguments(self, reward, on_collision, render_mode, dt, max_tries, n_obstacles, render_size) -> None:
        """The env's own argument checks (the task checks its own), one sentence each."""
        choice("on_collision", on_collision, ON_COLLISION)
        if reward == "sparse" and on_collision == "terminate":
            raise ValueError(
                "reward='sparse' with on_collision='terminate' rewards crashing (an episode cut short collects "
                "fewer -1 rewards); use the dense reward or on_collision='refuse'"
            )
        if render_mode is not None:
            choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        number("dt", dt, lo=0.0, lo_open=True)
        integer("max_tries", max_tries, 1)
        integer("n_obstacles", n_obstacles, 0)
        if not (isinstance(render_size, (tuple, list)) and len(render_size) == 2 and all(isinstance(v, int) and v > 0 for v in render_size)):
            raise ValueError(f"render_size must be (width, height) in pixels, got {render_size!r}")

    def _build_actions(self, action: str, max_step, cartesian_step: float, step_resolution) -> None:
        """The per-joint step bound (rad), the action mapping and the step's check resolution."""
        if max_step is None:
            self.max_step = self.robot.max_velocity * self.dt
        else:
            number("max_step", max_step, lo=0.0, lo_open=True)
            self.max_step = np.full(self.robot.dof, float(max_step))
        if step_resolution is not None:
            number("step_resolution", step_resolution, lo=0.0, lo_open=True)
        self.step_resolution = None if step_resolution is None else float(step_resolution)
        self._substeps = max(1, int(round(self.dt / SIM_DT)))
        if action == "cartesian":
            number("cartesian_step", cartesian_step, lo=0.0, lo_open=True)
            self.actions: JointAction | CartesianAction = CartesianAction(self.robot, cartesian_step, self.max_step)
        else:
            self.actions = JointAction(self.robot, self.max_step)
        self.action_mode = action

    def _build_world(self, scene, backend: str, margin: float) -> CollisionChecker:
        """The collision checker, in the fixed scene or the first random one (a new one at every reset)."""
        if self.random_scene:
            first = scenes.random_scene(self.family, 0, keep_out=self.keep_out)
        elif isinstance(scene, str) and scene == "empty":
            first = Scene("empty", (scenes.floor(),), description="an empty cell: the floor only")
        else:
            first = scenes.load(scene) if isinstance(scene, str) else scene
            if not isinstance(first, Scene):
                raise ValueError(f"scene must be 'random', a scene name or path, or a Scene; got {scene!r}")
        world = make_checker(self.robot, first, backend=backend, margin=margin)
        if self.dynamic and not callable(getattr(world, "drive", None)):
            world.close()
            raise ValueError(f"dynamic=True needs a backend that simulates motors ('bullet'); got backend={backend!r}")
        self._fixed_scene = None if self.random_scene else first
        self.task.set_scene(first)
        self.encoder.encode_scene(first)
        return world

    # ------------------------------------------------------------------ helpers
    def _checked_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        dim = self.actions.dim
        if a.shape != (dim,):
            a = a.reshape(-1)
            if a.shape != (dim,):
                raise ValueError(f"an action must have {dim} values; got shape {np.shape(action)}")
        if not np.isfinite(a).all():
            raise ValueError(f"an action must be finite; got {a.tolist()}")
        return np.minimum(np.maximum(a, -1.0), 1.0)

    def _dynamic_step(self, target: np.ndarray) -> bool:
        """Drive towards ``target`` for one control period; True (and the state kept) when the arm ends
        in a valid configuration, False (state untouched) otherwise."""
        q, qd = self.world.drive(self._q, self._qd, target, self._substeps)
        if not self.world.is_valid(q):
            return False
        self._q, self._qd = q, qd
        return True

    def _scene_changed(self) -> None:
        scene = self.world.scene
        self.task.set_scene(scene)
        self.encoder.encode_scene(scene)

    def _observation(self):
        return self.encoder.observation(self._q, self._qd, self._prev_action, self._achieved, self._desired)
