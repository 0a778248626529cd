"""Straight motions checked with proven skips (numba, cached on disk): after each checked state, the
smallest clearance of the robot's shapes to the scene and to each other, divided by how far each can
move per state (``motion_rates``), proves the next states valid without checking them.

A turn of joint j by dq moves a point of the robot at most |dq| times its distance to the joint's
axis; ``reach`` (n, S) bounds that distance per joint and shape for every configuration
(``envs.collision.fast.checker.joint_reach``), so along the motion a -> b in ``steps`` steps a shape
moves at most sum_j |b_j - a_j| / steps * reach[j, s] per step, and a pair at clearance d (beyond
``margin``) stays apart for d / rate steps. The verdict is ``kernels.check_motion``'s: every checked
state is decided by ``check``'s own tests, every skipped one is proven valid with ``SKIP_EPS`` to
spare, and the skipped states' joint limits are compared one by one.

The arrays are ``envs.collision.fast.kernels``'s (``*robot``, ``*scene``, ``margin``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from envs.collision.fast.gjk import BOX, SEGMENT, collides, gjk
from envs.collision.fast.kernels import (axes_distance, axis_box_distance, capsule_of, link_frames, point_part_distance,
                                         pose_shapes, raked_motion, scratch, segment_box_distance, segment_distance,
                                         shape_boxes)


#: Clearance (m) kept beyond ``margin`` before any state is skipped: covers the round-off of the states
#: a + (b - a) k / steps and GJK's tolerance (1e-7 m), so a skipped state is one ``check`` calls valid.
SKIP_EPS = 1e-6

#: At most this many states are skipped after one checked state (a longer reach makes more pairs need
#: their exact distance; measured on the thesis query and the Panda problems).
SKIP_CAP = 32

#: A motion whose consecutive states may move a point of the robot farther than this (m) is checked
#: raked instead (``check_motion``): one clearance would rarely prove a neighbour valid (OMPL's edges
#: at 0.05 rad: 40-70 mm on the IRB140; the dense re-check at 0.2 degrees: 4-6 mm), and raking
#: finds a collision early.
SWEEP_MAX_STEP = 0.02

#: After skipping m states, the next state from the same end asks for at most 2 m + GROW (clearance
#: changes slowly along a motion, and asking for more than can be had costs exact distances).
GROW = 4


@njit(cache=True)
def motion_rates(a, b, steps, reach, link, pairs, rate, prate):
    """Bounds (m) on how far any point of each robot shape moves between two consecutive states of the
    motion a -> b in ``steps`` equal steps, against the scene (``rate`` (S,)) and relative to the other
    shape of each self pair (``prate`` (P,)). ``reach`` (n, S): ``reach[j, s]`` bounds the distance
    from joint j's axis to any point of shape s (0 where joint j does not move it), so a turn by dq
    moves such a point by at most |dq| reach[j, s]; joints below both shapes of a pair move them
    rigidly together."""
    for s in range(link.shape[0]):
        v = 0.0
        for j in range(reach.shape[0]):
            v += abs(b[j] - a[j]) * reach[j, s]
        rate[s] = v / steps * (1.0 + 1e-9)
    for p in range(pairs.shape[0]):
        s, t = pairs[p, 0], pairs[p, 1]
        if link[s] > link[t]:
            s, t = t, s
        v = 0.0
        for j in range(link[s], link[t]):
            v += abs(b[j] - a[j]) * reach[j, t]
        prate[p] = v / steps * (1.0 + 1e-9)


@njit(cache=True)
def free_steps(q, cap, rate, prate, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
               skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box):
    """-1 when ``q`` is invalid (the same verdict as ``check``: every pair is decided by the same tests
    and the same GJK iterates), else how many of the next states of the motion are proven valid
    without checking them, up to ``cap``: the smallest over all pairs of (clearance - margin - SKIP_EPS)
    / rate, with ``rate``/``prate`` from ``motion_rates`` (a pair at clearance d stays apart while its
    shapes move less than d together). Pairs whose bounding spheres are farther than the reach asked
    are not computed (the bound is enough); the others get their exact distance (closed forms) or
    GJK's lower bound."""
    for i in range(q.shape[0]):
        if not (lower[i] <= q[i] <= upper[i]):
            return -1.0
    link_frames(q, dh, L)
    pose_shapes(L, link, local, C, R, kind)
    ax, ay, az, bx, by, bz = shape_boxes(link, bound, C, box)
    best = float(cap)
    top = 0.0
    for s in range(link.shape[0]):
        if link[s] != 0 and rate[s] > top:
            top = rate[s]
    for o in range(skind.shape[0]):
        gx = max(ax - shi[o, 0], slo[o, 0] - bx, 0.0)
        gy = max(ay - shi[o, 1], slo[o, 1] - by, 0.0)
        gz = max(az - shi[o, 2], slo[o, 2] - bz, 0.0)
        if math.sqrt(gx * gx + gy * gy + gz * gz) - margin >= top * best + SKIP_EPS:
            continue
        for s in range(link.shape[0]):
            if link[s] == 0:
                continue  # the fixed base never meets the scene (the world refuses such scenes)
            need = rate[s] * best + SKIP_EPS
            if point_part_distance(C[s, 0], C[s, 1], C[s, 2], o, skind, sradius, srot, scenter, sdims, slo,
                                   shi) - bound[s] - margin >= need:
                continue
            r = radius[s] + sradius[o]
            if kind[s] <= SEGMENT and skind[o] == BOX:
                dist = segment_box_distance(C, R, dims, kind, s, scenter, srot, sdims, o, W[:, 0])
                if dist < r + margin:
                    return -1.0
            else:
                if skind[o] == BOX:
                    h, c = capsule_of(kind, radius, dims, s)
                    if h >= 0.0 and axis_box_distance(
                            C, R, h, s, scenter, srot, sdims, o, W[:, 0]) - c - sradius[o] - margin >= need:
                        continue  # the shape's bounding capsule is clear of the box by the reach asked
                lo, up = gjk(kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o, verts, vstart[o], vcount[o],
                             r + margin + need, True, W, keep)
                if lo >= r + margin + need:
                    continue
                if lo < r + margin:
                    lo, up = gjk(kind[s], C, R, dims, s, skind[o], scenter, srot, sdims, o, verts, vstart[o],
                                 vcount[o], r + margin, True, W, keep)
                    if collides(lo, up, r + margin):
                        return -1.0
                dist = lo
            if rate[s] > 0.0:
                best = min(best, max(0.0, (dist - r - margin - SKIP_EPS) / rate[s]))
    for p in range(pairs.shape[0]):
        s, t = pairs[p, 0], pairs[p, 1]
        need = prate[p] * best + SKIP_EPS
        dx, dy, dz = C[s, 0] - C[t, 0], C[s, 1] - C[t, 1], C[s, 2] - C[t, 2]
        reach = bound[s] + bound[t] + margin
        if dx * dx + dy * dy + dz * dz >= (reach + need) * (reach + need):
            continue
        r = radius[s] + radius[t]
        if kind[s] <= SEGMENT and kind[t] <= SEGMENT:
            dist = segment_distance(C, R, dims, kind, s, t)
            if dist < r + margin:
                return -1.0
        elif kind[s] == BOX and kind[t] <= SEGMENT:
            dist = segment_box_distance(C, R, dims, kind, t, C, R, dims, s, W[:, 0])
            if dist < r + margin:
                return -1.0
        else:
            hs, cs = capsule_of(kind, radius, dims, s)
            ht, ct = capsule_of(kind, radius, dims, t)
            if hs >= 0.0 and ht >= 0.0 and axes_distance(C, R, s, hs, t, ht) - cs - ct - margin >= need:
                continue  # their bounding capsules are apart by the reach asked
            lo, up = gjk(kind[s], C, R, dims, s, kind[t], C, R, dims, t, verts, 0, 0, r + margin + need, True, W, keep)
            if lo >= r + margin + need:
                continue
            if lo < r + margin:
                lo, up = gjk(kind[s], C, R, dims, s, kind[t], C, R, dims, t, verts, 0, 0, r + margin, True, W, keep)
                if collides(lo, up, r + margin):
                    return -1.0
            dist = lo
        if prate[p] > 0.0:
            best = min(best, max(0.0, (dist - r - margin - SKIP_EPS) / prate[p]))
    return best


