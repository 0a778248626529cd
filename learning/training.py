"""RL training on the arm envs (stable-baselines3 SAC and PPO, sb3-contrib TQC, HER for the Dict
envs), and the ``config.json`` that describes a trained model, which this module alone writes and
reads.

A training folder holds ``model.zip`` (the last model), ``best_model.zip`` (the best evaluated one),
``config.json`` (``CONFIG_SCHEMA``), ``evaluations.csv`` and ``learning_curve.png`` (periodic
deterministic evaluation on held-out seeds), ``progress.csv`` (SB3's training log) and TensorBoard
logs in ``tb/`` when tensorboard is installed.

``config.json`` (schema 2; schema 1 files, from before this module, are read too):

- ``schema``: 2; ``algo``: "SAC", "TQC" or "PPO"; ``her``: whether the replay buffer is HER's;
- ``env_id``: the Gymnasium id trained on; ``env_kwargs``: the complete constructor arguments (the
  id's registered ones with the user's on top), so the env can be rebuilt from its class alone;
  ``user_env_kwargs``: what the user gave; ``max_episode_steps``;
- ``hyperparameters``: what the algorithm was built with (``net_arch`` and the rest);
- ``settings``: the ``TrainSettings`` (steps, seed, envs, evaluation, curriculum);
- ``result``: steps, seconds, steps per second, interrupted, final and best evaluation.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cellio import atomic_path, atomic_write_text
from learning.evaluation import BASELINES, EVAL_SEED, evaluate, make_evaluation_callback, model_predictor
from learning.normalization import ObservationNormalizer, identity

CONFIG_SCHEMA = 2
ALGORITHMS = ("sac", "tqc", "ppo")
#: How the training envs run: in this process, one process each, or as one batch (``envs.gym.vector_env``).
VEC_KINDS = ("dummy", "subproc", "batched")
#: The registered ids older configs and the plain defaults refer to.
DICT_V0, FLAT_V0 = "cellplan/IRB140Reach-v0", "cellplan/IRB140ReachFlat-v0"


class TrainingError(ValueError):
    """A training request that cannot run (unknown id, bad env argument, mismatched algorithm)."""


@dataclass
class TrainSettings:
    """One training run. ``env_id`` None: the v0 Dict id with HER, the v0 flat id without.
    ``eval_every`` (env steps, 0 = only at the end), ``eval_episodes``, ``eval_seed``: the periodic
    evaluation; ``curriculum``: goal radii (m) to step through when success reaches
    ``curriculum_threshold``; ``normalize``: normalise observations with running statistics
    (``learning.normalization``); ``max_seconds``: stop training after this much wall-clock time (the
    model so far is saved, as after Ctrl-C, and the result says ``stopped_at_time``). ``hyperparameters``
    override the algorithm's defaults here."""

    algo: str
    steps: int
    her: bool = False
    env_id: str | None = None
    env_kwargs: dict = field(default_factory=dict)
    max_episode_steps: int | None = None
    seed: int = 0
    n_envs: int = 1
    vec: str = "dummy"
    net: tuple[int, ...] | None = None
    threads: int = 1
    eval_every: int = 0
    eval_episodes: int = 20
    eval_seed: int = EVAL_SEED
    curriculum: tuple[float, ...] = ()
    curriculum_threshold: float = 0.8
    normalize: bool = True
    max_seconds: float | None = None
    hyperparameters: dict = field(default_factory=dict)

    def checked(self) -> "TrainSettings":
        if self.algo not in ALGORITHMS:
            raise TrainingError(f"unknown algorithm {self.algo!r}; algorithms: {', '.join(ALGORITHMS)}")
        if self.vec not in VEC_KINDS:
            raise TrainingError(f"unknown vec {self.vec!r}; one of {', '.join(VEC_KINDS)}")
        if self.her and self.algo == "ppo":
            raise TrainingError("--her needs --algo sac or tqc (HER relabels an off-policy replay buffer; PPO has none)")
        if self.env_id is None:
            self.env_id = DICT_V0 if self.her else FLAT_V0
        return self


