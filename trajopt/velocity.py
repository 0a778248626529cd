"""Speed limits along a path: the largest s'^2 the joint velocity limits allow at given s, and where to
check any speed limit inside the grid intervals (s'^2 is linear in s on an interval, the bound is curved)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["velocity_bound", "VelocityPoints", "velocity_points", "velocity_caps"]


@njit(cache=True)
def _velocity_bound(dq, lo, hi, bmax, joint):  # pragma: no cover - compiled
    for k in range(dq.shape[0]):
        m, jm = 0.0, -1
        for j in range(dq.shape[1]):
            d = dq[k, j]
            r = d / hi[j] if d > 0 else d / lo[j]
            r *= r
            if r > m:
                m, jm = r, j
        bmax[k] = 1.0 / m if m > 0 else np.inf
        joint[k] = jm


def velocity_bound(dq: NDArray[np.float64], vel: Optional[NDArray[np.float64]]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Max s'^2 allowed by velocity limits at each grid point, and the binding joint (0-based).

    dq: (K+1, n) q'(s); vel: (2, n) [lower; upper] rad/s or None. Returns ((K+1,), (K+1,)); inf and
    -1 where no joint moves or there are no velocity limits.
    """
    K1 = dq.shape[0]
    if vel is None:
        return np.full(K1, np.inf), np.full(K1, -1, dtype=np.int64)
    # (q'_i / v_i)^2 with v_i the bound on q'_i's side: s'^2 <= 1 / max_i of it
    bmax, joint = np.empty(K1), np.empty(K1, dtype=np.int64)
    _velocity_bound(np.ascontiguousarray(dq, dtype=float), np.ascontiguousarray(vel[0], dtype=float),
                    np.ascontiguousarray(vel[1], dtype=float), bmax, joint)
    return bmax, joint


@dataclass(frozen=True)
class VelocityPoints:
    """Velocity checks inside intervals: on interval k[j] at fraction u[j] (s = s[j]), s'^2 must
    stay below bmax[j] (1/s^2), set by joint joint[j] (0-based). All (M,) arrays."""

    k: NDArray[np.int64]
    u: NDArray[np.float64]
    s: NDArray[np.float64]
    bmax: NDArray[np.float64]
    joint: NDArray[np.int64]


@njit(cache=True)
def _candidates(be, bq, over):  # pragma: no cover - compiled
    """velocity_points' choice of the kept midpoints and quarter points: (interval, column) with bq (K, 3)
    the bound at u = 1/4, 1/2, 3/4 and be (K+1,) at the grid points."""
    K = bq.shape[0]
    ki, ci = np.empty(3 * K, dtype=np.int64), np.empty(3 * K, dtype=np.int64)
    m = 0
    for k in range(K):
        b0, b1, bm = be[k], be[k + 1], bq[k, 1]
        keep_m = np.isfinite(bm) and not (0.5 * (b0 + b1) <= over * bm)
        left = 0.5 * (b0 + bm) if keep_m else 0.75 * b0 + 0.25 * b1
        right = 0.5 * (bm + b1) if keep_m else 0.25 * b0 + 0.75 * b1
        keep_1 = np.isfinite(bq[k, 0]) and not (left <= over * bq[k, 0])
        keep_3 = np.isfinite(bq[k, 2]) and not (right <= over * bq[k, 2])
        for c, keep in ((0, keep_1), (1, keep_m), (2, keep_3)):
            if keep:
                ki[m], ci[m] = k, c
                m += 1
    return ki[:m], ci[:m]


@njit(cache=True)
def _check_points(s, dd):  # pragma: no cover - compiled
    """The candidate points of velocity_points: the quarter points and midpoint of every interval of `s`
    ((3K,), interval by interval), then the interior extrema of each q'_i (a sign change of q''_i, dd
    (K+1, n): interval and fraction by linear interpolation). Returns (s values, the extrema's interval
    and fraction)."""
    K, n = s.shape[0] - 1, dd.shape[1]
    kp, up = np.empty(K * n, dtype=np.int64), np.empty(K * n)
    q = 0
    for k in range(K):
        for j in range(n):
            d0, d1 = dd[k, j], dd[k + 1, j]
            if d0 * d1 < 0:
                kp[q], up[q] = k, min(max(d0 / (d0 - d1), 0.0), 1.0)
                q += 1
    pts = np.empty(3 * K + q)
    for k in range(K):
        h = s[k + 1] - s[k]
        pts[3 * k] = s[k] + 0.25 * h
        pts[3 * k + 1] = s[k] + 0.5 * h
        pts[3 * k + 2] = s[k] + 0.75 * h
    for i in range(q):
        pts[3 * K + i] = s[kp[i]] + up[i] * (s[kp[i] + 1] - s[kp[i]])
    return pts, kp[:q], up[:q]