@njit(cache=True)
def _in_limits(a, b, k, steps, lower, upper, q):
    for i in range(a.shape[0]):
        q[i] = a[i] + (b[i] - a[i]) * (k / steps)
        if not (lower[i] <= q[i] <= upper[i]):
            return False
    return True


@njit(cache=True)
def sweep_motion(a, b, steps, cap, reach, rate, prate, dh, lower, upper, link, kind, radius, local, dims, bound,
                 pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                 L, C, R, W, keep, box, q):
    """Whether the states a + (b - a) k / steps, k = 0..steps, are all valid: the same verdict as
    ``check_motion``, found by checking states alternately from both ends and skipping the states that
    ``free_steps`` proves valid (their joint limits still compared one by one); raked as
    ``check_motion`` when the states are more than ``SWEEP_MAX_STEP`` apart. ``rate``, ``prate``,
    ``q`` and the rest are scratch. Returns (valid, states checked)."""
    motion_rates(a, b, steps, reach, link, pairs, rate, prate)
    if rate.max() > SWEEP_MAX_STEP:
        return raked_motion(a, b, steps, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind,
                            sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep,
                            box, q)
    return _sweep_between(a, b, steps, 0, steps, cap, cap, cap, rate, prate, dh, lower, upper, link, kind, radius,
                          local, dims, bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo,
                          shi, margin, L, C, R, W, keep, box, q)


