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
    ("cellplan/IRB140ReachAnywhere-v2", {"reward": "dense"}),
    ("cellplan/IRB140ReachAnywhere-v2", {"reward": "dense", "residual": True}),
], ids=["v1", "obstacles-dense", "v0-joint", "v2-anywhere", "v2-residual"])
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


def test_the_sb3_adapter_resets_in_the_same_step_and_reports_the_terminal_observation():
    from envs.gym.sb3_vec import SB3VecAdapter, make_sb3_vec

    n = 4
    adapter = make_sb3_vec("cellplan/IRB140Reach-v1", n, max_episode_steps=6)
    reference = gym.make_vec("cellplan/IRB140Reach-v1", num_envs=n, vectorization_mode="vector_entry_point",
                             max_episode_steps=6, autoreset_mode=AutoresetMode.SAME_STEP)
    try:
        adapter.seed(11)
        obs = adapter.reset()
        ref_obs, _ = reference.reset(seed=11)
        assert data_equivalence(obs, ref_obs, exact=True)  # SB3's seed(s) gives sub-env i seed s + i
        rng = np.random.default_rng(2)
        dones_seen = 0
        for _ in range(6):
            a = _controller(obs, 3, rng)
            obs, rewards, dones, infos = adapter.step(a)
            ref_obs, ref_rewards, term, trunc, ref_info = reference.step(a)
            assert data_equivalence(obs, ref_obs, exact=True)
            np.testing.assert_array_equal(rewards, ref_rewards.astype(np.float32))
            np.testing.assert_array_equal(dones, term | trunc)
            assert len(infos) == n and "is_success" in infos[0]
            for i in np.flatnonzero(dones):
                dones_seen += 1
                for key in obs:
                    np.testing.assert_array_equal(infos[i]["terminal_observation"][key], ref_info["final_obs"][key][i])
                assert not np.array_equal(infos[i]["terminal_observation"]["desired_goal"], obs["desired_goal"][i])
                assert infos[i]["TimeLimit.truncated"] == bool(trunc[i] and not term[i])
        assert dones_seen >= n  # every first episode ended by the time limit of 6 steps, or earlier by success
        (rewards,) = adapter.env_method("compute_reward", obs["achieved_goal"], obs["desired_goal"], infos, indices=[0])
        assert rewards.shape == (n,)
        assert adapter.get_attr("num_envs", indices=[0, 1]) == [n, n]
    finally:
        adapter.close()
        reference.close()
    with pytest.raises(ValueError, match="build the batched env with autoreset_mode=AutoresetMode.SAME_STEP"):
        SB3VecAdapter(ArmReachVectorEnv(2))


@pytest.mark.slow
def test_sb3_trains_on_the_batched_env_ppo_flat_and_sac_with_her():
    import torch
    from stable_baselines3 import PPO, SAC, HerReplayBuffer

    from envs.gym.sb3_vec import make_sb3_vec

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # two threads on a busy two-core machine run many times slower than one
    try:
        _train_briefly(PPO, SAC, HerReplayBuffer, make_sb3_vec)
    finally:
        torch.set_num_threads(threads)


def _train_briefly(PPO, SAC, HerReplayBuffer, make_sb3_vec) -> None:
    venv = make_sb3_vec("cellplan/IRB140ReachFlat-v1", 8)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, device="cpu", seed=0)
    model.learn(128)
    assert model.num_timesteps == 128
    venv.close()
    venv = make_sb3_vec("cellplan/IRB140Reach-v1", 4, max_episode_steps=5)
    model = SAC("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer, learning_starts=40, batch_size=16,
                device="cpu", seed=0, policy_kwargs={"net_arch": [32, 32]})
    model.learn(60)
    assert model.replay_buffer.size() * 4 >= 60 and model.num_timesteps == 60
    venv.close()


@pytest.mark.parametrize("env_id,candidates", [
    ("cellplan/IRB140Reach-v1", 16), ("cellplan/IRB140ReachObstacles-v1", 16), ("cellplan/IRB140ReachObstacles-v1", 1),
], ids=["v1", "obstacles", "obstacles-one-candidate"])
def test_the_batched_draw_poses_the_problems_of_draw_and_leaves_the_generators_as_draw_does(env_id, candidates,
                                                                                            monkeypatch):
    import envs.gym.tasks.reach as reach
    from envs.gym.reach_env import reach_parts

    monkeypatch.setattr(reach, "_BATCH_CANDIDATES", candidates)  # one candidate: most problems fall back to draw
    parts = reach_parts(backend="fast", **gym.spec(env_id).kwargs)
    task, world = parts["task"], parts["checker"]
    try:
        task.set_scene(world.scene)
        seeds = range(40)
        one_by_one = [np.random.default_rng(s) for s in seeds]
        batched = [np.random.default_rng(s) for s in seeds]
        for _ in range(2):  # twice: the second round starts from where the first left the generators
            expected = [task.draw(world, rng) for rng in one_by_one]
            got = task.draw_batch(world, batched)
            for e, g in zip(expected, got):
                np.testing.assert_array_equal(g.start, e.start)
                np.testing.assert_array_equal(g.goal, e.goal)
                assert (g.blocked, g.fallback) == (e.blocked, e.fallback)
            assert [r.bit_generator.state for r in batched] == [r.bit_generator.state for r in one_by_one]
    finally:
        world.close()
