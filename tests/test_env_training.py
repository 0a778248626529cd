"""Training on the env: the README examples run as written, a tiny PPO run completes, and
scripts/train_policy.py trains, saves and refuses bad arguments with one sentence.

The trained folders of conftest's ``reach_policy`` (SAC + HER on v1, 4000 steps) and ``pillars_policy``
(a tiny PPO run) are trained once per session and shared with test_learning and test_policy_seeding."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest
from conftest import PILLARS_PPO_ARGS, REACH_EVAL_EPISODES, REACH_EVAL_EVERY, REACH_STEPS, train_policy

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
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


def test_the_readme_examples_here_are_the_readmes():
    # test_readme runs the README's SB3 example with fewer steps; this file runs it as written
    text = README.read_text()
    assert README_LOOP.strip() in text and README_SB3.strip() in text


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
    (["--algo", "sac", "--her", "--env-id", "cellplan/Nothing-v9", "--steps", "10", "--out", "x"],
     "unknown env id 'cellplan/Nothing-v9'"),
    (["--algo", "sac", "--her", "--preset", "free", "--env-kw", "goal_radius=-1", "--steps", "10", "--out", "x"],
     "goal_radius must be a finite number"),
    (["--algo", "sac", "--her", "--env-kw", "noequals", "--steps", "10", "--out", "x"], "expected key=value"),
    (["--algo", "sac", "--env-id", "cellplan/IRB140Reach-v1", "--steps", "10", "--out", "x"],
     "has Dict observations: train it with --her"),
    (["--algo", "ppo", "--steps", "0", "--out", "x"], "expected a positive integer, got 0"),
    (["--algo", "ppo", "--steps", "10", "--out", "x", "--scene", "nowhere"], "no standard scene named 'nowhere'"),
    (["--algo", "sac", "--steps", "10", "--out", "x", "--scene", "random", "--family", "kitchen"],
     "unknown scene family 'kitchen'"),
    (["--algo", "sac", "--her", "--preset", "shelf", "--vec", "batched", "--n-envs", "2", "--steps", "10", "--out", "x"],
     "doesn't have a vector entry point"),
    (["--algo", "ppo", "--env-id", "cellplan/IRB140ReachFlat-v1", "--vec", "batched", "--env-kw", "backend=bullet",
      "--steps", "10", "--out", "x"], "the batched env runs on the compiled backend ('fast')"),
    (["--algo", "ppo", "--preset", "anywhere", "--hp", "foo=1", "--steps", "10", "--out", "x"],
     "PPO does not take these hyperparameters (foo)"),
    (["--algo", "ppo", "--preset", "anywhere", "--max-minutes", "0", "--steps", "10", "--out", "x"],
     "expected a positive number, got '0'"),
])
def test_train_policy_refuses_bad_arguments_with_one_sentence(tmp_path, args, message):
    result = _train(*args, cwd=tmp_path)
    assert result.returncode == 1
    assert message in result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac-her"])
def test_train_policy_trains_and_saves_a_model(tmp_path, algo, request):
    if algo == "ppo":  # conftest's shared run: --scene random --family pillars --steps 512 --net 32,32 ...
        out, steps = request.getfixturevalue("pillars_policy"), 512
        assert PILLARS_PPO_ARGS[PILLARS_PPO_ARGS.index("--steps") + 1] == str(steps)
    else:
        steps = 150
        out = train_policy(tmp_path / algo, "--algo", "sac", "--her", "--scene", "random", "--family", "pillars",
                           "--steps", str(steps), "--net", "32,32", "--max-episode-steps", "40", "--eval-episodes", "3")
    with zipfile.ZipFile(out / "model.zip") as zf:
        assert "policy.pth" in zf.namelist()
    config = json.loads((out / "config.json").read_text())
    assert config["result"]["steps"] >= steps
    assert config["env_id"] == ("cellplan/IRB140Reach-v0" if algo == "sac-her" else "cellplan/IRB140ReachFlat-v0")
    assert config["env_kwargs"]["scene"] == "random" and config["env_kwargs"]["family"] == "pillars"
    assert config["max_episode_steps"] == 40 and config["hyperparameters"]["net_arch"] == [32, 32]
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


@pytest.mark.slow
def test_train_policy_trains_on_the_batched_env(tmp_path):
    out = tmp_path / "batched"
    result = _train("--algo", "ppo", "--env-id", "cellplan/IRB140ReachFlat-v1", "--vec", "batched", "--n-envs", "16",
                    "--steps", "512", "--out", str(out), "--net", "32,32", "--eval-episodes", "3", "--no-progress",
                    cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    config = json.loads((out / "config.json").read_text())
    assert config["result"]["steps"] >= 512 and config["settings"]["vec"] == "batched"
    assert config["hyperparameters"]["n_steps"] == 32 and config["hyperparameters"]["batch_size"] == 64


EVALUATE = ROOT / "scripts" / "evaluate_policy.py"


def _run(script, *args, cwd):
    return subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                          timeout=900, cwd=cwd)


@pytest.mark.slow
def test_training_evaluates_keeps_the_best_model_and_evaluate_policy_writes_the_json(reach_policy, tmp_path):
    out = reach_policy  # --steps 4000 --eval-every 2000 --eval-episodes 40 --env-kw goal_radius=0.15
    for name in ("model.zip", "best_model.zip", "config.json", "evaluations.csv", "learning_curve.png", "progress.csv"):
        assert (out / name).is_file(), name
    config = json.loads((out / "config.json").read_text())
    assert config["schema"] == 2 and config["algo"] == "SAC" and config["her"] is True
    assert config["user_env_kwargs"] == {"goal_radius": 0.15}
    assert config["env_kwargs"]["goal_radius"] == 0.15 and config["env_kwargs"]["action"] == "cartesian"
    assert config["max_episode_steps"] == 50
    assert config["settings"]["eval_every"] == REACH_EVAL_EVERY and config["settings"]["steps"] == REACH_STEPS
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("steps,success,refused,mean_return") and [r.split(",")[0] for r in rows[1:]] == ["2000", "4000"]
    assert [int(r.split(",")[6]) for r in rows[1:]] == [REACH_EVAL_EPISODES] * 2  # the episodes column
    assert "eval/success" in (out / "progress.csv").read_text().splitlines()[0]
    report = tmp_path / "eval.json"
    result = _run(EVALUATE, "--model", out, "--episodes", "5", "--seed", "7", "--json", report, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    data = json.loads(report.read_text())
    assert data["episodes"] == 5 and data["env_id"] == "cellplan/IRB140Reach-v1"
    assert 0.0 <= data["success"] <= 1.0 and 0.0 <= data["refused"] <= 1.0 and -50 <= data["mean_return"] <= 0
    again = tmp_path / "again.json"
    _run(EVALUATE, "--model", out, "--episodes", "5", "--seed", "7", "--json", again, cwd=tmp_path)
    assert json.loads(again.read_text())["mean_return"] == data["mean_return"]  # same seed, same result
    bad = _run(EVALUATE, "--model", tmp_path / "nowhere", "--episodes", "5", "--seed", "7", "--json", report, cwd=tmp_path)
    assert bad.returncode == 1 and "no such training folder" in bad.stderr and "Traceback" not in bad.stderr
    other = _run(EVALUATE, "--model", out, "--env-id", "cellplan/IRB140Reach-v0", "--episodes", "2", "--seed", "0",
                 "--json", tmp_path / "x.json", cwd=tmp_path)
    assert other.returncode == 1 and "the model observes" in other.stderr and not (tmp_path / "x.json").exists()


@pytest.mark.slow
def test_a_short_training_beats_a_random_policy_on_the_easiest_preset(reach_policy):
    # A regression in the task design (or the training defaults) that makes v1 unlearnable fails here.
    import gymnasium as gym

    from learning.evaluation import EVAL_SEED, evaluate, random_predictor

    config = json.loads((reach_policy / "config.json").read_text())
    final = config["result"]["final_evaluation"]
    assert config["settings"]["seed"] == 0 and final["steps"] == REACH_STEPS and final["episodes"] == REACH_EVAL_EPISODES
    learned = final["success"]
    env = gym.make("cellplan/IRB140Reach-v1")
    try:
        baseline = evaluate(random_predictor(env.action_space, 0), env, REACH_EVAL_EPISODES, EVAL_SEED).success
    finally:
        env.close()
    assert baseline < 0.4  # goals 10-15 cm away, 5 cm tolerance: a random walk reaches some
    assert learned >= baseline + 0.3, (learned, baseline)


@pytest.mark.slow
def test_the_curriculum_grows_the_goal_radius_when_success_reaches_the_threshold(tmp_path, one_torch_thread):
    from learning.training import TrainSettings, train

    config = train(TrainSettings(algo="sac", her=True, env_id="cellplan/IRB140Reach-v1", steps=300, eval_every=100,
                                 eval_episodes=2, net=(16, 16), curriculum=(0.12, 0.2, 0.3), curriculum_threshold=0.0),
                   tmp_path)
    radii = [float(line.split(",")[7]) for line in (tmp_path / "evaluations.csv").read_text().splitlines()[1:]]
    assert radii == [0.12, 0.2, 0.3]  # each evaluation passed the (zero) threshold: the next stage
    assert config["settings"]["curriculum"] == [0.12, 0.2, 0.3]


def test_the_batched_env_gets_one_gradient_step_per_transition_and_short_ppo_rollouts():
    from learning.training import TrainSettings, default_hyperparameters

    sac = default_hyperparameters(TrainSettings(algo="sac", steps=4000, her=True, n_envs=4, vec="batched"))
    assert sac["gradient_steps"] == -1
    assert "gradient_steps" not in default_hyperparameters(TrainSettings(algo="sac", steps=4000, her=True, n_envs=4))
    ppo = default_hyperparameters(TrainSettings(algo="ppo", steps=8192, n_envs=64, vec="batched"))
    assert (ppo["n_steps"], ppo["batch_size"]) == (128, 1024)
    many = default_hyperparameters(TrainSettings(algo="ppo", steps=8192, n_envs=64))  # 64 single envs: the same
    assert (many["n_steps"], many["batch_size"]) == (128, 1024)
    with pytest.raises(ValueError, match="unknown vec 'gpu'; one of dummy, subproc, batched"):
        TrainSettings(algo="sac", steps=10, vec="gpu").checked()


def test_hyperparameters_and_the_time_budget_reach_the_training():
    from cellplan.commands.train_policy import parse_args, settings_from
    from learning.training import _time_budget, default_hyperparameters

    args = parse_args(["--algo", "ppo", "--preset", "anywhere", "--vec", "batched", "--n-envs", "256", "--hp",
                       "learning_rate=0.001", "--hp", "n_steps=32", "--hp", "log_std_init=-1", "--max-minutes", "29",
                       "--steps", "100", "--out", "x"])
    settings = settings_from(args)
    assert settings.env_id == "cellplan/IRB140ReachAnywhereFlat-v2" and settings.max_seconds == 29 * 60
    hyper = default_hyperparameters(settings)
    assert (hyper["learning_rate"], hyper["n_steps"], hyper["log_std_init"]) == (0.001, 32, -1)
    spent, fresh = _time_budget(0.0), _time_budget(3600.0)
    for callback in (spent, fresh):
        callback._on_training_start()
    assert spent._on_step() is False and fresh._on_step() is True


def test_evaluate_policy_on_an_env_the_model_was_not_made_for_is_one_sentence(pillars_policy, tmp_path):
    # hostile report M7: a model for another env gave SB3's raw "Observation spaces do not match"
    r = subprocess.run([sys.executable, "-m", "cellplan", "evaluate-policy", "--model", str(pillars_policy), "--env-id",
                        "cellplan/IRB140Reach-v1", "--episodes", "1", "--seed", "0", "--json", str(tmp_path / "e.json")],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert r.returncode == 1 and "Traceback" not in r.stderr and len(lines) == 1, r.stderr[-2000:]
    assert f"{pillars_policy}: the model observes" in lines[0] and not (tmp_path / "e.json").exists()
