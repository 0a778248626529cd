"""Compiled collision kernels (numba, cached on disk): forward kinematics, broad phase, and the
validity of one configuration, a batch, or a straight joint-space motion (narrow phase:
``envs.collision.fast.gjk``).

The arrays come from ``envs.collision.fast.geometry`` (see its docstring for kinds and dims). Robot arrays, in
this order as ``*robot``: dh (n, 5), lower (n,), upper (n,), link (S,), kind (S,), radius (S,),
local (S, 3, 4), dims (S, 3), bound (S,), self_pairs (P, 2). Scene arrays as ``*scene``: kind (O,),
radius (O,), rot (O, 3, 3), center (O, 3), dims (O, 3), vstart (O,), vcount (O,), verts (V, 3),
lo (O, 3), hi (O, 3). ``margin`` (m): a pair closer than this counts as a collision (0: touching is
allowed, penetration is not).

Result codes of ``check``: 0 valid, 1 outside the joint limits, 2 robot-scene collision,
3 self-collision.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, prange, types
from numba.extending import intrinsic

from envs.collision.fast.chain import chain_frames
from envs.collision.fast.geometry import KIND_POINT as POINT
from envs.collision.fast.gjk import BOX, CYLINDER, GJK_TOL, HULL, MESH, SEGMENT, axis_bound, collides, gjk, gjk_axis

VALID, LIMITS, SCENE, SELF = 0, 1, 2, 3


# ---------------------------------------------------------------------- kinematics
@njit(cache=True)
def link_frames(q, dh, L):
    """URDF link frames 0..n of configuration ``q`` into ``L`` ((n+1, 3, 4): rotation | origin); a URDF
    robot's ``dh`` is its joint chain (``envs.collision.fast.chain``)."""
    if dh.shape[1] != 5:
        chain_frames(q, dh, L)
        return
    for r in range(3):
        for c in range(4):
            L[0, r, c] = 1.0 if r == c else 0.0
    # T: the current DH frame, starting at the base
    t00, t01, t02, t03 = 1.0, 0.0, 0.0, 0.0
    t10, t11, t12, t13 = 0.0, 1.0, 0.0, 0.0
    t20, t21, t22, t23 = 0.0, 0.0, 1.0, 0.0
    for i in range(q.shape[0]):
        th = q[i] + dh[i, 4]
        c, s = math.cos(th), math.sin(th)
        # link frame i+1 = T Rz(theta)
        x0, x1, x2 = c * t00 + s * t01, c * t10 + s * t11, c * t20 + s * t21
        y0, y1, y2 = -s * t00 + c * t01, -s * t10 + c * t11, -s * t20 + c * t21
        L[i + 1, 0, 0], L[i + 1, 1, 0], L[i + 1, 2, 0] = x0, x1, x2
        L[i + 1, 0, 1], L[i + 1, 1, 1], L[i + 1, 2, 1] = y0, y1, y2
        L[i + 1, 0, 2], L[i + 1, 1, 2], L[i + 1, 2, 2] = t02, t12, t22
        L[i + 1, 0, 3], L[i + 1, 1, 3], L[i + 1, 2, 3] = t03, t13, t23
        # next DH frame = link frame Tz(d) Tx(a) Rx(alpha)
        d, a, ca, sa = dh[i, 0], dh[i, 1], dh[i, 2], dh[i, 3]
        t03, t13, t23 = t03 + d * t02 + a * x0, t13 + d * t12 + a * x1, t23 + d * t22 + a * x2
        t00, t10, t20 = x0, x1, x2
        n01, n11, n21 = ca * y0 + sa * t02, ca * y1 + sa * t12, ca * y2 + sa * t22
        n02, n12, n22 = -sa * y0 + ca * t02, -sa * y1 + ca * t12, -sa * y2 + ca * t22
        t01, t11, t21, t02, t12, t22 = n01, n11, n21, n02, n12, n22


@njit(cache=True)
def pose_shapes(L, link, local, C, R, kind):
    """World centres ``C`` (S, 3) and rotations ``R`` (S, 3, 3) of the robot shapes from link frames;
    for segments only the axis (column 2) is written, for points no rotation (nothing reads the rest)."""
    for s in range(link.shape[0]):
        k = link[s]
        first = 0 if kind[s] >= BOX else (2 if kind[s] == SEGMENT else 3)
        for r in range(3):
            C[s, r] = L[k, r, 0] * local[s, 0, 3] + L[k, r, 1] * local[s, 1, 3] + L[k, r, 2] * local[s, 2, 3] + L[k, r, 3]
            for c in range(first, 3):
                R[s, r, c] = L[k, r, 0] * local[s, 0, c] + L[k, r, 1] * local[s, 1, c] + L[k, r, 2] * local[s, 2, c]


