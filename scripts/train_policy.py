#!/usr/bin/env python
"""Train an RL policy (stable-baselines3 PPO, or SAC with optional HER) on the IRB140 reach env.

    python scripts/train_policy.py --algo sac --her --scene random --family conveyor --steps 200000 --out models/sac
    python scripts/train_policy.py --algo ppo --scene benchmark --steps 500000 --out models/ppo --n-envs 2

PPO and plain SAC train on ``cellplan/IRB140ReachFlat-v0`` (one Box observation); SAC with ``--her``
on ``cellplan/IRB140Reach-v0`` (Dict observation, HerReplayBuffer). Writes DIR/model.zip (load with
``PPO.load`` / ``SAC.load``; SAC+HER needs ``SAC.load(path, env=env)``), DIR/config.json (the
arguments and env options), DIR/progress.csv, and TensorBoard logs in DIR/tb when the tensorboard
package is installed (``tensorboard --logdir DIR/tb``). Ctrl-C stops training and saves the model so
far.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cli import fail, write_json  # noqa: E402

DICT_ID = "cellplan/IRB140Reach-v0"
FLAT_ID = "cellplan/IRB140ReachFlat-v0"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one sentence and exit 1, as every cellplan script
        fail(message)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _net(text: str) -> list[int]:
    try:
        sizes = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected layer sizes like '256,256', got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"expected positive layer sizes like '256,256', got {text!r}")
    return sizes


def parse_args(argv=None) -> argparse.Namespace:
    parser = _Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", choices=("ppo", "sac"), required=True)
    parser.add_argument("--her", action="store_true", help="SAC with a HerReplayBuffer on the Dict env")
    parser.add_argument("--scene", default="benchmark", help="'random', a standard scene name, or a scene file")
    parser.add_argument("--family", default="conveyor", help="scene family when --scene random")
    parser.add_argument("--goal", choices=("joint", "position"), default="joint")
    parser.add_argument("--reward", choices=("dense", "sparse"), default="dense")
    parser.add_argument("--steps", type=_positive_int, required=True, help="environment steps to train for")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=_positive_int, default=1, help="parallel envs (default 1)")
    parser.add_argument("--vec", choices=("dummy", "subproc"), default="dummy",
                        help="run the envs in this process (dummy) or one process each (subproc)")
    parser.add_argument("--max-episode-steps", type=_positive_int, default=200)
    parser.add_argument("--net", type=_net, default=[256, 256], help="hidden layer sizes (default 256,256)")
    parser.add_argument("--threads", type=_positive_int, default=1,
                        help="torch threads (default 1: more threads on a busy 2-core machine are slower)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.her and args.algo != "sac":
        fail("--her needs --algo sac (HER relabels an off-policy replay buffer; PPO has none)")
    return args


def _check_scene(args) -> None:
    import scenes

    if args.scene == "random":
        if args.family not in scenes.families():
            fail(f"unknown scene family {args.family!r}; families: {', '.join(scenes.families())}")
        return
    try:
        scenes.load(args.scene)
    except (ValueError, OSError) as exc:
        fail(str(exc))


def _progress_callback(total: int, enabled: bool):
    """SB3's own bar when tqdm and rich are installed, otherwise a plain tqdm bar; (use_sb3_bar, callback)."""
    if not enabled:
        return False, None
    if importlib.util.find_spec("rich") is not None and importlib.util.find_spec("tqdm") is not None:
        return True, None
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class TqdmCallback(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, unit="step", dynamic_ncols=True)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            buffer = self.model.ep_success_buffer
            if buffer and self.n_calls % 200 == 0:
                self.bar.set_postfix(success=f"{sum(buffer) / len(buffer):.2f}", refresh=False)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return False, TqdmCallback()