def velocity_points(
    path, s: NDArray[np.float64], limits, rtol: float = 1e-3,
    q: Optional[NDArray[np.float64]] = None, dq: Optional[NDArray[np.float64]] = None,
    ddq: Optional[NDArray[np.float64]] = None,
) -> VelocityPoints:
    """Where to check the speed limits of `limits` (:class:`trajopt.Limits`, its
    :meth:`~trajopt.Limits.speed_bound`) inside the intervals of grid `s` (K+1,).

    s'^2 is linear in s on an interval while the velocity bound bmax(s) = min_i v_i^2 / q'_i(s)^2
    is curved (mostly convex), so a profile meeting it at the interval ends can overshoot in
    between. Candidates: the midpoint, the quarter points, and each interior extremum of a
    joint's q'_i(s) (a zero of q''_i between the ends, by linear interpolation; exact when the
    interval lies in one spline piece). A candidate is kept where the chord of bmax between its
    neighbouring check points exceeds bmax there by more than `rtol` (relative), i.e. where a
    profile at the limit at the checked points would overshoot by more than that; extrema are
    always kept. `q`, `dq`, `ddq`: q, q', q'' at `s` when already known. Returns a :class:`VelocityPoints`
    (``joint`` there is the row of :meth:`trajopt.Limits.speed_rows` that sets the bound).
    """
    e = np.zeros(0, dtype=np.int64)
    if not limits.of_order(1):
        return VelocityPoints(e, np.zeros(0), np.zeros(0), np.zeros(0), e)
    K = len(s) - 1
    be, _ = limits.speed_bound(*path.derivatives(s, 1)) if q is None or dq is None else limits.speed_bound(q, dq)
    dd = path.ddq(s) if ddq is None else ddq
    pts, k_pk, u_pk = _check_points(np.ascontiguousarray(s, dtype=float), np.ascontiguousarray(dd, dtype=float))
    qv, dqv = path.derivatives(pts, 1)
    ball, jall = limits.speed_bound(qv, dqv)
    b_pk, j_pk = ball[3 * K :], jall[3 * K :]
    ki, ci = _candidates(be, ball[: 3 * K].reshape(K, 3), 1.0 + rtol)
    fin = np.isfinite(b_pk) & (b_pk > 0)
    sel = 3 * ki + ci
    return VelocityPoints(
        k=np.concatenate([ki, k_pk[fin]]),
        u=np.concatenate([_U[ci], u_pk[fin]]),
        s=np.concatenate([pts[sel], pts[3 * K :][fin]]),
        bmax=np.concatenate([ball[sel], b_pk[fin]]),
        joint=np.concatenate([jall[sel], j_pk[fin]]),
    )


_U = np.array([0.25, 0.5, 0.75])


@njit(cache=True, error_model="numpy")
def _caps(bmax, k, u, c, vjoint, start_b, end_b, out, joint):  # pragma: no cover - compiled
    """velocity_caps' loop: out, joint (K+1,) start as bmax and its rows and end as the caps."""
    K = bmax.shape[0] - 1
    for i in range(k.shape[0]):
        kk, uu, cc = k[i], u[i], c[i]
        b0, b1 = bmax[kk], bmax[kk + 1]
        # the check alone bounds b_k by c / (1 - u) and b_{k+1} by c / u: an end bound far above that
        # (q' almost zero there, e.g. at a cusp) would otherwise scale the other end's bound to nothing
        b0c, b1c = min(b0, cc / (1.0 - uu)), min(b1, cc / uu)
        if np.isfinite(b0) and np.isfinite(b1):
            chord = (1.0 - uu) * b0c + uu * b1c
            lam = min(1.0, cc / chord) if np.isfinite(chord) else 1.0
            cap0, cap1 = lam * b0c, lam * b1c
        else:
            cap0, cap1 = cc, cc
        if kk == 0:
            cap1 = (cc - (1.0 - uu) * start_b) / uu
        if kk == K - 1:
            cap0 = (cc - uu * end_b) / (1.0 - uu)
        # the smallest cap wins (ties: the later check), and only where it lowers the bound
        if cap0 < bmax[kk] and cap0 <= out[kk]:
            out[kk], joint[kk] = cap0, vjoint[i]
        if cap1 < bmax[kk + 1] and cap1 <= out[kk + 1]:
            out[kk + 1], joint[kk + 1] = cap1, vjoint[i]
    out[0], out[K] = bmax[0], bmax[K]  # fixed by the boundary speeds (checked against bmax)
    for p in range(K + 1):
        if out[p] < 0.0:
            out[p] = 0.0


def velocity_caps(
    bound: tuple[NDArray[np.float64], NDArray[np.int64]],
    vp: Optional[VelocityPoints],
    start_b: float = 0.0,
    end_b: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The largest s'^2 at each grid point ((K+1,), 1/s^2) and the speed row that sets it (-1: none):
    the speed bound there (`bound` = (bmax, row), :meth:`trajopt.Limits.speed_bound` at the grid),
    lowered so that every interior check of `vp` holds.

    On interval k, s'^2 is linear, so at the check s_u it is (1 - u) b_k + u b_{k+1}. With the bounds
    at the two ends (each first lowered to what the check alone allows there, bmax(s_u) / (1 - u) and
    bmax(s_u) / u) scaled by one factor lam = bmax(s_u) / ((1 - u) bmax_k + u bmax_{k+1}) (when
    below 1), b_k <= lam bmax_k and b_{k+1} <= lam bmax_{k+1} imply the check: the interval's
    velocity bound becomes two simple bounds (a lattice form: larger speeds elsewhere never hurt,
    which the reachability solver needs), losing only the curvature of bmax between the points. A
    fixed boundary value (b_0 = start_b, b_K = end_b) leaves the whole check to the other end. An end
    without a bound (no joint moves there) gets bmax(s_u) itself.
    """
    bmax, vj = bound
    if vp is None or vp.k.size == 0:
        return bmax, vj
    out, joint = bmax.astype(float), vj.astype(np.int64)
    _caps(np.ascontiguousarray(bmax, dtype=float), vp.k, vp.u, vp.bmax, vp.joint, float(start_b), float(end_b),
          out, joint)
    joint[[0, -1]] = vj[[0, -1]]
    return out, joint

