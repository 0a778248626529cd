"""Adversarial search for the collision contract (behind ``scripts/search_contract.py``; the placement
also builds the analytic edge and corner cases of ``tests/test_contact_contract.py``).

A *probe* puts one obstacle so that a chosen feature of it (a box corner, edge or face, a cylinder rim,
side or end, a mesh hull's vertex, a sphere) meets a chosen feature of one robot shape (a cylinder's
rim, side or end face, a capsule, a box's corner, edge or face) at a gap ``g`` along a direction ``n``:
the robot shape's farthest point along ``n`` is P, the obstacle's farthest point along ``-n`` is put at
P + g n. The plane through P normal to ``n`` then separates the two, so their exact distance is ``g``
for every g >= 0, and they overlap for g < 0. Each backend's *flip* is the gap, found by bisection,
below which it calls the configuration invalid; ``envs.collision.exact`` judges the last valid one.

Self-collision is searched the same way in joint space: random segments from a valid configuration of
the empty cell to one in self-collision, bisected on each backend's boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from envs.collision.exact import Solid, exact_verdict, robot_solids
from envs.robot import Robot
from scenes import Scene, SceneObject, mesh_from_triangles
from scenes.moveit import quaternion_from_matrix

#: Obstacle kinds a probe can use and the features of each it can present.
OBSTACLE_FEATURES = {"box": ("corner", "edge", "face"), "cylinder": ("rim", "side", "face"),
                     "mesh": ("corner", "edge", "face"), "sphere": ("surface",)}
#: Robot shape kinds and the features a probe can aim at.
ROBOT_FEATURES = {"cylinder": ("rim", "side", "face"), "capsule": ("surface",), "sphere": ("surface",),
                  "box": ("corner", "edge", "face")}


def support_point(solid: Solid, u: np.ndarray) -> np.ndarray:
    """A point of ``solid`` farthest along the unit direction ``u`` (3,) (the middle of a face or edge
    when ``u`` is normal to it)."""
    R, c = solid.pose[:3, :3], solid.pose[:3, 3]
    local = R.T @ u
    if solid.kind == "box":
        return c + R @ (np.sign(np.round(local, 12)) * np.asarray(solid.dims) / 2.0)
    if solid.kind == "sphere":
        return c + solid.dims[0] * u
    radius, half = solid.dims[0], solid.dims[1] / 2.0
    along = np.sign(np.round(local[2], 12)) * half
    if solid.kind == "capsule":
        return c + R @ np.array([0.0, 0.0, along]) + radius * u
    radial = np.array([local[0], local[1], 0.0])
    norm = np.linalg.norm(radial)
    radial = radial / norm * radius if norm > 1e-12 else np.zeros(3)
    return c + R @ (radial + np.array([0.0, 0.0, along]))


def feature_direction(kind: str, feature: str, rot: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A unit direction (base frame) along which a shape of ``kind`` with rotation ``rot`` (3, 3) has
    ``feature`` as its farthest part: a corner (all three local components non-zero), an edge (one
    zero), a face (two zero); a rim (axial and radial components), a side (radial only), an end face
    (axial only); any direction for a capsule's or sphere's surface."""
    if feature == "surface":
        u = rng.normal(size=3)
        return u / np.linalg.norm(u)
    signs = rng.choice([-1.0, 1.0], size=3)
    if kind in ("box", "mesh"):
        a, b = rng.uniform(0.2, 1.0, size=2)
        local = {"corner": np.array([a, b, rng.uniform(0.2, 1.0)]), "edge": np.array([a, b, 0.0]),
                 "face": np.array([1.0, 0.0, 0.0])}[feature]
        local = rng.permutation(local) * signs
    else:  # cylinder: local z is the axis
        phi = rng.uniform(0.0, 2 * math.pi)
        tilt = {"rim": rng.uniform(0.1, math.pi / 2 - 0.1), "side": math.pi / 2, "face": 0.0}[feature]
        local = np.array([math.sin(tilt) * math.cos(phi), math.sin(tilt) * math.sin(phi), signs[0] * math.cos(tilt)])
    local = local / np.linalg.norm(local)
    return rot @ local


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation matrix (3, 3)."""
    q = rng.normal(size=4)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rotation_taking(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) that takes unit vector ``u`` onto unit vector ``v``."""
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(np.dot(u, v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return 2.0 * np.outer(perp, perp) - np.eye(3)
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def _box_mesh(size: np.ndarray):
    """A closed triangle mesh of a box of full extents ``size`` (3,) m centred on its origin."""
    h = np.asarray(size) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    from scipy.spatial import ConvexHull

    return mesh_from_triangles(corners[ConvexHull(corners).simplices])


@dataclass(frozen=True)
class Obstacle:
    """An obstacle in its own frame: ``kind`` (box, cylinder, sphere, mesh: a box-shaped triangle mesh),
    ``size`` (the ``SceneObject`` size; a mesh's box extents), ``rot`` (3, 3) its orientation."""

    kind: str
    size: tuple[float, ...]
    rot: np.ndarray

    def solid(self, centre: np.ndarray) -> Solid:
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = self.rot, centre
        if self.kind == "mesh":
            return Solid("box", self.size, pose, "o")  # the same solid as its hull
        return Solid(self.kind, self.size, pose, "o")

    def placed(self, point: np.ndarray, n: np.ndarray, gap: float) -> SceneObject:
        """The obstacle with its farthest point along ``-n`` at ``point + gap * n``."""
        offset = support_point(self.solid(np.zeros(3)), -n)  # that point, relative to the centre
        centre = point + gap * n - offset
        quaternion = quaternion_from_matrix(self.rot)
        if self.kind == "mesh":
            return SceneObject("o", "mesh", (), position=tuple(centre), orientation=quaternion,
                               mesh=_box_mesh(np.array(self.size)))
        return SceneObject("o", self.kind, self.size, position=tuple(centre), orientation=quaternion)


@dataclass(frozen=True)
class Probe:
    """One contact to test: robot shape ``shape`` (index into ``robot_solids``) at ``q`` meeting
    ``obstacle`` along ``n`` (unit, base frame) at its support point ``point``; ``label`` names the two
    features ("box corner on cylinder rim")."""

    q: np.ndarray
    shape: int
    obstacle: Obstacle
    n: np.ndarray
    point: np.ndarray
    label: str

    def scene(self, gap: float) -> Scene:
        return Scene("probe", (self.obstacle.placed(self.point, self.n, gap),))


def make_probe(robot: Robot, q: np.ndarray, shape: int, robot_feature: str, obstacle: Obstacle,
               obstacle_feature: str, rng: np.random.Generator) -> Probe:
    """A probe of ``robot_feature`` of robot shape ``shape`` at ``q`` against ``obstacle_feature`` of
    ``obstacle`` (whose rotation is then turned so that that feature faces the robot)."""
    link, solid = robot_solids(robot, q)[shape]
    n = feature_direction(solid.kind, robot_feature, solid.pose[:3, :3], rng)
    point = support_point(solid, n)
    if obstacle.kind != "sphere":
        # turn the obstacle so that -n meets the chosen feature: draw the feature's direction in its
        # frame, then rotate that direction onto -n (and spin about n at random)
        u = feature_direction("box" if obstacle.kind == "mesh" else obstacle.kind, obstacle_feature, np.eye(3), rng)
        spin = rotation_taking(np.array([0.0, 0.0, 1.0]), -n)
        about = spin @ _rot_z(rng.uniform(0, 2 * math.pi)) @ spin.T
        obstacle = Obstacle(obstacle.kind, obstacle.size, about @ rotation_taking(u, -n))
    label = f"{obstacle.kind} {obstacle_feature} on {solid.kind} {robot_feature}"
    return Probe(np.asarray(q, dtype=float), shape, obstacle, n, point, label)


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def flip_gap(valid: Callable[[float], bool], low: float = -3e-3, high: float = 3e-3,
             tolerance: float = 1e-9) -> float | None:
    """The smallest gap (m) at which ``valid(gap)`` holds, by bisection between ``low`` (must be
    invalid) and ``high`` (must be valid); None when the ends do not bracket a flip."""
    if valid(low) or not valid(high):
        return None
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        if valid(mid):
            high = mid
        else:
            low = mid
    return high


def probe_flip(checker, probe: Probe, **kw) -> float | None:
    """``flip_gap`` of ``checker`` (a World or FastChecker; its scene is replaced) on ``probe``; None also
    when a placement intersects the base (refused)."""
    def valid(gap: float) -> bool:
        checker.set_scene(probe.scene(gap))
        return checker.is_valid(probe.q)

    try:
        return flip_gap(valid, **kw)
    except ValueError:  # the obstacle reached the base
        return None


def segment_flip(checker, a: np.ndarray, b: np.ndarray, tolerance: float = 1e-10) -> np.ndarray:
    """The last valid configuration on the segment from valid ``a`` to invalid ``b`` ((n,) rad) on
    ``checker``'s boundary, by bisection to ``tolerance`` of the segment's length fraction."""
    lo, hi = 0.0, 1.0
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        if checker.is_valid(a + mid * (b - a)):
            lo = mid
        else:
            hi = mid
    return a + lo * (b - a)


@dataclass
class Finding:
    """One searched contact: its ``label``, each backend's flip gap (m; None for self-collision
    segments) and the exact verdict at each backend's last valid state."""

    label: str
    flips: dict
    verdicts: dict

    def to_json(self) -> dict:
        return {"label": self.label, "flips_m": self.flips,
                "verdicts": {k: {"coal_distance_m": v.distance, "support_bound_m": v.bound, "depth_bound_m": v.depth,
                                 "pair": [v.a, v.b]} for k, v in self.verdicts.items()}}


def _obstacle_size(kind: str, rng: np.random.Generator) -> tuple[float, ...]:
    if kind in ("box", "mesh"):
        return tuple(float(x) for x in rng.uniform(0.01, 0.06, size=3))
    if kind == "cylinder":
        return float(rng.uniform(0.005, 0.04)), float(rng.uniform(0.01, 0.08))
    return (float(rng.uniform(0.005, 0.04)),)


def combinations(robot: Robot) -> list[tuple[int, str, str, str]]:
    """Every (robot shape index, robot feature, obstacle kind, obstacle feature) a probe can test on
    the moving links of ``robot``."""
    out = []
    for shape, (link, solid) in enumerate(robot_solids(robot, np.zeros(robot.dof))):
        if link == 0:
            continue
        for feature in ROBOT_FEATURES[solid.kind]:
            out += [(shape, feature, kind, f) for kind, fs in OBSTACLE_FEATURES.items() for f in fs]
    return out


def search_probes(robot: Robot, checkers: dict, count: int, rng: np.random.Generator,
                  tries: int = 30) -> list[Finding]:
    """``count`` probes cycling through ``combinations(robot)`` (each cycle in a random order), at
    q = 0 or a random configuration that every checker (name -> World or FastChecker; their scenes are replaced) calls valid in the
    empty cell, each flipped on every checker and judged exactly. A probe whose ends do not bracket a
    flip on every checker (the obstacle meets another link first, or reaches the base) is drawn again,
    up to ``tries`` times."""
    combos = combinations(robot)
    order = np.concatenate([rng.permutation(len(combos)) for _ in range(count // len(combos) + 1)])
    empty = Scene("empty", ())
    out = []
    for k in range(count):
        shape, robot_feature, kind, feature = combos[order[k]]
        for _ in range(tries):
            q = np.zeros(robot.dof)
            if rng.random() < 0.5:
                q = rng.uniform(robot.lower, robot.upper)
                for checker in checkers.values():
                    checker.set_scene(empty)
                if not all(c.is_valid(q) for c in checkers.values()):
                    continue
            obstacle = Obstacle(kind, _obstacle_size(kind, rng), np.eye(3))
            probe = make_probe(robot, q, shape, robot_feature, obstacle, feature, rng)
            flips = {name: probe_flip(c, probe) for name, c in checkers.items()}
            if any(f is None for f in flips.values()):
                continue
            verdicts = {name: exact_verdict(robot, q, probe.scene(f)) for name, f in flips.items()}
            out.append(Finding(probe.label, flips, verdicts))
            break
    return out


def search_self(robot: Robot, checkers: dict, count: int, rng: np.random.Generator) -> list[Finding]:
    """``count`` random joint-space segments per checker from a valid configuration of the empty cell
    to one in self-collision, bisected on that checker's boundary and judged exactly there."""
    empty = Scene("empty", ())
    out = []
    for name, checker in checkers.items():
        checker.set_scene(empty)
        found = 0
        while found < count:
            a, b = rng.uniform(robot.lower, robot.upper, size=(2, robot.dof))
            if not checker.is_valid(a) or checker.is_valid(b):
                continue
            q = segment_flip(checker, a, b)
            v = exact_verdict(robot, q, empty)
            out.append(Finding("self-collision (random segments)", {name: None}, {name: v}))
            found += 1
    return out
