"""GJK (Gilbert-Johnson-Keerthi) distance bounds between two convex cores, compiled with numba.

Cores (``envs.collision.fast.geometry``): point, segment, box, cylinder, convex hull; each given by its row ``i``
of centre (N, 3), rotation (N, 3, 3) and dims (N, 3) arrays, and for a hull its rows of a vertex
array. Two swept shapes collide when the core distance is below the sum of their sweep radii; GJK
brackets that distance from both sides (a separating-plane lower bound and the closest simplex point's
upper bound) and stops as soon as the comparison is settled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from envs.collision.fast.geometry import KIND_BOX as BOX
from envs.collision.fast.geometry import KIND_CYLINDER as CYLINDER
from envs.collision.fast.geometry import KIND_HULL as HULL
from envs.collision.fast.geometry import KIND_MESH as MESH
from envs.collision.fast.geometry import KIND_SEGMENT as SEGMENT

#: GJK stops when its upper and lower distance bounds are this close (m); an undecided pair counts as
#: colliding, so the answer is conservative by at most this much.
GJK_TOL = 1e-7
GJK_MAX_ITER = 64


@njit(cache=True, inline="always")
def support(kind, C, R, D, i, verts, v0, vn, keep, slot, dx, dy, dz):
    """The point of core ``i`` farthest along (dx, dy, dz); a robot mesh's climb starts at the vertex
    row ``keep[slot]`` (the last one found for it, or -1) and leaves its answer there."""
    px, py, pz = C[i, 0], C[i, 1], C[i, 2]
    if kind == SEGMENT:
        h = D[i, 0] if dx * R[i, 0, 2] + dy * R[i, 1, 2] + dz * R[i, 2, 2] >= 0.0 else -D[i, 0]
        return px + h * R[i, 0, 2], py + h * R[i, 1, 2], pz + h * R[i, 2, 2]
    if kind == BOX:
        for j in range(3):
            h = D[i, j] if dx * R[i, 0, j] + dy * R[i, 1, j] + dz * R[i, 2, j] >= 0.0 else -D[i, j]
            px += h * R[i, 0, j]
            py += h * R[i, 1, j]
            pz += h * R[i, 2, j]
        return px, py, pz
    if kind == CYLINDER:
        zx, zy, zz = R[i, 0, 2], R[i, 1, 2], R[i, 2, 2]
        along = dx * zx + dy * zy + dz * zz
        h = D[i, 1] if along >= 0.0 else -D[i, 1]
        ex, ey, ez = dx - along * zx, dy - along * zy, dz - along * zz
        norm = math.sqrt(ex * ex + ey * ey + ez * ez)
        px, py, pz = px + h * zx, py + h * zy, pz + h * zz
        if norm > 1e-12:
            f = D[i, 0] / norm
            px, py, pz = px + f * ex, py + f * ey, pz + f * ez
        return px, py, pz
    if kind == HULL:
        best = -np.inf
        for v in range(v0, v0 + vn):
            value = dx * verts[v, 0] + dy * verts[v, 1] + dz * verts[v, 2]
            if value > best:
                best = value
                px, py, pz = verts[v, 0], verts[v, 1], verts[v, 2]
        return px, py, pz
    if kind == MESH:
        return _mesh_support(C, R, D, i, verts, keep, slot, dx, dy, dz)
    return px, py, pz  # POINT


@njit(cache=True)
def _mesh_support(C, R, D, i, verts, keep, slot, dx, dy, dz):
    """Support point of a robot mesh hull (``KIND_MESH``): vertices rows D[i, 0] .. D[i, 0] + D[i, 1] - 1
    of ``verts`` in the shape's frame, posed by R[i] and C[i]. With the hull's neighbour rows in
    ``verts``' columns 3.. (``RobotGeometry.vertex_table``) it climbs from ``keep[slot]`` (or the first
    vertex) to a neighbour farther along the direction while there is one: on a convex hull a vertex
    with no farther neighbour is a farthest vertex. Without them it looks at every vertex."""
    lx = dx * R[i, 0, 0] + dy * R[i, 1, 0] + dz * R[i, 2, 0]
    ly = dx * R[i, 0, 1] + dy * R[i, 1, 1] + dz * R[i, 2, 1]
    lz = dx * R[i, 0, 2] + dy * R[i, 1, 2] + dz * R[i, 2, 2]
    start = int(D[i, 0])
    if verts.shape[1] > 3:
        arg = keep[slot] if keep[slot] >= 0 else start
        best = lx * verts[arg, 0] + ly * verts[arg, 1] + lz * verts[arg, 2]
        while True:
            step = -1
            for c in range(3, verts.shape[1]):
                v = int(verts[arg, c])
                if v < 0:
                    break
                value = lx * verts[v, 0] + ly * verts[v, 1] + lz * verts[v, 2]
                if value > best:
                    best, step = value, v
            if step < 0:
                break
            arg = step
        keep[slot] = arg
    else:
        best, arg = -np.inf, start
        for v in range(start, start + int(D[i, 1])):
            value = lx * verts[v, 0] + ly * verts[v, 1] + lz * verts[v, 2]
            if value > best:
                best, arg = value, v
    x, y, z = verts[arg, 0], verts[arg, 1], verts[arg, 2]
    return (C[i, 0] + R[i, 0, 0] * x + R[i, 0, 1] * y + R[i, 0, 2] * z,
            C[i, 1] + R[i, 1, 0] * x + R[i, 1, 1] * y + R[i, 1, 2] * z,
            C[i, 2] + R[i, 2, 0] * x + R[i, 2, 1] * y + R[i, 2, 2] * z)


@njit(cache=True, inline="always")
def _dot(W, i, x, y, z):
    return W[i, 0] * x + W[i, 1] * y + W[i, 2] * z


@njit(cache=True)
def _triangle(W, a, b, c):
    """Closest point to the origin on triangle W[a] W[b] W[c] (Ericson 5.1.5) and the vertex mask
    (1 = a, 2 = b, 4 = c) of the feature it lies on. A degenerate triangle (repeated vertices, as GJK's
    simplex can hold when two support points coincide) divides by nothing: its zero-length edges and
    zero area fall back to a vertex."""
    abx, aby, abz = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
    acx, acy, acz = W[c, 0] - W[a, 0], W[c, 1] - W[a, 1], W[c, 2] - W[a, 2]
    d1, d2 = -_dot(W, a, abx, aby, abz), -_dot(W, a, acx, acy, acz)
    if d1 <= 0.0 and d2 <= 0.0:
        return W[a, 0], W[a, 1], W[a, 2], 1
    d3, d4 = -_dot(W, b, abx, aby, abz), -_dot(W, b, acx, acy, acz)
    if d3 >= 0.0 and d4 <= d3:
        return W[b, 0], W[b, 1], W[b, 2], 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3) if d1 - d3 > 0.0 else 0.0  # a == b: the edge is the point a
        return W[a, 0] + t * abx, W[a, 1] + t * aby, W[a, 2] + t * abz, 3
    d5, d6 = -_dot(W, c, abx, aby, abz), -_dot(W, c, acx, acy, acz)
    if d6 >= 0.0 and d5 <= d6:
        return W[c, 0], W[c, 1], W[c, 2], 4
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6) if d2 - d6 > 0.0 else 0.0
        return W[a, 0] + t * acx, W[a, 1] + t * acy, W[a, 2] + t * acz, 5
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        span = (d4 - d3) + (d5 - d6)
        t = (d4 - d3) / span if span > 0.0 else 0.0
        return (W[b, 0] + t * (W[c, 0] - W[b, 0]), W[b, 1] + t * (W[c, 1] - W[b, 1]),
                W[b, 2] + t * (W[c, 2] - W[b, 2]), 6)
    area = va + vb + vc
    if not area > 0.0:  # a flat triangle (repeated support points): its vertex a
        return W[a, 0], W[a, 1], W[a, 2], 1
    denom = 1.0 / area
    v, w = vb * denom, vc * denom
    return W[a, 0] + abx * v + acx * w, W[a, 1] + aby * v + acy * w, W[a, 2] + abz * v + acz * w, 7


@njit(cache=True)
def _outside(W, a, b, c, d):
    """Whether the origin lies strictly outside face a b c of tetrahedron a b c d (or the tetrahedron
    is flat there, so the face must be looked at)."""
    abx, aby, abz = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
    acx, acy, acz = W[c, 0] - W[a, 0], W[c, 1] - W[a, 1], W[c, 2] - W[a, 2]
    nx, ny, nz = aby * acz - abz * acy, abz * acx - abx * acz, abx * acy - aby * acx
    sign_p = -_dot(W, a, nx, ny, nz)
    sign_d = (W[d, 0] - W[a, 0]) * nx + (W[d, 1] - W[a, 1]) * ny + (W[d, 2] - W[a, 2]) * nz
    return sign_p * sign_d < 0.0 or abs(sign_d) < 1e-18


@njit(cache=True)
def _closest(W, n, keep):
    """Closest point to the origin of the simplex W[:n]; keeps only the vertices of its feature (moved
    to the front of W) and returns (x, y, z, new n); n = 4 is returned when the origin is inside."""
    if n == 1:
        return W[0, 0], W[0, 1], W[0, 2], 1
    if n == 2:
        ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
        ee = ex * ex + ey * ey + ez * ez
        t = -_dot(W, 0, ex, ey, ez) / ee if ee > 0.0 else 1.0
        if t >= 1.0:
            W[0, 0], W[0, 1], W[0, 2] = W[1, 0], W[1, 1], W[1, 2]
            return W[0, 0], W[0, 1], W[0, 2], 1
        if t <= 0.0:
            return W[0, 0], W[0, 1], W[0, 2], 1
        return W[0, 0] + t * ex, W[0, 1] + t * ey, W[0, 2] + t * ez, 2
    if n == 3:
        x, y, z, mask = _triangle(W, 0, 1, 2)
        keep[0], keep[1], keep[2] = 0, 1, 2
    else:
        best, mask = np.inf, 0
        x = y = z = 0.0
        inside = True
        faces = ((0, 1, 2, 3), (0, 2, 3, 1), (0, 3, 1, 2), (1, 3, 2, 0))
        for f in faces:
            if _outside(W, f[0], f[1], f[2], f[3]):
                inside = False
                fx, fy, fz, fm = _triangle(W, f[0], f[1], f[2])
                dist = fx * fx + fy * fy + fz * fz
                if dist < best:
                    best, x, y, z, mask = dist, fx, fy, fz, fm
                    keep[0], keep[1], keep[2] = f[0], f[1], f[2]
        if inside:
            return 0.0, 0.0, 0.0, 4
    m = 0
    for j in range(3):
        if mask & (1 << j):
            keep[3 + m] = keep[j]
            m += 1
    for j in range(m):  # gather the kept rows (indices ascend, so copying in place is safe)
        src = keep[3 + j]
        W[4 + j, 0], W[4 + j, 1], W[4 + j, 2] = W[src, 0], W[src, 1], W[src, 2]
    for j in range(m):
        W[j, 0], W[j, 1], W[j, 2] = W[4 + j, 0], W[4 + j, 1], W[4 + j, 2]
    return x, y, z, m


@njit(cache=True)
def gjk(kA, CA, RA, DA, iA, kB, CB, RB, DB, iB, verts, v0, vn, radius, decide, W, keep):
    """Bounds (lower, upper) on the distance (m) between core ``iA`` (of arrays A) and core ``iB``.

    With ``decide`` it stops as soon as the comparison with ``radius`` is settled (lower >= radius:
    apart; upper < radius: colliding). upper = 0 means the cores intersect. ``W`` (8, 3) and ``keep``
    (8,) are scratch."""
    lower, upper, _, _, _ = gjk_axis(kA, CA, RA, DA, iA, kB, CB, RB, DB, iB, verts, v0, vn, radius, decide, W, keep)
    return lower, upper


@njit(cache=True)
def axis_bound(kA, CA, RA, DA, iA, kB, CB, RB, DB, iB, verts, v0, vn, keep, vx, vy, vz):
    """GJK's separating-plane lower bound (m) on the distance between core ``iA`` and core ``iB`` along
    the direction (vx, vy, vz) (from B towards A, any length > 0): (v . (support_A(-v) - support_B(v))) / |v|.
    A mesh hull's climb starts at ``keep[6]`` (A) / ``keep[7]`` (B) and leaves its answer there."""
    ax, ay, az = support(kA, CA, RA, DA, iA, verts, 0, 0, keep, 6, -vx, -vy, -vz)
    bx, by, bz = support(kB, CB, RB, DB, iB, verts, v0, vn, keep, 7, vx, vy, vz)
    return (vx * (ax - bx) + vy * (ay - by) + vz * (az - bz)) / math.sqrt(vx * vx + vy * vy + vz * vz)


