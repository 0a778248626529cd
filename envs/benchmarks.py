"""Measurements behind ``scripts/bench_world.py``: collision checks per second and memory growth.

Timings are wall-clock on one core; they belong in benchmark output, never in tests.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

import scenes
from envs.robot import Robot
from envs.world import World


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


def bench_checks(n: int = 20000, seed: int = 0, robot: Robot | None = None) -> list[dict]:
    """``is_valid`` on ``n`` uniformly random configurations in each standard scene."""
    robot = robot or Robot.load()
    q = np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(n, robot.dof))
    rows = []
    for name in scenes.names():
        with World(robot, scenes.load(name)) as world:
            world.is_valid(q[0])  # warm-up
            start = time.perf_counter()
            valid = sum(world.is_valid(row) for row in q)
            elapsed = time.perf_counter() - start
        rows.append({
            "scene": name,
            "checks": n,
            "seconds": elapsed,
            "checks_per_s": n / elapsed,
            "us_per_check": 1e6 * elapsed / n,
            "valid_fraction": valid / n,
        })
    return rows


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
