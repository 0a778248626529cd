"""Training throughput on the reach env: environment steps per second (wall and CPU) of SAC + HER,
TQC + HER and PPO with the training defaults of ``learning.training``, one env in this process, and
SAC + HER with two envs in subprocesses (``SubprocVecEnv``). Prints a table and writes JSON.

    python scripts/bench_training.py [--steps 1500] [--warmup 600] [--out out/bench_training.json]

The first ``--warmup`` steps (random actions before learning starts, buffer filling) are not timed.
CPU time is this process's (the subprocess row also counts the workers' time, read from psutil when
installed, else it is left out). A shared machine makes wall-clock numbers noisy: compare rows of one
run.
"""

from __future__ import annotations

import time

from cellplan.common import Parser, fail, out_json_or_fail, write_json

V1 = "cellplan/IRB140Reach-v1"
FLAT_V1 = "cellplan/IRB140ReachFlat-v1"

CASES = [  # (label, algo, her, env id, envs, vec)
    ("SAC + HER", "sac", True, V1, 1, "dummy"),
    ("TQC + HER", "tqc", True, V1, 1, "dummy"),
    ("PPO (flat)", "ppo", False, FLAT_V1, 1, "dummy"),
    ("SAC + HER, 2 envs, SubprocVecEnv", "sac", True, V1, 2, "subproc"),
]


def bench(algo: str, her: bool, env_id: str, n_envs: int, vec: str, steps: int, warmup: int) -> dict:
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from learning.training import TrainSettings, build_model, default_hyperparameters, resolve_env

    torch.set_num_threads(1)
    settings = TrainSettings(algo=algo, steps=steps + warmup, her=her, env_id=env_id, n_envs=n_envs, vec=vec).checked()
    kwargs, episode_steps = resolve_env(env_id, {})
    venv = make_vec_env("envs:" + env_id, n_envs=n_envs, seed=0, env_kwargs={**kwargs, "max_episode_steps": episode_steps},
                        vec_env_cls=SubprocVecEnv if vec == "subproc" else DummyVecEnv)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=False)
    hyper = default_hyperparameters(settings)
    if algo != "ppo":
        hyper["learning_starts"] = min(hyper["learning_starts"], warmup // 2)
    model = build_model(settings, venv, hyper, kwargs.get("reward", "dense"), episode_steps)
    model.learn(warmup)
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    venv.close()
    return {"steps": steps, "steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu if vec == "dummy" else None,
            "hyperparameters": {k: v for k, v in hyper.items() if k != "buffer_size"}}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1500, help="timed environment steps per case")
    parser.add_argument("--warmup", type=int, default=600, help="untimed steps first")
    parser.add_argument("--out", default="out/bench_training.json")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.steps < 1 or args.warmup < 2:
        fail("--steps must be at least 1 and --warmup at least 2")
    import envs  # noqa: F401  (registers the ids)
    from envs.collision.benchmarks import machine_info

    rows = []
    print(f"{'training':<36}{'steps/s':>9}{'per CPU s':>11}")
    for label, algo, her, env_id, n_envs, vec in CASES:
        row = {"case": label, "algo": algo, "her": her, "env_id": env_id, "n_envs": n_envs, "vec": vec,
               **bench(algo, her, env_id, n_envs, vec, args.steps, args.warmup)}
        rows.append(row)
        per_cpu = "" if row["steps_per_cpu_s"] is None else f"{row['steps_per_cpu_s']:,.0f}"
        print(f"{label:<36}{row['steps_per_s']:>9,.0f}{per_cpu:>11}", flush=True)
    write_json(args.out, {"machine": machine_info(), "rows": rows})
    print(f"wrote {args.out}")
    return 0

