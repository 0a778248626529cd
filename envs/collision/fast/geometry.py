"""Robot and scene geometry as flat arrays for the compiled kernels (``envs.collision.fast.kernels``).

Every collision shape is a convex *core* swept by a sphere of radius ``radius`` (m): a capsule is a
segment core with its radius, a sphere a point core with its radius; boxes, cylinders and convex mesh
parts are their own cores with radius 0. Two shapes collide when the distance between their cores is
below the sum of their radii, which the kernels decide exactly with closed forms or GJK
(``envs.collision.fast.gjk``).

The solids are the files' own, exactly: a box has sharp edges and corners, a cylinder a sharp rim,
and a mesh part is its convex hull with nothing added. (PyBullet, the other backend, rounds every
box and cylinder edge by Bullet's 1 mm collision margin and sweeps mesh hulls 1 mm outward; the README's
contract section gives the measured difference.)

Core kinds (``KIND_*``) and per-shape ``dims`` (m): point (0, 0, 0); segment (half-length, 0, 0) along
the local z axis; box (half extents); cylinder (radius, half-height, 0) along the local z axis; hull
(0, 0, 0) with its vertices in the scene's vertex array.

Robot shapes are posed in their link's URDF frame (``local``, (S, 3, 4): rotation | centre); scene parts
in the base frame. Which robot shapes meet the scene and which pairs are checked for self-collision
follow ``envs.World`` (PyBullet): the fixed base never meets the scene (the world refuses a scene that
intersects it), and self-collision skips parent-child links and the robot file's ``allowed_collisions``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from envs.collision.protocol import limit_bounds
from envs.robot import Robot
from scenes import Scene, quaternion_matrix

KIND_POINT, KIND_SEGMENT, KIND_BOX, KIND_CYLINDER, KIND_HULL = 0, 1, 2, 3, 4

#: A robot link's mesh as its convex hull (URDF robots): its vertices are rows ``dims[0]`` to
#: ``dims[0] + dims[1] - 1`` of the robot's vertex array (``RobotGeometry.verts``, in the shape's frame,
#: posed by the shape's rotation and centre), exact: nothing added (PyBullet sweeps it by its 1 mm
#: margin).
KIND_MESH = 5

#: ``RobotGeometry.dh`` of a URDF robot: per joint its origin (3 x 4, row-major: rotation | position),
#: axis (3,) and kind (``CHAIN_REVOLUTE`` or ``CHAIN_PRISMATIC``); a DH robot's has 5 columns.
CHAIN_COLUMNS = 16
CHAIN_REVOLUTE, CHAIN_PRISMATIC = 0.0, 1.0


@dataclass(frozen=True, eq=False)
class RobotGeometry:
    """The robot's kinematics and collision shapes as arrays (n joints, S shapes, P self pairs).

    ``dh`` (n, 5): d, a, cos(alpha), sin(alpha), offset per joint (m, -, -, rad); ``lower``/``upper`` (n,) rad,
    the limits as every backend compares them (``envs.collision.protocol.limit_bounds``: widened by a float32 spacing); ``link`` (S,)
    link index (0 = base); ``kind`` (S,); ``radius`` (S,) m; ``local`` (S, 3, 4) pose in the link frame;
    ``dims`` (S, 4) m (a primitive's three, then 0; a mesh: its first vertex row, vertex count, and its
    bounding capsule's half-length and radius, the capsule along the shape frame's z axis through its
    centre: ``bounding_capsule``); ``bound`` (S,) radius (m) of a sphere about the pose centre enclosing the shape;
    ``self_pairs`` (P, 2) shape indices checked against each other; ``names``: link name per shape;
    ``verts`` (V, 3) the vertices of the robot's mesh hulls (``KIND_MESH``), each in its shape's frame;
    ``neighbours`` (V, K) the rows of each vertex's neighbours on its hull, -1 padded (``hull_neighbours``).
    A URDF robot's ``dh`` is its joint chain instead (n, ``CHAIN_COLUMNS``)."""

    dh: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    link: np.ndarray
    kind: np.ndarray
    radius: np.ndarray
    local: np.ndarray
    dims: np.ndarray
    bound: np.ndarray
    self_pairs: np.ndarray
    names: tuple[str, ...]
    verts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    neighbours: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=np.int64))

    def vertex_table(self, scene_verts: np.ndarray) -> np.ndarray:
        """The kernels' vertex array: the robot's hull vertices, then ``scene_verts`` ((Vs, 3), the
        scene's), (V + Vs, 3 + K): coordinates, then for a robot vertex the rows of its neighbours
        on its hull (-1 after the last; ``gjk`` climbs them to a support point), as floats. (V + Vs, 3)
        when the robot has no meshes."""
        if len(self.verts) == 0:
            return np.ascontiguousarray(scene_verts)
        table = np.full((len(self.verts) + len(scene_verts), 3 + self.neighbours.shape[1]), -1.0)
        table[:, :3] = np.concatenate([self.verts, scene_verts])
        table[: len(self.verts), 3:] = self.neighbours
        return table


