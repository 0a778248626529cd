"""Speed and memory of the Gymnasium reach env: kinematic steps per second, reset time with a new
random scene, memory growth over many random-scene resets and over many new random worlds. Prints a
table and writes JSON.

    cellplan bench-env [--steps 20000] [--resets 10000] [--worlds 1000] [--out out/bench_env.json]
        [--matrix-steps 3000] [--before DIR] [--num-envs 1,16,64,256,512,1024] [--batched-steps 200]

Targets: >= 5,000 kinematic steps/s on one core; reset with a new random scene < 10 ms; < 20 MB memory
growth over 10,000 random-scene resets and over 1,000 new random worlds; the v1 step (Cartesian
action) >= 10,000 per CPU second with the PyBullet checker (issue 22). Wall-clock numbers on a
shared machine are noisy: CPU time (process_time) is given beside them.

The step matrix (v0 and v1, ``backend="bullet"`` and ``"fast"``, through ``gym.make`` as a user would
call it, resets included) runs in fresh processes; ``--before DIR`` runs the same code against another
checkout (e.g. a worktree of an older commit, ``git worktree add --detach /tmp/before e8ce49d``) in the
same run, interleaved, and compares the rollouts' refused steps and final configurations (the checker's
answers must not change). The batched env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``)
is timed over N sub-envs, random actions, autoresets included: aggregate env steps per CPU second on
one core (target >= 200,000 at N = 256-1024).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cellplan.common import Parser, fail, out_json_or_fail, write_json

import gymnasium as gym

import envs  # registers the ids
import scenes
from envs.collision.benchmarks import bench_world_memory, machine_info, rss_mb

TARGET_STEPS_PER_S = 5000
TARGET_RESET_MS = 10.0
TARGET_GROWTH_MB = 20.0
TARGET_V1_STEPS_PER_CPU_S = 10000
TARGET_BATCHED_STEPS_PER_S = 200000
BATCHED_IDS = ("cellplan/IRB140Reach-v1", "cellplan/IRB140ReachObstacles-v1")
MATRIX_IDS = ("cellplan/IRB140Reach-v0", "cellplan/IRB140Reach-v1", "cellplan/IRB140ReachObstacles-v1")
MATRIX_BACKENDS = ("bullet", "fast")

#: One cell of the step matrix, run in a fresh process against the checkout on PYTHONPATH: random
#: actions through gym.make (resets on termination or truncation), steps per CPU second, and what the
#: rollout's checker said (refused steps, a digest of the configurations visited).
_MATRIX_CELL = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
import numpy as np, gymnasium as gym, envs
env_id, backend, steps, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
env = gym.make(env_id, backend=backend)
actions = np.random.default_rng(seed).uniform(-1, 1, (steps,) + env.action_space.shape).astype(np.float32)
env.reset(seed=seed)
for a in actions[:200]:
    if any(env.step(a)[2:4]):
        env.reset()
env.reset(seed=seed)
refused, visited = 0, 0.0
cpu, wall = time.process_time(), time.perf_counter()
for a in actions:
    _, _, terminated, truncated, info = env.step(a)
    refused += info["refused"]
    visited += float(env.unwrapped.configuration.sum())
    if terminated or truncated:
        env.reset()
cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
print(json.dumps({"steps_per_cpu_s": steps / cpu, "steps_per_s": steps / wall, "refused": refused,
                  "visited": visited, "module": envs.__file__}))
"""


