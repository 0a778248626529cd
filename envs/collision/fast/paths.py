"""A whole path smoothed in one compiled call (numba, cached on disk): OMPL 2.0.1's
``PathSimplifier::smoothBSpline`` as ``planners.smoothing.smooth_bspline`` runs it in numpy, its passes
and edge checks in one kernel, with the same states bit for bit.

Each of at most ``max_steps`` passes subdivides the path (the midpoint between every two states), then
moves every second interior state i to the midpoint of the midpoints of its two segments when it moves
by more than ``min_change`` (Euclidean, rad) and both new edges are valid at OMPL's states
(ceil(|b - a| / resolution) equal segments, Euclidean, both ends; ``kernels.raked_motion``); a pass
that moves no state ends it. The states a pass moves never neighbour one another, so moving them in
place decides as the numpy version's batch does. The arrays are ``envs.collision.fast.kernels``'s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from envs.collision.fast.kernels import VALID, check, raked_interior, scratch


@njit(cache=True)
def _edge_steps(a, b, resolution):
    total = 0.0
    for i in range(a.shape[0]):
        d = b[i] - a[i]
        total += d * d
    return max(1, int(math.ceil(math.sqrt(total) / resolution)))


@njit(cache=True)
def smooth_bspline(P, resolution, max_steps, min_change, dh, lower, upper, link, kind, radius, local, dims, bound,
                   pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin):
    """The path ``P`` ((N, n) rad, valid edges) smoothed: (the new (N', n) array, states checked).

    Each edge's states are checked as ``kernels.raked_motion`` checks them, but a state shared by two
    edges is checked once: the moved state ends one new edge and starts the next, and a pass's
    midpoint P[i + 1] ends the edge of state i and starts that of state i + 2 (``known``: 0 not yet
    checked, 1 valid, -1 invalid, per state of the pass)."""
    n = P.shape[1]
    P = P.copy()
    if P.shape[0] < 3:
        return P, 0
    L, C, R, W, keep, box = scratch(n, link.shape[0])
    q = np.empty(n)
    m1, m2, new = np.empty(n), np.empty(n), np.empty(n)
    total = 0
    for _ in range(max_steps):
        m = P.shape[0]
        Q = np.empty((2 * m - 1, n))
        for i in range(m):
            Q[2 * i] = P[i]
        for i in range(m - 1):
            for j in range(n):
                Q[2 * i + 1, j] = P[i, j] + (P[i + 1, j] - P[i, j]) * 0.5
        P = Q
        if P.shape[0] - 1 <= 2:
            break
        known = np.zeros(P.shape[0], dtype=np.int8)
        moved = False
        for i in range(2, P.shape[0] - 1, 2):
            change = 0.0
            for j in range(n):
                m1[j] = P[i - 1, j] + (P[i, j] - P[i - 1, j]) * 0.5
                m2[j] = P[i, j] + (P[i + 1, j] - P[i, j]) * 0.5
                new[j] = m1[j] + (m2[j] - m1[j]) * 0.5
                change += (P[i, j] - new[j]) ** 2
            if not math.sqrt(change) > min_change:
                continue
            ok = True
            for end in (i - 1, -1, i + 1):
                if end < 0:
                    total += 1
                    ok = check(new, dh, lower, upper, link, kind, radius, local, dims, bound, pairs, skind, sradius,
                               srot, scenter, sdims, vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep,
                               box) == VALID
                    if ok:
                        ok, count = raked_interior(P[i - 1], new, _edge_steps(P[i - 1], new, resolution), dh, lower,
                                                   upper, link, kind, radius, local, dims, bound, pairs, skind,
                                                   sradius, srot, scenter, sdims, vstart, vcount, verts, slo, shi,
                                                   margin, L, C, R, W, keep, box, q)
                        total += count
                else:
                    if known[end] == 0:
                        total += 1
                        known[end] = 1 if check(P[end], dh, lower, upper, link, kind, radius, local, dims, bound,
                                                pairs, skind, sradius, srot, scenter, sdims, vstart, vcount, verts,
                                                slo, shi, margin, L, C, R, W, keep, box) == VALID else -1
                    ok = known[end] == 1
                if not ok:
                    break
            if not ok:
                continue
            ok, count = raked_interior(new, P[i + 1], _edge_steps(new, P[i + 1], resolution), dh, lower, upper, link,
                                       kind, radius, local, dims, bound, pairs, skind, sradius, srot, scenter, sdims,
                                       vstart, vcount, verts, slo, shi, margin, L, C, R, W, keep, box, q)
            total += count
            if ok:
                P[i] = new
                moved = True
        if not moved:
            break
    return P, total