def hull_neighbours(vertices: np.ndarray, first: int) -> list[list[int]]:
    """For each of a hull's ``vertices`` ((V, 3), every one a vertex of their convex hull), the rows
    (``first`` + index) of the vertices it shares an edge with (qhull's triangulated facets: every
    edge of the hull, and facet diagonals), so that climbing from any vertex to a neighbour farther
    along a direction, while there is one, ends at a farthest vertex."""
    from scipy.spatial import ConvexHull

    near: list[set[int]] = [set() for _ in range(len(vertices))]
    for a, b, c in ConvexHull(vertices).simplices:
        near[a] |= {b, c}
        near[b] |= {a, c}
        near[c] |= {a, b}
    return [sorted(first + int(j) for j in row) for row in near]


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """A scene's solids (O parts: one per box, cylinder or sphere, one per convex part of a mesh).

    ``kind`` (O,); ``radius`` (O,) m (spheres); ``rot`` (O, 3, 3) and ``center`` (O, 3): the pose in the
    base frame;
    ``dims`` (O, 3) m; ``vstart``/``vcount`` (O,) the part's rows of ``verts`` (V, 3), hull vertices in
    the base frame; ``bcenter`` (O, 3) / ``bradius`` (O,) an enclosing sphere; ``lo``/``hi`` (O, 3) an
    axis-aligned bounding box; ``floor`` (O,) bool (role "floor"); ``owner`` (O,) object index;
    ``names``: object name per part."""

    kind: np.ndarray
    radius: np.ndarray
    rot: np.ndarray
    center: np.ndarray
    dims: np.ndarray
    vstart: np.ndarray
    vcount: np.ndarray
    verts: np.ndarray
    bcenter: np.ndarray
    bradius: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    floor: np.ndarray
    owner: np.ndarray
    names: tuple[str, ...]


def _primitive(shape) -> tuple[int, float, np.ndarray, float]:
    """(core kind, radius m, dims (3,) m, bounding radius m) of a box, sphere, capsule or cylinder, exact:
    the file's own solid, with no margin (see ``KIND_*``)."""
    if shape.kind == "box":
        dm = np.asarray(shape.dims, dtype=float) / 2.0
        return KIND_BOX, 0.0, dm, float(np.linalg.norm(dm))
    if shape.kind == "sphere":
        r = float(shape.dims[0])
        return KIND_POINT, r, np.zeros(3), r
    if shape.kind == "capsule":
        r = float(shape.dims[0])
        return KIND_SEGMENT, r, np.array([shape.dims[1] / 2.0, 0.0, 0.0]), r + shape.dims[1] / 2.0
    dm = np.array([shape.dims[0], shape.dims[1] / 2.0, 0.0])  # cylinder
    return KIND_CYLINDER, 0.0, dm, float(np.hypot(dm[0], dm[1]))


def robot_geometry(robot: Robot) -> RobotGeometry:
    """The arrays of ``robot``'s kinematics and collision shapes (see ``RobotGeometry``)."""
    if robot.tree is not None:
        return urdf_robot_geometry(robot)
    link, kind, radius, local, dims, bound, names = [], [], [], [], [], [], []
    for i, lk in enumerate(robot.links):
        for shape in lk.shapes:
            pose = np.asarray(shape.pose, dtype=float)
            k, r, dm, b = _primitive(shape)
            link.append(i)
            kind.append(k)
            radius.append(r)
            local.append(pose[:3, :4])
            dims.append(dm)
            bound.append(b)
            names.append(lk.name)
    index = {lk.name: i for i, lk in enumerate(robot.links)}
    allowed = {frozenset((index[a], index[b])) for a, b in robot.allowed_collisions}
    pairs = [
        (s, t)
        for s in range(len(link)) for t in range(s + 1, len(link))
        if abs(link[s] - link[t]) >= 2 and frozenset((link[s], link[t])) not in allowed
    ]
    dh = np.stack([robot.d, robot.a, np.cos(robot.alpha), np.sin(robot.alpha), robot.offset], axis=1).astype(float)
    lower, upper = limit_bounds(robot.lower, robot.upper)
    return RobotGeometry(
        dh=np.ascontiguousarray(dh), lower=np.ascontiguousarray(lower), upper=np.ascontiguousarray(upper),
        link=np.array(link, dtype=np.int64), kind=np.array(kind, dtype=np.int64), radius=np.array(radius),
        local=np.ascontiguousarray(np.array(local)), dims=_dims4(dims), bound=np.array(bound),
        self_pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2), names=tuple(names),
    )


