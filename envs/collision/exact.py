"""Exact signed distances between the robot's declared shapes and a scene's, as the judge of the
collision contract (``scripts/search_contract.py``, ``tests/test_contact_contract.py``).

Two opinions that share no code with either backend:

- coal (``pip install cellplan[test]`` brings it through Pinocchio): its exact Box, Cylinder,
  Capsule and Sphere and the convex hull of each mesh part, ``coal.distance`` with GJK and EPA
  tolerances of 1e-9 (signed: negative is penetration depth);
- ``support_distance``: the largest separation of two solids' projections over many directions,
  refined by a local search. Every direction's separation is a lower bound of the signed distance
  (for a pair that overlaps, minus an upper bound of its penetration depth), so this one can only
  understate a gap and overstate a depth; it is the check on coal's EPA, which was seen to overstate
  depths at rims and once returned infinity (the contract report of 2026-12-17).

The rules are the backends' (``envs.World``): links 1..n against every scene object, the base against
none; every pair of links two or more apart, less the robot file's ``allowed_collisions``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from envs.robot import Robot
from scenes import Scene, quaternion_matrix

#: coal's GJK and EPA tolerances (m).
COAL_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Solid:
    """One convex solid in the base frame: ``kind`` (box, cylinder, capsule, sphere, hull), ``dims`` (box
    full extents; cylinder and capsule (radius, axis length) along local z; sphere (radius,)), ``pose``
    (4, 4) m, ``points`` (V, 3) m for a hull (base frame), and the name of its link or object."""

    kind: str
    dims: tuple[float, ...]
    pose: np.ndarray
    name: str
    points: np.ndarray | None = None

    def support(self, U: np.ndarray) -> np.ndarray:
        """max over the solid of u . x for each row of ``U`` ((K, 3) unit directions): (K,) m."""
        if self.kind == "hull":
            return np.max(U @ self.points.T, axis=1)
        R, c = self.pose[:3, :3], self.pose[:3, 3]
        local = U @ R
        value = U @ c
        if self.kind == "box":
            return value + np.abs(local) @ (np.asarray(self.dims) / 2.0)
        if self.kind == "sphere":
            return value + self.dims[0]
        radius, half = self.dims[0], self.dims[1] / 2.0
        if self.kind == "capsule":
            return value + half * np.abs(local[:, 2]) + radius
        return value + half * np.abs(local[:, 2]) + radius * np.hypot(local[:, 0], local[:, 1])  # cylinder

    def axes(self) -> np.ndarray:
        """Directions worth trying for separation: the solid's own axes, or a hull's face normals."""
        if self.kind == "hull":
            from scipy.spatial import ConvexHull

            try:
                return ConvexHull(self.points).equations[:, :3]
            except Exception:  # flat or degenerate hull: no face normals
                return np.zeros((0, 3))
        return self.pose[:3, :3].T


def robot_solids(robot: Robot, q: np.ndarray) -> list[tuple[int, Solid]]:
    """(link index, solid) of every collision shape of ``robot`` at ``q`` ((n,) rad)."""
    frames = robot.link_frames(np.asarray(q, dtype=float))
    out = []
    for i, link in enumerate(robot.links):
        for shape in link.shapes:
            out.append((i, Solid(shape.kind, tuple(shape.dims), frames[i] @ shape.pose, link.name)))
    return out


def scene_solids(scene: Scene) -> list[Solid]:
    """The solids of ``scene``: one per box, cylinder or sphere, one hull per connected mesh part."""
    out = []
    for obj in scene.objects:
        pose = np.eye(4)
        pose[:3, :3] = quaternion_matrix(obj.orientation)
        pose[:3, 3] = obj.position
        if obj.type != "mesh":
            out.append(Solid(obj.type, tuple(obj.size), pose, obj.name))
            continue
        for part in obj.mesh.parts:
            world = obj.mesh.vertices[part] @ pose[:3, :3].T + pose[:3, 3]
            out.append(Solid("hull", (), np.eye(4), obj.name, world))
    return out


def checked_pairs(robot: Robot, q: np.ndarray, scene: Scene) -> list[tuple[Solid, Solid]]:
    """The pairs of solids the backends check at ``q``: moving links against the scene, then the
    self-collision pairs."""
    shapes = robot_solids(robot, q)
    objects = scene_solids(scene)
    index = {link.name: i for i, link in enumerate(robot.links)}
    allowed = {frozenset((index[a], index[b])) for a, b in robot.allowed_collisions}
    pairs = [(s, o) for i, s in shapes if i != 0 for o in objects]
    for m, (i, s) in enumerate(shapes):
        for j, t in shapes[m + 1:]:
            if abs(i - j) >= 2 and frozenset((i, j)) not in allowed:
                pairs.append((s, t))
    return pairs


# ---------------------------------------------------------------------- coal
def _coal_geometry(solid: Solid):
    import coal

    if solid.kind == "box":
        return coal.Box(*solid.dims)
    if solid.kind == "sphere":
        return coal.Sphere(solid.dims[0])
    if solid.kind == "capsule":
        return coal.Capsule(solid.dims[0], solid.dims[1])
    if solid.kind == "cylinder":
        return coal.Cylinder(solid.dims[0], solid.dims[1])
    points = coal.StdVec_Vec3s()
    for p in solid.points:
        points.append(np.asarray(p, dtype=float))
    return coal.Convex.convexHull(points, False, None)


def coal_distance(a: Solid, b: Solid) -> float:
    """coal's signed distance (m, negative = penetration depth) between two solids."""
    import coal

    request = coal.DistanceRequest()
    request.gjk_tolerance = COAL_TOLERANCE
    request.epa_tolerance = COAL_TOLERANCE
    ta = coal.Transform3s(a.pose[:3, :3].copy(), a.pose[:3, 3].copy())
    tb = coal.Transform3s(b.pose[:3, :3].copy(), b.pose[:3, 3].copy())
    return float(coal.distance(_coal_geometry(a), ta, _coal_geometry(b), tb, request, coal.DistanceResult()))