# ---------------------------------------------------------------------- broad phase
@njit(cache=True)
def point_part_distance(x, y, z, o, skind, sradius, srot, scenter, sdims, slo, shi):
    """A lower bound (exact for spheres, boxes, cylinders) on the distance (m) from a point to part o
    (its core swept by its radius; a hull's box includes its radius); 0 inside."""
    dx, dy, dz = x - scenter[o, 0], y - scenter[o, 1], z - scenter[o, 2]
    k = skind[o]
    if k == POINT:
        return max(0.0, math.sqrt(dx * dx + dy * dy + dz * dz) - sradius[o])
    if k == HULL:
        ex = max(slo[o, 0] - x, 0.0, x - shi[o, 0])
        ey = max(slo[o, 1] - y, 0.0, y - shi[o, 1])
        ez = max(slo[o, 2] - z, 0.0, z - shi[o, 2])
        return math.sqrt(ex * ex + ey * ey + ez * ez)
    lx = dx * srot[o, 0, 0] + dy * srot[o, 1, 0] + dz * srot[o, 2, 0]
    ly = dx * srot[o, 0, 1] + dy * srot[o, 1, 1] + dz * srot[o, 2, 1]
    lz = dx * srot[o, 0, 2] + dy * srot[o, 1, 2] + dz * srot[o, 2, 2]
    if k == BOX:
        ex, ey, ez = max(abs(lx) - sdims[o, 0], 0.0), max(abs(ly) - sdims[o, 1], 0.0), max(abs(lz) - sdims[o, 2], 0.0)
        return max(0.0, math.sqrt(ex * ex + ey * ey + ez * ez) - sradius[o])
    er = max(math.sqrt(lx * lx + ly * ly) - sdims[o, 0], 0.0)  # cylinder
    ez = max(abs(lz) - sdims[o, 1], 0.0)
    return max(0.0, math.sqrt(er * er + ez * ez) - sradius[o])


# ---------------------------------------------------------------------- one configuration
@njit(cache=True)
def segment_distance(C, R, D, kind, s, t):
    """Exact distance (m) between two point or segment cores ``s`` and ``t`` of the same arrays
    (Ericson 5.1.9, closest points of two segments)."""
    return axes_distance(C, R, s, D[s, 0] if kind[s] == SEGMENT else 0.0, t, D[t, 0] if kind[t] == SEGMENT else 0.0)


@njit(cache=True)
def axes_distance(C, R, s, hs, t, ht):
    """Exact distance (m) between the segments C[s] +- hs R[s, :, 2] and C[t] +- ht R[t, :, 2]
    (half-lengths m; 0: a point, whose rotation is not read)."""
    # segment s: C[s] + u * R[s, :, 2], u in [-hs, hs]; segment t likewise with v
    ux = uy = uz = vx = vy = vz = 0.0
    if hs > 0.0:
        ux, uy, uz = R[s, 0, 2], R[s, 1, 2], R[s, 2, 2]
    if ht > 0.0:
        vx, vy, vz = R[t, 0, 2], R[t, 1, 2], R[t, 2, 2]
    rx, ry, rz = C[s, 0] - C[t, 0], C[s, 1] - C[t, 1], C[s, 2] - C[t, 2]
    b = ux * vx + uy * vy + uz * vz
    c = ux * rx + uy * ry + uz * rz
    f = vx * rx + vy * ry + vz * rz
    denom = 1.0 - b * b  # unit directions
    u = 0.0
    if denom > 1e-12 and hs > 0.0:
        u = min(max((b * f - c) / denom, -hs), hs)
    v = b * u + f
    if v < -ht or v > ht:
        v = min(max(v, -ht), ht)
        u = min(max(b * v - c, -hs), hs)
    dx = rx + u * ux - v * vx
    dy = ry + u * uy - v * vy
    dz = rz + u * uz - v * vz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def segment_box_distance(C, R, D, kind, s, BC, BR, BD, o, T):
    """Exact distance (m) from point or segment core ``s`` (arrays C, R, D) to the solid box core ``o``
    (arrays BC, BR, BD; 0 when they meet): ``axis_box_distance``."""
    return axis_box_distance(C, R, D[s, 0] if kind[s] == SEGMENT else 0.0, s, BC, BR, BD, o, T)