def main(argv=None) -> int:
    args = parse_args(argv)
    _check_scene(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        fail(f"--out {out} exists and is not a folder")

    import torch
    from stable_baselines3 import PPO, SAC, HerReplayBuffer
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(args.threads)
    env_id = DICT_ID if args.her else FLAT_ID
    env_kwargs = {"scene": args.scene, "family": args.family, "goal": args.goal, "reward": args.reward,
                  "max_episode_steps": args.max_episode_steps}
    try:
        # "envs:" imports the package in every worker, which registers the ids there too.
        venv = make_vec_env(
            "envs:" + env_id, n_envs=args.n_envs, seed=args.seed, env_kwargs=env_kwargs,
            vec_env_cls=SubprocVecEnv if args.vec == "subproc" else DummyVecEnv,
        )
    except (ValueError, RuntimeError) as exc:
        fail(str(exc))

    out.mkdir(parents=True, exist_ok=True)
    formats = ["csv"]
    if importlib.util.find_spec("tensorboard") is not None:
        formats.append("tensorboard")
        print(f"TensorBoard logs in {out / 'tb'} (tensorboard --logdir {out / 'tb'})")
    else:
        print("TensorBoard logs off: the tensorboard package is not installed (pip install tensorboard); "
              f"the training curves go to {out / 'progress.csv'} only")
    logger = configure(str(out / "tb") if "tensorboard" in formats else str(out), formats)
    if "tensorboard" in formats:  # the CSV next to the model either way
        from stable_baselines3.common.logger import CSVOutputFormat

        logger.output_formats = [f for f in logger.output_formats if not isinstance(f, CSVOutputFormat)]
        logger.output_formats.append(CSVOutputFormat(str(out / "progress.csv")))

    policy_kwargs = {"net_arch": list(args.net)}
    if args.algo == "ppo":
        n_steps = max(16, min(2048, args.steps // args.n_envs))
        model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=min(64, n_steps * args.n_envs),
                    policy_kwargs=policy_kwargs, seed=args.seed, verbose=0)
    else:
        extra = {}
        learning_starts = min(1000, max(1, args.steps // 10))
        policy = "MlpPolicy"
        if args.her:
            policy = "MultiInputPolicy"
            # HER samples only from finished episodes; the dense reward reads info (copy_info_dict).
            learning_starts = max(learning_starts, args.max_episode_steps + 1)
            extra = {"replay_buffer_class": HerReplayBuffer,
                     "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future",
                                              "copy_info_dict": args.reward == "dense"}}
        model = SAC(policy, venv, learning_starts=learning_starts, policy_kwargs=policy_kwargs,
                    seed=args.seed, verbose=0, **extra)
    model.set_logger(logger)

    use_sb3_bar, callback = _progress_callback(args.steps, not args.no_progress)
    config = {"args": {k: v for k, v in vars(args).items()}, "env_id": env_id, "env_kwargs": env_kwargs,
              "algo": type(model).__name__, "policy": policy_kwargs}
    started = time.perf_counter()
    interrupted = False
    try:
        model.learn(total_timesteps=args.steps, callback=callback, progress_bar=use_sb3_bar)
    except KeyboardInterrupt:
        interrupted = True
        print(f"\ninterrupted after {model.num_timesteps} steps; saving the model so far")
    seconds = time.perf_counter() - started
    tmp = out / "model.tmp.zip"
    model.save(str(tmp))
    os.replace(tmp, out / "model.zip")
    successes = list(model.ep_success_buffer)
    config["result"] = {"steps": int(model.num_timesteps), "seconds": seconds, "interrupted": interrupted,
                        "recent_success_rate": (sum(successes) / len(successes)) if successes else None,
                        "recent_episodes": len(successes)}
    write_json(str(out / "config.json"), config)
    venv.close()
    rate = config["result"]["recent_success_rate"]
    print(f"trained {type(model).__name__}{' + HER' if args.her else ''} for {model.num_timesteps} steps in "
          f"{seconds:.1f} s ({model.num_timesteps / max(seconds, 1e-9):.0f} steps/s); success rate over the last "
          f"{len(successes)} episodes: {'n/a' if rate is None else f'{rate:.2f}'}; wrote {out / 'model.zip'}")
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