def bench_steps(steps: int, seed: int, **kw) -> dict:
    """Random actions in the unwrapped env and in the one ``gym.make`` gives (checker, order, TimeLimit)."""
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 6)).astype(np.float32)
    out = {"steps": steps, "options": kw}
    for label, env in (("unwrapped", envs.ArmReachEnv(**kw)), ("gym_make", gym.make("cellplan/IRB140Reach-v0", **kw))):
        env.reset(seed=seed)
        refused = 0
        wall, cpu = time.perf_counter(), time.process_time()
        for a in actions:
            _, _, terminated, truncated, info = env.step(a)
            refused += info["refused"]
            if terminated or truncated:
                env.reset()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        out[label] = {"steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu, "refused_fraction": refused / steps}
        env.close()
    return out


def _matrix_cell(root: Path, env_id: str, backend: str, steps: int, seed: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", _MATRIX_CELL, env_id, backend, str(steps), str(seed)],
                         capture_output=True, text=True, env=env, cwd=str(root))
    if out.returncode != 0:
        fail(f"the step matrix failed in {root} for {env_id} {backend}: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_step_matrix(steps: int, seed: int, before: Path | None, rounds: int = 2) -> list[dict]:
    """Steps per CPU second of v0/v1 x bullet/fast (the best of ``rounds`` fresh processes, the
    checkouts interleaved), and whether the before checkout's rollouts saw the same checker answers."""
    roots = {"after": Path(__file__).resolve().parents[1]}
    if before is not None:
        roots = {"before": before.resolve(), **roots}
    rows = []
    for env_id in MATRIX_IDS:
        for backend in MATRIX_BACKENDS:
            row = {"env_id": env_id, "backend": backend, "steps": steps}
            for _ in range(rounds):
                for label, root in roots.items():
                    cell = _matrix_cell(root, env_id, backend, steps, seed)
                    if not cell["module"].startswith(str(root)):
                        fail(f"the {label} run imported envs from {cell['module']}, not from {root}")
                    best = row.get(label)
                    if best is None or cell["steps_per_cpu_s"] > best["steps_per_cpu_s"]:
                        row[label] = cell
            if before is not None:
                b, a = row["before"], row["after"]
                row["speedup"] = a["steps_per_cpu_s"] / b["steps_per_cpu_s"]
                row["same_answers"] = b["refused"] == a["refused"] and abs(b["visited"] - a["visited"]) < 1e-6 * steps
            rows.append(row)
    return rows


def print_step_matrix(rows: list[dict]) -> None:
    before = "before" in rows[0]
    head = f"{'env.step (gym.make, resets incl.)':<40}{'after /CPU s':>13}"
    if before:
        head += f"{'before /CPU s':>14}{'speedup':>9}{'same answers':>14}"
    print(head + f"{'refused':>9}")
    for row in rows:
        line = f"{row['env_id'].split('/')[1] + ', ' + row['backend']:<40}{row['after']['steps_per_cpu_s']:>13,.0f}"
        if before:
            line += (f"{row['before']['steps_per_cpu_s']:>14,.0f}{row['speedup']:>8.1f}x"
                     f"{'yes' if row['same_answers'] else 'NO':>14}")
        print(line + f"{row['after']['refused'] / row['steps']:>9.2f}")
    print(f"target: v1 with the PyBullet checker >= {TARGET_V1_STEPS_PER_CPU_S:,} steps per CPU second\n")


def bench_batched(sizes: list[int], steps: int, seed: int, rounds: int = 2) -> list[dict]:
    """Aggregate env steps per CPU second of the batched env for each N (random actions, autoresets
    and their problem draws included), per id; the best of ``rounds`` runs (a shared machine's load
    only ever slows a run down)."""
    rows = []
    for env_id in BATCHED_IDS:
        for n in sizes:
            rows.append(max((_batched_run(env_id, n, steps, seed) for _ in range(rounds)),
                            key=lambda row: row["env_steps_per_cpu_s"]))
    return rows


def _batched_run(env_id: str, n: int, steps: int, seed: int) -> dict:
    """One timed run of the batched env: N sub-envs, ``steps`` batch steps of random actions."""
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps + 5, n) + venv.single_action_space.shape)
    venv.reset(seed=seed)
    for a in actions[:5]:
        venv.step(a)
    ends = refused = 0
    cpu, wall = time.process_time(), time.perf_counter()
    for a in actions[5:]:
        _, _, terminated, truncated, info = venv.step(a)
        ends += int(np.count_nonzero(terminated | truncated))
        refused += int(np.count_nonzero(info["refused"]))
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    venv.close()
    return {"env_id": env_id, "num_envs": n, "batch_steps": steps, "env_steps_per_cpu_s": n * steps / cpu,
            "env_steps_per_s": n * steps / wall, "episodes_ended": ends, "refused_fraction": refused / (n * steps)}


def print_batched(rows: list[dict]) -> None:
    print(f"{'batched env (make_vec, one core)':<40}{'N':>6}{'env steps /CPU s':>18}{'per s':>11}{'ended':>8}{'refused':>9}")
    for row in rows:
        print(f"{row['env_id'].split('/')[1]:<40}{row['num_envs']:>6}{row['env_steps_per_cpu_s']:>18,.0f}"
              f"{row['env_steps_per_s']:>11,.0f}{row['episodes_ended']:>8}{row['refused_fraction']:>9.2f}")
    print(f"target: >= {TARGET_BATCHED_STEPS_PER_S:,} env steps/s at N = 256-1024\n")


