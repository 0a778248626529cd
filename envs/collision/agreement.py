"""Agreement of the two collision backends (PyBullet ``World`` and the compiled ``FastChecker``) on
the same configurations, behind ``scripts/check_agreement.py`` and the agreement tests.

The two contracts differ on purpose: the fast backend is exact on the files' shapes (no overlap
accepted beyond 0.01 mm), PyBullet, the simulator, rounds every box edge and cylinder rim by Bullet's
1 mm margin (it accepts overlaps there, up to 1.15 mm) and sweeps mesh hulls 1 mm outward (it refuses
gaps under 1 mm there). So a configuration only PyBullet calls valid is *PyBullet's miss* against the
exact shapes (its depth: the fast backend's exact penetration, the pair's support-function bound), and
one only the fast backend calls valid is *PyBullet's alarm* (its depth: PyBullet's own). An alarm
deeper than PyBullet's 1 mm mesh sweep plus the contract's 0.01 mm cannot come from the difference
between the contracts and counts as a real miss of the fast backend (``deep_misses``: must be zero).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import scenes
from envs.collision.fast import FastChecker
from envs.robot import Robot
from envs.collision.bullet.world import World

#: PyBullet's outward sweep of mesh hulls (m), the most by which it may call a configuration invalid
#: that the exact shapes leave free.
MESH_SWEEP = 1e-3
#: The contract's tolerance (m).
CONTRACT = 1e-5
#: PyBullet penetration (m) beyond which a fast-valid configuration is a real miss of the fast backend.
MISS_DEPTH = MESH_SWEEP + CONTRACT


@dataclass
class Agreement:
    """Counts over ``configs`` configurations of one or more scenes. ``bullet_miss_depths`` (m): at each
    configuration only PyBullet calls valid, the exact shapes' deepest penetration; ``bullet_alarm_depths``
    (m): at each configuration only the fast backend calls valid, PyBullet's deepest penetration;
    ``bullet_miss_kinds`` / ``bullet_alarm_kinds``: the type of the object in that deepest pair (box,
    cylinder, sphere, mesh, or "self" for two links); ``rows``: one dict per scene."""

    configs: int = 0
    both_valid: int = 0
    both_invalid: int = 0
    bullet_miss_depths: list[float] = field(default_factory=list)
    bullet_alarm_depths: list[float] = field(default_factory=list)
    bullet_miss_kinds: list[str] = field(default_factory=list)
    bullet_alarm_kinds: list[str] = field(default_factory=list)
    rows: list[dict] = field(default_factory=list)

    @property
    def bullet_misses(self) -> int:
        return len(self.bullet_miss_depths)

    @property
    def bullet_alarms(self) -> int:
        return len(self.bullet_alarm_depths)

    @property
    def deep_misses(self) -> int:
        """Configurations the fast backend calls valid where PyBullet penetrates deeper than
        ``MISS_DEPTH``: must be zero."""
        return int(sum(d > MISS_DEPTH for d in self.bullet_alarm_depths))

    @property
    def differ_share(self) -> float:
        """Configurations the backends answer differently, per configuration."""
        return (self.bullet_misses + self.bullet_alarms) / self.configs if self.configs else 0.0

    def add(self, other: "Agreement") -> None:
        self.configs += other.configs
        self.both_valid += other.both_valid
        self.both_invalid += other.both_invalid
        self.bullet_miss_depths += other.bullet_miss_depths
        self.bullet_alarm_depths += other.bullet_alarm_depths
        self.bullet_miss_kinds += other.bullet_miss_kinds
        self.bullet_alarm_kinds += other.bullet_alarm_kinds
        self.rows += other.rows

    def histogram(self, which: str, edges_mm=(0, 0.01, 0.1, 0.5, 1.0, 1.01, 2.0, np.inf)) -> list[tuple[str, int]]:
        """Counts of ``which`` ("misses" or "alarms") depths per bin of ``edges_mm`` (mm)."""
        depths = np.array(self.bullet_miss_depths if which == "misses" else self.bullet_alarm_depths) * 1000
        out = []
        for lo, hi in zip(edges_mm[:-1], edges_mm[1:]):
            label = f"{lo:g}-{hi:g} mm" if np.isfinite(hi) else f">= {lo:g} mm"
            out.append((label, int(np.sum((depths >= lo) & (depths < hi)))))
        return out

    def kinds(self, which: str) -> dict[str, int]:
        """How many of ``which`` ("misses" or "alarms") involve each object type."""
        found = self.bullet_miss_kinds if which == "misses" else self.bullet_alarm_kinds
        return {k: found.count(k) for k in sorted(set(found))}

    def to_json(self) -> dict:
        return {
            "configs": self.configs, "both_valid": self.both_valid, "both_invalid": self.both_invalid,
            "bullet_misses": self.bullet_misses, "bullet_alarms": self.bullet_alarms,
            "deep_misses": self.deep_misses, "differ_share": self.differ_share,
            "bullet_miss_depths_m": self.bullet_miss_depths, "bullet_alarm_depths_m": self.bullet_alarm_depths,
            "bullet_miss_histogram": self.histogram("misses"), "bullet_alarm_histogram": self.histogram("alarms"),
            "bullet_miss_kinds": self.kinds("misses"), "bullet_alarm_kinds": self.kinds("alarms"),
            "scenes": self.rows,
        }


def _kind(scene: scenes.Scene, robot: Robot, other: str) -> str:
    """The object type of the part named ``other`` (a scene object or a link: "self")."""
    if other in {link.name for link in robot.links}:
        return "self"
    return next((o.type for o in scene.objects if o.name == other), "?")


def compare(robot: Robot, scene: scenes.Scene, Q: np.ndarray) -> Agreement:
    """Both backends on the rows of ``Q`` ((m, n) rad) in ``scene``."""
    with World(robot, scene) as world, FastChecker(robot, scene) as fast:
        bullet_ok = world.is_valid_batch(Q)
        fast_ok = fast.is_valid_batch(Q)
        result = Agreement(configs=len(Q), both_valid=int(np.sum(bullet_ok & fast_ok)),
                           both_invalid=int(np.sum(~bullet_ok & ~fast_ok)))
        for i in np.flatnonzero(fast_ok & ~bullet_ok):
            deepest = min(world.contacts(Q[i]), key=lambda c: c.distance, default=None)
            result.bullet_alarm_depths.append(max(0.0, -deepest.distance) if deepest else 0.0)
            result.bullet_alarm_kinds.append(_kind(scene, robot, deepest.b) if deepest else "?")
        for i in np.flatnonzero(~fast_ok & bullet_ok):
            deepest = min(fast.contacts(Q[i]), key=lambda c: c[3], default=None)
            result.bullet_miss_depths.append(max(0.0, -deepest[3]) if deepest else 0.0)
            result.bullet_miss_kinds.append(_kind(scene, robot, deepest[2]) if deepest else "?")
    result.rows.append({"scene": scene.name, "configs": len(Q), "valid": int(np.sum(fast_ok)),
                        "bullet_misses": result.bullet_misses, "bullet_alarms": result.bullet_alarms})
    return result


def near_boundary(checker, rng: np.random.Generator, pairs: int, iterations: int = 16) -> np.ndarray:
    """Configurations on both sides of ``checker``'s (a World or FastChecker) collision boundary: for
    ``pairs`` random segments from a valid to an invalid configuration, the last valid and first invalid
    states of a bisection ``iterations`` deep (2 * pairs rows; the two lie about 1e-4 rad apart on the
    longest joint)."""
    robot = checker.robot
    rows = []
    while len(rows) < 2 * pairs:
        a, b = rng.uniform(robot.lower, robot.upper, size=(2, robot.dof))
        if not (checker.is_valid(a) and not checker.is_valid(b)):
            continue
        for _ in range(iterations):
            mid = 0.5 * (a + b)
            if checker.is_valid(mid):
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
    ``2 * boundary_per_scene`` next to PyBullet's collision boundary and as many next to the fast
    backend's: (uniform, boundary) totals."""
    robot = robot or Robot.load()
    rng = np.random.default_rng(seed)
    uniform, boundary = Agreement(), Agreement()
    for scene in scene_list if scene_list is not None else standard_and_random_scenes(random_per_family):
        Q = rng.uniform(robot.lower, robot.upper, size=(configs_per_scene, robot.dof))
        uniform.add(compare(robot, scene, Q))
        if boundary_per_scene:
            with World(robot, scene) as world, FastChecker(robot, scene) as fast:
                B = np.concatenate([near_boundary(world, rng, boundary_per_scene),
                                    near_boundary(fast, rng, boundary_per_scene)])
            boundary.add(compare(robot, scene, B))
    return uniform, boundary
