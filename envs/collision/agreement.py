"""Agreement of the two collision backends (PyBullet ``World`` and the compiled ``FastChecker``) on
the same configurations, behind ``scripts/check_agreement.py`` and the agreement tests.

A configuration is a *miss* when the fast backend calls it valid and PyBullet does not (how deep
PyBullet's deepest contact is decides whether it matters: PyBullet's own contact threshold is 1 mm),
and a *false alarm* when the fast backend calls it invalid and PyBullet valid (then the fast
backend's own deepest penetration says how marginal it was).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import scenes
from envs.collision.fast import FastChecker
from envs.robot import Robot
from envs.collision.bullet.world import World

#: PyBullet penetration (m) beyond which a fast-valid configuration is a real miss.
MISS_DEPTH = 1e-3


@dataclass
class Agreement:
    """Counts over ``configs`` configurations of one or more scenes. ``miss_depths`` (m): PyBullet's
    deepest penetration at each miss; ``false_alarm_depths`` (m): the fast backend's deepest
    penetration at each false alarm; ``rows``: one dict per scene."""

    configs: int = 0
    both_valid: int = 0
    both_invalid: int = 0
    miss_depths: list[float] = field(default_factory=list)
    false_alarm_depths: list[float] = field(default_factory=list)
    rows: list[dict] = field(default_factory=list)

    @property
    def misses(self) -> int:
        return len(self.miss_depths)

    @property
    def deep_misses(self) -> int:
        """Misses where PyBullet penetrates deeper than ``MISS_DEPTH``: must be zero."""
        return int(sum(d > MISS_DEPTH for d in self.miss_depths))

    @property
    def false_alarms(self) -> int:
        return len(self.false_alarm_depths)

    @property
    def false_alarm_share(self) -> float:
        """False alarms per configuration PyBullet calls valid."""
        valid = self.both_valid + self.false_alarms
        return self.false_alarms / valid if valid else 0.0

    def add(self, other: "Agreement") -> None:
        self.configs += other.configs
        self.both_valid += other.both_valid
        self.both_invalid += other.both_invalid
        self.miss_depths += other.miss_depths
        self.false_alarm_depths += other.false_alarm_depths
        self.rows += other.rows

    def histogram(self, which: str, edges_mm=(0, 0.01, 0.1, 0.5, 1.0, 2.0, 5.0, np.inf)) -> list[tuple[str, int]]:
        """Counts of ``which`` ("misses" or "false_alarms") depths per bin of ``edges_mm`` (mm)."""
        depths = np.array(self.miss_depths if which == "misses" else self.false_alarm_depths) * 1000
        out = []
        for lo, hi in zip(edges_mm[:-1], edges_mm[1:]):
            label = f"{lo:g}-{hi:g} mm" if np.isfinite(hi) else f">= {lo:g} mm"
            out.append((label, int(np.sum((depths >= lo) & (depths < hi)))))
        return out

    def to_json(self) -> dict:
        return {
            "configs": self.configs, "both_valid": self.both_valid, "both_invalid": self.both_invalid,
            "misses": self.misses, "deep_misses": self.deep_misses, "false_alarms": self.false_alarms,
            "false_alarm_share": self.false_alarm_share, "miss_depths_m": self.miss_depths,
            "false_alarm_depths_m": self.false_alarm_depths,
            "miss_histogram": self.histogram("misses"), "false_alarm_histogram": self.histogram("false_alarms"),
            "scenes": self.rows,
        }


def compare(robot: Robot, scene: scenes.Scene, Q: np.ndarray) -> Agreement:
    """Both backends on the rows of ``Q`` ((m, n) rad) in ``scene``."""
    with World(robot, scene) as world, FastChecker(robot, scene) as fast:
        bullet_ok = world.is_valid_batch(Q)
        fast_ok = fast.is_valid_batch(Q)
        result = Agreement(configs=len(Q), both_valid=int(np.sum(bullet_ok & fast_ok)),
                           both_invalid=int(np.sum(~bullet_ok & ~fast_ok)))
        for i in np.flatnonzero(fast_ok & ~bullet_ok):
            found = world.contacts(Q[i])
            result.miss_depths.append(max(0.0, -min((c.distance for c in found), default=0.0)))
        for i in np.flatnonzero(~fast_ok & bullet_ok):
            found = fast.contacts(Q[i])
            result.false_alarm_depths.append(max(0.0, -min((c[3] for c in found), default=0.0)))
    result.rows.append({"scene": scene.name, "configs": len(Q), "valid": int(np.sum(bullet_ok)),
                        "misses": result.misses, "false_alarms": result.false_alarms})
    return result


def near_boundary(world: World, rng: np.random.Generator, pairs: int, iterations: int = 16) -> np.ndarray:
    """Configurations on both sides of PyBullet's collision boundary: for ``pairs`` random segments
    from a valid to an invalid configuration, the last valid and first invalid states of a bisection
    ``iterations`` deep (2 * pairs rows; the two lie about 1e-4 rad apart on the longest joint)."""
    robot = world.robot
    rows = []
    while len(rows) < 2 * pairs:
        a, b = rng.uniform(robot.lower, robot.upper, size=(2, robot.dof))
        if not (world.is_valid(a) and not world.is_valid(b)):
            continue
        for _ in range(iterations):
            mid = 0.5 * (a + b)
            if world.is_valid(mid):
                a = mid
            else:
                b = mid
        rows += [a, b]
    return np.array(rows)


def standard_and_random_scenes(random_per_family: int) -> list[scenes.Scene]:
    """The standard scenes and ``random_per_family`` random scenes (seeds 0..k-1) of every family."""
    out = [scenes.load(name) for name in scenes.names()]
    out += [scenes.random_scene(f, seed) for f in scenes.families() for seed in range(random_per_family)]
    return out


def run_agreement(configs_per_scene: int, random_per_family: int, seed: int = 0, boundary_per_scene: int = 0,
                  robot: Robot | None = None, scene_list: list[scenes.Scene] | None = None) -> tuple[Agreement, Agreement]:
    """``compare`` in every scene of ``scene_list`` (default ``standard_and_random_scenes(random_per_family)``)
    on ``configs_per_scene`` uniformly random configurations (one seeded stream), and on
    ``2 * boundary_per_scene`` next to PyBullet's collision boundary: (uniform, boundary) totals."""
    robot = robot or Robot.load()
    rng = np.random.default_rng(seed)
    uniform, boundary = Agreement(), Agreement()
    for scene in scene_list if scene_list is not None else standard_and_random_scenes(random_per_family):
        Q = rng.uniform(robot.lower, robot.upper, size=(configs_per_scene, robot.dof))
        uniform.add(compare(robot, scene, Q))
        if boundary_per_scene:
            with World(robot, scene) as world:
                B = near_boundary(world, rng, boundary_per_scene)
            boundary.add(compare(robot, scene, B))
    return uniform, boundary