@njit(cache=True)
def axis_box_distance(C, R, h, s, BC, BR, BD, o, T):
    """Exact distance (m) from the segment C[s] +- h R[s, :, 2] (half-length ``h`` m; 0: a point) to
    the solid box core ``o`` (arrays BC, BR, BD; 0 when they meet). In the box frame the squared
    distance along the segment, sum_j max(|p_j(t)| - h_j, 0)^2, is a convex piecewise quadratic in t in
    [0, 1]: it is minimised exactly on each piece between the t where a coordinate crosses a face
    plane. ``T`` (>= 8,) is scratch."""
    ax = ay = az = dx = dy = dz = 0.0
    ex = ey = ez = 0.0
    if h > 0.0:
        ex, ey, ez = R[s, 0, 2], R[s, 1, 2], R[s, 2, 2]
    for j in range(3):  # segment start and direction in the box frame
        lj = ((C[s, 0] - h * ex - BC[o, 0]) * BR[o, 0, j] + (C[s, 1] - h * ey - BC[o, 1]) * BR[o, 1, j]
              + (C[s, 2] - h * ez - BC[o, 2]) * BR[o, 2, j])
        vj = 2.0 * h * (ex * BR[o, 0, j] + ey * BR[o, 1, j] + ez * BR[o, 2, j])
        if j == 0:
            ax, dx = lj, vj
        elif j == 1:
            ay, dy = lj, vj
        else:
            az, dz = lj, vj
    # breakpoints in (0, 1), sorted by insertion
    n = 2
    T[0], T[1] = 0.0, 1.0
    for j in range(3):
        aj = ax if j == 0 else (ay if j == 1 else az)
        dj = dx if j == 0 else (dy if j == 1 else dz)
        if dj == 0.0:
            continue
        for sign in (-1.0, 1.0):
            t = (sign * BD[o, j] - aj) / dj
            if 0.0 < t < 1.0:
                T[n] = t
                n += 1
    for i in range(1, n):
        v = T[i]
        k = i - 1
        while k >= 0 and T[k] > v:
            T[k + 1] = T[k]
            k -= 1
        T[k + 1] = v
    best = np.inf
    for i in range(n - 1):
        t0, t1 = T[i], T[i + 1]
        tm = 0.5 * (t0 + t1)
        qa = qb = qc = 0.0  # f(t) = qa t^2 + qb t + qc on this piece
        for j in range(3):
            aj = ax if j == 0 else (ay if j == 1 else az)
            dj = dx if j == 0 else (dy if j == 1 else dz)
            pj = aj + tm * dj
            if pj > BD[o, j]:
                e = aj - BD[o, j]
            elif pj < -BD[o, j]:
                e = aj + BD[o, j]
            else:
                continue
            qa += dj * dj
            qb += 2.0 * e * dj
            qc += e * e
        t = t0
        if qa > 0.0:
            t = min(max(-qb / (2.0 * qa), t0), t1)
        value = min(qa * t * t + qb * t + qc, qa * t0 * t0 + qb * t0 + qc, qa * t1 * t1 + qb * t1 + qc)
        if value < best:
            best = value
    return math.sqrt(max(best, 0.0))


@njit(cache=True, inline="always")
def capsule_of(kind, radius, dims, s):
    """(half-length, radius) m of a capsule along robot shape s's z axis through its centre that holds
    the shape (itself for a capsule or sphere; a cylinder's rim; a mesh hull's ``bounding_capsule``),
    or (-1, 0) for a box (no such capsule is kept)."""
    k = kind[s]
    if k == POINT:
        return 0.0, radius[s]
    if k == SEGMENT:
        return dims[s, 0], radius[s]
    if k == CYLINDER:
        return dims[s, 1], dims[s, 0] + radius[s]
    if k == MESH:
        return dims[s, 2], dims[s, 3]
    return -1.0, 0.0


@njit(cache=True)
def shape_boxes(link, bound, C, box):
    """Axis-aligned boxes ``box`` (S, 6: lo, hi) of the shapes' bounding spheres and their union over
    the moving links (returned as lo x, y, z, hi x, y, z)."""
    ax, ay, az, bx, by, bz = np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf
    for s in range(link.shape[0]):
        for j in range(3):
            box[s, j] = C[s, j] - bound[s]
            box[s, 3 + j] = C[s, j] + bound[s]
        if link[s] != 0:
            ax, ay, az = min(ax, box[s, 0]), min(ay, box[s, 1]), min(az, box[s, 2])
            bx, by, bz = max(bx, box[s, 3]), max(by, box[s, 4]), max(bz, box[s, 5])
    return ax, ay, az, bx, by, bz


@njit(cache=True, inline="always")
def _apart(box, s, lo, hi, o, margin):
    return (box[s, 0] - hi[o, 0] >= margin or lo[o, 0] - box[s, 3] >= margin or box[s, 1] - hi[o, 1] >= margin
            or lo[o, 1] - box[s, 4] >= margin or box[s, 2] - hi[o, 2] >= margin or lo[o, 2] - box[s, 5] >= margin)


