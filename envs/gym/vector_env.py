"""The batched reach env: ``ArmReachVectorEnv``, a ``gymnasium.vector.VectorEnv`` of N kinematic reach
envs on the compiled collision backend, stepped together: the actions' targets in one compiled call
(``envs.robot.kernels``: FK, the Cartesian DLS step), validity in one (``FastChecker.is_valid_batch``),
the goals' FK in one, reward and episode ends in numpy over the batch. It is the vector entry point of
the reach ids: ``gym.make_vec("cellplan/IRB140Reach-v1", num_envs=N, vectorization_mode="vector_entry_point")``.

Same transitions as N single envs: sub-env i behaves as ``gym.make(id, backend="fast")`` reset with seed
``seed + i`` (or the i-th of a list of seeds) and stepped with row i of the actions, under Gymnasium's
vector autoreset convention (``autoreset_mode``): ``NEXT_STEP`` (default; the step after an episode
ends resets that sub-env, ignores its action and returns reward 0, not terminated, not truncated) or
``SAME_STEP`` (the step that ends it returns the new episode's observation, with the last one in
``info["final_obs"]`` and the mask ``info["_final_obs"]``). Each sub-env draws its problems with its own
generator and the reach task's own ``draw`` (so start and goal are those of the single env), in the one
checker's scene.

What it takes: the keyword arguments of ``ArmReachEnv`` for a kinematic env in a fixed scene (the
presets v0, v1, Flat-v1, Obstacles-v1, Blocked-v1, Anywhere-v2, AnywhereFlat-v2); ``scene="random"``,
``dynamic=True``, ``step_resolution``, rendering and a backend other than ``"fast"`` are refused with one sentence.
``max_episode_steps`` (the id's, as ``make_vec`` passes it) truncates; ``flat=True`` gives the flat
``Box`` observations of the Flat ids.

``info`` holds (N,) arrays: ``is_success``, ``refused``, ``collision``, ``distance``, ``clipped``,
``checks`` (validity checks of the sub-env's step or reset), and ``previous_achieved_goal`` (N, g)
(what the dense reward's ``compute_reward`` reads).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.gym.actions import CartesianAction
from envs.gym.arguments import integer
from envs.gym.reach_env import reach_parts
from envs.robot import kernels

#: Keywords of the single env the batched env cannot honour (value: why).
_REFUSED = {
    "dynamic": "the batched env is kinematic (dynamic=True needs PyBullet's motors)",
    "step_resolution": "the batched env checks a step at its end configuration (step_resolution must be None)",
    "render_mode": "the batched env does not render (render_mode must be None)",
}


class ArmReachVectorEnv(VectorEnv):
    """N reach envs stepped as one batch (see the module docstring). ``num_envs``: N;
    ``max_episode_steps``: truncation (None: never); ``flat``: ``Box`` observations; ``autoreset_mode``:
    ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``; the rest: ``ArmReachEnv``'s keywords.
    ``env.task``, ``env.world`` (the one ``FastChecker``) and ``env.encoder`` are the parts, shared by the
    sub-envs; ``env.configurations`` ((N, n) rad) is the batch's state."""

    def __init__(self, num_envs: int, max_episode_steps: int | None = None, flat: bool = False,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **options: Any):
        integer("num_envs", num_envs, 1)
        if max_episode_steps is not None:
            integer("max_episode_steps", max_episode_steps, 1)
        mode = AutoresetMode(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")
        for key, why in _REFUSED.items():
            if options.get(key) not in (None, False):
                raise ValueError(f"{key}={options[key]!r}: {why}")
        if options.get("scene") == "random":
            raise ValueError("scene='random': the batched env steps all sub-envs in one fixed scene")
        if options.setdefault("backend", "fast") != "fast":
            raise ValueError(f"backend={options['backend']!r}: the batched env runs on the compiled backend ('fast')")
        parts = reach_parts(bool(flat), **options)
        self.world, self.task, self.encoder, self.actions = parts["checker"], parts["task"], parts["encoder"], parts["actions"]
        self.limits, self.on_collision = parts["limits"], parts["on_collision"]
        self.terminate_on_success = bool(parts["terminate_on_success"])
        self.robot = self.world.robot
        if self.robot.tree is not None:
            self.world.close()
            raise ValueError(f"robot {self.robot.name!r} comes from a URDF and the batched env runs on DH kernels: "
                             "use ArmReachEnv(robot=...), one env per worker")
        self.task.set_scene(self.world.scene)
        self._obstacles = self.encoder.encode_scene(self.world.scene)  # (6 * n_obstacles,): one scene
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.flat = bool(flat)
        self.metadata = {"autoreset_mode": mode}
        self.autoreset_mode = mode
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.actions.dim,), np.float32)
        self.single_observation_space = self.encoder.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._cartesian = isinstance(self.actions, CartesianAction)
        self._dh = self.robot.dh_table
        self._lower, self._upper = self.robot.lower.astype(float), self.robot.upper.astype(float)
        self._mid, self._half = (self._upper + self._lower) / 2.0, (self._upper - self._lower) / 2.0
        n, N, g = self.robot.dof, self.num_envs, self.task.goal_dim
        self._rngs = [seeding.np_random(None)[0] for _ in range(N)]
        self.configurations = np.zeros((N, n))
        self._achieved = np.zeros((N, g), np.float32)
        self._desired = np.zeros((N, g), np.float32)
        self._prev_action = np.zeros((N, self.actions.dim), np.float32)
        self._refused = np.zeros(N, bool)  # the last step's, observed with encoder.observe_refused
        self._distance = np.zeros(N)
        self._elapsed = np.zeros(N, np.int64)
        self._needs_reset = np.zeros(N, bool)
        self._started = False

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every sub-env: ``seed`` an int (sub-env i gets ``seed + i``), a list of N seeds (or
        None each), or None (fresh entropy). ``options`` is not supported (one sentence if given)."""
        if options:
            raise ValueError("the batched env takes no reset options (pose given problems in a single env)")
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) needs {self.num_envs} seeds, got {len(seeds)}")
        super().reset(seed=seeds[0])
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        everyone = np.ones(self.num_envs, bool)
        checks = self._reset_envs(everyone)
        self._needs_reset[:] = False
        self._started = True
        info = self._info(np.zeros(self.num_envs, bool), np.zeros(self.num_envs, bool), np.zeros(self.num_envs, np.int64),
                          checks)
        info["previous_achieved_goal"] = self._achieved.copy()
        return self._observations(), info

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step(): the episodes have no start and goal yet")
        a = self._checked_actions(actions)
        N = self.num_envs
        checks = np.zeros(N, np.int64)
        rewards = np.zeros(N)
        terminated = np.zeros(N, bool)
        truncated = np.zeros(N, bool)
        refused = np.zeros(N, bool)
        within = np.ones(N, bool)
        clipped = np.zeros(N, np.int64)
        resetting = self._needs_reset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(N, bool)
        if resetting.any():
            checks += self._reset_envs(resetting)
        previous = self._achieved.copy()  # after the resets: a reset sub-env's is its new start's
        idx = np.flatnonzero(~resetting)
        if idx.size:
            q = self.configurations[idx]
            commands = a[idx]
            if self._cartesian and self.actions.residual:
                commands = self.actions.command(commands, self._achieved[idx], self._desired[idx])
            targets = self._targets(q, commands)
            if self.limits == "clip":
                outside = (targets < self._lower) | (targets > self._upper)
                clipped[idx] = np.count_nonzero(outside, axis=1)
                targets = np.minimum(np.maximum(targets, self._lower), self._upper)
            inside = np.all((targets >= self._lower) & (targets <= self._upper), axis=1)
            ok = self.world.is_valid_batch(targets)
            checks[idx] += 1
            moved = idx[ok]
            self.configurations[moved] = targets[ok]
            refused[idx] = ~ok
            within[idx] = inside
            d_prev = self._distance[idx].copy()
            if moved.size:
                self._achieved[moved] = self._goals(self.configurations[moved])
                self._distance[moved] = self.task.distance(self._achieved[moved], self._desired[moved])
            d = self._distance[idx]
            self._prev_action[idx] = a[idx].astype(np.float32)
            self._refused[idx] = refused[idx]
            rewards[idx] = self.task.reward(d_prev, d, refused[idx])
            success = d < self.task.goal_tolerance
            term = (success & self.terminate_on_success) | (refused[idx] & (self.on_collision == "terminate"))
            terminated[idx] = term
            self._elapsed[idx] += 1
            if self.max_episode_steps is not None:
                truncated[idx] = self._elapsed[idx] >= self.max_episode_steps
        done = terminated | truncated
        info = self._info(refused, refused & within, clipped, checks)
        info["previous_achieved_goal"] = previous
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._needs_reset = done
            return self._observations(), rewards, terminated, truncated, info
        obs = self._observations()
        if done.any():  # SAME_STEP: the ended sub-envs start anew now; their last observation goes in info
            info["final_obs"], info["_final_obs"] = obs, done.copy()
            info["checks"] = checks + self._reset_envs(done)
            obs = self._observations()
        return obs, rewards, terminated, truncated, info

    def set_curriculum(self, goal_radius: float | None = None, blocked_fraction: float | None = None) -> None:
        """The task's curriculum knob, for every sub-env from its next reset on."""
        self.task.set_curriculum(goal_radius=goal_radius, blocked_fraction=blocked_fraction)

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The task's reward for relabelled goals (HER), as ``ArmReachEnv.compute_reward``."""
        return self.task.compute_reward(achieved_goal, desired_goal, info)

    def close_extras(self, **kwargs: Any) -> None:
        self.world.close()

    # ------------------------------------------------------------------ the batch
    def _reset_envs(self, mask: np.ndarray) -> np.ndarray:
        """Draw a new problem for each sub-env in ``mask``, each with its own generator, in one
        ``ReachTask.draw_batch``; the checks spent, (N,) (the batch's, shared out evenly)."""
        checks = np.zeros(self.num_envs, np.int64)
        rows = np.flatnonzero(mask)
        before = self.world.checks
        problems = self.task.draw_batch(self.world, [self._rngs[i] for i in rows])
        for i, problem in zip(rows, problems):
            self.configurations[i] = problem.start
            self._desired[i] = self.task.desired_goal(problem.goal)
        self._achieved[rows] = self._goals(self.configurations[rows])
        spent = self.world.checks - before
        checks[rows] = spent // max(1, len(rows))
        checks[rows[: spent % max(1, len(rows))]] += 1
        self._distance[rows] = self.task.distance(self._achieved[rows], self._desired[rows])
        self._prev_action[rows] = 0.0
        self._refused[rows] = False
        self._elapsed[rows] = 0
        return checks

    def _targets(self, q: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The configurations (m, n) the actions ask for from ``q`` (m, n)."""
        if not self._cartesian:
            return q + a * self.actions.max_step
        out = np.empty_like(q)
        act = self.actions
        if act.lock_limits:
            kernels.cartesian_targets_locked(q, a * act.step, self._dh, self._lower, self._upper, act.max_step,
                                             act.damping, act.iterations, out)
        else:
            kernels.cartesian_targets(q, a * act.step, self._dh, act.max_step, act.damping, act.iterations, out)
        return out

    def _goals(self, q: np.ndarray) -> np.ndarray:
        """The achieved goal vectors (m, g) float32 of configurations (m, n)."""
        if self.task.goal_mode == "joint":
            return ((q - self._mid) / self._half).astype(np.float32)
        out = np.empty((q.shape[0], 3))
        kernels.flange_positions(np.ascontiguousarray(q), self._dh, out)
        return out.astype(np.float32)

    def _checked_actions(self, actions) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float64)
        shape = (self.num_envs, self.actions.dim)
        if a.shape != shape:
            raise ValueError(f"actions must have shape {shape}; got {np.shape(actions)}")
        if not np.isfinite(a).all():
            raise ValueError("actions must be finite; got NaN or infinity")
        return np.minimum(np.maximum(a, -1.0), 1.0)

    def _observations(self):
        enc, n = self.encoder, self.robot.dof
        m = n + self.actions.dim
        obs = np.empty((self.num_envs, enc.obs_dim), np.float32)
        obs[:, :n] = np.minimum(np.maximum((self.configurations - self._mid) / self._half, -1.0), 1.0)
        obs[:, n:m] = self._prev_action
        obs[:, m:m + self._obstacles.size] = self._obstacles[None]
        if enc.observe_refused:
            obs[:, -1] = self._refused
        if self.flat:
            return np.concatenate([obs, self._achieved, self._desired], axis=1)
        return {"observation": obs, "achieved_goal": self._achieved.copy(), "desired_goal": self._desired.copy()}

    def _info(self, refused, collision, clipped, checks) -> dict:
        return {
            "is_success": self._distance < self.task.goal_tolerance,
            "refused": refused,
            "collision": collision,
            "distance": self._distance.copy(),
            "clipped": clipped,
            "checks": checks,
        }


class ArmReachFlatVectorEnv(ArmReachVectorEnv):
    """``ArmReachVectorEnv`` with the flat ``Box`` observations of ``ArmReachFlatEnv`` (the Flat ids)."""

    def __init__(self, num_envs: int, max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **options: Any):
        super().__init__(num_envs, max_episode_steps, True, autoreset_mode, **options)
