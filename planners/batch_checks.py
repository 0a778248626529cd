"""Many straight motions checked at once: the dense re-check of a whole path and the edge checks of a
simplification pass, each as one ``motions_valid`` call when the checker declares motion batches
(``checker.abilities.motion_batches``: the fast backend, raked per motion), else as one
``is_valid_batch`` call over all their states when it declares compiled batches (``batch_checks``),
else motion by motion with the same states.

Two state counts, as the two kinds of check define them (both ends of every motion included):

* ``segments_valid``: ``motion_valid``'s states, ceil(max_i |b_i - a_i| / step) equal segments (the
  per-joint step of the dense re-check, rad);
* ``edges_valid``: OMPL's states, ceil(|b - a| / resolution) equal segments (Euclidean joint-space
  distance, rad; ``planners.motion_validator.EdgeValidator``'s count).

The states are ``a + (b - a) * (k / steps)``, the expression the checkers' own ``motion_valid`` and
``edge_valid`` use, so a batch decides exactly what the motion-by-motion calls decide.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker


def motion_states(A: np.ndarray, B: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The states of the motions ``A[j] -> B[j]`` ((m, n) rad each), ``steps[j]`` equal segments, ends
    included, stacked as (sum(steps + 1), n), and the row where each motion's states begin ((m,))."""
    counts = steps + 1
    first = np.zeros(len(steps), dtype=np.int64)
    np.cumsum(counts[:-1], out=first[1:])
    owner = np.repeat(np.arange(len(steps)), counts)
    k = np.arange(int(counts.sum())) - first[owner]
    t = k / steps[owner]
    return A[owner] + (B[owner] - A[owner]) * t[:, None], first


def _batch_verdicts(checker: "CollisionChecker", A: np.ndarray, B: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Each motion's verdict in one call: ``motions_valid`` where declared, else one state batch."""
    if checker.abilities.motion_batches:
        return checker.motions_valid(A, B, steps)
    Q, first = motion_states(A, B, steps)
    valid = checker.is_valid_batch(Q)
    return np.logical_and.reduceat(valid, first)


def segments_valid(checker: "CollisionChecker", P: np.ndarray, step: float) -> np.ndarray:
    """Whether each segment ``P[i] -> P[i + 1]`` of the path ``P`` ((N, n) rad) is valid at
    configurations at most ``step`` rad apart on every joint (``motion_valid``'s states): (N - 1,) bool.
    One batch for a checker with compiled batches; else one ``motion_valid`` per segment (raked, so a
    collision is found early)."""
    P = np.asarray(P, dtype=float)
    if len(P) < 2:
        return np.zeros(0, dtype=bool)
    if not (checker.abilities.batch_checks or checker.abilities.motion_batches):
        return np.array([checker.motion_valid(a, b, step) for a, b in zip(P[:-1], P[1:])], dtype=bool)
    largest = np.abs(np.diff(P, axis=0)).max(axis=1)
    steps = np.maximum(1, np.ceil(largest / step)).astype(np.int64)
    return _batch_verdicts(checker, P[:-1], P[1:], steps)


def edges_valid(checker: "CollisionChecker", A: np.ndarray, B: np.ndarray, resolution: float) -> np.ndarray:
    """Whether each edge ``A[j] -> B[j]`` ((m, n) rad) is valid at OMPL's states (ceil(|B[j] - A[j]| /
    ``resolution``) equal segments, Euclidean, at least one): (m,) bool, as ``checkMotion`` with
    ``planners.motion_validator.EdgeValidator`` decides each. One batch for a checker with compiled
    batches; else per edge, by ``edge_valid`` where declared, else ``motion_valid`` with the per-joint
    step that gives the same states."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if len(A) == 0:
        return np.zeros(0, dtype=bool)
    D = B - A
    euclid = np.sqrt((D * D).sum(axis=1))
    steps = np.maximum(1, np.ceil(euclid / resolution)).astype(np.int64)
    if checker.abilities.batch_checks or checker.abilities.motion_batches:
        return _batch_verdicts(checker, A, B, steps)
    if checker.abilities.edge_checks:
        return np.array([checker.edge_valid(a, b, resolution) for a, b in zip(A, B)], dtype=bool)
    out = np.empty(len(A), dtype=bool)
    for j, (a, b) in enumerate(zip(A, B)):
        largest = float(np.abs(D[j]).max())
        # a per-joint step slightly above largest / steps gives exactly ``steps`` segments
        step = largest / steps[j] * (1 + 1e-12) if largest > 0 else math.inf
        out[j] = checker.motion_valid(a, b, step) if largest > 0 else checker.is_valid(a)
    return out


__all__ = ["edges_valid", "motion_states", "segments_valid"]