def bench_resets(resets: int, seed: int) -> list[dict]:
    """Resets with a new random scene, per family, split into scene generation, World.set_scene and
    the rest (drawing start and goal, encoding the scene)."""
    rows = []
    for family in scenes.families():
        env = envs.ArmReachEnv(scene="random", family=family)
        gen, swap = [], []
        real_generate, real_set = scenes.random_scene, env.world.set_scene

        def generate(*a, **k):
            t = time.perf_counter()
            scene = real_generate(*a, **k)
            gen.append(time.perf_counter() - t)
            return scene

        def set_scene(scene):
            t = time.perf_counter()
            real_set(scene)
            swap.append(time.perf_counter() - t)

        scenes.random_scene, env.world.set_scene = generate, set_scene
        try:
            env.reset(seed=seed)
            gen.clear(), swap.clear()
            wall, fallbacks = [], 0
            cpu = time.process_time()
            for i in range(resets):
                t = time.perf_counter()
                _, info = env.reset(seed=seed + 1 + i)
                wall.append(time.perf_counter() - t)
                fallbacks += bool(info["fallback"])
            cpu = time.process_time() - cpu
        finally:
            scenes.random_scene = real_generate
            env.close()
        wall_ms = 1e3 * np.array(wall)
        rows.append({
            "family": family,
            "resets": resets,
            "mean_ms": float(wall_ms.mean()),
            "median_ms": float(np.median(wall_ms)),
            "p95_ms": float(np.percentile(wall_ms, 95)),
            "cpu_mean_ms": 1e3 * cpu / resets,
            "scene_generation_ms": 1e3 * float(np.mean(gen)),
            "set_scene_ms": 1e3 * float(np.mean(swap)),
            "problem_ms": float(wall_ms.mean()) - 1e3 * float(np.mean(gen)) - 1e3 * float(np.mean(swap)),
            "fallback_fraction": fallbacks / resets,
        })
    return rows


def bench_reset_memory(resets: int, warmup: int = 200) -> dict:
    """Memory growth over ``resets`` resets of one env with a new random scene each (families in turn)."""
    families = scenes.families()
    env = envs.ArmReachEnv(scene="random", family=families[0])
    for i in range(warmup):
        env.cells.family = families[i % len(families)]
        env.reset(seed=i)
    base = rss_mb()
    start = time.perf_counter()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a fallback warning is not what is measured here
        for i in range(resets):
            env.cells.family = families[i % len(families)]
            env.reset(seed=warmup + i)
    elapsed = time.perf_counter() - start
    growth = rss_mb() - base
    rebuilds = env.world.rebuilds
    env.close()
    return {"resets": resets, "warmup": warmup, "ms_per_reset": 1e3 * elapsed / resets, "growth_mb": growth,
            "world_rebuilds": rebuilds}


