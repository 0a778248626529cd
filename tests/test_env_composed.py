"""The composed env: ``ArmEnv`` / ``ArmGoalEnv`` run any ``Task`` they are given with a checker, an
observation encoder and an action mapping (panda-gym's ``RobotTaskEnv(robot, task)``); the keyword
factory behind ``gym.make`` builds the reach task's parts."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
import scenes
from envs import make_checker
from envs.gym.actions import JointAction
from envs.gym.arm_env import ArmEnv, ArmGoalEnv
from envs.gym.observation import ObservationEncoder
from envs.gym.reach_env import TASK_KEYWORDS, ArmReachEnv, reach_parts
from envs.gym.tasks import CurriculumTask, Problem, ReachTask, Task


class NearHomeReach:
    """A tiny reach variant: start at home, reach a joint configuration at most ``spread`` rad from it
    on every joint; goals are the joints normalised to [-1, 1]; reward ``-distance`` (rad); success
    within ``goal_tolerance`` rad. It offers the ``Task`` members and nothing else."""

    goal_bound = 1.0

    def __init__(self, robot, spread: float = 0.4, goal_tolerance: float = 0.15):
        self.robot, self.spread, self.goal_tolerance = robot, spread, goal_tolerance
        self.goal_dim = robot.dof
        self._mid = (robot.upper + robot.lower) / 2.0
        self._half = (robot.upper - robot.lower) / 2.0
        self.scenes_seen = 0

    def set_scene(self, scene) -> None:
        self.scenes_seen += 1

    def draw(self, world, rng, start=None, goal=None) -> Problem:
        start = self.robot.home.astype(float) if start is None else np.asarray(start, float)
        while goal is None:
            candidate = start + rng.uniform(-self.spread, self.spread, self.robot.dof)
            if world.is_valid(candidate):
                goal = candidate
        return Problem(start, np.asarray(goal, float), False, "")

    def achieved_goal(self, q):
        return ((q - self._mid) / self._half).astype(np.float32)

    desired_goal = achieved_goal

    def distance(self, ag, dg):
        return np.linalg.norm((np.asarray(ag, float) - np.asarray(dg, float)) * self._half, axis=-1)

    def reward_terms(self, d_prev, d, refused):
        return {"distance": -d}

    def reward(self, d_prev, d, refused):
        return -d

    def compute_reward(self, achieved_goal, desired_goal, info):
        d = self.distance(achieved_goal, desired_goal)
        return float(-d) if np.ndim(d) == 0 else -d


def _compose(robot, cls=ArmGoalEnv, flat=False, **rules):
    task = NearHomeReach(robot)
    checker = make_checker(robot, scenes.load("benchmark"), backend="fast")
    actions = JointAction(robot, robot.max_velocity * 0.05)
    encoder = ObservationEncoder(robot, 4, False, flat, task.goal_dim, task.goal_bound, actions.dim)
    return cls(checker, task, encoder, actions, **rules)


@pytest.mark.parametrize("cls,flat", [(ArmGoalEnv, False), (ArmEnv, True)], ids=["goal-dict", "flat-box"])
def test_a_stand_in_task_composed_into_the_env_passes_gymnasiums_check_env(robot, cls, flat):
    from gymnasium.utils.env_checker import check_env

    env = _compose(robot, cls, flat)
    try:
        assert isinstance(env.task, Task) and not isinstance(env.task, CurriculumTask)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env, skip_render_check=True)
        assert [str(w.message) for w in caught] == []
        space = env.observation_space
        assert (space.shape == (6 + 6 + 24 + 12,)) if flat else (space["desired_goal"].shape == (6,))
        assert hasattr(env, "compute_reward") is (not flat)
    finally:
        env.close()


def test_the_stand_in_task_drives_the_episode_start_goal_reward_and_success(robot):
    env = _compose(robot)
    try:
        obs, info = env.reset(seed=3)
        np.testing.assert_array_equal(info["start"], robot.home)
        assert np.max(np.abs(info["goal"])) <= 0.4 and set(info["reward_terms"]) == {"distance"}
        assert env.task.scenes_seen == 1  # told the checker's scene once, at composition
        goal = info["goal"]
        for _ in range(40):  # a proportional controller reaches the task's goal
            a = np.clip((goal - env.configuration) / env.actions.max_step, -1, 1).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(a)
            assert reward == pytest.approx(-info["distance"], abs=1e-12)
            if terminated:
                break
        assert terminated and info["is_success"] and info["distance"] < 0.15
        assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == pytest.approx(reward)
        with pytest.raises(ValueError, match="the env's task \\(NearHomeReach\\) has no curriculum"):
            env.set_curriculum(goal_radius=0.3)
    finally:
        env.close()


def test_parts_that_do_not_fit_are_refused_with_one_sentence(robot):
    checker = make_checker(robot, scenes.load("benchmark"), backend="fast")
    actions = JointAction(robot, robot.max_velocity * 0.05)
    dict_encoder = ObservationEncoder(robot, 4, False, False, 6, 1.0, 6)
    with pytest.raises(TypeError, match="task must offer the Task protocol; a object lacks goal_dim, goal_bound"):
        ArmEnv(checker, object(), dict_encoder, actions)
    with pytest.raises(ValueError, match="the encoder's goal vectors do not fit the task's goal_dim = 6"):
        ArmEnv(checker, NearHomeReach(robot), ObservationEncoder(robot, 4, False, False, 3, 2.0, 6), actions)
    with pytest.raises(ValueError, match="the encoder observes 3 action values, the action has 6"):
        ArmEnv(checker, NearHomeReach(robot), ObservationEncoder(robot, 4, False, False, 6, 1.0, 3), actions)
    with pytest.raises(ValueError, match="a goal env needs Dict observations"):
        ArmGoalEnv(checker, NearHomeReach(robot), ObservationEncoder(robot, 4, False, True, 6, 1.0, 6), actions)
    with pytest.raises(ValueError, match="dynamic=True needs a backend that simulates motors"):
        ArmEnv(checker, NearHomeReach(robot), dict_encoder, actions, dynamic=True)


def test_the_keyword_factory_builds_the_reach_parts_and_the_ids_keep_their_keywords(robot):
    assert TASK_KEYWORDS == ("goal", "reward", "blocked_fraction", "min_goal_distance", "goal_tolerance",
                             "collision_penalty", "success_bonus", "blocked_resolution", "max_tries", "goal_radius",
                             "start")
    parts = reach_parts(scene="empty", goal="position", action="cartesian", goal_radius=0.4, backend="fast")
    try:
        assert isinstance(parts["task"], ReachTask) and isinstance(parts["task"], CurriculumTask)
        assert parts["task"].goal_radius == 0.4 and parts["actions"].dim == 3 and parts["encoder"].action_dim == 3
        assert parts["cells"].first.name == "empty"
    finally:
        parts["checker"].close()
    for env_id in envs.ENV_IDS:
        env = gym.make(env_id, backend="fast")
        try:
            u = env.unwrapped
            assert isinstance(u, ArmReachEnv) is (u.encoder.flat is False)
            for key, value in gym.spec(env_id).kwargs.items():
                if key in TASK_KEYWORDS:
                    attribute = {"goal": "goal_mode", "reward": "reward_mode", "start": "start_mode"}.get(key, key)
                    assert getattr(u.task, attribute) == value, (env_id, key)
            env.reset(seed=0)
        finally:
            env.close()
    with pytest.raises(TypeError, match="unknown reach env argument 'goal_radious'; the task takes goal, reward"):
        ArmReachEnv(goal_radious=0.2)