def _dims4(dims: list) -> np.ndarray:
    """The robot's ``dims`` rows as an (S, 4) array (primitives: their three, then 0)."""
    out = np.zeros((len(dims), 4))
    for s, row in enumerate(dims):
        out[s, : len(row)] = row
    return out


#: Slack (m) added to a bounding capsule's radius and half-length, so that round-off never leaves a
#: vertex outside it.
CAPSULE_SLACK = 1e-9


def bounding_capsule(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A capsule enclosing a mesh hull's ``vertices`` ((V, 3) m, in the mesh's frame), along their
    principal axis: (the vertices in the capsule's frame (V, 3), that frame in the mesh's (3, 4:
    rotation | centre, its z axis the capsule's axis), half-length m, radius m). The radius is the
    largest distance of a vertex from the axis, the half-length the least that then holds every vertex
    (each with ``CAPSULE_SLACK`` to spare), so the capsule holds the hull; the centre is the middle of
    the vertices' extent along and across the axis, which keeps the bounding sphere tight too."""
    centred = vertices - (vertices.min(axis=0) + vertices.max(axis=0)) / 2.0
    _, vectors = np.linalg.eigh(np.cov(centred.T) if len(centred) > 1 else np.eye(3))
    rot = vectors[:, ::-1].copy()  # principal axis last would be column 0: put it on z
    rot = rot[:, [1, 2, 0]]
    if np.linalg.det(rot) < 0:
        rot[:, 0] = -rot[:, 0]
    local = centred @ rot
    mid = (local.min(axis=0) + local.max(axis=0)) / 2.0
    local = local - mid
    radial = np.hypot(local[:, 0], local[:, 1])
    cap = float(radial.max()) + CAPSULE_SLACK
    half = max(0.0, float(np.max(np.abs(local[:, 2]) - np.sqrt(np.maximum(cap * cap - radial * radial, 0.0)))))
    frame = np.zeros((3, 4))
    frame[:, :3] = rot
    frame[:, 3] = (vertices.min(axis=0) + vertices.max(axis=0)) / 2.0 + rot @ mid
    return np.ascontiguousarray(local), frame, half + CAPSULE_SLACK, cap


def urdf_robot_geometry(robot: Robot) -> RobotGeometry:
    """``robot_geometry`` of a robot read from a URDF: its joint chain as ``dh`` (see ``CHAIN_COLUMNS``),
    its primitives as for a TOML robot, its meshes as ``KIND_MESH`` hulls, and the self pairs PyBullet
    checks: shapes of two different URDF links that are not parent and child in the URDF's tree and
    not a ``disable_collisions`` pair of the SRDF (links merged into one moving body included; links
    fixed to the root are part of PyBullet's base, ``envs.robot.urdf_reader``, so PyBullet may skip
    more of their pairs: never fewer)."""
    tree = robot.tree
    link, kind, radius, local, dims, bound, owner, verts = [], [], [], [], [], [], [], []
    near: list[list[int]] = []
    total = 0
    for i, lk in enumerate(robot.links):
        for shape in lk.shapes:
            pose = np.asarray(shape.pose, dtype=float)
            if shape.kind == "mesh":
                hull, frame, half, cap = bounding_capsule(np.asarray(shape.vertices, dtype=float))
                pose = pose.copy()
                pose[:3, 3] = pose[:3, 3] + pose[:3, :3] @ frame[:, 3]
                pose[:3, :3] = pose[:3, :3] @ frame[:, :3]
                k, r, dm = KIND_MESH, 0.0, np.array([total, len(hull), half, cap])
                b = float(np.max(np.linalg.norm(hull, axis=1))) + r
                near += hull_neighbours(hull, total)
                verts.append(hull)
                total += len(hull)
            else:
                k, r, dm, b = _primitive(shape)
            link.append(i)
            kind.append(k)
            radius.append(r)
            local.append(pose[:3, :4])
            dims.append(dm)
            bound.append(b)
            owner.append(shape.link or lk.name)
    disabled = {frozenset(pair) for pair in robot.allowed_collisions}
    pairs = [
        (s, t)
        for s in range(len(link)) for t in range(s + 1, len(link))
        if owner[s] != owner[t] and tree.parents.get(owner[s]) != owner[t] and tree.parents.get(owner[t]) != owner[s]
        and frozenset((owner[s], owner[t])) not in disabled
    ]
    chain = np.zeros((robot.dof, CHAIN_COLUMNS))
    for j, joint in enumerate(tree.joints):
        chain[j, :12] = np.asarray(joint.origin, dtype=float)[:3, :4].reshape(12)
        chain[j, 12:15] = joint.axis
        chain[j, 15] = CHAIN_PRISMATIC if joint.kind == "prismatic" else CHAIN_REVOLUTE
    lower, upper = limit_bounds(robot.lower, robot.upper)
    return RobotGeometry(
        dh=np.ascontiguousarray(chain), lower=np.ascontiguousarray(lower), upper=np.ascontiguousarray(upper),
        link=np.array(link, dtype=np.int64), kind=np.array(kind, dtype=np.int64), radius=np.array(radius),
        local=np.ascontiguousarray(np.array(local).reshape(-1, 3, 4)), dims=_dims4(dims),
        bound=np.array(bound), self_pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2), names=tuple(owner),
        verts=np.ascontiguousarray(np.concatenate(verts) if verts else np.zeros((0, 3))), neighbours=_padded(near),
    )


def _padded(rows: list[list[int]]) -> np.ndarray:
    """Integer rows of different lengths as one (len(rows), longest) array, -1 padded."""
    out = np.full((len(rows), max((len(r) for r in rows), default=0)), -1, dtype=np.int64)
    for i, row in enumerate(rows):
        out[i, : len(row)] = row
    return out


def scene_geometry(scene: Scene) -> SceneGeometry:
    """The arrays of ``scene``'s solids (see ``SceneGeometry``)."""
    rows: list[tuple] = []  # kind, radius, pose (3, 4), dims (3,), hull vertices or None, floor, owner
    for j, obj in enumerate(scene.objects):
        pose = np.zeros((3, 4))
        pose[:, :3] = quaternion_matrix(obj.orientation)
        pose[:, 3] = obj.position
        floor = obj.role == "floor"
        if obj.type == "box":
            rows.append((KIND_BOX, 0.0, pose, np.asarray(obj.size, dtype=float) / 2.0, None, floor, j))
        elif obj.type == "cylinder":
            r, h = obj.size
            rows.append((KIND_CYLINDER, 0.0, pose, np.array([r, h / 2.0, 0.0]), None, floor, j))
        elif obj.type == "sphere":
            rows.append((KIND_POINT, float(obj.size[0]), pose, np.zeros(3), None, floor, j))
        else:
            for part in obj.mesh.parts:
                world = obj.mesh.vertices[part] @ pose[:, :3].T + pose[:, 3]
                part_pose = np.zeros((3, 4))
                part_pose[:, :3] = np.eye(3)
                part_pose[:, 3] = world.mean(axis=0)
                rows.append((KIND_HULL, 0.0, part_pose, np.zeros(3), world, floor, j))
    count = len(rows)
    verts, vstart, vcount = [], np.zeros(count, dtype=np.int64), np.zeros(count, dtype=np.int64)
    bcenter, bradius = np.zeros((count, 3)), np.zeros(count)
    lo, hi = np.zeros((count, 3)), np.zeros((count, 3))
    total = 0
    for o, (kind, radius, pose, dims, hull, _, _) in enumerate(rows):
        centre = pose[:, 3]
        if kind == KIND_HULL:
            vstart[o], vcount[o] = total, len(hull)
            verts.append(hull)
            total += len(hull)
            lo[o], hi[o] = hull.min(axis=0) - radius, hull.max(axis=0) + radius
            bradius[o] = float(np.max(np.linalg.norm(hull - centre, axis=1))) + radius
        else:
            half = _aabb_half(kind, radius, pose[:, :3], dims)
            lo[o], hi[o] = centre - half, centre + half
            bradius[o] = radius + {KIND_BOX: float(np.linalg.norm(dims)), KIND_CYLINDER: float(np.hypot(dims[0], dims[1])),
                                   KIND_POINT: 0.0}[kind]
        bcenter[o] = centre
    return SceneGeometry(
        kind=np.array([r[0] for r in rows], dtype=np.int64), radius=np.array([r[1] for r in rows], dtype=float),
        rot=np.ascontiguousarray(np.array([r[2][:, :3] for r in rows], dtype=float).reshape(count, 3, 3)),
        center=np.ascontiguousarray(np.array([r[2][:, 3] for r in rows], dtype=float).reshape(count, 3)),
        dims=np.array([r[3] for r in rows], dtype=float).reshape(count, 3), vstart=vstart, vcount=vcount,
        verts=np.ascontiguousarray(np.concatenate(verts) if verts else np.zeros((0, 3))),
        bcenter=bcenter, bradius=bradius, lo=lo, hi=hi,
        floor=np.array([r[5] for r in rows], dtype=np.bool_), owner=np.array([r[6] for r in rows], dtype=np.int64),
        names=tuple(scene.objects[r[6]].name for r in rows),
    )


def _aabb_half(kind: int, radius: float, rot: np.ndarray, dims: np.ndarray) -> np.ndarray:
    if kind == KIND_POINT:
        return np.full(3, radius)
    if kind == KIND_BOX:
        return np.abs(rot) @ dims + radius
    axis = rot[:, 2]  # cylinder
    return np.abs(axis) * dims[1] + dims[0] * np.sqrt(np.maximum(0.0, 1.0 - axis * axis)) + radius


# ---------------------------------------------------------------------- penetration depth (messages only)
def _support(kind: int, radius: float, pose: np.ndarray, dims: np.ndarray, hull, dirs: np.ndarray) -> np.ndarray:
    """Support values max over the shape of u . x for unit directions ``dirs`` (K, 3) in the base frame."""
    rot, centre = pose[:, :3], pose[:, 3]
    local = dirs @ rot  # directions in the shape frame
    if kind == KIND_HULL:
        return np.max(dirs @ hull.T, axis=1)
    value = dirs @ centre + radius
    if kind == KIND_SEGMENT:
        value = value + dims[0] * np.abs(local[:, 2])
    elif kind == KIND_BOX:
        value = value + np.abs(local) @ dims
    elif kind == KIND_CYLINDER:
        value = value + dims[1] * np.abs(local[:, 2]) + dims[0] * np.hypot(local[:, 0], local[:, 1])
    return value


def penetration_estimate(a: tuple, b: tuple, samples: int = 4000) -> float:
    """Penetration depth (m, >= 0) of two overlapping shapes, each given as (kind, radius, pose (3, 4),
    dims (3,), hull vertices or None): the smallest overlap of their projections over the shapes' own
    axes, their cross products, the hulls' face normals and ``samples`` directions spread over the
    sphere, refined by a local search (Nelder-Mead) from the best three. Every direction's overlap
    bounds the depth from above, so this is an upper bound: exact for two boxes or box and hull, within
    well under 1e-6 m of the depth otherwise. For messages and the agreement's depths, not for deciding."""
    k = np.arange(samples) + 0.5
    phi = np.arccos(1 - 2 * k / samples)
    theta = np.pi * (1 + 5**0.5) * k
    dirs = [np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)]
    axes = [shape[2][:, :3].T for shape in (a, b)]
    dirs += axes + [np.cross(u, v) for u in axes[0] for v in axes[1]]
    for shape in (a, b):
        if shape[0] == KIND_HULL and len(shape[4]) >= 4:
            from scipy.spatial import ConvexHull

            dirs.append(ConvexHull(shape[4]).equations[:, :3])
    dirs.append(a[2][None, :, 3] - b[2][None, :, 3])
    D = np.concatenate([np.reshape(d, (-1, 3)) for d in dirs])
    norms = np.linalg.norm(D, axis=1)
    D = D[norms > 1e-9] / norms[norms > 1e-9, None]
    D = np.concatenate([D, -D])
    overlap = _support(*a, D) + _support(*b, -D)
    best = float(np.min(overlap))
    from scipy.optimize import minimize

    def along(angles: np.ndarray) -> float:
        t, p = angles
        u = np.array([[np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)]])
        return float(_support(*a, u)[0] + _support(*b, -u)[0])

    for i in np.argsort(overlap)[:3]:
        u = D[i]
        start = np.array([np.arccos(np.clip(u[2], -1.0, 1.0)), np.arctan2(u[1], u[0])])
        found = minimize(along, start, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxfev": 3000})
        best = min(best, float(found.fun))
    return max(0.0, best)
