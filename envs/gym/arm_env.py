"""The composed arm env (panda-gym's ``RobotTaskEnv(robot, task)`` pattern): ``ArmEnv(checker, task,
encoder, actions, cells=...)`` receives a built collision checker (``envs.CollisionChecker``), a task
(``envs.gym.tasks.Task``), an observation encoder (``envs.gym.observation``) and an action mapping
(``envs.gym.actions``) and runs episodes with them; ``ArmGoalEnv`` adds HER's ``compute_reward``. The
reach envs that ``gym.make`` builds from keywords are in ``envs.gym.reach_env`` (spaces, reward, start
state, episode end, version history).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import scenes
from envs.collision.protocol import CollisionChecker
from envs.gym.actions import CartesianAction, JointAction
from envs.gym.arguments import choice, number
from envs.gym.cells import FixedCell, SceneSource
from envs.gym.observation import ObservationEncoder
from envs.gym.tasks.protocol import CurriculumTask, Task

#: PyBullet's default simulation time step (s), used in dynamic mode.
SIM_DT = 1.0 / 240.0

ON_COLLISION = ("refuse", "terminate")
LIMITS = ("refuse", "clip")
RENDER_MODES = ("rgb_array", "human")


def check_rules(on_collision: str = "refuse", limits: str = "refuse", dt: float = 0.05,
                step_resolution: float | None = None, render_mode: str | None = None,
                render_size=(320, 240)) -> None:
    """The env's own argument checks, one sentence each (factories call it before building anything)."""
    choice("on_collision", on_collision, ON_COLLISION)
    choice("limits", limits, LIMITS)
    number("dt", dt, lo=0.0, lo_open=True)
    if step_resolution is not None:
        number("step_resolution", step_resolution, lo=0.0, lo_open=True)
    if render_mode is not None:
        choice("render_mode", render_mode, RENDER_MODES)
    if not (isinstance(render_size, (tuple, list)) and len(render_size) == 2
            and all(isinstance(v, int) and v > 0 for v in render_size)):
        raise ValueError(f"render_size must be (width, height) in pixels, got {render_size!r}")


