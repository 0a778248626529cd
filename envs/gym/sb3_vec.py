"""The batched reach env as a stable-baselines3 ``VecEnv``: ``SB3VecAdapter(vector_env)`` over an
``ArmReachVectorEnv`` in same-step autoreset mode, which is SB3's convention (``done = terminated or
truncated``; the episode's last observation in ``infos[i]["terminal_observation"]``, and
``infos[i]["TimeLimit.truncated"]`` when the time limit, not the task, ended it). Infos are one dict per
sub-env with the batched env's keys (``is_success``, ``refused``, ``previous_achieved_goal``, ...), so
SB3's ``HerReplayBuffer`` (``copy_info_dict=True`` for the dense reward) and ``VecMonitor`` work on it.
``make_sb3_vec(env_id, num_envs, **keywords)`` builds both from a registered id.

Imports stable-baselines3 (load it only where SB3 trains).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from envs.gym.vector_env import ArmReachVectorEnv


class SB3VecAdapter(VecEnv):
    """SB3's ``VecEnv`` over an ``ArmReachVectorEnv`` built with ``autoreset_mode=SAME_STEP``. The
    sub-envs share one task and checker, so ``get_attr`` gives every index the batched env's attribute
    and ``env_method`` (``set_curriculum``, ``compute_reward``) calls the batched env's method once per
    index asked for."""

    def __init__(self, venv: ArmReachVectorEnv):
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("SB3 resets in the step that ends an episode: build the batched env with "
                             "autoreset_mode=AutoresetMode.SAME_STEP")
        self.venv = venv
        self.render_mode = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        final = info.get("final_obs")
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            item = {key: value[i] for key, value in info.items() if key not in ("final_obs", "_final_obs")}
            if dones[i]:
                item["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                item["terminal_observation"] = ({k: v[i] for k, v in final.items()} if isinstance(final, dict)
                                                else final[i])
            infos.append(item)
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_sb3_vec(env_id: str, num_envs: int, **keywords: Any) -> SB3VecAdapter:
    """An ``SB3VecAdapter`` over ``gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point")``
    in same-step autoreset mode; ``keywords`` as the id's (e.g. ``max_episode_steps``, ``goal_radius``)."""
    import gymnasium as gym

    from envs.gym.registration import register_envs

    register_envs()
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP, **keywords)
    return SB3VecAdapter(venv)
