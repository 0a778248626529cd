"""Policy model files are read without unpickling anything (hostile report X1) and with the
normalisation they were trained with (S2): a tiny PPO model made by hand with SB3, saved with the
config.json and normalisation file ``learning.training`` writes."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from envs import Robot
from learning.normalization import ObservationNormalizer

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "cellplan/IRB140ReachFlat-v0"
STEPS = 5  # episode length: evaluate_policy.py's episodes stay short


class _Shell:
    """Pickles to ``os.system(command)``: what a replaced serialized entry of a model file holds."""

    def __init__(self, command: str):
        self.command = command

    def __reduce__(self):
        return (os.system, (self.command,))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A training folder: best_model.zip (PPO, net 8), config.json (trained normalised), the statistics."""
    from stable_baselines3 import PPO

    from learning.training import make_env, resolve_env, write_config

    out = tmp_path_factory.mktemp("ppo")
    kwargs, _ = resolve_env(ENV_ID, {})
    env = make_env(ENV_ID, kwargs, STEPS)
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, n_steps=16, batch_size=16, seed=0, device="cpu")
    model.save(out / "best_model.zip")
    dim = env.observation_space.shape[0]
    ObservationNormalizer({"": (np.full(dim, 0.1), np.full(dim, 4.0))}).save(out / "best_normalization.json")
    env.close()
    write_config(out, {"schema": 2, "algo": "PPO", "her": False, "env_id": ENV_ID, "env_kwargs": kwargs,
                       "max_episode_steps": STEPS, "hyperparameters": {"net_arch": [8]},
                       "settings": {"normalize": True}})
    return out


def _copy(folder: Path, to: Path, data=None, policy: bytes | None = None) -> Path:
    """``folder`` copied to ``to`` with best_model.zip's ``data`` (a dict) or ``policy.pth`` replaced."""
    to.mkdir()
    for name in ("config.json", "best_normalization.json"):
        (to / name).write_bytes((folder / name).read_bytes())
    with zipfile.ZipFile(folder / "best_model.zip") as src, zipfile.ZipFile(to / "best_model.zip", "w") as dst:
        for name in src.namelist():
            content = src.read(name)
            if name == "data" and data is not None:
                content = json.dumps(data).encode()
            elif name == "policy.pth" and policy is not None:
                content = policy
            dst.writestr(name, content)
    return to


def _data(folder: Path) -> dict:
    with zipfile.ZipFile(folder / "best_model.zip") as archive:
        return json.loads(archive.read("data"))


def _evil(folder: Path, to: Path, marker: Path) -> Path:
    """Every serialized entry of ``data`` replaced by a pickle that creates ``marker``."""
    shell = base64.b64encode(pickle.dumps(_Shell(f"touch {marker}"))).decode()
    data = {k: ({**v, ":serialized:": shell} if isinstance(v, dict) and ":serialized:" in v else v)
            for k, v in _data(folder).items()}
    assert sum(isinstance(v, dict) and ":serialized:" in v for v in data.values()) >= 4  # spaces, schedules, class
    return _copy(folder, to, data=data)


def test_a_model_file_with_replaced_serialized_entries_runs_nothing_and_acts_as_saved(folder, tmp_path):
    from stable_baselines3 import PPO

    from learning.policy import Policy
    from learning.training import load_model

    marker = tmp_path / "PWNED_BY_MODEL"
    evil = _evil(folder, tmp_path / "evil", marker)
    policy, config, normalize = load_model(evil)
    robot_policy = Policy(evil / "best_model.zip", Robot.load())
    assert not marker.exists()  # SB3's own load unpickled the entries and ran the command
    reference = PPO.load(folder / "best_model.zip", device="cpu")  # the untouched file, SB3's loader
    obs = np.random.default_rng(0).normal(size=(20, policy.observation_space.shape[0])).astype(np.float32)
    for o in obs:
        expected = reference.predict(normalize(o), deterministic=True)[0]
        np.testing.assert_array_equal(policy.predict(normalize(o), deterministic=True)[0], expected)
        np.testing.assert_array_equal(robot_policy.model.predict(robot_policy.normalize(o), deterministic=True)[0],
                                      expected)
    assert config["algo"] == "PPO" and robot_policy.flat and robot_policy.max_steps == STEPS


def test_pickled_policy_settings_or_weights_are_refused_with_one_sentence(folder, tmp_path):
    import torch

    from learning.policy import Policy, PolicyFileError
    from learning.training import load_model

    marker = tmp_path / "PWNED_BY_WEIGHTS"
    data = _data(folder)
    shell = base64.b64encode(pickle.dumps(_Shell(f"touch {marker}"))).decode()
    kwargs = _copy(folder, tmp_path / "kwargs", data={**data, "policy_kwargs": {":type:": "dict", ":serialized:": shell}})
    with pytest.raises(ValueError, match=r"kwargs/best_model.zip: its policy_kwargs are pickled"):
        load_model(kwargs)
    buffer = io.BytesIO()
    torch.save({"weight": _Shell(f"touch {marker}")}, buffer)
    weights = _copy(folder, tmp_path / "weights", policy=buffer.getvalue())
    with pytest.raises(PolicyFileError, match=r"weights/best_model.zip: policy.pth is not a plain state dict") as info:
        Policy(weights / "best_model.zip", Robot.load())
    assert "\n" not in str(info.value) and not marker.exists()
    sac = _copy(folder, tmp_path / "sac")
    (sac / "config.json").write_text(json.dumps({**json.loads((folder / "config.json").read_text()), "algo": "SAC"}))
    with pytest.raises(ValueError, match=r"its weights do not fit a SAC SACPolicy .*config.json says SAC on "):
        load_model(sac)  # hostile report C7: a TypeError traceback


def test_a_missing_normalisation_file_is_refused_when_the_model_was_trained_normalised(folder, tmp_path):
    from learning.policy import Policy, PolicyFileError
    from learning.training import load_model

    bare = _copy(folder, tmp_path / "bare")
    (bare / "best_normalization.json").unlink()  # hostile report S2: success 0.30 -> 0.00, no word said
    with pytest.raises(ValueError, match=r"best_normalization.json: missing; best_model.zip was trained with "
                                         r"observation normalisation"):
        load_model(bare)
    with pytest.raises(PolicyFileError, match=r"best_normalization.json: missing"):
        Policy(bare / "best_model.zip", Robot.load())
    config = json.loads((bare / "config.json").read_text())
    (bare / "config.json").write_text(json.dumps({**config, "settings": {"normalize": False}}))
    policy, _, normalize = load_model(bare)  # trained raw: the identity, as before
    obs = np.ones(policy.observation_space.shape, np.float32)
    assert normalize(obs) is obs


def test_evaluate_policy_on_an_evil_model_runs_nothing(folder, tmp_path):
    marker = tmp_path / "PWNED_BY_EVALUATE"
    evil = _evil(folder, tmp_path / "evil", marker)
    report = tmp_path / "eval.json"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate_policy.py"), "--model", str(evil),
                          "--episodes", "1", "--seed", "0", "--json", str(report)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert not marker.exists()
    assert json.loads(report.read_text())["episodes"] == 1
