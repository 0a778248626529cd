"""The env in vectorised runners: Gymnasium's Sync/AsyncVectorEnv and SB3's Dummy/SubprocVecEnv. Each
worker builds its own env (and so its own PyBullet client) inside the factory.

A worker started by forkserver or spawn (SB3's SubprocVecEnv default) has not imported ``envs``, and
Gymnasium 1.x does not load entry points: the factory must use the module-qualified id
``"envs:cellplan/IRB140Reach-v0"`` (or import envs itself)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)

ENV_ID = "cellplan/IRB140Reach-v0"
KW = {"scene": "random", "family": "pillars"}


def _factory():
    def make():
        return gym.make("envs:" + ENV_ID, **KW)

    return make


def _reference(seeds, actions):
    """What single envs in this process observe for the same seeds and actions."""
    out = []
    for i, seed in enumerate(seeds):
        env = gym.make(ENV_ID, **KW)
        obs, _ = env.reset(seed=seed)
        for a in actions:
            obs, *_ = env.step(a[i])
        out.append(obs["observation"])
        env.close()
    return np.stack(out)


def _actions(n_envs=2, steps=3):
    return np.random.default_rng(0).uniform(-1, 1, (steps, n_envs, 6)).astype(np.float32)


@pytest.mark.parametrize("kind", ["sync", "async"])
def test_gymnasium_vector_envs(kind):
    cls = gym.vector.SyncVectorEnv if kind == "sync" else gym.vector.AsyncVectorEnv
    vec = cls([_factory(), _factory()])
    try:
        actions = _actions()
        obs, info = vec.reset(seed=[11, 12])
        assert obs["observation"].shape == (2, 60)
        assert info["scene"][0] != info["scene"][1]
        for a in actions:
            obs, reward, terminated, truncated, info = vec.step(a)
        assert reward.shape == (2,) and terminated.dtype == bool
        assert "is_success" in info and info["checks"].shape == (2,)
        np.testing.assert_array_equal(obs["observation"], _reference([11, 12], actions))
    finally:
        vec.close()


@pytest.mark.parametrize("kind", ["dummy", "subproc"])
def test_sb3_vec_envs(kind):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = DummyVecEnv if kind == "dummy" else SubprocVecEnv
    vec = cls([_factory(), _factory()])
    try:
        vec.seed(21)
        obs = vec.reset()
        assert obs["observation"].shape == (2, 60)
        actions = _actions()
        for a in actions:
            obs, reward, done, infos = vec.step(a)
        assert len(infos) == 2 and "is_success" in infos[0]
        np.testing.assert_array_equal(obs["observation"], _reference([21, 22], actions))
        # HER reaches compute_reward through env_method.
        (rewards,) = vec.env_method("compute_reward", obs["achieved_goal"], obs["desired_goal"], infos, indices=[0])
        assert rewards.shape == (2,)
    finally:
        vec.close()
