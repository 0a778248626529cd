"""RL seeding: roll out a stable-baselines3 policy (from ``scripts/train_policy.py``) in the reach env
from a start toward a goal configuration, in the planner's scene. Both kinds of policy: a joint-goal
one (v0 ids, ``goal="joint"``) rolls out toward the configuration itself; a position-goal one (v1 ids,
``goal="position"``) toward its flange position (forward kinematics). The rollout's last state is then
joined to the goal configuration by a straight joint segment; when that segment and every step are
collision-free re-checked densely (``RECHECK_RESOLUTION``), the rollout is the path, else its states
seed the planner (``RolloutSampler``).
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs import CollisionChecker, Robot
from planners.resolutions import VERIFY_RESOLUTION
from scenes import Scene

#: Joint step (rad) at which a rollout's steps are re-checked before it may be a path.
RECHECK_RESOLUTION = VERIFY_RESOLUTION  # the planners' dense re-check step, 0.2 degrees


class PolicyFileError(ValueError):
    """A policy file is missing, corrupt, or was trained for another robot or observation layout."""


#: The goal kinds a policy may have been trained for (the env's ``goal`` argument).
GOAL_KINDS = ("joint", "position")


@dataclass
class Rollout:
    """A policy's rollout toward a goal configuration ``goal`` (6,) rad.

    ``states`` (T, 6) rad: the configurations visited, the start first (refused steps leave the arm
    where it was). ``reached``: the policy's own goal tolerance was met (joint distance for a joint-goal
    policy, flange distance in m for a position-goal one). ``valid``: every step is collision-free
    re-checked densely (None: not re-checked, because the join failed and they cannot be a path).
    ``joined``: the straight joint segment from the last state to ``goal`` is collision-free re-checked
    densely. ``steps``: policy steps taken. ``checks``: validity checks the rollout made (the env's
    reset and steps, and both re-checks). ``goal_kind``: "joint" or "position"."""

    states: np.ndarray
    goal: np.ndarray
    reached: bool
    valid: bool | None
    joined: bool
    steps: int
    checks: int = 0
    goal_kind: str = "joint"

    @property
    def is_path(self) -> bool:
        """The rollout solves the query by itself: every step and the joining segment are valid."""
        return self.joined and self.valid is True

    @property
    def path(self) -> np.ndarray:
        """The states then the goal configuration, (T + 1, 6) rad (the goal only once if the last
        state is it); a path from start to goal when ``is_path``."""
        if np.array_equal(self.states[-1], self.goal):
            return self.states.copy()
        return np.vstack([self.states, self.goal])


class Policy:
    """A trained SB3 policy with the env settings it was trained with (``config.json`` beside the
    ``.zip``, as ``learning.training`` writes it; without one, a PPO or SAC model with the env's
    defaults). The policy is rebuilt from that description and the file's weights without unpickling
    anything of the file (``learning.policy_files``): a model file cannot run code. ``model`` is SB3's
    policy object (``predict``, ``observation_space``)."""

    def __init__(self, path: str | os.PathLike, robot: Robot):
        path = Path(path)
        if path.is_dir():
            raise PolicyFileError(f"{path}: is a folder, not a policy file (give the model's .zip)")
        if not path.is_file():
            raise PolicyFileError(f"{path}: policy file does not exist")
        if not zipfile.is_zipfile(path):
            raise PolicyFileError(f"{path}: not a stable-baselines3 model (.zip) file")
        from learning.policy_files import ModelFileError, build_policy, read_archive
        from learning.training import (
            algorithm_class, check_model_config, load_normalizer, model_spaces, read_config, trained_normalized,
        )

        try:
            config = read_config(path.parent)
            if config:
                check_model_config(config, path.parent / "config.json")
            policy_kwargs, state = read_archive(path)
        except ValueError as exc:
            raise PolicyFileError(str(exc)) from None
        kwargs = dict(config.get("env_kwargs", {}))
        self.max_steps = int(config.get("max_episode_steps", 200))
        self.env_kwargs = {k: v for k, v in kwargs.items() if k not in ("scene", "family", "render_mode")}
        self.goal_kind = str(kwargs.get("goal", "joint"))
        if self.goal_kind not in GOAL_KINDS:
            raise PolicyFileError(f"{path.parent / 'config.json'}: env goal {self.goal_kind!r} is not one of "
                                  f"{', '.join(GOAL_KINDS)}")
        self.robot, self.path = robot, path
        if config:  # the env trained on, rebuilt from its config, gives the spaces
            candidates = [(config["algo"].upper(), lambda: model_spaces(config))]
        else:  # the env's defaults, flat or goal-conditioned
            candidates = [(algo, lambda flat=flat: self._spaces(flat)) for algo, flat in
                          (("PPO", True), ("SAC", True), ("SAC", False))]
        self.model = None
        why: list[str] = []
        for algo, spaces_of in candidates:
            try:
                observation_space, action_space = spaces_of()
            except ValueError as exc:  # TrainingError: the config's env cannot be built here
                raise PolicyFileError(f"{path.parent / 'config.json'}: its env cannot be built ({exc})") from None
            try:
                self.model = build_policy(algorithm_class(algo), policy_kwargs, state, observation_space, action_space)
                break
            except ModelFileError as exc:
                why.append(f"as {algo}: {exc}")
        if self.model is None:
            names = " or ".join(dict.fromkeys(algo for algo, _ in candidates))
            raise PolicyFileError(f"{path}: cannot be read as a {names} model ({'; '.join(why)})")
        from gymnasium import spaces

        try:
            self.normalize = load_normalizer(path, required=trained_normalized(config))
        except ValueError as exc:
            raise PolicyFileError(str(exc)) from None
        self.flat = not isinstance(self.model.observation_space, spaces.Dict)

    def _spaces(self, flat: bool):
        """(observation, action space) of the reach env with its defaults (flat or Dict)."""
        with self._env(flat, scene="benchmark") as env:
            return env.observation_space, env.action_space

    def _env(self, flat: bool, scene):
        from envs.gym.reach_env import ArmReachEnv, ArmReachFlatEnv

        return (ArmReachFlatEnv if flat else ArmReachEnv)(scene=scene, robot=self.robot, **self.env_kwargs)

    def rollout(self, scene: Scene, start, goal, max_steps: int | None = None,
                random_actions: np.random.Generator | None = None) -> Rollout:
        """Run the policy deterministically from ``start`` toward the goal configuration ``goal`` (rad)
        in ``scene`` (a position-goal policy toward its flange position), for at most ``max_steps``
        steps (default: the training episodes' length); then re-check the steps and the straight
        segment onto ``goal`` densely. ``random_actions``: uniform random actions drawn from it instead
        of the policy's (a control: what the same env and join give without the policy)."""
        start, goal = np.asarray(start, float), np.asarray(goal, float)
        env = self._env(self.flat, scene)
        try:
            if env.observation_space != self.model.observation_space:
                raise PolicyFileError(
                    f"{self.path}: trained on observations {self.model.observation_space}, the env gives "
                    f"{env.observation_space} (another robot or env settings?)"
                )
            world = env.unwrapped.world
            checks0 = world.checks
            limit = self.max_steps if max_steps is None else int(max_steps)
            states, reached, steps = self._run(env, start, goal, limit, random_actions)
            joined = bool(world.motion_valid(states[-1], goal, RECHECK_RESOLUTION))
            valid = _steps_valid(world, states) if joined else None  # steps matter only when the join holds
            checks = world.checks - checks0
        finally:
            env.close()
        return Rollout(states=states, goal=goal, reached=reached, valid=valid, joined=joined, steps=steps,
                       checks=checks, goal_kind=self.goal_kind)

    def _run(self, env, start: np.ndarray, goal: np.ndarray, max_steps: int, rng: np.random.Generator | None
             ) -> tuple[np.ndarray, bool, int]:
        """(states (T, 6) rad, reached, steps) of one episode posed at ``start``, ``goal``: the policy's
        deterministic actions, or uniform random ones from ``rng``."""
        obs, _ = env.reset(seed=0, options={"start": start, "goal": goal})
        return self.episode(env, obs, max_steps, rng)

    def episode(self, env, obs, max_steps: int, rng: np.random.Generator | None = None
                ) -> tuple[np.ndarray, bool, int]:
        """(states (T, 6) rad, the start first; reached the goal tolerance; steps taken) of the episode
        ``env`` was just reset into (``obs``: its observation), at most ``max_steps`` steps: the
        policy's deterministic actions, or uniform random ones from ``rng``."""
        states = [env.unwrapped.configuration]
        reached, steps = False, 0
        for steps in range(1, max_steps + 1):
            if rng is None:
                action, _ = self.model.predict(self.normalize(obs), deterministic=True)
            else:
                action = rng.uniform(env.action_space.low, env.action_space.high).astype(env.action_space.dtype)
            obs, _, terminated, truncated, info = env.step(action)
            states.append(env.unwrapped.configuration)
            if info.get("is_success"):
                reached = True
                break
            if terminated or truncated:
                break
        return np.array(states), reached, steps


def _steps_valid(world: CollisionChecker, states: np.ndarray) -> bool:
    return all(world.motion_valid(a, b, RECHECK_RESOLUTION) for a, b in zip(states[:-1], states[1:]))


class RolloutSampler:
    """Serves a rollout's states as samples (with a Gaussian spread of ``sigma`` rad, so a planner
    sees configurations around the rollout), mixed with uniform ones at rate ``1 - lam``."""

    def __init__(self, rollout: Rollout, robot: Robot, lam: float = 0.5, sigma: float = 0.15, seed: int = 0):
        self.states, self.robot, self.lam, self.sigma = rollout.states, robot, float(lam), float(sigma)
        self.rng = np.random.default_rng(seed)
        self.calls = 0

    def draw(self, n: int) -> np.ndarray:
        """``n`` configurations (n, dof) rad inside the joint limits (points outside are redrawn
        uniformly, not clipped)."""
        self.calls += 1
        picks = self.states[self.rng.integers(0, len(self.states), n)]
        q = picks + self.rng.normal(0.0, self.sigma, picks.shape)
        uniform = self.rng.uniform(self.robot.lower, self.robot.upper, q.shape)
        use_uniform = (self.rng.random(n) >= self.lam) | np.any((q < self.robot.lower) | (q > self.robot.upper), axis=1)
        q[use_uniform] = uniform[use_uniform]
        return q