# ---------------------------------------------------------------------- support functions
def _sphere_points(count: int) -> np.ndarray:
    k = np.arange(count) + 0.5
    phi = np.arccos(1 - 2 * k / count)
    theta = np.pi * (1 + 5**0.5) * k
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


def _separation(a: Solid, b: Solid, U: np.ndarray) -> np.ndarray:
    """Separation of the projections of ``b`` beyond ``a`` along each unit row of ``U`` (m)."""
    return -(a.support(U) + b.support(-U))


def support_distance(a: Solid, b: Solid, samples: int = 2000) -> float:
    """A lower bound (m) of the signed distance of two solids, tight to well under 1e-7 m: the largest
    separation of their projections over ``samples`` spread directions, the solids' axes, their cross
    products and the line between their centres, then refined by Nelder-Mead from the best few."""
    from scipy.optimize import minimize

    axes = [a.axes(), b.axes()]
    candidates = [_sphere_points(samples), *axes, (b.pose[:3, 3] - a.pose[:3, 3])[None]]
    if a.kind == "hull":
        candidates.append((b.pose[:3, 3] - a.points.mean(axis=0))[None])
    candidates += [np.cross(u, v)[None] for u in axes[0][:3] for v in axes[1][:3]]
    U = np.concatenate([np.reshape(c, (-1, 3)) for c in candidates])
    norms = np.linalg.norm(U, axis=1)
    U = U[norms > 1e-12] / norms[norms > 1e-12, None]
    U = np.concatenate([U, -U])
    values = _separation(a, b, U)
    best = float(values.max())

    def minus(angles: np.ndarray) -> float:
        t, p = angles
        u = np.array([[np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)]])
        return -float(_separation(a, b, u)[0])

    for i in np.argsort(values)[-4:]:
        u = U[i]
        start = np.array([np.arccos(np.clip(u[2], -1.0, 1.0)), np.arctan2(u[1], u[0])])
        found = minimize(minus, start, method="Nelder-Mead",
                         options={"xatol": 1e-12, "fatol": 1e-13, "maxiter": 4000, "maxfev": 8000})
        best = max(best, -float(found.fun))
    return best


@dataclass(frozen=True)
class Verdict:
    """The exact answer at one configuration: ``distance`` (m), the smallest signed distance over the
    checked pairs by coal; ``bound`` (m), the support-function lower bound of that pair's signed
    distance (so ``-bound`` bounds its penetration depth from above); and the pair's names."""

    distance: float
    bound: float
    a: str
    b: str

    @property
    def depth(self) -> float:
        """An upper bound (m, >= 0) of the pair's penetration depth: minus the support bound, which no
        error of coal's can make smaller than the truth."""
        return max(0.0, -self.bound)

    @property
    def coal_depth(self) -> float:
        """coal's penetration depth (m, >= 0), the second opinion."""
        return max(0.0, -self.distance)


def exact_verdict(robot: Robot, q: np.ndarray, scene: Scene, near: float = 1e-3) -> Verdict:
    """The closest checked pair at ``q`` by coal, with the support bound of every pair coal puts
    within ``near`` m (so a pair whose depth coal overstates is not taken for the deepest)."""
    scored = []
    for a, b in checked_pairs(robot, q, scene):
        d = coal_distance(a, b)
        if not np.isfinite(d):
            d = -np.inf
        scored.append((d, a, b))
    if not scored:
        return Verdict(np.inf, np.inf, "", "")
    nearest = min(d for d, _, _ in scored)
    best: Verdict | None = None
    for d, a, b in scored:
        if d > nearest + near:
            continue
        bound = support_distance(a, b)
        v = Verdict(d, bound, a.name, b.name)
        if best is None or v.bound < best.bound:
            best = v
    return best