class ArmEnv(gym.Env):
    """An arm env composed of parts it is given (see ``envs.gym.reach_env.ArmReachEnv`` for the
    documented reach envs built from keywords).

    ``checker``: the collision checker (``env.world``; its ``robot`` is the env's), in
    ``cells.first``; ``task``: a ``Task``; ``encoder``: an ``ObservationEncoder`` for that task's goals and
    the action's size (flat: one ``Box``, else a ``Dict``); ``actions``: a ``JointAction`` or
    ``CartesianAction`` (``dim``, ``max_step`` (n,) rad, ``target(q, a)``); ``cells``: where each
    episode's scene comes from (default: the checker's scene, fixed). ``dt`` (s): the control period;
    ``dynamic``: drive the joints with the checker's motors (``start_motors`` / ``drive``, PyBullet's
    World) instead of setting them; ``limits``: "refuse" or "clip" a target beyond a joint limit;
    ``on_collision``: "refuse" the step (the arm stays) or also "terminate" the episode;
    ``step_resolution`` (rad): check the step's segment at this resolution (None: its end only);
    ``terminate_on_success``; ``render_mode``, ``render_size`` (width, height px), ``camera``.
    The env closes the checker when it is closed."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(
        self,
        checker: CollisionChecker,
        task: Task,
        encoder: ObservationEncoder,
        actions: JointAction | CartesianAction,
        *,
        cells: SceneSource | None = None,
        dt: float = 0.05,
        dynamic: bool = False,
        limits: str = "refuse",
        on_collision: str = "refuse",
        step_resolution: float | None = None,
        terminate_on_success: bool = True,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        camera=None,
    ):
        check_rules(on_collision, limits, dt, step_resolution, render_mode, render_size)
        _check_parts(checker, task, encoder, actions, dynamic)
        self.world: CollisionChecker = checker
        self.robot = checker.robot
        self.task, self.encoder, self.actions = task, encoder, actions
        self.cells: SceneSource = FixedCell(checker.scene) if cells is None else cells
        self.limits, self.on_collision = limits, on_collision
        self.dt, self.dynamic = float(dt), bool(dynamic)
        self.step_resolution = None if step_resolution is None else float(step_resolution)
        self.terminate_on_success = bool(terminate_on_success)
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.camera = camera
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.dt}
        self.action_space = gym.spaces.Box(-1.0, 1.0, (actions.dim,), np.float32)
        self.observation_space = encoder.observation_space
        self._substeps = max(1, int(round(self.dt / SIM_DT)))
        self._lower, self._upper = self.robot.lower.astype(float), self.robot.upper.astype(float)
        self._n = self.robot.dof
        task.set_scene(checker.scene)
        encoder.encode_scene(checker.scene)

        self._q = self.robot.home.astype(float)
        self._episode_started = False  # step() before the first reset() is refused
        self._qd = np.zeros(self._n)
        self._goal_q = self.robot.home.astype(float)
        self._desired = np.zeros(task.goal_dim, dtype=np.float32)
        self._prev_action = np.zeros(actions.dim, dtype=np.float32)
        self._achieved = task.achieved_goal(self._q)
        self._d = 0.0
        self._refused = False  # whether the last step was refused (observed with encoder.observe_refused)
        self._episode_refused = self._episode_clipped = 0
        self._renderer = None

    def set_curriculum(self, goal_radius: float | None = None, blocked_fraction: float | None = None) -> None:
        """Change the task's goal radius and/or blocked share from the next reset on (a curriculum's
        knob; ``VecEnv.env_method("set_curriculum", ...)`` reaches it in every worker). The task must be
        a ``CurriculumTask``."""
        if not isinstance(self.task, CurriculumTask):
            raise ValueError(f"the env's task ({type(self.task).__name__}) has no curriculum (set_curriculum)")
        self.task.set_curriculum(goal_radius=goal_radius, blocked_fraction=blocked_fraction)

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
        world, task = self.world, self.task
        checks0 = world.checks
        if "scene" in options:
            scene = options["scene"]
            scene = scenes.load(scene) if isinstance(scene, str) else scene
        else:
            scene = self.cells.next(self.np_random, world.scene)
        if scene is not None:
            world.set_scene(scene)
            task.set_scene(scene)
            self.encoder.encode_scene(scene)
        problem = task.draw(world, self.np_random, options.get("start"), options.get("goal"))
        start = problem.start
        self._q, self._qd, self._goal_q = start, np.zeros_like(start), problem.goal
        self._prev_action = np.zeros(self.actions.dim, dtype=np.float32)
        self._refused = False
        self._episode_refused = self._episode_clipped = 0
        self._desired = task.desired_goal(problem.goal)
        self._achieved = task.achieved_goal(start)
        if self.dynamic:
            world.start_motors(start)
        obs = self._observation()
        distance = self._d = float(task.distance(self._achieved[None], self._desired[None])[0])
        info = {
            "is_success": bool(distance < task.goal_tolerance),
            "collision": False,
            "refused": False,
            "distance": distance,
            "checks": world.checks - checks0,
            "previous_achieved_goal": self._achieved.copy(),
            "clipped": 0,
            "episode_refused": 0,
            "episode_clipped": 0,
            "reward_terms": {k: 0.0 for k in task.reward_terms(distance, distance, False)},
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
        world, task = self.world, self.task
        checks0 = world.checks
        if getattr(self.actions, "residual", False):  # a correction of the straight-line command
            target = self.actions.target(self._q, self.actions.command(a, self._achieved, self._desired))
        else:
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
            self._achieved = task.achieved_goal(self._q)
            self._d = float(task.distance(self._achieved[None], self._desired[None])[0])
        self._prev_action = a.astype(np.float32)
        self._refused = refused
        d = self._d
        success = d < task.goal_tolerance
        terms = task.reward_terms(d_prev, d, refused)
        reward = float(task.reward(d_prev, d, refused))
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

    def _observation(self):
        return self.encoder.observation(self._q, self._qd, self._prev_action, self._achieved, self._desired,
                                        self._refused)


class ArmGoalEnv(ArmEnv):
    """``ArmEnv`` with goal-conditioned ``Dict`` observations and HER's ``compute_reward`` (the task's
    one reward function); its encoder must not be flat."""

    def __init__(self, checker: CollisionChecker, task: Task, encoder: ObservationEncoder,
                 actions: JointAction | CartesianAction, **rules):
        if encoder.flat:
            raise ValueError("a goal env needs Dict observations: build its ObservationEncoder with flat=False")
        super().__init__(checker, task, encoder, actions, **rules)

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, for one step
        (goals of shape (g,), ``info`` a dict; returns a float) or a batch (goals (B, g); ``info`` a
        list or array of B dicts, or a dict of arrays; returns (B,) float64); see the task's
        ``compute_reward`` for the info it reads."""
        return self.task.compute_reward(achieved_goal, desired_goal, info)


def _check_parts(checker, task, encoder: ObservationEncoder, actions, dynamic: bool) -> None:
    """One sentence for parts that do not fit together."""
    if not isinstance(task, Task):
        missing = [m for m in ("goal_dim", "goal_bound", "goal_tolerance", "set_scene", "draw", "achieved_goal",
                               "desired_goal", "distance", "reward_terms", "reward", "compute_reward")
                   if not hasattr(task, m)]
        raise TypeError(f"task must offer the Task protocol; a {type(task).__name__} lacks {', '.join(missing)}")
    goal_space = encoder.observation_space if encoder.flat else encoder.observation_space["desired_goal"]
    want = encoder.obs_dim + 2 * task.goal_dim if encoder.flat else task.goal_dim
    if goal_space.shape[0] != want:
        raise ValueError(f"the encoder's goal vectors do not fit the task's goal_dim = {task.goal_dim}")
    if encoder.action_dim != actions.dim:
        raise ValueError(f"the encoder observes {encoder.action_dim} action values, the action has {actions.dim}")
    if dynamic and not callable(getattr(checker, "drive", None)):
        raise ValueError(f"dynamic=True needs a backend that simulates motors ('bullet'); got a {type(checker).__name__}")