@njit(cache=True)
def gjk_axis(kA, CA, RA, DA, iA, kB, CB, RB, DB, iB, verts, v0, vn, radius, decide, W, keep):
    """``gjk``, and the last search direction (vx, vy, vz): when the lower bound settles the pair apart
    it is the direction whose separating plane proved it (``axis_bound`` along it gives that bound)."""
    vx, vy, vz = CA[iA, 0] - CB[iB, 0], CA[iA, 1] - CB[iB, 1], CA[iA, 2] - CB[iB, 2]
    if vx * vx + vy * vy + vz * vz < 1e-24:
        vx, vy, vz = 1.0, 0.0, 0.0
    n = 0
    lower, upper = -np.inf, np.inf
    keep[6] = keep[7] = -1  # where the mesh hulls' climbs start (``support``)
    for _ in range(GJK_MAX_ITER):
        ax, ay, az = support(kA, CA, RA, DA, iA, verts, 0, 0, keep, 6, -vx, -vy, -vz)
        bx, by, bz = support(kB, CB, RB, DB, iB, verts, v0, vn, keep, 7, vx, vy, vz)
        wx, wy, wz = ax - bx, ay - by, az - bz
        norm = math.sqrt(vx * vx + vy * vy + vz * vz)
        bound = (vx * wx + vy * wy + vz * wz) / norm
        if bound > lower:
            lower = bound
        if decide and lower >= radius:
            return lower, upper, vx, vy, vz
        if upper - lower <= GJK_TOL:
            return lower, upper, vx, vy, vz
        W[n, 0], W[n, 1], W[n, 2] = wx, wy, wz
        px, py, pz = vx, vy, vz
        vx, vy, vz, n = _closest(W, n + 1, keep)
        dist = math.sqrt(vx * vx + vy * vy + vz * vz)
        if n == 4 or dist < 1e-12:
            return min(lower, 0.0), 0.0, px, py, pz
        if dist >= upper:  # no progress: converged to round-off
            return lower, upper, px, py, pz
        upper = dist
        if decide and upper < radius:
            return lower, upper, vx, vy, vz
    return lower, upper, vx, vy, vz


@njit(cache=True, inline="always")
def collides(lower, upper, radius):
    """The decision from GJK's bounds: colliding unless the cores are provably ``radius`` apart."""
    return lower < radius or upper <= 0.0
