"""Training on the env: the README examples run as written, a tiny PPO run completes, and
scripts/train_policy.py trains, saves and refuses bad arguments with one sentence."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ROOT / "scripts" / "train_policy.py"

#: The README's ten-line RL loop (tests run exactly this text).
README_LOOP = textwrap.dedent('''
    import gymnasium as gym
    import envs  # registers cellplan/IRB140Reach-v0 and cellplan/IRB140ReachFlat-v0

    env = gym.make("cellplan/IRB140Reach-v0", scene="random", family="conveyor")
    obs, info = env.reset(seed=0)
    for _ in range(500):
        action = env.action_space.sample()  # your policy here
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            obs, info = env.reset()
    env.close()
''')

#: The README's ten-line SB3 training example.
README_SB3 = textwrap.dedent('''
    import gymnasium as gym
    from stable_baselines3 import PPO
    import envs  # registers the cellplan ids

    env = gym.make("cellplan/IRB140ReachFlat-v0", scene="benchmark")
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, verbose=1)
    model.learn(total_timesteps=2_048)
    model.save("irb140_reach_ppo")
    obs, info = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
''')


@pytest.fixture
def one_torch_thread():
    """Two torch threads on a busy two-core machine run many times slower than one."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_readme_loop_runs_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert len(README_LOOP.strip().splitlines()) <= 11
    namespace: dict = {}
    exec(compile(README_LOOP, "README-loop", "exec"), namespace)
    assert namespace["env"].unwrapped.world is not None


def test_readme_sb3_example_runs_as_written_a_tiny_ppo_run(tmp_path, monkeypatch, one_torch_thread):
    monkeypatch.chdir(tmp_path)
    assert len(README_SB3.strip().splitlines()) <= 11
    namespace: dict = {}
    exec(compile(README_SB3, "README-sb3", "exec"), namespace)
    assert (tmp_path / "irb140_reach_ppo.zip").is_file()
    assert namespace["model"].num_timesteps >= 2048
    assert namespace["env"].action_space.contains(namespace["action"])


def _train(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, str(TRAIN), *args], capture_output=True, text=True, timeout=timeout, cwd=cwd)


@pytest.mark.parametrize("args,message", [
    (["--algo", "dqn", "--steps", "10", "--out", "x"], "invalid choice: 'dqn'"),
    (["--algo", "ppo", "--her", "--steps", "10", "--out", "x"], "--her needs --algo sac"),
    (["--algo", "ppo", "--steps", "0", "--out", "x"], "expected a positive integer, got 0"),
    (["--algo", "ppo", "--steps", "10", "--out", "x", "--scene", "nowhere"], "no standard scene named 'nowhere'"),
    (["--algo", "sac", "--steps", "10", "--out", "x", "--scene", "random", "--family", "kitchen"],
     "unknown scene family 'kitchen'"),
])
def test_train_policy_refuses_bad_arguments_with_one_sentence(tmp_path, args, message):
    result = _train(*args, cwd=tmp_path)
    assert result.returncode == 1
    assert message in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac-her"])
def test_train_policy_trains_and_saves_a_model(tmp_path, algo):
    out = tmp_path / algo
    args = ["--algo", "ppo"] if algo == "ppo" else ["--algo", "sac", "--her"]
    steps = "512" if algo == "ppo" else "150"
    result = _train(*args, "--scene", "random", "--family", "pillars", "--steps", steps, "--out", str(out),
                    "--net", "32,32", "--max-episode-steps", "40", "--no-progress", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "wrote" in result.stdout
    with zipfile.ZipFile(out / "model.zip") as zf:
        assert "policy.pth" in zf.namelist()
    config = json.loads((out / "config.json").read_text())
    assert config["result"]["steps"] >= int(steps)
    assert config["env_id"] == ("cellplan/IRB140Reach-v0" if algo == "sac-her" else "cellplan/IRB140ReachFlat-v0")
    assert (out / "progress.csv").is_file()
    from stable_baselines3 import PPO, SAC

    if algo == "ppo":
        model = PPO.load(out / "model.zip")
        assert model.observation_space.shape == (72,)
    else:
        import gymnasium as gym

        import envs  # noqa: F401

        env = gym.make("cellplan/IRB140Reach-v0")
        model = SAC.load(out / "model.zip", env=env)
        obs, _ = env.reset(seed=0)
        action, _ = model.predict(obs)
        assert env.action_space.contains(action)
        env.close()
