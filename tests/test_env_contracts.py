"""What the env refuses (issue 14): an unknown family even when the scene is fixed, a step before the
first reset, and any use after close (the world says it is closed)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.collision.errors import WorldClosedError


@pytest.mark.parametrize("env_id", ["cellplan/IRB140Reach-v0", "cellplan/IRB140Reach-v1"])
def test_an_unknown_family_is_refused_even_with_a_fixed_scene(env_id):
    with pytest.raises(ValueError, match="unknown scene family 'kitchen'; families: conveyor, pillars, shelf, table"):
        gym.make(env_id, scene="benchmark", family="kitchen")


def test_step_before_reset_is_refused():
    env = gym.make("cellplan/IRB140Reach-v1").unwrapped
    try:
        with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))  # then it steps
    finally:
        env.close()


def test_step_after_close_says_the_world_is_closed():
    env = gym.make("cellplan/IRB140Reach-v1").unwrapped
    env.reset(seed=0)
    env.close()
    with pytest.raises(WorldClosedError, match="is closed"):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