@njit(cache=True)
def check(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
          skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box):
    """Result code (``VALID``, ``LIMITS``, ``SCENE``, ``SELF``) of configuration ``q``; ``L``, ``C``,
    ``R``, ``W``, ``keep``, ``box`` are scratch arrays (see ``scratch``).

    Scene parts: the moving links' bounding box against the part's, then each shape's bounding sphere
    (its box, then the exact sphere-part distance), then the exact distance: closed-form for a capsule
    or sphere against a box, GJK otherwise (a cylinder or mesh hull after its bounding capsule
    against a box, ``capsule_of``). Self pairs: bounding spheres, then closed-form distances for
    capsule/sphere pairs and a box against a capsule or sphere, GJK otherwise (after the two shapes'
    bounding capsules)."""
    for i in range(q.shape[0]):
        if not (lower[i] <= q[i] <= upper[i]):
            return LIMITS
    link_frames(q, dh, L)
    pose_shapes(L, link, local, C, R, kind)
    ax, ay, az, bx, by, bz = shape_boxes(link, bound, C, box)
    for o in range(skind.shape[0]):
        if (ax - shi[o, 0] >= margin or slo[o, 0] - bx >= margin or ay - shi[o, 1] >= margin
                or slo[o, 1] - by >= margin or az - shi[o, 2] >= margin or slo[o, 2] - bz >= margin):
            continue
        for s in range(link.shape[0]):
            if link[s] == 0 or _apart(box, s, slo, shi, o, margin):
                continue  # the fixed base never meets the scene (the world refuses such scenes)
            if point_part_distance(C[s, 0], C[s, 1], C[s, 2], o, skind, sradius, srot, scenter, sdims, slo,
                                   shi) >= bound[s] + margin:
                continue
            r = radius[s] + sradius[o] + margin
            if kind[s] <= SEGMENT and skind[o] == BOX:
                if segment_box_distance(C, R, dims, kind, s, scenter, srot, sdims, o, W[:, 0]) < r:
                    return SCENE
                continue
            if skind[o] == BOX:
                h, c = capsule_of(kind, radius, dims, s)
                if h >= 0.0 and axis_box_distance(C, R, h, s, scenter, srot, sdims, o, W[:, 0]) >= c + sradius[o] + margin:
                    continue  # the shape's bounding capsule is clear of the box
            lo, up = gjk(kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o, verts, vstart[o], vcount[o], r,
                         True, W, keep)
            if collides(lo, up, r):
                return SCENE
    for p in range(pairs.shape[0]):
        s, t = pairs[p, 0], pairs[p, 1]
        dx, dy, dz = C[s, 0] - C[t, 0], C[s, 1] - C[t, 1], C[s, 2] - C[t, 2]
        reach = bound[s] + bound[t] + margin
        if dx * dx + dy * dy + dz * dz >= reach * reach:
            continue
        r = radius[s] + radius[t] + margin
        if kind[s] <= SEGMENT and kind[t] <= SEGMENT:
            if segment_distance(C, R, dims, kind, s, t) < r:
                return SELF
            continue
        if kind[s] == BOX and kind[t] <= SEGMENT:
            if segment_box_distance(C, R, dims, kind, t, C, R, dims, s, W[:, 0]) < r:
                return SELF
            continue
        hs, cs = capsule_of(kind, radius, dims, s)
        ht, ct = capsule_of(kind, radius, dims, t)
        if hs >= 0.0 and ht >= 0.0 and axes_distance(C, R, s, hs, t, ht) >= cs + ct + margin:
            continue  # their bounding capsules are apart
        lo, up = gjk(kind[s], C, R, dims, s, kind[t], C, R, dims, t, verts, 0, 0, r, True, W, keep)
        if collides(lo, up, r):
            return SELF
    return VALID


@njit(cache=True)
def check_with_axes(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                    skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                    L, C, R, W, keep, box, axes, hint):
    """``check``'s result code of ``q``, its tests in its order, with memory for the planners' callbacks
    (``packed_check``, ``packed_motion``; ``check`` itself, for batches and paths, has none).

    ``axes`` ((S O + P, 3)) and ``hint`` ((S O + P, 2) int): per pair (scene pair s O + o, then self
    pair S O + p) the direction whose separating plane last proved it apart (zeros: none yet) and
    where its mesh hulls' support climbs ended. Before GJK, a pair whose remembered direction still
    proves it apart by ``GJK_TOL`` more than asked is passed over, and a mesh whose vertex deepest
    along it lies within reach of a box collides: consecutive configurations of a plan are close, so
    one plane often separates a pair for many of them. Both are proofs (any direction's plane gives a
    true lower bound; a hull's vertex is on the hull) with ``GJK_TOL`` to spare, and GJK decides every
    pair farther than its tolerance from the decision the same way, so the code is ``check``'s (where
    a pair lies within 1e-7 m of its decision, GJK's own path may differ)."""
    O = skind.shape[0]
    for i in range(q.shape[0]):
        if not (lower[i] <= q[i] <= upper[i]):
            return LIMITS
    link_frames(q, dh, L)
    pose_shapes(L, link, local, C, R, kind)
    ax, ay, az, bx, by, bz = shape_boxes(link, bound, C, box)
    for o in range(skind.shape[0]):
        if (ax - shi[o, 0] >= margin or slo[o, 0] - bx >= margin or ay - shi[o, 1] >= margin
                or slo[o, 1] - by >= margin or az - shi[o, 2] >= margin or slo[o, 2] - bz >= margin):
            continue
        for s in range(link.shape[0]):
            if link[s] == 0 or _apart(box, s, slo, shi, o, margin):
                continue  # the fixed base never meets the scene (the world refuses such scenes)
            if point_part_distance(C[s, 0], C[s, 1], C[s, 2], o, skind, sradius, srot, scenter, sdims, slo,
                                   shi) >= bound[s] + margin:
                continue
            r = radius[s] + sradius[o] + margin
            if kind[s] <= SEGMENT and skind[o] == BOX:
                if segment_box_distance(C, R, dims, kind, s, scenter, srot, sdims, o, W[:, 0]) < r:
                    return SCENE
                continue
            if skind[o] == BOX:
                h, c = capsule_of(kind, radius, dims, s)
                if h >= 0.0 and axis_box_distance(C, R, h, s, scenter, srot, sdims, o, W[:, 0]) >= c + sradius[o] + margin:
                    continue  # the shape's bounding capsule is clear of the box
            row = s * O + o
            if _remembered_apart(axes, hint, row, kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o,
                                 verts, vstart[o], vcount[o], keep, r):
                continue
            if kind[s] == MESH and skind[o] == BOX and hint[row, 0] >= 0 and _vertex_in_box(
                    C, R, s, verts, hint[row, 0], scenter, srot, sdims, o, r):
                return SCENE
            lo, up, vx, vy, vz = gjk_axis(kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o, verts,
                                          vstart[o], vcount[o], r, True, W, keep)
            if collides(lo, up, r):
                return SCENE
            axes[row, 0], axes[row, 1], axes[row, 2] = vx, vy, vz
            hint[row, 0], hint[row, 1] = keep[6], keep[7]
    for p in range(pairs.shape[0]):
        s, t = pairs[p, 0], pairs[p, 1]
        dx, dy, dz = C[s, 0] - C[t, 0], C[s, 1] - C[t, 1], C[s, 2] - C[t, 2]
        reach = bound[s] + bound[t] + margin
        if dx * dx + dy * dy + dz * dz >= reach * reach:
            continue
        r = radius[s] + radius[t] + margin
        if kind[s] <= SEGMENT and kind[t] <= SEGMENT:
            if segment_distance(C, R, dims, kind, s, t) < r:
                return SELF
            continue
        if kind[s] == BOX and kind[t] <= SEGMENT:
            if segment_box_distance(C, R, dims, kind, t, C, R, dims, s, W[:, 0]) < r:
                return SELF
            continue
        hs, cs = capsule_of(kind, radius, dims, s)
        ht, ct = capsule_of(kind, radius, dims, t)
        if hs >= 0.0 and ht >= 0.0 and axes_distance(C, R, s, hs, t, ht) >= cs + ct + margin:
            continue  # their bounding capsules are apart
        row = link.shape[0] * O + p
        if _remembered_apart(axes, hint, row, kind[s], C, R, dims, s, kind[t], C, R, dims, t, verts, 0, 0, keep, r):
            continue
        lo, up, vx, vy, vz = gjk_axis(kind[s], C, R, dims, s, kind[t], C, R, dims, t, verts, 0, 0, r, True, W, keep)
        if collides(lo, up, r):
            return SELF
        axes[row, 0], axes[row, 1], axes[row, 2] = vx, vy, vz
        hint[row, 0], hint[row, 1] = keep[6], keep[7]
    return VALID


