"""The thesis' smoothing and OMPL's interpolation, in numpy on (N, n) arrays (rad), with the edge
checks of each pass as one batch (``planners.batch_checks.edges_valid``).

``smooth_bspline`` is OMPL 2.0.1's ``PathSimplifier::smoothBSpline`` step for step: each of at most
``max_steps`` passes subdivides the path (a midpoint between every two states), then moves every
second interior state ``i`` to the midpoint of the midpoints of its two segments when both new edges
``P[i-1] -> new`` and ``new -> P[i+1]`` are valid (OMPL's states at ``resolution``); a pass that moves
no state ends it. The states moved in one pass never neighbour one another, so a pass is one batch of
edge checks. ``interpolate`` is ``PathGeometric::interpolate(count)``: states added on each segment in
proportion to its length, every added state on the straight segment (the geometry is unchanged).
Both give OMPL's own numbers (the tests compare them to the bindings').
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import numpy as np

from planners.batch_checks import edges_valid

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker

#: OMPL's defaults of ``smoothBSpline(path, maxSteps, minChange)``.
MAX_STEPS = 5
MIN_CHANGE = sys.float_info.epsilon


def _lerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """OMPL's ``RealVectorStateSpace::interpolate``: a + (b - a) * t, row by row."""
    return a + (b - a) * t


def subdivide(P: np.ndarray) -> np.ndarray:
    """``PathGeometric::subdivide``: the midpoint inserted between every two consecutive states."""
    out = np.empty((2 * len(P) - 1, P.shape[1]))
    out[0::2] = P
    out[1::2] = _lerp(P[:-1], P[1:], 0.5)
    return out


def smooth_bspline(checker: "CollisionChecker", P: np.ndarray, resolution: float, max_steps: int = MAX_STEPS,
                   min_change: float = MIN_CHANGE) -> np.ndarray:
    """The path ``P`` ((N, n) rad, valid edges) smoothed as OMPL's ``smoothBSpline`` smooths it, the
    edges checked at OMPL's states every ``resolution`` rad (Euclidean). Returns a new array. A checker
    that declares ``abilities.compiled_smoothing`` (the fast backend) runs it all in one compiled call,
    with the same states."""
    if checker.abilities.compiled_smoothing:
        return checker.smooth_bspline(P, resolution, max_steps, min_change)
    P = np.array(P, dtype=float)
    if len(P) < 3:
        return P
    for _ in range(max_steps):
        P = subdivide(P)
        i = np.arange(2, len(P) - 1, 2)
        if len(i) == 0:
            break
        before, here, after = P[i - 1], P[i], P[i + 1]
        new = _lerp(_lerp(before, here, 0.5), _lerp(here, after, 0.5), 0.5)
        ok = edges_valid(checker, np.concatenate([before, new]), np.concatenate([new, after]), resolution)
        moved = ok[: len(i)] & ok[len(i):]
        moved &= np.sqrt(((here - new) ** 2).sum(axis=1)) > min_change
        if not moved.any():
            break
        P[i[moved]] = new[moved]
    return P


def interpolate(P: np.ndarray, count: int) -> np.ndarray:
    """``PathGeometric::interpolate(count)``: ``P`` ((N, n)) with states added on its segments, in
    proportion to their lengths, up to ``count`` states; ``P`` itself when it has that many already."""
    n = len(P)
    if count < n or n < 2:
        return P
    lengths = np.sqrt((np.diff(P, axis=0) ** 2).sum(axis=1))
    remaining = float(lengths.sum())
    left = count
    rows = []
    for i in range(n - 1):
        rows.append(P[i: i + 1])
        room = left + i - n  # states that may still go on this segment, ends excluded
        if room > 0:
            ns = room + 2 if i + 1 == n - 1 else int(np.floor(0.5 + left * lengths[i] / remaining)) + 1
            if ns > 2:
                ns = min(ns - 2, room)
                t = np.arange(1, ns + 1) / (ns + 1)
                rows.append(P[i] + (P[i + 1] - P[i]) * t[:, None])
            else:
                ns = 0
            left -= ns + 1
            remaining -= lengths[i]
        else:
            left -= 1
    rows.append(P[-1:])
    return np.concatenate(rows)


__all__ = ["MAX_STEPS", "MIN_CHANGE", "interpolate", "smooth_bspline", "subdivide"]