def main(argv: list[str] | None = None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="kinematic steps to time")
    parser.add_argument("--timing-resets", type=int, default=300, help="timed resets per scene family")
    parser.add_argument("--resets", type=int, default=10000, help="random-scene resets for the memory check")
    parser.add_argument("--worlds", type=int, default=1000, help="new random worlds for the memory check")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--matrix-steps", type=int, default=3000, help="steps per cell of the v0/v1 x backend matrix")
    parser.add_argument("--before", type=Path, default=None,
                        help="another checkout to time the step matrix against (e.g. a worktree of e8ce49d)")
    parser.add_argument("--matrix-only", action="store_true", help="time the step matrix (and the batched env) only")
    parser.add_argument("--num-envs", default="1,16,64,256,512,1024", help="comma-separated N for the batched env")
    parser.add_argument("--batched-steps", type=int, default=200, help="batch steps timed per N")
    parser.add_argument("--out", default="out/bench_env.json", help="JSON file to write")
    args = parser.parse_args(argv)
    out_json_or_fail(args.out, "--out")
    if args.steps < 1 or args.timing_resets < 1 or args.resets < 1 or args.worlds < 2 or args.matrix_steps < 1:
        fail("--steps, --timing-resets, --resets and --matrix-steps must be at least 1, and --worlds at least 2")
    try:
        sizes = [int(v) for v in args.num_envs.split(",")]
    except ValueError:
        fail(f"--num-envs {args.num_envs!r}: give comma-separated positive integers, e.g. 1,16,256")
    if min(sizes) < 1 or args.batched_steps < 1:
        fail(f"--num-envs ({args.num_envs}) and --batched-steps ({args.batched_steps}) must be positive")
    if args.before is not None and not (args.before / "envs" / "__init__.py").is_file():
        fail(f"--before {args.before}: not a cellplan checkout (no envs/__init__.py there)")

    matrix = bench_step_matrix(args.matrix_steps, args.seed, args.before)
    print_step_matrix(matrix)
    v1_bullet = next(r for r in matrix if r["env_id"].endswith("Reach-v1") and r["backend"] == "bullet")
    batched = bench_batched(sizes, args.batched_steps, args.seed)
    print_batched(batched)
    at_scale = [r["env_steps_per_cpu_s"] for r in batched if 256 <= r["num_envs"] <= 1024]
    batched_met = bool(at_scale) and max(at_scale) >= TARGET_BATCHED_STEPS_PER_S
    if args.matrix_only:
        met = {"v1_steps_per_cpu_s": v1_bullet["after"]["steps_per_cpu_s"] >= TARGET_V1_STEPS_PER_CPU_S,
               "batched_steps_per_s": batched_met}
        write_json(args.out, {"machine": machine_info(), "step_matrix": matrix, "batched": batched, "met": met})
        print(f"wrote {args.out}")
        return 0

    import warnings

    warnings.filterwarnings("ignore", message=".*no start-goal pair.*")  # counted as fallback_fraction

    kin = bench_steps(args.steps, args.seed)
    dyn = bench_steps(max(1, args.steps // 20), args.seed, dynamic=True)
    print(f"{'env.step':<34}{'steps/s':>10}{'per CPU s':>11}{'refused':>9}")
    for label, res in (("kinematic, unwrapped", kin["unwrapped"]), ("kinematic, gym.make wrappers", kin["gym_make"]),
                       ("dynamic, unwrapped", dyn["unwrapped"])):
        print(f"{label:<34}{res['steps_per_s']:>10,.0f}{res['steps_per_cpu_s']:>11,.0f}{res['refused_fraction']:>9.2f}")
    print(f"target: >= {TARGET_STEPS_PER_S:,} kinematic steps/s\n")

    resets = bench_resets(args.timing_resets, args.seed)
    print(f"{'reset, new random scene':<24}{'mean ms':>9}{'median':>8}{'p95':>8}{'CPU ms':>8}"
          f"{'scene':>7}{'world':>7}{'s+g':>7}{'fallback':>9}")
    for row in resets:
        print(f"{row['family']:<24}{row['mean_ms']:>9.2f}{row['median_ms']:>8.2f}{row['p95_ms']:>8.2f}"
              f"{row['cpu_mean_ms']:>8.2f}{row['scene_generation_ms']:>7.2f}{row['set_scene_ms']:>7.2f}"
              f"{row['problem_ms']:>7.2f}{row['fallback_fraction']:>9.3f}")
    print("(scene: scenes.random_scene; world: World.set_scene; s+g: drawing start and goal, encoding)")
    print(f"target: < {TARGET_RESET_MS:g} ms\n")

    memory = bench_reset_memory(args.resets)
    print(f"{memory['resets']} random-scene resets: {memory['ms_per_reset']:.1f} ms each, memory growth "
          f"{memory['growth_mb']:+.1f} MB after {memory['warmup']} warm-up resets ({memory['world_rebuilds']} "
          f"simulation rebuilds; target: under {TARGET_GROWTH_MB:g} MB)")
    worlds = bench_world_memory(args.worlds)
    print(f"{worlds['worlds']} new random worlds: {worlds['ms_per_world']:.1f} ms each, memory growth "
          f"{worlds['growth_mb']:+.1f} MB after the first {worlds['warmup']} (target: under {TARGET_GROWTH_MB:g} MB)")

    mean_reset = float(np.mean([r["mean_ms"] for r in resets]))
    verdict = {
        "steps_per_s": kin["unwrapped"]["steps_per_s"] >= TARGET_STEPS_PER_S,
        "reset_ms": mean_reset < TARGET_RESET_MS,
        "reset_memory": memory["growth_mb"] < TARGET_GROWTH_MB,
        "world_memory": worlds["growth_mb"] < TARGET_GROWTH_MB,
        "v1_steps_per_cpu_s": v1_bullet["after"]["steps_per_cpu_s"] >= TARGET_V1_STEPS_PER_CPU_S,
        "batched_steps_per_s": batched_met,
    }
    print("\n" + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in verdict.items()))
    write_json(args.out, {
        "machine": machine_info(),
        "targets": {"steps_per_s": TARGET_STEPS_PER_S, "reset_ms": TARGET_RESET_MS, "growth_mb": TARGET_GROWTH_MB},
        "steps": {"kinematic": kin, "dynamic": dyn},
        "resets": resets,
        "mean_reset_ms": mean_reset,
        "reset_memory": memory,
        "world_memory": worlds,
        "step_matrix": matrix,
        "batched": batched,
        "met": verdict,
    })
    print(f"wrote {args.out}")
    return 0

