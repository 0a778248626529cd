"""The batched reach env (``envs.gym.vector_env``): ``gym.make_vec(..., vectorization_mode=
"vector_entry_point")`` builds it, it keeps Gymnasium's vector API (batched spaces, seeding, next-step
and same-step autoreset) and gives the same transitions as N single envs for the same seeds."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.utils.passive_env_checker import check_obs
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import envs  # noqa: F401  (registers the ids)
from envs.gym.vector_env import ArmReachFlatVectorEnv, ArmReachVectorEnv


def _controller(obs, n_actions: int, rng: np.random.Generator) -> np.ndarray:
    """Actions towards the goal for even sub-envs (so that episodes succeed and terminate), random ones
    for odd sub-envs (so that steps are refused and clipped)."""
    n = len(obs["desired_goal"])
    a = rng.uniform(-1, 1, (n, n_actions))
    if n_actions == 3:
        toward = np.clip((obs["desired_goal"] - obs["achieved_goal"]) / 0.05, -1, 1)
        a[::2] = toward[::2]
    return a.astype(np.float32)


def _single_rollout(env_id: str, seeds, actions, steps: int, kw: dict):
    """N single envs (``gym.make``, the fast backend) stepped with Gymnasium's next-step autoreset."""
    out = []
    for i, seed in enumerate(seeds):
        env = gym.make(env_id, backend="fast", max_episode_steps=steps, **kw)
        obs, _ = env.reset(seed=seed)
        rows, ended = [(obs, 0.0, False, False)], False
        for a in actions:
            if ended:
                obs, _ = env.reset()
                rows.append((obs, 0.0, False, False))
                ended = False
                continue
            obs, reward, terminated, truncated, _ = env.step(a[i])
            rows.append((obs, reward, terminated, truncated))
            ended = terminated or truncated
        env.close()
        out.append(rows)
    return out


@pytest.mark.parametrize("env_id,kw", [
    ("cellplan/IRB140Reach-v1", {}),
    ("cellplan/IRB140ReachObstacles-v1", {"reward": "dense"}),
    ("cellplan/IRB140Reach-v0", {}),
], ids=["v1", "obstacles-dense", "v0-joint"])
def test_the_batched_env_gives_the_same_transitions_as_n_single_envs(env_id, kw):
    n, steps, max_steps = 6, 30, 9
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", max_episode_steps=max_steps, **kw)
    assert isinstance(vec, ArmReachVectorEnv) and vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    rng = np.random.default_rng(0)
    obs, _ = vec.reset(seed=40)
    batched, actions = [(obs, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool))], []
    for _ in range(steps):
        a = _controller(obs, vec.single_action_space.shape[0], rng)
        obs, reward, terminated, truncated, info = vec.step(a)
        actions.append(a)
        batched.append((obs, reward, terminated, truncated))
    vec.close()
    single = _single_rollout(env_id, [40 + i for i in range(n)], actions, max_steps, kw)
    ends = refused = 0
    for t, (obs, reward, terminated, truncated) in enumerate(batched):
        for i in range(n):
            s_obs, s_reward, s_term, s_trunc = single[i][t]
            for key in obs:
                np.testing.assert_array_equal(obs[key][i], s_obs[key], err_msg=f"{key} of env {i} at step {t}")
            assert (reward[i], terminated[i], truncated[i]) == (s_reward, s_term, s_trunc), (i, t)
            ends += bool(s_term or s_trunc)
    assert ends >= n  # episodes ended (succeeded or truncated) and were reset within the rollout
    if env_id.endswith("Obstacles-v1"):
        refused = sum(r < -0.4 for step in batched for r in step[1])  # dense: a refused step costs 0.5
        assert refused > 0


def test_gymnasiums_vector_api_spaces_seeding_and_same_step_autoreset():
    n = 5
    vec = gym.make_vec("cellplan/IRB140Reach-v1", num_envs=n, vectorization_mode="vector_entry_point")
    same = ArmReachVectorEnv(n, max_episode_steps=50, autoreset_mode=AutoresetMode.SAME_STEP, **gym.spec("cellplan/IRB140Reach-v1").kwargs)
    try:
        assert vec.observation_space == batch_space(vec.single_observation_space, n)
        assert vec.action_space == batch_space(vec.single_action_space, n)
        assert vec.single_observation_space == gym.make("cellplan/IRB140Reach-v1").observation_space
        obs, info = vec.reset(seed=3)
        check_obs(obs, vec.observation_space, "reset")
        assert set(info) >= {"is_success", "refused", "distance", "checks"} and info["distance"].shape == (n,)
        again, _ = vec.reset(seed=3)
        assert data_equivalence(obs, again, exact=True)  # the same seed, the same problems
        other, _ = vec.reset(seed=4)
        assert not np.array_equal(other["desired_goal"], obs["desired_goal"])
        vec.reset(seed=3)
        same.reset(seed=3)
        rng = np.random.default_rng(1)
        finals = 0
        for _ in range(60):
            a = _controller(obs, 3, rng)
            obs, reward, terminated, truncated, info = vec.step(a)
            s_obs, s_reward, s_term, s_trunc, s_info = same.step(a)
            check_obs(obs, vec.observation_space, "step")
            assert reward.dtype == np.float64 and terminated.dtype == bool and truncated.shape == (n,)
            np.testing.assert_array_equal(reward, s_reward)
            done = terminated | truncated
            if done.any():  # same-step: the last observation is in info, the new episode's is returned
                finals += int(done.sum())
                np.testing.assert_array_equal(s_info["_final_obs"], done)
                np.testing.assert_array_equal(s_info["final_obs"]["achieved_goal"][done], obs["achieved_goal"][done])
                obs, *_ = vec.step(a)  # next-step: the reset happens one step later, with the same draw
                for key in obs:
                    np.testing.assert_array_equal(s_obs[key][done], obs[key][done])
                break
        assert finals >= 1
        with pytest.raises(ValueError, match="actions must have shape \\(5, 3\\)"):
            vec.step(np.zeros((4, 3)))
        with pytest.raises(ValueError, match="actions must be finite"):
            vec.step(np.full((5, 3), np.nan))
    finally:
        vec.close()
        same.close()


def test_what_the_batched_env_cannot_do_is_refused_with_one_sentence():
    for kw, message in [
        ({"scene": "random"}, "scene='random': the batched env steps all sub-envs in one fixed scene"),
        ({"dynamic": True}, "dynamic=True: the batched env is kinematic"),
        ({"backend": "bullet"}, "backend='bullet': the batched env runs on the compiled backend"),
        ({"step_resolution": 0.05}, "step_resolution=0.05: the batched env checks a step at its end"),
    ]:
        with pytest.raises(ValueError, match=message):
            ArmReachVectorEnv(2, **kw)
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        ArmReachVectorEnv(0)
    with pytest.raises(gym.error.Error, match="doesn't have a vector entry point"):
        gym.make_vec("cellplan/IRB140ReachShelf-v1", num_envs=2, vectorization_mode="vector_entry_point")
    flat = gym.make_vec("cellplan/IRB140ReachFlat-v1", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(flat, ArmReachFlatVectorEnv) and flat.reset(seed=0)[0].shape == (2, 57 + 6)
    flat.close()