@njit(cache=True, inline="always")
def _vertex_in_box(C, R, s, verts, v, BC, BR, BD, o, r):
    """Whether vertex row ``v`` of robot mesh shape ``s``, posed, lies closer than ``r`` - ``GJK_TOL``
    to the box core ``o`` (or inside it by more than ``GJK_TOL``): a proof that the hull and the box
    are closer than ``r`` that GJK would reach too."""
    x, y, z = verts[v, 0], verts[v, 1], verts[v, 2]
    dx = C[s, 0] + R[s, 0, 0] * x + R[s, 0, 1] * y + R[s, 0, 2] * z - BC[o, 0]
    dy = C[s, 1] + R[s, 1, 0] * x + R[s, 1, 1] * y + R[s, 1, 2] * z - BC[o, 1]
    dz = C[s, 2] + R[s, 2, 0] * x + R[s, 2, 1] * y + R[s, 2, 2] * z - BC[o, 2]
    outside, depth = 0.0, np.inf
    for j in range(3):
        e = abs(dx * BR[o, 0, j] + dy * BR[o, 1, j] + dz * BR[o, 2, j]) - BD[o, j]
        if e > 0.0:
            outside += e * e
        depth = min(depth, -e)
    if outside > 0.0:
        return math.sqrt(outside) < r - GJK_TOL
    return r > GJK_TOL or depth > GJK_TOL


@njit(cache=True, inline="always")
def _remembered_apart(axes, hint, row, kA, CA, RA, DA, iA, kB, CB, RB, DB, iB, verts, v0, vn, keep, r):
    """Whether pair ``row``'s remembered direction (``check_with_axes``) proves it at least
    ``r`` + ``GJK_TOL`` apart (m); its climbs start where they last ended and leave their ends."""
    vx, vy, vz = axes[row, 0], axes[row, 1], axes[row, 2]
    if vx == 0.0 and vy == 0.0 and vz == 0.0:
        return False
    keep[6], keep[7] = hint[row, 0], hint[row, 1]
    apart = axis_bound(kA, CA, RA, DA, iA, kB, CB, RB, DB, iB, verts, v0, vn, keep, vx, vy, vz) >= r + GJK_TOL
    hint[row, 0], hint[row, 1] = keep[6], keep[7]
    return apart


@njit(cache=True)
def scratch(n, shapes):
    """Scratch arrays for ``check``: link frames, shape centres and rotations, simplex, indices, boxes."""
    return (np.empty((n + 1, 3, 4)), np.empty((shapes, 3)), np.empty((shapes, 3, 3)), np.empty((8, 3)),
            np.empty(8, dtype=np.int64), np.empty((shapes, 6)))


