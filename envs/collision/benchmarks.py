"""Measurements behind ``scripts/bench_world.py``: collision checks per second of both backends and
memory growth.

Timings are wall-clock on one core; they belong in benchmark output, never in tests.
"""

from __future__ import annotations

import math
import os
import platform
import time

import numpy as np

import scenes
from envs.robot import Robot
from envs.collision.bullet.world import World


def rss_mb() -> float:
    """Resident memory of this process (MB)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:  # not Linux: peak instead of current
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def machine_info() -> dict:
    """What the numbers were measured on."""
    return {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
    }


def bench_world_memory(worlds: int = 1000, warmup: int = 100, robot: Robot | None = None) -> dict:
    """Build ``worlds`` random worlds one after another (a new ``World`` each, closed after use) and
    report the memory growth after the first ``warmup`` (allocator pools settle by then)."""
    robot = robot or Robot.load()
    families = scenes.families()
    warmup = min(warmup, worlds // 2)
    start = time.perf_counter()
    base = rss_mb()
    for i in range(worlds):
        with World(robot, scenes.random_scene(families[i % len(families)], i)) as world:
            world.is_valid(robot.home)
        if i + 1 == warmup:
            base = rss_mb()
    elapsed = time.perf_counter() - start
    return {
        "worlds": worlds,
        "warmup": warmup,
        "ms_per_world": 1e3 * elapsed / worlds,
        "rss_mb": rss_mb(),
        "growth_mb": rss_mb() - base,
    }


def _rate(fn, count: int, repeat: int = 3, clock=time.process_time) -> float:
    """Best of ``repeat`` timings of ``fn()``, as ``count`` items per second. The default clock is this
    process's CPU time, so that other programs on a shared machine do not slow the numbers down
    (single-threaded work only; multi-threaded batches are timed by the wall clock)."""
    best = math.inf
    for _ in range(repeat):
        start = clock()
        fn()
        best = min(best, clock() - start)
    return count / best


def edge_pairs(checker, n: int, length: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` motions between valid configurations: a uniformly random valid start and an end
    ``length`` rad away (joint-space Euclidean) in a random direction, kept inside the limits."""
    robot = checker.robot
    rng = np.random.default_rng(seed)
    starts = np.empty((0, robot.dof))
    while len(starts) < n:
        Q = rng.uniform(robot.lower, robot.upper, size=(4 * n, robot.dof))
        starts = np.concatenate([starts, Q[checker.is_valid_batch(Q)]])
    starts = starts[:n]
    step = rng.normal(size=starts.shape)
    step *= length / np.linalg.norm(step, axis=1, keepdims=True)
    return starts, np.clip(starts + step, robot.lower, robot.upper)


def bench_backends(singles: int = 20000, batch: int = 1000, motions: int = 500, edge: float = 0.5,
                   seed: int = 0, robot: Robot | None = None) -> list[dict]:
    """Both collision backends side by side in each standard scene, on the same inputs: single
    ``is_valid`` calls on ``singles`` uniformly random configurations, ``is_valid_batch`` over them in
    batches of ``batch`` (the fast backend on one thread) and in one batch of all of them (the fast
    backend on one thread and on every numba thread), and ``motion_valid`` (default resolution) on
    ``motions`` edges of ``edge`` rad between valid configurations. Rates per second of CPU time
    (``_rate``), except the all-threads batch (wall clock). Also counts the configurations and motions
    the two answer differently."""
    import numba

    from envs.collision.fast import FastChecker

    robot = robot or Robot.load()
    Q = np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(singles, robot.dof))
    chunks = [Q[i:i + batch] for i in range(0, singles, batch)]
    threads = numba.config.NUMBA_NUM_THREADS
    rows = []
    for name in scenes.names():
        scene = scenes.load(name)
        with World(robot, scene) as world, FastChecker(robot, scene) as fast:
            parallel = FastChecker(robot, scene, threads=threads)
            a, b = edge_pairs(fast, motions, edge, seed + 1)
            answers = {}
            for label, checker in (("bullet", world), ("fast", fast)):
                checker.is_valid(Q[0])  # warm-up (compiles the fast kernels on a first run)
                checker.is_valid_batch(Q[:2])
                checker.motion_valid(a[0], b[0])
                repeat = 1 if label == "bullet" else 3
                row = {"scene": name, "backend": label}
                row["single_per_s"] = _rate(lambda: [checker.is_valid(q) for q in Q], singles, repeat)
                row["batch_per_s"] = _rate(lambda: [checker.is_valid_batch(c) for c in chunks], singles, repeat)
                if label == "fast":
                    row["big_batch_per_s"] = _rate(lambda: checker.is_valid_batch(Q), singles)
                    parallel.is_valid_batch(Q)
                    row["big_batch_per_s_threads"] = _rate(lambda: parallel.is_valid_batch(Q), singles,
                                                           clock=time.perf_counter)
                    row["threads"] = threads
                c0 = checker.checks
                verdicts = [checker.motion_valid(x, y) for x, y in zip(a, b)]
                row["states_per_motion"] = (checker.checks - c0) / motions
                row["motions_per_s"] = _rate(lambda: [checker.motion_valid(x, y) for x, y in zip(a, b)], motions, repeat)
                answers[label] = (checker.is_valid_batch(Q), np.array(verdicts))
                row["valid_fraction"] = float(np.mean(answers[label][0]))
                row["motions_valid"] = float(np.mean(verdicts))
                rows.append(row)
            rows[-1]["disagree_configs"] = int(np.sum(answers["bullet"][0] != answers["fast"][0]))
            rows[-1]["disagree_motions"] = int(np.sum(answers["bullet"][1] != answers["fast"][1]))
    return rows
