"""Train an RL policy (SAC or TQC, with HER for the goal-conditioned Dict envs, or PPO) on a cellplan
reach env, with periodic deterministic evaluation, a learning curve and the best model kept.

    python scripts/train_policy.py --algo tqc --her --env-id cellplan/IRB140Reach-v1 --steps 20000 --out models/tqc
    python scripts/train_policy.py --algo sac --her --preset obstacles --steps 60000 --out models/obstacles
    python scripts/train_policy.py --algo ppo --env-id cellplan/IRB140ReachFlat-v1 --steps 200000 --out models/ppo

``--env-kw key=value`` sets any env constructor argument (numbers, true/false/none and strings are
understood; repeat it). Without ``--env-id`` or ``--preset``: ``cellplan/IRB140Reach-v0`` with ``--her``,
``cellplan/IRB140ReachFlat-v0`` without (``--scene``, ``--family``, ``--goal``, ``--reward`` set those).
Writes DIR/model.zip, DIR/best_model.zip, DIR/config.json, DIR/evaluations.csv,
DIR/learning_curve.png, DIR/progress.csv and TensorBoard logs in DIR/tb (``tensorboard --logdir
DIR/tb``). Ctrl-C stops training and saves the model so far. The training itself is
``learning.training.train``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cellplan.common import fail, out_dir_or_fail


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


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _net(text: str) -> list[int]:
    try:
        sizes = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected layer sizes like '256,256', got {text!r}") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"expected positive layer sizes like '256,256', got {text!r}")
    return sizes


def _radii(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected goal radii in metres like '0.15,0.3,0.6', got {text!r}") from None
    if not values or min(values) <= 0:
        raise argparse.ArgumentTypeError(f"expected positive goal radii like '0.15,0.3,0.6', got {text!r}")
    return values


def env_kw(text: str) -> tuple[str, object]:
    """``key=value`` with the value read as a number, true/false, none, or else a string."""
    key, sep, raw = text.partition("=")
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected key=value (an env argument), got {text!r}")
    lowered = raw.strip().lower()
    if lowered in ("true", "false"):
        return key, lowered == "true"
    if lowered in ("none", "null"):
        return key, None
    for kind in (int, float):
        try:
            return key, kind(raw)
        except ValueError:
            pass
    return key, raw


def parse_args(argv=None) -> argparse.Namespace:
    parser = _Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algo", choices=("ppo", "sac", "tqc"), required=True)
    parser.add_argument("--her", action="store_true", help="HER replay buffer (SAC, TQC) on a Dict env")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--env-id", help="a registered id, e.g. cellplan/IRB140Reach-v1")
    which.add_argument("--preset", help="a preset (its Flat twin with --algo ppo): " + ", ".join(_preset_names()))
    parser.add_argument("--env-kw", type=env_kw, action="append", default=[], metavar="KEY=VALUE",
                        help="an env constructor argument (repeat); e.g. --env-kw goal_radius=0.3")
    parser.add_argument("--scene", help="shorthand for --env-kw scene=...: 'random', a scene name or file")
    parser.add_argument("--family", help="shorthand for --env-kw family=... (with --scene random)")
    parser.add_argument("--goal", choices=("joint", "position"), help="shorthand for --env-kw goal=...")
    parser.add_argument("--reward", choices=("dense", "sparse"), help="shorthand for --env-kw reward=...")
    parser.add_argument("--steps", type=_positive_int, required=True, help="environment steps to train for")
    parser.add_argument("--max-minutes", type=_positive_float, help="stop after this much wall-clock time (the model so far is saved)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=_positive_int, default=1, help="parallel envs (default 1)")
    parser.add_argument("--vec", choices=("dummy", "subproc", "batched"), default="dummy",
                        help="run the envs in this process (dummy), one process each (subproc), or as one "
                             "compiled batch on the fast backend (batched: fixed-scene ids)")
    parser.add_argument("--max-episode-steps", type=_positive_int, help="episode length (default: the id's)")
    parser.add_argument("--net", type=_net, help="hidden layer sizes (default 64,64 for SAC/TQC, 256,256 for PPO)")
    parser.add_argument("--eval-every", type=_positive_int, help="evaluate every N steps (default: steps / 10, at least 1000) and at the end")
    parser.add_argument("--eval-episodes", type=_positive_int, default=50, help="episodes per evaluation (default 50)")
    parser.add_argument("--curriculum", type=_radii, default=[],
                        help="goal radii (m) to grow through as evaluated success reaches --curriculum-threshold")
    parser.add_argument("--curriculum-threshold", type=float, default=0.8)
    parser.add_argument("--hp", type=env_kw, action="append", default=[], metavar="KEY=VALUE",
                        help="an algorithm hyperparameter over the defaults (repeat); e.g. --hp learning_rate=0.001 "
                             "--hp n_steps=32 --hp log_std_init=-1")
    parser.add_argument("--threads", type=_positive_int, default=1,
                        help="torch threads (default 1: more threads on a busy 2-core machine are slower)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.her and args.algo == "ppo":
        fail("--her needs --algo sac or tqc (HER relabels an off-policy replay buffer; PPO has none)")
    return args


def _preset_names() -> list[str]:
    from envs.gym.registration import PRESETS

    return list(PRESETS)


def settings_from(args: argparse.Namespace):
    from envs.gym.registration import PRESETS
    from learning.training import TrainSettings

    env_id = args.env_id
    if args.preset is not None:
        if args.preset not in PRESETS:
            fail(f"unknown preset {args.preset!r}; presets: {', '.join(PRESETS)}")
        env_id = PRESETS[args.preset][0]
        if args.algo == "ppo":  # PPO has no HER: the preset's flat twin (one Box), where there is one
            env_id = _flat_twin(env_id)
    kwargs = dict(args.env_kw)
    for name in ("scene", "family", "goal", "reward"):
        if getattr(args, name) is not None:
            kwargs[name] = getattr(args, name)
    steps = args.steps
    return TrainSettings(
        algo=args.algo, steps=steps, her=args.her, env_id=env_id, env_kwargs=kwargs,
        max_episode_steps=args.max_episode_steps, seed=args.seed, n_envs=args.n_envs, vec=args.vec,
        net=tuple(args.net) if args.net else None, threads=args.threads,
        eval_every=args.eval_every or max(1000, steps // 10), eval_episodes=args.eval_episodes,
        curriculum=tuple(args.curriculum), curriculum_threshold=args.curriculum_threshold,
        max_seconds=None if args.max_minutes is None else 60.0 * args.max_minutes, hyperparameters=dict(args.hp),
    )


def _flat_twin(env_id: str) -> str:
    """The Flat id of a Dict id ("cellplan/IRB140ReachAnywhere-v2" -> "cellplan/IRB140ReachAnywhereFlat-v2")
    when it is registered; else the id itself (its Dict observations are then refused with one sentence)."""
    from envs.gym.registration import ENV_IDS

    name, _, version = env_id.rpartition("-")
    flat = f"{name}Flat-{version}"
    return flat if flat in ENV_IDS else env_id


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        fail(f"--out {out} exists and is not a folder")
    out_dir_or_fail(args.out, "--out")
    from learning.training import TrainingError, train

    settings = settings_from(args)
    try:
        config = train(settings, out, progress_bar=not args.no_progress and _has_rich())
    except TrainingError as exc:
        fail(str(exc))
    result = config["result"]
    final = result["final_evaluation"]
    if final:
        best = "" if result["best_success"] is None else f" (best {result['best_success']:.2f})"
        evaluated = f"evaluated success {final['success']:.2f}{best} over {final.get('episodes', 0)} episodes"
    else:  # interrupted before the first evaluation
        evaluated = "not evaluated yet"
    written = [p for p in (out / "model.zip", out / "learning_curve.png") if p.is_file()]
    stopped = " (stopped at --max-minutes)" if result.get("stopped_at_time") else ""
    print(f"{'interrupted: ' if result['interrupted'] else ''}trained {config['algo']}"
          f"{' + HER' if config['her'] else ''} on {config['env_id']} for {result['steps']} steps in "
          f"{result['seconds']:.1f} s{stopped} ({result['steps_per_s']:.0f} steps/s); {evaluated}; wrote "
          + ", ".join(map(str, written)))
    return 130 if result["interrupted"] else 0


def _has_rich() -> bool:
    import importlib.util

    return importlib.util.find_spec("rich") is not None and importlib.util.find_spec("tqdm") is not None

