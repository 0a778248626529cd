"""The grid s_0 = 0 < ... < s_K = 1 of a retiming, and its refinement until the sampled trajectory
meets the limits.

The limits are enforced at the grid points (and velocity inside the intervals, see
:mod:`trajopt.velocity`); between grid points acceleration and torque follow the path's curvature,
so a grid coarser than the path overshoots them. Every grid here therefore contains the path's states
(the spline knots, where q''' jumps), three points subdividing the first and the last interval
geometrically (the motion starts and ends slowly), and more points where the path turns. After a
solve, :func:`limit_excess` samples every interval at 7 interior points and at any knot inside it,
and :func:`refine` splits the intervals where a limit is exceeded by more than the tolerance (at
their knots, else into as many pieces as :func:`split_pieces` expects to bring the excess down).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional, Union

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .constraints import Evaluation
    from .path import Path
    from .trajectory import Trajectory

__all__ = ["DEFAULT_GRID", "END_LEVELS", "make_grid", "min_points", "auto_grid", "limit_excess", "refine", "split_pieces", "Excess"]

#: points of the automatic grid along a smooth path (more where the path has many states or turns)
DEFAULT_GRID = 200
#: points added inside the first and the last interval (at 1/4, 1/16, 1/64 of it)
END_LEVELS = 3
#: the automatic grid splits a knot interval where the path's direction turns by more than this (rad)
MAX_TURN = 0.2
_CHECK_U = np.arange(1, 8) / 8.0


@njit(cache=True)
def _with_ends(s):  # pragma: no cover - compiled
    """`s` (sorted, s[0] = 0, s[-1] = 1) with END_LEVELS points inside its first and last interval, at
    1/4, 1/16, 1/64 of it from the end; the result sorted, without duplicates."""
    n, L = s.shape[0], END_LEVELS
    pts = np.empty(n + 2 * L)
    pts[:n] = s
    f = 1.0
    for i in range(L):
        f *= 0.25
        pts[n + i] = s[1] * f
        pts[n + L + i] = 1.0 - (1.0 - s[n - 2]) * f
    return np.unique(pts)


@njit(cache=True)
def _fill(knots, pieces):  # pragma: no cover - compiled
    """Knots with knot interval j cut into pieces[j] equal parts (each knot kept exactly)."""
    out = np.empty(1 + pieces.sum())
    out[0] = knots[0]
    m = 1
    for j in range(pieces.shape[0]):
        p, a, h = pieces[j], knots[j], knots[j + 1] - knots[j]
        for i in range(1, p):
            out[m] = a + h * (i / p)
            m += 1
        out[m] = knots[j + 1]
        m += 1
    return out


@njit(cache=True)
def _int_grid(knots, N, need):  # pragma: no cover - compiled
    """make_grid's int case: the N - need points beyond the knots and end points spread over the knot
    intervals in proportion to their length (largest remainders first, ties to the lower index)."""
    M = knots.shape[0] - 1
    extra = N - need
    share = np.empty(M)
    pieces = np.empty(M, dtype=np.int64)
    total = 0
    for j in range(M):
        share[j] = extra * (knots[j + 1] - knots[j])
        pieces[j] = np.int64(np.floor(share[j]))
        total += pieces[j]
    left = extra - total
    if left > 0:
        order = np.argsort(-(share - pieces), kind="mergesort")
        for i in range(left):
            pieces[order[i]] += 1
    return _with_ends(_fill(knots, pieces + 1))


def min_points(knots: NDArray[np.float64]) -> int:
    """The fewest points an int grid may have on a path with these knots."""
    return len(knots) + 2 * END_LEVELS


def make_grid(grid: Union[int, ArrayLike, None], knots: Optional[NDArray[np.float64]] = None) -> NDArray[np.float64]:
    """Grid s_0 = 0 < ... < s_K = 1.

    An int N gives exactly N points: every spline knot in `knots` (the path's states), END_LEVELS
    points inside the first and the last interval, and the rest spread over the knot intervals in
    proportion to their length. N below :func:`min_points` cannot represent the path and raises
    ValueError. An array is used as given (must start at 0, end at 1 and increase strictly).
    None -> DEFAULT_GRID points, or the knots and the end points if there are more.
    """
    knots = np.array([0.0, 1.0]) if knots is None else np.asarray(knots, dtype=float)
    if grid is None:
        grid = max(DEFAULT_GRID, min_points(knots))
    if np.ndim(grid) == 0:
        try:
            N = int(grid)
        except (TypeError, ValueError):
            raise ValueError(f"grid must be an int (number of points) or an array of s values, got {grid!r}") from None
        need = min_points(knots)
        if N != grid or N < need:
            raise ValueError(
                f"a grid of {grid} points cannot represent this path: its {len(knots)} states are grid "
                f"points and each end takes {END_LEVELS} more, so it needs at least {need} points "
                f"(or leave the grid unset for an automatic one)"
            )
        return _int_grid(knots, int(N), int(need))
    s = np.asarray(grid, dtype=float)
    if s.ndim != 1 or s.size < 2 or not np.all(np.isfinite(s)):
        raise ValueError("grid array must be 1-D, finite, with at least 2 values")
    if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise ValueError("grid array must start at 0, end at 1 and increase strictly")
    return s


def auto_grid(path: "Path") -> NDArray[np.float64]:
    """The automatic grid of `path`: its knots, each knot interval of length h cut into at least
    ceil(h DEFAULT_GRID) pieces and into pieces over which the direction of q'(s) turns by at most
    MAX_TURN rad, plus the end points. The turn of an interval is estimated by h max |q''| / |q'| at
    its ends, and is at most 2 pi (q' of a cubic piece is a quadratic curve, whose direction sweeps less
    than a full turn): where q' vanishes (a cusp, the path going out and back through a state) the
    estimate is infinite and the bound holds, so a piece there gets ceil(2 pi / MAX_TURN) points."""
    k = path.knots
    _, d1, d2 = path.derivatives(k, 2)
    speed = np.linalg.norm(d1, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        curv = np.where(speed > 0, np.linalg.norm(d2, axis=1) / speed, np.inf)
    h = np.diff(k)
    turn = np.minimum(h * np.maximum(curv[:-1], curv[1:]), 2.0 * np.pi)
    pieces = np.maximum(np.ceil(h * DEFAULT_GRID), np.ceil(turn / MAX_TURN)).astype(np.int64)
    return _with_ends(_fill(k, np.maximum(pieces, 1)))


@dataclass(frozen=True)
class Excess:
    """Largest ratio |value| / limit (on its side) inside each interval, (K,), and where the worst
    one is: kind (the limit's name: "velocity", "acceleration", "torque", ...), joint (1-based, 0: none),
    s."""

    ratio: NDArray[np.float64]
    worst: float
    kind: str
    joint: int
    s: float
    #: what the next round's check reuses (:func:`limit_excess` with ``previous``): the checked
    #: trajectory's grid and b, and per interval the worst limit's index in ``limits.constraints``
    #: (-1: none over 0), its joint (1-based) and s there; None where the check cannot be reused
    reuse: Optional[tuple] = None

    def describe(self) -> str:
        return f"the sampled {self.kind} of joint {self.joint} was {self.worst:.4g}x its limit at s = {self.s:.4g}"


@njit(cache=True)
def _row_ratio(values, lo, hi, out, which):  # pragma: no cover - compiled
    """Per sample: the largest value / bound-on-its-side over the columns, and its column; lo, hi are
    (M, R) or (1, R) (the same bounds for every sample)."""
    per_row = lo.shape[0] > 1
    for k in range(values.shape[0]):
        kb = k if per_row else 0
        best, arg = -np.inf, 0
        for j in range(values.shape[1]):
            v = values[k, j]
            r = v / hi[kb, j] if v >= 0 else v / lo[kb, j]
            if r > best:
                best, arg = r, j
        out[k], which[k] = best, arg


def _bounds(x, shape) -> NDArray[np.float64]:
    """Bounds broadcast to (M, R), kept as one (1, R) row when they are the same for every sample."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 2 and x.shape[0] == 1:
        x = x[0]
    if x.ndim < 2:
        return np.ascontiguousarray(np.broadcast_to(x, shape[1:])).reshape(1, shape[1])
    return np.ascontiguousarray(np.broadcast_to(x, shape))


def _ratio(values: NDArray, lo, hi) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """(M,) the largest value / the bound on its side per row of `values` (M, R), and its column;
    lo, hi broadcast against `values`."""
    values = np.ascontiguousarray(values, dtype=float)
    out, which = np.empty(values.shape[0]), np.empty(values.shape[0], dtype=np.int64)
    _row_ratio(values, _bounds(lo, values.shape), _bounds(hi, values.shape), out, which)
    return out, which


def limit_excess(traj: "Trajectory", previous: Optional[Excess] = None) -> Excess:
    """Sample `traj` inside every interval (:meth:`trajopt.Trajectory.check_samples`: 7 points and any
    knot inside, exact s(t)) and compare every limit's values there
    (:meth:`trajopt.constraints.Constraint.sampled`) with its bounds.

    `previous`: the check of an earlier solve on the same path and limits whose grid the grid of
    `traj` refines (the refinement rounds of :func:`trajopt.retime`): an interval with the same two
    end points and the same b at both is the same piece of trajectory, so its result is taken over
    and only the other intervals are sampled. The ratios are the same as a full check's; where two
    intervals' worst values tie exactly, the one named may differ."""
    from .trajectory import Trajectory

    K = len(traj.s) - 1
    if type(traj).check_samples is not Trajectory.check_samples:  # e.g. jerk-limited: its own samples
        return _full_excess(traj)
    todo = np.ones(K, dtype=bool)
    ratio, kinds, joints, at = np.zeros(K), np.full(K, -1), np.ones(K, dtype=np.int64), np.zeros(K)
    if previous is not None and previous.reuse is not None and previous.reuse[0] is traj.path:
        _, s0, b0, r0, k0, j0, a0 = previous.reuse
        i = np.clip(np.searchsorted(s0, traj.s), 0, len(s0) - 1)
        kept = s0[i] == traj.s
        same = kept[:-1] & kept[1:] & (i[1:] == i[:-1] + 1)
        same &= (b0[i[:-1]] == traj.b[:-1]) & (b0[i[1:]] == traj.b[1:])
        o = i[:-1][same]
        ratio[same], kinds[same], joints[same], at[same] = r0[o], k0[o], j0[o], a0[o]
        todo = ~same
    if todo.any():
        _check_intervals(traj, np.flatnonzero(todo), ratio, kinds, joints, at)
    worst = (0.0, "velocity", 1, 0.0)
    k = int(np.argmax(ratio)) if K else 0
    if K and ratio[k] > 0 and kinds[k] >= 0:
        worst = (float(ratio[k]), traj.limits.constraints[kinds[k]].name, int(joints[k]), float(at[k]))
    return Excess(ratio, *worst, reuse=(traj.path, traj.s, traj.b, ratio, kinds, joints, at))


@njit(cache=True)
def _interval_samples(s, b, a, ks, knots):  # pragma: no cover - compiled
    """The check points of intervals `ks` of grid `s` (7 per interval, interval by interval, then every
    knot strictly inside one of them) with the constant-s'' profile (b, a): (s, interval, s', s'')."""
    K = s.shape[0] - 1
    want = np.zeros(K, dtype=np.bool_)
    for k in ks:
        want[k] = True
    kin, kat = np.empty(knots.shape[0], dtype=np.int64), np.empty(knots.shape[0])  # knots inside ks
    m = 0
    for knot in knots:
        i = min(np.searchsorted(s, knot), K)
        if abs(s[i] - knot) > 1e-15:
            k = min(max(np.searchsorted(s, knot, side="right") - 1, 0), K - 1)
            if want[k]:
                kin[m], kat[m] = k, knot
                m += 1
    n7 = _CHECK_U.shape[0]
    M = n7 * ks.shape[0] + m
    sp, kk = np.empty(M), np.empty(M, dtype=np.int64)
    q = 0
    for k in ks:
        h = s[k + 1] - s[k]
        for u in _CHECK_U:
            sp[q], kk[q] = s[k] + u * h, k
            q += 1
    for j in range(m):
        sp[q], kk[q] = kat[j], kin[j]
        q += 1
    sd, sdd = np.empty(M), np.empty(M)
    for q in range(M):
        k = kk[q]
        sd[q] = np.sqrt(max(b[k] + 2.0 * a[k] * (sp[q] - s[k]), 0.0))
        sdd[q] = a[k]
    return sp, kk, sd, sdd


@njit(cache=True)
def _joint_check(sp, kk, sd, sdd, dq, ddq, tau, kinds, bounds, ratio, code, joint, at):  # pragma: no cover
    """The sampled check of the per-joint limits in one pass: kinds[c] 0 velocity, 1 acceleration, 2
    torque (tau (M, n)) with bounds[c] = [lower; upper]. Per point the largest value / bound on its side
    (the first limit and joint that reach it); per interval the largest over its points (the first point
    that reaches it) into ratio, code (the limit's index, -1: none over 0), joint (1-based), at (s)."""
    n = dq.shape[1]
    first = np.full(ratio.shape[0], -1)
    for p in range(sp.shape[0]):
        best, bc, bj = 0.0, -1, 1
        for c in range(kinds.shape[0]):
            lo, hi = bounds[c, 0], bounds[c, 1]
            if kinds[c] == 0:
                mm, jm = 0.0, -1
                for j in range(n):
                    d = dq[p, j]
                    r = d / hi[j] if d > 0 else d / lo[j]
                    r *= r
                    if r > mm:
                        mm, jm = r, j
                if jm < 0:
                    continue
                v, col = sd[p] / np.sqrt(1.0 / mm), jm
            else:
                v, col = -np.inf, 0
                for j in range(n):
                    x = dq[p, j] * sdd[p] + ddq[p, j] * (sd[p] * sd[p]) if kinds[c] == 1 else tau[p, j]
                    r = x / hi[j] if x >= 0 else x / lo[j]
                    if r > v:
                        v, col = r, j
            if v > best:
                best, bc, bj = v, c, col + 1
        k = kk[p]
        if first[k] < 0 or best > ratio[k]:
            first[k] = p
            ratio[k], code[k], joint[k], at[k] = best, bc, bj, sp[p]


def _joint_limits_only(traj: "Trajectory"):
    """(kinds, bounds) for :func:`_joint_check` when every limit of `traj` is a per-joint velocity,
    acceleration or torque limit (torque only with the inverse dynamics given); else None."""
    from .constraints import JointAcceleration, JointTorque, JointVelocity

    kinds = []
    for c in traj.limits.constraints:
        kind = {JointVelocity: 0, JointAcceleration: 1, JointTorque: 2}.get(type(c))
        if kind is None or kind == 2 and traj.inverse_dynamics is None:
            return None
        kinds.append(kind)
    bounds = np.ascontiguousarray([c.bounds for c in traj.limits.constraints], dtype=float)
    return np.asarray(kinds, dtype=np.int64), bounds


def _check_intervals(traj: "Trajectory", ks: NDArray[np.int64], ratio, kinds, joints, at) -> None:
    """Sample intervals `ks` of `traj` as :meth:`trajopt.Trajectory.check_samples` does and write, per
    interval, the largest ratio, the index of its limit, its joint (1-based) and its s. Per-joint
    velocity, acceleration and torque limits are checked in one compiled pass (:func:`_joint_check`),
    any other limit by its :meth:`~trajopt.constraints.Constraint.sampled`."""
    joint_only = _joint_limits_only(traj)
    if joint_only is not None:
        path = traj.path
        sp, kk, sd, sdd = _interval_samples(traj.s, traj.b, traj.a, np.ascontiguousarray(ks, dtype=np.int64),
                                            path.knots)
        q, dq, ddq = path.derivatives(sp, 2)
        tau = np.zeros((0, dq.shape[1]))
        if (joint_only[0] == 2).any():
            from .dynamics import batch_inverse_dynamics

            tau = np.ascontiguousarray(batch_inverse_dynamics(traj.inverse_dynamics, q, dq * sd[:, None],
                                                              dq * sdd[:, None] + ddq * (sd**2)[:, None],
                                                              batched=traj.batched))
        _joint_check(sp, kk, sd, sdd, dq, ddq, tau, *joint_only, ratio, kinds, joints, at)
        return
    s, K = traj.s, len(traj.s) - 1
    ds = s[ks + 1] - s[ks]
    inner = _inner_knots(s, traj.path.knots)
    kin = np.clip(np.searchsorted(s, inner, side="right") - 1, 0, K - 1)
    want = np.zeros(K, dtype=bool)
    want[ks] = True
    sel = want[kin]
    sp = np.concatenate([(s[ks, None] + _CHECK_U[None, :] * ds[:, None]).ravel(), inner[sel]])
    kk = np.concatenate([np.repeat(ks, len(_CHECK_U)), kin[sel]])
    bs = np.maximum(traj.b[kk] + 2.0 * traj.a[kk] * (sp - s[kk]), 0.0)
    ev = sample_evaluation(traj, sp, np.sqrt(bs), traj.a[kk])
    best = np.zeros(sp.size)
    code, jnt = np.full(sp.size, -1), np.ones(sp.size, dtype=np.int64)
    for ci, c in enumerate(traj.limits.constraints):
        if c.needs_dynamics and traj.inverse_dynamics is None:
            continue
        values, lo, hi = c.sampled(ev)
        m, col = _ratio(values, lo, hi)
        up = m > best
        best[up], code[up], jnt[up] = m[up], ci, np.asarray(c.joints)[col[up]] + 1
    r = np.zeros(K)
    np.maximum.at(r, kk, best)
    first = np.full(K, sp.size)
    hit = np.flatnonzero(best == r[kk])
    np.minimum.at(first, kk[hit], hit)
    f = first[ks]
    ratio[ks], kinds[ks], joints[ks], at[ks] = r[ks], code[f], jnt[f], sp[f]


def _full_excess(traj: "Trajectory") -> Excess:
    """The check of every interval at the trajectory's own samples (:meth:`check_samples`)."""
    sp, sd, sdd, sddd, kk = traj.check_samples()
    ev = sample_evaluation(traj, sp, sd, sdd, sddd)
    per_point = np.zeros(sp.size)
    worst = (0.0, "velocity", 1, 0.0)
    for c in traj.limits.constraints:
        if c.needs_dynamics and traj.inverse_dynamics is None:
            continue
        values, lo, hi = c.sampled(ev)
        m, col = _ratio(values, lo, hi)
        per_point = np.maximum(per_point, m)
        i = int(np.argmax(m))
        if m[i] > worst[0]:
            worst = (float(m[i]), c.name, int(c.joints[col[i]]) + 1, float(sp[i]))
    ratio = np.zeros(len(traj.s) - 1)
    np.maximum.at(ratio, kk, per_point)
    return Excess(ratio, *worst)


def check_points(s: NDArray[np.float64], knots: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The points where the sampled check looks inside the intervals of grid `s`: 7 per interval and
    every knot that is not a grid point (q\'\'\' jumps there, the excess may peak exactly there); returns
    (s values (M,), their interval (M,))."""
    K = len(s) - 1
    ds = np.diff(s)
    inner = _inner_knots(s, knots)
    sp = np.concatenate([(s[:-1, None] + _CHECK_U[None, :] * ds[:, None]).ravel(), inner])
    kk = np.concatenate([np.repeat(np.arange(K), len(_CHECK_U)),
                         np.clip(np.searchsorted(s, inner, side="right") - 1, 0, K - 1)])
    return sp, kk


def sample_evaluation(traj: "Trajectory", sp: NDArray[np.float64], sd: NDArray[np.float64],
                      sdd: NDArray[np.float64], sddd: Optional[NDArray[np.float64]] = None) -> "Evaluation":
    """The trajectory's quantities at path points `sp` with s' = `sd`, s'' = `sdd` (and s''' = `sddd`
    for the joint jerk) (all (M,)), for the limits' sampled checks; torques and path dynamics are
    computed only if a limit asks."""
    from .constraints import Evaluation
    from .dynamics import batch_inverse_dynamics, path_dynamics

    path = traj.path
    d = path.derivatives(sp, 2 if sddd is None else 3)
    q, dq, ddq = d[0], d[1], d[2]
    qd = dq * sd[:, None]
    qdd = dq * sdd[:, None] + ddq * (sd**2)[:, None]
    qddd = None if sddd is None else dq * sddd[:, None] + 3.0 * ddq * (sd * sdd)[:, None] + d[3] * (sd**3)[:, None]
    idf = traj.inverse_dynamics

    def torque():
        return batch_inverse_dynamics(idf, q, qd, qdd, batched=traj.batched)

    def path_data():
        return path_dynamics(path, sp, idf, batched=traj.batched)

    return Evaluation(s=sp, sd=sd, sdd=sdd, q=q, dq=dq, ddq=ddq, qd=qd, qdd=qdd, qddd=qddd,
                      _torque=None if idf is None else torque, _path_data=path_data)


def _inner_knots(s: NDArray[np.float64], knots: NDArray[np.float64]) -> NDArray[np.float64]:
    """The knots that are not grid points (strictly inside an interval of `s`)."""
    i = np.clip(np.searchsorted(s, knots), 0, len(s) - 1)
    return knots[np.abs(s[i] - knots) > 1e-15]


#: at most this many pieces per interval in one refinement round
MAX_SPLIT = 16


def refine(s: NDArray[np.float64], bad: NDArray[np.bool_], knots: Optional[NDArray[np.float64]] = None,
           pieces: Optional[NDArray[np.int64]] = None) -> NDArray[np.float64]:
    """`s` with the intervals marked in `bad` (K,) split: at the spline knots inside them if there
    are any (where q\'\'\' jumps), else into `pieces` (K,) equal parts (default 2: halved)."""
    new = []
    if knots is not None:
        inner = _inner_knots(s, knots)
        k = np.clip(np.searchsorted(s, inner, side="right") - 1, 0, len(s) - 2)
        new.append(inner[bad[k]])
        has_knot = np.zeros(len(s) - 1, dtype=bool)
        has_knot[k] = True
        bad = bad & ~has_knot
    idx = np.flatnonzero(bad)
    m = np.full(idx.size, 2, dtype=np.int64) if pieces is None else np.clip(pieces[idx], 2, MAX_SPLIT)
    j = np.repeat(idx, m - 1)
    u = (np.arange(j.size) - np.repeat(np.cumsum(m - 1) - (m - 1), m - 1) + 1) / np.repeat(m, m - 1)
    new.append(s[j] + u * (s[j + 1] - s[j]))
    return np.unique(np.concatenate([s, *new]))


def split_pieces(ratio: NDArray[np.float64], target: float) -> NDArray[np.int64]:
    """Pieces per interval so that an excess `ratio` - 1 (K,) falls below `target` (relative): the
    excess between the points where the limits hold grows with the square of the interval's length, so
    m = ceil(sqrt(excess / target)), 2..MAX_SPLIT."""
    excess = np.maximum(ratio - 1.0, 0.0)
    return np.clip(np.ceil(np.sqrt(excess / target)), 2, MAX_SPLIT).astype(np.int64)