@njit(cache=True)
def _sweep_between(a, b, steps, front, back, reach_front, reach_back, cap, rate, prate, dh, lower, upper, link, kind,
                   radius, local, dims, bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts,
                   slo, shi, margin, L, C, R, W, keep, box, q):
    """``sweep_motion``'s loop over the states ``front``..``back`` of a -> b not yet decided (the others
    valid), asking at most ``reach_front``/``reach_back`` skips from each end. Returns (valid, states
    checked)."""
    count = 0
    from_front = True
    while front <= back:
        k = front if from_front else back
        _in_limits(a, b, k, steps, lower, upper, q)
        count += 1
        ask = min(reach_front if from_front else reach_back, back - front)
        f = free_steps(q, ask, rate, prate, dh, lower, upper, link, kind, radius, local, dims,
                       bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                       L, C, R, W, keep, box)
        if f < 0.0:
            return False, count
        m = int(f)
        for j in range(1, m + 1):
            if not _in_limits(a, b, k + j if from_front else k - j, steps, lower, upper, q):
                return False, count
        if from_front:
            front += 1 + m
            reach_front = min(cap, 2 * m + GROW)
        else:
            back -= 1 + m
            reach_back = min(cap, 2 * m + GROW)
        from_front = not from_front
    return True, count


@njit(cache=True)
def sweep_motions(A, B, steps, out, cap, reach, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                  skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``check_motions`` by ``sweep_motion``: ``out[j]`` = whether ``A[j] -> B[j]`` is valid at its
    ``steps[j]`` + 1 states. Returns the number of states checked (skipped ones not counted)."""
    L, C, R, W, keep, box = scratch(A.shape[1], link.shape[0])
    rate, prate, q = np.empty(link.shape[0]), np.empty(pairs.shape[0]), np.empty(A.shape[1])
    total = 0
    for j in range(A.shape[0]):
        valid, count = sweep_motion(A[j], B[j], steps[j], cap, reach, rate, prate, dh, lower, upper, link, kind, radius,
                                    local, dims, bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount,
                                    verts, slo, shi, margin, L, C, R, W, keep, box, q)
        out[j] = valid
        total += count
    return total


@njit(cache=True)
def _skipped_in_limits(a, b, k, m, direction, steps, lower, upper, q):
    """Whether the states k + direction * j, j = 1..m, of a -> b in ``steps`` steps are within limits."""
    for j in range(1, m + 1):
        if not _in_limits(a, b, k + direction * j, steps, lower, upper, q):
            return False
    return True


@njit(cache=True)
def sweep_path(P, steps, out, cap, reach, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
               skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """``sweep_motions`` over the segments ``P[j] -> P[j + 1]`` of a path ((N, n) rad; ``steps`` (N - 1,),
    ``out`` (N - 1,) bool), each vertex checked once for the two segments it ends: its clearance
    proves states of both, against the larger of their two rates (each skipped state moves no more
    than that from the vertex). The same verdicts as ``sweep_motions`` on the segments; a segment
    raked there is raked here. Returns the number of states checked."""
    N, n, S, K = P.shape[0], P.shape[1], link.shape[0], pairs.shape[0]
    L, C, R, W, keep, box = scratch(n, S)
    rates, prates = np.empty((max(N - 1, 0), S)), np.empty((max(N - 1, 0), K))
    swept = np.zeros(max(N - 1, 0), dtype=np.bool_)
    for j in range(N - 1):
        motion_rates(P[j], P[j + 1], steps[j], reach, link, pairs, rates[j], prates[j])
        swept[j] = rates[j].max() <= SWEEP_MAX_STEP
    rate, prate, q = np.empty(S), np.empty(K), np.empty(n)
    free = np.zeros(N)  # per vertex: -1 invalid, else the states proven valid on either side
    total = 0
    for v in range(N):
        left, right = v > 0 and swept[v - 1], v < N - 1 and swept[v]
        if not (left or right):
            continue
        rate[:] = 0.0
        prate[:] = 0.0
        ask = 0
        for j in (v - 1, v):
            if (j == v - 1 and left) or (j == v and right):
                rate[:] = np.maximum(rate, rates[j])
                prate[:] = np.maximum(prate, prates[j])
                ask = max(ask, min(cap, steps[j]))
        total += 1
        free[v] = free_steps(P[v], ask, rate, prate, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                             skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                             L, C, R, W, keep, box)
    for j in range(N - 1):
        a, b, k = P[j], P[j + 1], steps[j]
        if not swept[j]:
            valid, count = raked_motion(a, b, k, dh, lower, upper, link, kind, radius, local, dims, bound, pairs,
                                        skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin,
                                        L, C, R, W, keep, box, q)
            out[j] = valid
            total += count
            continue
        if free[j] < 0.0 or free[j + 1] < 0.0:
            out[j] = False
            continue
        m0, m1 = min(int(free[j]), k), min(int(free[j + 1]), k)
        if not (_skipped_in_limits(a, b, 0, m0, 1, k, lower, upper, q)
                and _skipped_in_limits(a, b, k, m1, -1, k, lower, upper, q)):
            out[j] = False
            continue
        valid, count = _sweep_between(a, b, k, 1 + m0, k - 1 - m1, min(cap, 2 * m0 + GROW), min(cap, 2 * m1 + GROW),
                                      cap, rates[j], prates[j], dh, lower, upper, link, kind, radius, local, dims,
                                      bound, pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo,
                                      shi, margin, L, C, R, W, keep, box, q)
        out[j] = valid
        total += count
    return total