def resolve_env(env_id: str, user_kwargs: dict, max_episode_steps: int | None = None) -> tuple[dict, int]:
    """The complete constructor arguments (registered kwargs with ``user_kwargs`` on top) and the
    episode length of ``env_id``; ``TrainingError`` for an unknown id."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        known = ", ".join(sorted(k for k in gym.registry if k.startswith("cellplan/")))
        raise TrainingError(f"unknown env id {env_id!r}; cellplan ids: {known}") from None
    steps = max_episode_steps or spec.max_episode_steps
    return {**spec.kwargs, **user_kwargs}, int(steps)


def make_env(env_id: str, env_kwargs: dict, max_episode_steps: int):
    """``gym.make`` of the id with these (complete) kwargs; a bad argument is a ``TrainingError``.
    Gymnasium's notice that a v0 id is out of date is not repeated: the id was asked for by name."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    try:
        with _v0_asked_for():
            return gym.make(env_id, max_episode_steps=max_episode_steps, **env_kwargs)
    except (ValueError, RuntimeError, TypeError, FileNotFoundError, gym.error.Error) as exc:
        raise TrainingError(str(exc)) from None


@contextlib.contextmanager
def _v0_asked_for():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*is out of date. You should consider upgrading",
                                category=DeprecationWarning)
        yield


