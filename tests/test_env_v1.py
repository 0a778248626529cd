"""The learnable reach task (``cellplan/IRB140Reach-v1`` and its curriculum): limits clip, collisions
refuse, the Cartesian action, goals near the start, reward terms, and every registered id passing
both checkers."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs import ArmReachEnv
from envs.gym.registration import CURRICULUM, ENV_IDS, V1

V1_ID = "cellplan/IRB140Reach-v1"


@pytest.fixture
def make_env():
    made = []

    def factory(env_id=None, **kw):
        env = gym.make(env_id, **kw) if env_id else ArmReachEnv(**kw)
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_every_registered_id_passes_both_checkers_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(env_id).unwrapped
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # SB3's checker resets unseeded: a random shelf may (rarely) have no blocked pair, which the
            # env reports as it should; that is not an API warning
            warnings.filterwarnings("ignore", message=".*no start-goal pair with a blocked straight segment")
            gym_check(env, skip_render_check=True)
            sb3_check(env, warn=True)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()


def test_a_step_past_one_joint_limit_clips_it_and_still_moves_the_others(make_env):
    env = make_env(scene="table", limits="clip", max_step=0.3)
    start = np.array([0.0, 0.0, 0.0, 0.0, 0.0, env.robot.upper[5] - 0.1])
    env.reset(seed=0, options={"start": start, "goal": np.zeros(6)})
    action = np.array([0.5, 0.5, 0.0, 0.5, 0.0, 1.0], np.float32)
    *_, info = env.step(action)
    assert not info["refused"] and info["clipped"] == 1 and info["episode_clipped"] == 1
    expected = start + action * 0.3
    expected[5] = env.robot.upper[5]
    np.testing.assert_allclose(env.configuration, expected, atol=1e-12)
    # v0 (limits="refuse") refuses the whole step and moves nothing
    old = make_env(scene="table", max_step=0.3)
    old.reset(seed=0, options={"start": start, "goal": np.zeros(6)})
    *_, info = old.step(action)
    assert info["refused"] and not info["collision"] and info["clipped"] == 0
    np.testing.assert_array_equal(old.configuration, start)


def test_with_clipped_limits_only_a_collision_refuses(make_env):
    from scenes import Scene, SceneObject, floor

    pillar = SceneObject("pillar", "cylinder", (0.1, 1.5), (0.0, 0.6, 0.75), role="pillar")
    env = make_env(scene=Scene("pillar", (floor(), pillar)), limits="clip", max_step=0.2)
    env.reset(seed=0, options={"start": np.zeros(6), "goal": np.radians([150, 0, 0, 0, 0, 0])})
    for _ in range(20):
        before = env.configuration
        *_, info = env.step(np.array([1, 0, 0, 0, 0, 0], np.float32))
        if info["refused"]:
            break
    assert info["refused"] and info["collision"] and info["episode_refused"] == 1
    np.testing.assert_array_equal(env.configuration, before)


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, -1, 0), (0, 0, 1), (0.6, 0.6, -0.5)])
def test_the_cartesian_action_moves_the_flange_by_the_commanded_displacement(make_env, direction):
    env = make_env(V1_ID)
    u = env.unwrapped
    start = np.array([0.3, 0.2, -0.4, 0.5, 0.8, 0.1])  # well inside the limits, away from singularities
    env.reset(seed=0, options={"start": start, "goal": start + 0.3})
    for _ in range(3):
        before = u.robot.fk(u.configuration)[:3, 3]
        a = np.asarray(direction, np.float32)
        *_, info = env.step(a)
        moved = u.robot.fk(u.configuration)[:3, 3] - before
        assert not info["refused"] and info["clipped"] == 0
        np.testing.assert_allclose(moved, a * u.actions.step, atol=2e-3)  # within 2 mm of the command
    assert u.configuration[5] == pytest.approx(start[5])  # joint 6 does not move the flange: it stays


def test_v1_defaults_goals_near_the_start_and_reward_terms(make_env):
    env = make_env(V1_ID)
    u = env.unwrapped
    assert env.spec.max_episode_steps == 50 and env.action_space.shape == (3,)
    assert u.task.goal_tolerance == 0.05 and u.limits == "clip" and u.task.reward_mode == "sparse"
    distances = []
    for seed in range(30):
        _, info = env.reset(seed=seed)
        distances.append(info["distance"])
        assert u.world.is_valid(info["start"]) and u.world.is_valid(info["goal"])
    assert 0.1 <= min(distances) and max(distances) <= 0.15
    _, reward, *_, info = env.step(env.action_space.sample())
    assert sum(info["reward_terms"].values()) == reward
    u.set_curriculum(goal_radius=0.4)
    far = [env.reset(seed=s)[1]["distance"] for s in range(30)]
    assert max(far) > 0.15 and max(far) <= 0.4
    dense = make_env(V1_ID, reward="dense")
    _, reward, *_, info = dense.step(dense.action_space.sample()) if dense.reset(seed=0) else None
    assert set(info["reward_terms"]) == {"progress", "collision", "success"}
    assert sum(info["reward_terms"].values()) == pytest.approx(reward, abs=1e-12)


def test_curriculum_presets_are_registered_ids_from_free_reach_to_random_shelves():
    assert list(CURRICULUM) == ["free", "obstacles", "blocked", "shelf"]
    for name, (env_id, kwargs, steps) in CURRICULUM.items():
        spec = gym.spec(env_id)
        assert spec.kwargs == {**V1, **kwargs} and spec.max_episode_steps == steps
    assert gym.spec("cellplan/IRB140ReachShelf-v1").kwargs["scene"] == "random"
    # v0 is as it was: no v1 argument among its registered ones
    assert set(gym.spec("cellplan/IRB140Reach-v0").kwargs) == {"keep_out"}
    assert gym.spec("cellplan/IRB140Reach-v0").max_episode_steps == 200


def test_v1_arguments_are_checked_with_one_sentence():
    for kw, message in [
        ({"action": "cartesian"}, "action='cartesian' moves the flange: it needs goal='position'"),
        ({"action": "twist"}, "action must be one of 'joint', 'cartesian'"),
        ({"limits": "wrap"}, "limits must be one of 'refuse', 'clip'"),
        ({"goal": "position", "goal_radius": 0.1, "min_goal_distance": 0.2}, "goal_radius must be a finite number > 0.2"),
    ]:
        with pytest.raises(ValueError, match=message):
            ArmReachEnv(**kw)