@njit(cache=True)
def check_one(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
              skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``check`` with its own scratch arrays."""
    L, C, R, W, keep, box = scratch(q.shape[0], link.shape[0])
    return check(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                 skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box)


_CHUNK = 64


@njit(cache=True)
def check_rows(Q, out, start, stop, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
               skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``out[i] = check(Q[i]) == VALID`` for rows ``start``..``stop - 1`` of ``Q`` (m, n), one thread
    (the chunk worker of ``check_batch``)."""
    L, C, R, W, keep, box = scratch(Q.shape[1], link.shape[0])
    for i in range(start, stop):
        out[i] = check(Q[i], dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius,
                       srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box) == VALID


@njit(cache=True, parallel=True)
def check_batch(Q, out, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``check_rows`` over all rows of ``Q`` in chunks spread over numba's threads."""
    m = Q.shape[0]
    chunks = (m + _CHUNK - 1) // _CHUNK
    for c in prange(chunks):
        check_rows(Q, out, c * _CHUNK, min(m, (c + 1) * _CHUNK), dh, lower, upper, link, kind, radius, local, dims,
                   bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin)


@njit(cache=True)
def check_motion(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                 skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """Whether the states a + (b - a) k / steps, k = 0..steps, are all valid, checked raked: both ends,
    then the odd multiples of the largest power of two below ``steps``, then of half of it, and so on,
    so each round is a comb of states spread over the whole edge, each finer than the last. Returns
    (valid, states checked)."""
    L, C, R, W, keep, box = scratch(a.shape[0], link.shape[0])
    return raked_motion(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius,
                        srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box,
                        np.empty(a.shape[0]))


@njit(cache=True)
def raked_motion(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                 skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                 L, C, R, W, keep, box, q):
    """``check_motion`` with the caller's scratch arrays (``scratch``, and ``q`` (n,))."""
    count = 0
    for end in range(2):
        kk = 0 if end == 0 else steps
        for i in range(a.shape[0]):
            q[i] = a[i] + (b[i] - a[i]) * (kk / steps)
        count += 1
        if check(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot,
                 scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box) != VALID:
            return False, count
    valid, inner = raked_interior(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind,
                                  sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W,
                                  keep, box, q)
    return valid, count + inner


@njit(cache=True)
def raked_interior(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                   skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                   L, C, R, W, keep, box, q):
    """Whether the states a + (b - a) k / steps, 0 < k < steps, are valid, checked raked (every
    largest-power-of-two stride first, then the halves between): ``raked_motion`` after its ends.
    Returns (valid, states checked)."""
    count = 0
    stride = 1
    while stride * 2 < steps:
        stride *= 2
    while stride >= 1:
        for kk in range(stride, steps, 2 * stride):
            for i in range(a.shape[0]):
                q[i] = a[i] + (b[i] - a[i]) * (kk / steps)
            count += 1
            if check(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot,
                     scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box) != VALID:
                return False, count
        stride //= 2
    return True, count


@njit(cache=True)
def raked_from(first, a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
               skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
               L, C, R, W, keep, box, q, axes, hint):
    """``raked_motion``, the end ``a`` left unchecked when ``first`` is 1 (OMPL's ``checkMotion``
    assumes its first state valid), each state checked by ``check_with_axes`` with ``axes`` and
    ``hint``."""
    count = 0
    stride = 1
    while stride * 2 < steps:
        stride *= 2
    for end in range(first, 2):
        kk = 0 if end == 0 else steps
        for i in range(a.shape[0]):
            q[i] = a[i] + (b[i] - a[i]) * (kk / steps)
        count += 1
        if check_with_axes(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot,
                           scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box, axes,
                           hint) != VALID:
            return False, count
    while stride >= 1:
        for kk in range(stride, steps, 2 * stride):
            for i in range(a.shape[0]):
                q[i] = a[i] + (b[i] - a[i]) * (kk / steps)
            count += 1
            if check_with_axes(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius,
                               srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box,
                               axes, hint) != VALID:
                return False, count
        stride //= 2
    return True, count


@njit(cache=True)
def contact_bounds(q, dh, link, kind, radius, local, dims, bound, pairs,
                   skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, out):
    """GJK bounds for every pair that ``check`` looks at, for explaining a collision: ``out`` (S * O + P, 3)
    gets (lower, upper, radius + margin) per robot-shape/part pair (row s * O + o; NaN where the pair is
    skipped or provably apart) and then per self pair."""
    L, C, R, W, keep, box = scratch(q.shape[0], link.shape[0])
    link_frames(q, dh, L)
    pose_shapes(L, link, local, C, R, kind)
    O = skind.shape[0]
    out[:] = np.nan
    for s in range(link.shape[0]):
        if link[s] == 0:
            continue
        for o in range(O):
            if point_part_distance(C[s, 0], C[s, 1], C[s, 2], o, skind, sradius, srot, scenter, sdims, slo, shi) >= bound[s] + margin:
                continue
            r = radius[s] + sradius[o] + margin
            lo, up = gjk(kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o, verts, vstart[o], vcount[o], r,
                         False, W, keep)
            out[s * O + o, 0], out[s * O + o, 1], out[s * O + o, 2] = lo, up, r
    base = link.shape[0] * O
    for p in range(pairs.shape[0]):
        s, t = pairs[p, 0], pairs[p, 1]
        r = radius[s] + radius[t] + margin
        lo, up = gjk(kind[s], C, R, dims, s, kind[t], C, R, dims, t, verts, 0, 0, r, False, W, keep)
        out[base + p, 0], out[base + p, 1], out[base + p, 2] = lo, up, r


@njit(cache=True)
def clearance(q, dh, link, kind, radius, local, dims, bound,
              skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, sfloor, max_distance):
    """A lower bound (m) on the smallest distance between the robot's shapes and the scene parts (the
    base against floor parts not counted), capped at ``max_distance``. Where two cores intersect the
    pair counts as -(its sweep radius), or -1e-9 m for unrounded shapes: negative means penetrating."""
    L, C, R, W, keep, box = scratch(q.shape[0], link.shape[0])
    link_frames(q, dh, L)
    pose_shapes(L, link, local, C, R, kind)
    best = max_distance
    for s in range(link.shape[0]):
        for o in range(skind.shape[0]):
            if link[s] == 0 and sfloor[o]:
                continue
            near = point_part_distance(C[s, 0], C[s, 1], C[s, 2], o, skind, sradius, srot, scenter, sdims, slo, shi)
            if near - bound[s] >= best:
                continue
            r = radius[s] + sradius[o]
            lo, up = gjk(kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o, verts, vstart[o], vcount[o], r,
                         False, W, keep)
            d = lo - r if up > 0.0 else -max(r, 1e-9)
            if d < best:
                best = d
    return best


@njit(cache=True)
def check_edge(a, b, resolution, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
               skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``check_motion`` with OMPL's state count: ceil(|b - a| / resolution) segments (Euclidean norm,
    rad), at least one. Returns (valid, states checked)."""
    total = 0.0
    for i in range(a.shape[0]):
        total += (b[i] - a[i]) ** 2
    steps = max(1, int(math.ceil(math.sqrt(total) / resolution)))
    return check_motion(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                        skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin)


@njit(cache=True)
def check_segment(a, b, resolution, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                  skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``check_motion`` with World's state count: ceil(max_i |b_i - a_i| / resolution) segments, at
    least one. Returns (valid, states checked), or (False, -1) without checking anything when ``a`` or
    ``b`` holds NaN or infinity."""
    largest = 0.0
    for i in range(a.shape[0]):
        if not (math.isfinite(a[i]) and math.isfinite(b[i])):
            return False, -1
        largest = max(largest, abs(b[i] - a[i]))
    steps = max(1, int(math.ceil(largest / resolution)))
    return check_motion(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                        skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin)


@njit(cache=True)
def check_motions(A, B, steps, out, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                  skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``out[j]`` = whether the straight motion ``A[j] -> B[j]`` ((m, n) each) is valid at its
    ``steps[j]`` + 1 states (``check_motion``: raked, both ends, stopping at the first invalid state),
    for every j, in one call: a whole path's dense re-check, or a simplification pass's edges. Returns
    the number of states checked."""
    total = 0
    for j in range(A.shape[0]):
        valid, count = check_motion(A[j], B[j], steps[j], dh, lower, upper, link, kind, radius, local, dims,
                                    bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts,
                                    slo, shi, margin)
        out[j] = valid
        total += count
    return total


# ---------------------------------------------------------------------- packed arguments
# One call from Python pays numba's dispatch per argument (typing and unboxing each array: about as
# much as a whole configuration check for the 22 arrays above), so the callbacks OMPL makes hundreds
# of times a plan take the arrays packed into one float64 and one int64 array (``pack``), with the
# scratch arrays inside, and unpack them as views in compiled code.

_FLOAT_PARTS = ("dh", "lower", "upper", "radius", "local", "dims", "bound", "sradius", "srot", "scenter", "sdims",
                "verts", "slo", "shi", "margin", "L", "C", "R", "W", "box", "q", "axes")
_INT_PARTS = ("link", "kind", "pairs", "skind", "vstart", "vcount", "keep", "hint")
_HEADER = 8  # n, dh columns, shapes S, dims columns, self pairs P, parts O, vertices V, vertex columns


def pack(args: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The checker's ``args`` (``*robot``, ``*scene``, ``margin``, as ``check_one`` takes them) and
    scratch arrays for one configuration, as (F (float64,), I (int64,)) for ``unpack``: I holds the
    sizes, then the offsets of each float part in F, then of each int part in I."""
    (dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
     skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin) = args
    n, S, O = dh.shape[0], link.shape[0], skind.shape[0]
    floats = dict(dh=dh, lower=lower, upper=upper, radius=radius, local=local, dims=dims, bound=bound,
                  sradius=sradius, srot=srot, scenter=scenter, sdims=sdims, verts=verts, slo=slo, shi=shi,
                  margin=np.array([margin]), L=np.zeros((n + 1, 3, 4)), C=np.zeros((S, 3)), R=np.zeros((S, 3, 3)),
                  W=np.zeros((8, 3)), box=np.zeros((S, 6)), q=np.zeros(n), axes=np.zeros((S * O + len(pairs), 3)))
    ints = dict(link=link, kind=kind, pairs=pairs, skind=skind, vstart=vstart, vcount=vcount,
                keep=np.zeros(8, dtype=np.int64), hint=np.full((S * O + len(pairs), 2), -1, dtype=np.int64))
    if sdims.shape != (O, 3) or srot.shape != (O, 3, 3) or local.shape != (S, 3, 4):
        raise ValueError("pack: unexpected array shapes")
    head = [n, dh.shape[1], S, dims.shape[1], pairs.shape[0], O, verts.shape[0], verts.shape[1]]
    I_start = _HEADER + len(_FLOAT_PARTS) + len(_INT_PARTS)
    offsets, at = [], 0
    for name in _FLOAT_PARTS:
        offsets.append(at)
        at += floats[name].size
    F = np.concatenate([np.ascontiguousarray(floats[name], dtype=np.float64).ravel() for name in _FLOAT_PARTS])
    int_offsets, at = [], I_start
    for name in _INT_PARTS:
        int_offsets.append(at)
        at += ints[name].size
    I = np.concatenate([np.array(head + offsets + int_offsets, dtype=np.int64)]
                       + [np.ascontiguousarray(ints[name], dtype=np.int64).ravel() for name in _INT_PARTS])
    return F, I


@intrinsic
def _at(typingctx, arr, offset):
    """A pointer to element ``offset`` of the contiguous 1-D array ``arr`` (for ``carray`` views)."""
    sig = types.CPointer(arr.dtype)(arr, types.intp)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(ary.data, [args[1]])

    return sig, codegen


@intrinsic
def _at(typingctx, arr, offset):
    """A pointer to element ``offset`` of the contiguous 1-D array ``arr`` (for ``carray`` views)."""
    sig = types.CPointer(arr.dtype)(arr, types.intp)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(ary.data, [args[1]])

    return sig, codegen


@njit(cache=True)
def unpack(F, I):
    """The arrays ``pack`` packed, as views: (dh, lower, upper, link, kind, radius, local, dims, bound,
    pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W,
    keep, box, q, axes, hint), in ``check_with_axes``' argument order, with ``q`` ((n,) scratch) before
    ``axes``. The views are ``carray``s on the two arrays' memory (a few ns each; slicing and
    reshaping cost about 100 ns a view): valid while ``F`` and ``I`` are."""
    n, hc, S, dc, P, O, V, vc = I[0], I[1], I[2], I[3], I[4], I[5], I[6], I[7]
    f, g = _HEADER, _HEADER + 22
    dh = carray(_at(F, I[f]), (n, hc))
    lower, upper = carray(_at(F, I[f + 1]), n), carray(_at(F, I[f + 2]), n)
    radius = carray(_at(F, I[f + 3]), S)
    local = carray(_at(F, I[f + 4]), (S, 3, 4))
    dims = carray(_at(F, I[f + 5]), (S, dc))
    bound = carray(_at(F, I[f + 6]), S)
    sradius = carray(_at(F, I[f + 7]), O)
    srot = carray(_at(F, I[f + 8]), (O, 3, 3))
    scenter = carray(_at(F, I[f + 9]), (O, 3))
    sdims = carray(_at(F, I[f + 10]), (O, 3))
    verts = carray(_at(F, I[f + 11]), (V, vc))
    slo = carray(_at(F, I[f + 12]), (O, 3))
    shi = carray(_at(F, I[f + 13]), (O, 3))
    margin = F[I[f + 14]]
    L = carray(_at(F, I[f + 15]), (n + 1, 3, 4))
    C = carray(_at(F, I[f + 16]), (S, 3))
    R = carray(_at(F, I[f + 17]), (S, 3, 3))
    W = carray(_at(F, I[f + 18]), (8, 3))
    box = carray(_at(F, I[f + 19]), (S, 6))
    q = carray(_at(F, I[f + 20]), n)
    axes = carray(_at(F, I[f + 21]), (S * O + P, 3))
    link, kind = carray(_at(I, I[g]), S), carray(_at(I, I[g + 1]), S)
    pairs = carray(_at(I, I[g + 2]), (P, 2))
    skind, vstart, vcount = carray(_at(I, I[g + 3]), O), carray(_at(I, I[g + 4]), O), carray(_at(I, I[g + 5]), O)
    keep = carray(_at(I, I[g + 6]), 8)
    hint = carray(_at(I, I[g + 7]), (S * O + P, 2))
    return (dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot, scenter, sdims,
            vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box, q, axes, hint)


@njit(cache=True)
def packed_check(q, F, I):
    """``check`` of configuration ``q`` ((n,) rad) on packed arrays (``pack``): its result code."""
    (dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot, scenter, sdims,
     vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box, _, axes, hint) = unpack(F, I)
    return check_with_axes(q, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot,
                           scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box, axes, hint)


@njit(cache=True)
def packed_motion(a, b, resolution, F, I):
    """OMPL's ``checkMotion(a, b)`` on packed arrays (``pack``): the states of ``check_edge``
    (ceil(|b - a| / resolution) segments, Euclidean, rad), raked, with ``a`` assumed valid and left
    unchecked, as OMPL's own validator assumes. Returns the states checked, negated when the motion is
    invalid."""
    (dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius, srot, scenter, sdims,
     vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box, q, axes, hint) = unpack(F, I)
    total = 0.0
    for i in range(a.shape[0]):
        total += (b[i] - a[i]) ** 2
    steps = max(1, int(math.ceil(math.sqrt(total) / resolution)))
    valid, count = raked_from(1, a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                              skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                              L, C, R, W, keep, box, q, axes, hint)
    return count if valid else -count