def default_hyperparameters(settings: TrainSettings) -> dict:
    """The algorithm's settings: for SAC/TQC those RL Zoo uses on the field's reach tasks (learning
    rate 1e-3, batch 256, gamma 0.95, tau 0.05, a 64x64 net; see the README for why)."""
    if settings.algo == "ppo" and (settings.vec == "batched" or settings.n_envs >= 16):
        # many envs: short rollouts each, 8 minibatches per epoch (not thousands of 64-sample ones)
        n_steps = max(16, min(128, settings.steps // settings.n_envs))
        out = {"n_steps": n_steps, "batch_size": max(64, n_steps * settings.n_envs // 8), "net_arch": [256, 256]}
    elif settings.algo == "ppo":
        n_steps = max(16, min(2048, settings.steps // settings.n_envs))
        out = {"n_steps": n_steps, "batch_size": min(64, n_steps * settings.n_envs), "net_arch": [256, 256]}
    else:
        out = {"learning_rate": 1e-3, "batch_size": 256, "gamma": 0.95, "tau": 0.05, "buffer_size": 1_000_000,
               "learning_starts": min(1000, max(1, settings.steps // 10)), "net_arch": [64, 64]}
        if settings.vec == "batched":  # one gradient step per transition, as with one env (SB3 counts vector steps)
            out["gradient_steps"] = -1
    if settings.net is not None:
        out["net_arch"] = list(settings.net)
    return {**out, **settings.hyperparameters}


def algorithm_class(name: str):
    """The SB3 / sb3-contrib class of "sac", "tqc" or "ppo" (any case)."""
    name = name.lower()
    if name == "tqc":
        from sb3_contrib import TQC

        return TQC
    from stable_baselines3 import PPO, SAC

    return {"sac": SAC, "ppo": PPO}[name]


def build_model(settings: TrainSettings, venv, hyper: dict, reward: str, max_episode_steps: int):
    """The SB3 model of ``settings`` on ``venv`` (HER with ``copy_info_dict`` for the dense reward)."""
    hyper = dict(hyper)
    policy_kwargs = {"net_arch": hyper.pop("net_arch")}
    if "log_std_init" in hyper:  # the Gaussian policy's initial log standard deviation (SAC/TQC/PPO)
        policy_kwargs["log_std_init"] = hyper.pop("log_std_init")
    cls = algorithm_class(settings.algo)
    if settings.algo == "ppo":
        return cls("MlpPolicy", venv, policy_kwargs=policy_kwargs, seed=settings.seed, verbose=0, **hyper)
    extra = {}
    policy = "MlpPolicy"
    if settings.her:
        from stable_baselines3 import HerReplayBuffer

        policy = "MultiInputPolicy"
        # HER samples only from finished episodes; the dense reward reads info (copy_info_dict).
        hyper["learning_starts"] = max(hyper["learning_starts"], max_episode_steps + 1)
        extra = {"replay_buffer_class": HerReplayBuffer,
                 "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future",
                                          "copy_info_dict": reward == "dense"}}
    return cls(policy, venv, policy_kwargs=policy_kwargs, seed=settings.seed, verbose=0, **hyper, **extra)


#: The files a training writes into its folder (what ``train`` refuses to mix with a new training's).
TRAINING_FILES = ("config.json", "model.zip", "best_model.zip", "evaluations.csv", "learning_curve.png")


def train(settings: TrainSettings, out: str | os.PathLike, callbacks=(), progress_bar: bool = False) -> dict:
    """Train as ``settings`` say and write the training folder ``out`` (see the module docstring).
    Returns the ``config.json`` content. Ctrl-C (or SIGTERM) stops training and saves what there is."""
    settings = settings.checked()
    out = Path(out)
    earlier = sorted(name for name in TRAINING_FILES if (out / name).exists())
    if earlier:  # their best model and curve would stay beside a config that no longer describes them
        raise TrainingError(f"{out}: holds an earlier training ({', '.join(earlier)}); train into a new or empty folder")
    env_kwargs, episode_steps = resolve_env(settings.env_id, settings.env_kwargs, settings.max_episode_steps)
    probe = make_env(settings.env_id, env_kwargs, episode_steps)  # bad arguments fail here, before any output
    is_dict = hasattr(probe.unwrapped, "compute_reward")
    if settings.her and not is_dict:
        probe.close()
        raise TrainingError(f"--her needs a goal-conditioned (Dict) env; {settings.env_id} has one Box observation")
    if is_dict and not settings.her:
        probe.close()
        raise TrainingError(f"{settings.env_id} has Dict observations: train it with --her (SAC, TQC), or use a Flat id")
    reward = probe.unwrapped.task.reward_mode
    eval_env = probe

    import gymnasium as gym
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(settings.threads)
    try:
        if settings.vec == "batched":  # N envs stepped as one compiled batch (envs.gym.vector_env)
            from envs.gym.sb3_vec import make_sb3_vec

            with _v0_asked_for():
                venv = make_sb3_vec(settings.env_id, settings.n_envs, max_episode_steps=episode_steps, **env_kwargs)
            venv.seed(settings.seed)
        else:
            # "envs:" imports the package in every worker, which registers the ids there too.
            with _v0_asked_for():
                venv = make_vec_env(
                    "envs:" + settings.env_id, n_envs=settings.n_envs, seed=settings.seed,
                    env_kwargs={**env_kwargs, "max_episode_steps": episode_steps},
                    vec_env_cls=SubprocVecEnv if settings.vec == "subproc" else DummyVecEnv,
                )
    except (ValueError, RuntimeError, gym.error.Error) as exc:
        raise TrainingError(str(exc)) from None
    normalizer = None
    if settings.normalize:
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=10.0)
        normalizer = lambda: ObservationNormalizer.from_vec_normalize(venv)  # noqa: E731
    hyper = default_hyperparameters(settings)
    try:
        model = build_model(settings, venv, hyper, reward, episode_steps)
    except TypeError as exc:  # a hyperparameter the algorithm does not take
        venv.close()
        eval_env.close()
        raise TrainingError(f"{settings.algo.upper()} does not take these hyperparameters "
                            f"({', '.join(sorted(settings.hyperparameters))}): {exc}") from None
    out.mkdir(parents=True, exist_ok=True)
    model.set_logger(_logger(out))
    title = f"{settings.algo.upper()}{' + HER' if settings.her else ''} on {settings.env_id}"
    evaluation = make_evaluation_callback(
        eval_env, out, settings.eval_every or settings.steps, settings.eval_episodes, settings.eval_seed, title,
        tuple(settings.curriculum), settings.curriculum_threshold, normalizer,
    )
    config = {
        "schema": CONFIG_SCHEMA, "algo": type(model).__name__, "her": settings.her, "env_id": settings.env_id,
        "env_kwargs": env_kwargs, "user_env_kwargs": dict(settings.env_kwargs), "max_episode_steps": episode_steps,
        "hyperparameters": hyper, "settings": _jsonable(asdict(settings)),
    }
    started, interrupted = time.perf_counter(), False
    try:
        with _terminate_as_interrupt():
            budget = [] if settings.max_seconds is None else [_time_budget(settings.max_seconds)]
            model.learn(total_timesteps=settings.steps, callback=CallbackList([evaluation, *budget, *callbacks]),
                        progress_bar=progress_bar)
    except KeyboardInterrupt:
        interrupted = True
    seconds = time.perf_counter() - started
    with atomic_path(out / "model.zip") as tmp:
        model.save(tmp)
    if normalizer is not None:
        normalizer().save(out / normalizer_file("model.zip"))
    rows = evaluation.rows
    config["result"] = {
        "steps": int(model.num_timesteps), "seconds": round(seconds, 2),
        "stopped_at_time": settings.max_seconds is not None and model.num_timesteps < settings.steps and not interrupted,
        "steps_per_s": round(model.num_timesteps / max(seconds, 1e-9), 1), "interrupted": interrupted,
        "final_evaluation": rows[-1] if rows else None,
        "best_success": evaluation.best if rows and evaluation.best > -1 else None,  # of the final curriculum stage
    }
    write_config(out, config)
    venv.close()
    eval_env.close()
    return config


def _time_budget(seconds: float):
    """An SB3 callback that ends training once ``seconds`` of wall-clock time have passed since it began
    (the evaluation callback then evaluates the model as at any other end)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class TimeBudget(BaseCallback):
        def _on_training_start(self) -> None:
            self.deadline = time.perf_counter() + seconds

        def _on_step(self) -> bool:
            return time.perf_counter() < self.deadline

    return TimeBudget()


@contextlib.contextmanager
def _terminate_as_interrupt():
    """SIGTERM (``kill``, a job scheduler) stops training like Ctrl-C: the model so far is saved."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _logger(out: Path):
    """SB3's logger: progress.csv beside the model, TensorBoard in out/tb when installed."""
    from stable_baselines3.common.logger import CSVOutputFormat, configure

    formats = ["tensorboard"] if importlib.util.find_spec("tensorboard") is not None else []
    logger = configure(str(out / "tb"), formats) if formats else configure(None, [])
    logger.output_formats.append(CSVOutputFormat(str(out / "progress.csv")))
    return logger


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


# ---------------------------------------------------------------------- config.json
def write_config(folder: str | os.PathLike, config: dict) -> None:
    """Write ``folder/config.json`` atomically."""
    atomic_write_text(Path(folder) / "config.json", json.dumps(config, indent=2) + "\n")


def read_config(folder: str | os.PathLike) -> dict:
    """``folder/config.json`` in schema 2 (a schema-1 file is converted: its env kwargs held the
    episode length, its args the algorithm flags); ``{}`` when there is none. ``ValueError`` naming the
    file when it is corrupt."""
    path = Path(folder) / "config.json"
    if not path.is_file():
        return {}
    try:
        config = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: corrupt ({exc})") from None
    if not isinstance(config, dict):
        raise ValueError(f"{path}: expected a JSON object")
    if config.get("schema") == CONFIG_SCHEMA:
        return config
    kwargs = dict(config.get("env_kwargs", {}))
    steps = int(kwargs.pop("max_episode_steps", 200))
    args = config.get("args", {})
    return {**config, "schema": CONFIG_SCHEMA, "her": bool(args.get("her")), "env_kwargs": kwargs,
            "max_episode_steps": steps}


def normalizer_file(model_name: str) -> str:
    """The normalisation file saved with a model file: model.zip -> normalization.json,
    best_model.zip -> best_normalization.json."""
    stem = Path(model_name).name[: -len(".zip")] if model_name.endswith(".zip") else Path(model_name).name
    return "normalization.json" if stem == "model" else f"{stem.removesuffix('_model')}_normalization.json"


def load_normalizer(model_path: str | os.PathLike, required: bool = False):
    """``normalize(obs)`` for the model file at ``model_path``: its saved statistics, or the identity
    when it was trained without normalisation. ``required`` (the model's config says it was trained
    with normalisation): a missing file is a ``ValueError`` naming it, not a silent identity."""
    path = Path(model_path).parent / normalizer_file(Path(model_path).name)
    if path.is_file():
        return ObservationNormalizer.load(path).normalize
    if required:
        raise ValueError(f"{path}: missing; {Path(model_path).name} was trained with observation normalisation "
                         "(config.json) and acts wrongly without its statistics")
    return identity


def trained_normalized(config: dict) -> bool:
    """Whether ``config`` (``read_config``) says the model was trained with normalised observations."""
    return bool((config.get("settings") or {}).get("normalize", False))


def check_model_config(config: dict, path: Path) -> None:
    """``ValueError`` naming ``path`` unless ``config`` says which algorithm and env (what a model is
    rebuilt from)."""
    missing = [k for k in ("algo", "env_id", "env_kwargs", "max_episode_steps") if k not in config]
    if missing:
        raise ValueError(f"{path}: no {', '.join(missing)} (not a config.json of train_policy.py?)")
    if not isinstance(config["algo"], str) or config["algo"].lower() not in ALGORITHMS:
        raise ValueError(f"{path}: algo {config['algo']!r} is not one of {', '.join(a.upper() for a in ALGORITHMS)}")


def model_spaces(config: dict):
    """(observation space, action space) of the env ``config`` was trained on, rebuilt from it."""
    env = make_env(config["env_id"], config["env_kwargs"], config["max_episode_steps"])
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def load_model(folder: str | os.PathLike, which: str = "best"):
    """(policy, config, normalize) of a training folder: the SB3 policy of ``best_model.zip`` (or
    ``model.zip`` when there is none, or ``which="last"``), rebuilt from ``config.json`` without
    unpickling anything of the model file (``learning.policy_files``), and the ``normalize(obs)`` it
    was trained with. ``ValueError`` naming the file for anything unreadable."""
    from learning.policy_files import ModelFileError, build_policy, read_archive

    folder = Path(folder)
    config = read_config(folder)
    path = folder / "best_model.zip"
    if which == "last" or not path.is_file():
        path = folder / "model.zip"
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: no model.zip or best_model.zip (not a training folder?)")
    if not config:
        raise ValueError(f"{folder}: no config.json beside the model (it says which algorithm and env)")
    check_model_config(config, folder / "config.json")
    normalize = load_normalizer(path, required=trained_normalized(config))
    kwargs, state = read_archive(path)
    observation_space, action_space = model_spaces(config)
    try:
        policy = build_policy(algorithm_class(config["algo"]), kwargs, state, observation_space, action_space)
    except ModelFileError as exc:
        raise ModelFileError(f"{path}: {exc} (config.json says {config['algo']} on {config['env_id']})") from None
    return policy, config, normalize


def evaluate_folder(folder: str | os.PathLike, episodes: int, seed: int = EVAL_SEED, env_id: str | None = None,
                    env_kwargs: dict | None = None) -> dict:
    """Evaluate a training folder's model deterministically: ``{"success", "refused", "mean_return",
    "episodes", ...}`` on ``env_id`` (default: the one trained on) with the trained env arguments and
    ``env_kwargs`` on top."""
    model, config, normalize = load_model(folder)
    env_id = env_id or config["env_id"]
    if env_id == config["env_id"]:
        kwargs, steps = {**config["env_kwargs"], **(env_kwargs or {})}, config["max_episode_steps"]
    else:
        kwargs, steps = resolve_env(env_id, env_kwargs or {})
    env = make_env(env_id, kwargs, steps)
    try:
        if env.observation_space != model.observation_space:
            raise TrainingError(f"{folder}: the model observes {model.observation_space}, {env_id} gives {env.observation_space}")
        result = evaluate(model_predictor(model, normalize), env, episodes, seed)
    finally:
        env.close()
    return {**result.as_dict(), "env_id": env_id, "env_kwargs": kwargs, "seed": seed, "model": str(folder)}


def evaluate_baseline(name: str, env_id: str, episodes: int, seed: int = EVAL_SEED, env_kwargs: dict | None = None) -> dict:
    """Evaluate a baseline controller (``learning.evaluation.BASELINES``: "random", "straight") on
    ``env_id`` with its registered arguments and ``env_kwargs`` on top, as ``evaluate_folder`` does a
    model: the same episodes for the same seed."""
    if name not in BASELINES:
        raise TrainingError(f"unknown baseline {name!r}; baselines: {', '.join(BASELINES)}")
    kwargs, steps = resolve_env(env_id, env_kwargs or {})
    env = make_env(env_id, kwargs, steps)
    try:
        result = evaluate(BASELINES[name](env), env, episodes, seed)
    finally:
        env.close()
    return {**result.as_dict(), "env_id": env_id, "env_kwargs": kwargs, "seed": seed, "model": f"baseline:{name}"}
