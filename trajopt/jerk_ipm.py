"""Fast jerk-limited retiming: the convex-concave procedure of :mod:`trajopt.jerk` solved by a compiled
(numba) primal-dual interior-point method on the problem's banded structure, instead of Clarabel.

Same discretisation and the same convex inner approximation of the jerk limit as :mod:`trajopt.jerk`
(b = s'^2 and a = s'' at the grid points, s'' linear in s inside an interval, constant-jerk start and
stop; the jerk row |L| <= J / sqrt(b) replaced by its tangent at a reference b_ref, which lies inside
it). The variables are x = (b_p, a_p) at the interior grid points p = 1..K-1 (b, a scaled by B); the
time T(b) = sum 2 ds_k / (sqrt(b_k) + sqrt(b_{k+1})) (3 ds / sqrt(b) on the first and last interval) is
convex in b, every limit is a side c . x <= h of at most three variables of two neighbouring points,
and the equalities E x = 0 (the trapezoid b_{k+1} - b_k = (a_k + a_{k+1}) ds_k, the constant-jerk
ends) link neighbours only. So every Newton system of the interior-point method (Hessian of T plus
sum (lambda / s) c c^T, with E) is one banded KKT solve: ordering the unknowns point by point (b_p,
a_p, then the multipliers of the equalities at p) makes it symmetric quasi-definite with bandwidth 5
(a tiny negative diagonal on the multipliers), factorised by LDL^T without pivoting in O(K) and used
twice per iteration (Mehrotra's predictor and corrector).

Rows that cannot bind are dropped before solving (:func:`_prune2d`: a grid point's acceleration and
torque sides outside its (s'', s'^2) polygon; :func:`_jerk_needed`: a joint's jerk row implied by the
joint with the narrowest range of ds''/ds there); the midpoint rows, pruned under an assumed bound on
s'^2 there, are checked at the solution and the solve repeated without that pruning if one is exceeded.

The start is strictly feasible by construction: a smooth rest-to-rest profile (s'' = cos(pi s), exact
in the discretisation) scaled down until every side has slack (every limit is met at rest). The first
linearisation is at the jerk-free optimum (floored at 1e-3 of its largest value), as in
:mod:`trajopt.jerk`; once its duality gap is below `RELIN_GAP` of the time, the jerk rows are moved to
every new iterate (the convex-concave step: the iterate stays strictly feasible). It stops when the gap
is below `GAP` of the time and the time changes by less than `rtol` between iterations. Every iterate
meets every row of the inner approximation, hence the limits, at the grid points and interval
midpoints; the sampled check of :func:`trajopt.retime` then verifies the trajectory densely.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["ipm_jerk", "IpmFailure"]

#: band width of the KKT matrix in the point-by-point ordering
W = 5
#: the duality gap at the end, relative to the time
GAP = 1e-4
#: the first linearisation's problem is solved to this relative gap, then every iterate re-linearises
RELIN_GAP = 0.2
#: iterations at most
MAX_ITER = 200
#: the start: complementarity lambda s = MU0 T / (sides), the profile at EPS0 of the largest feasible
#: scale; each step goes STEP of the way to the boundary
MU0, EPS0, STEP = 10.0, 0.9, 0.995
#: the first linearisation floors the reference at this fraction of its largest value (a cusp of the
#: jerk-free profile would otherwise pin b there to nearly zero)
REF_FLOOR = 1e-3


class IpmFailure(RuntimeError):
    """The interior-point method found no strictly feasible start or did not converge."""


@njit(cache=True)
def _ldl(M):  # pragma: no cover - compiled
    """LDL^T of the symmetric band matrix M (lower band M[i, d] = M(i, i - d), d = 0..W) in place
    without pivoting (quasi-definite M): L's band in M (unit diagonal implied), D returned."""
    n = M.shape[0]
    Wd = M.shape[1] - 1
    D = np.empty(n)
    for j in range(n):
        dj = M[j, 0]
        for k in range(max(0, j - Wd), j):
            lk = M[j, j - k]
            dj -= lk * lk * D[k]
        if dj == 0.0 or not np.isfinite(dj):
            D[0] = np.nan
            return D
        D[j] = dj
        for i in range(j + 1, min(n, j + Wd + 1)):
            v = M[i, i - j]
            for k in range(max(0, i - Wd), j):
                v -= M[i, i - k] * M[j, j - k] * D[k]
            M[i, i - j] = v / dj
    return D


@njit(cache=True)
def _ldl_solve(M, D, rhs):  # pragma: no cover - compiled
    """z with L D L^T z = rhs (the factor of :func:`_ldl`)."""
    n = M.shape[0]
    Wd = M.shape[1] - 1
    y = rhs.copy()
    for i in range(n):
        acc = y[i]
        for k in range(max(0, i - Wd), i):
            acc -= M[i, i - k] * y[k]
        y[i] = acc
    for i in range(n):
        y[i] /= D[i]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, min(n, i + Wd + 1)):
            acc -= M[k, k - i] * y[k]
        y[i] = acc
    return y


@njit(cache=True)
def _add(M, i, j, val):  # pragma: no cover - compiled
    if i >= j:
        M[i, i - j] += val
    else:
        M[j, j - i] += val


@njit(cache=True)
def _time(x, bpos, ds, K):  # pragma: no cover - compiled
    """The time sum 2 ds_k / (sqrt(b_k) + sqrt(b_{k+1})) in scaled b (times 1 / sqrt(B): seconds)."""
    T = 3.0 * ds[0] / math.sqrt(x[bpos[1]]) + 3.0 * ds[K - 1] / math.sqrt(x[bpos[K - 1]])
    for k in range(1, K - 1):
        T += 2.0 * ds[k] / (math.sqrt(x[bpos[k]]) + math.sqrt(x[bpos[k + 1]]))
    return T


@njit(cache=True)
def _objective(x, bpos, ds, K, M, g):  # pragma: no cover - compiled
    """Gradient (into g) and Hessian (added to the band M) of the time."""
    for e in range(2):
        p = 1 if e == 0 else K - 1
        d = ds[0] if e == 0 else ds[K - 1]
        y = x[bpos[p]]
        g[bpos[p]] += -1.5 * d * y ** -1.5
        M[bpos[p], 0] += 2.25 * d * y ** -2.5
    for k in range(1, K - 1):
        i, j = bpos[k], bpos[k + 1]
        u, w = math.sqrt(x[i]), math.sqrt(x[j])
        S = u + w
        d = ds[k]
        g[i] += -d / (S * S * u)
        g[j] += -d / (S * S * w)
        M[i, 0] += d * (1.0 / (S ** 3 * u * u) + 0.5 / (S * S * u ** 3))
        M[j, 0] += d * (1.0 / (S ** 3 * w * w) + 0.5 / (S * S * w ** 3))
        _add(M, j, i, d / (S ** 3 * u * w))


@njit(cache=True)
def _jerk_sides(x, floor, sqB, base, jp, jlo, jhi, sidx, C, h, S0, bpos):  # pragma: no cover - compiled
    """The linearised jerk rows as sides S0.. (upper) and S0 + J.. (lower) at the reference b = x
    (scaled, floored at floor * its largest value): with L = base[j] . (a_k, a_{k+1}, b_p), br = B x_r,
    L / J + (hi / J) b / (2 br^1.5) <= 1.5 hi / (J sqrt(br)), and the same with lo, >= (the tangent of
    J / sqrt(b) at br). The coefficient on L stays 1 / J, so a multiplier keeps its meaning. Returns
    nothing; the slacks of these sides must be recomputed."""
    bmx = 0.0
    for p in range(1, bpos.shape[0] - 1):
        bmx = max(bmx, x[bpos[p]])
    nj = base.shape[0]
    for j in range(nj):
        xr = max(x[bpos[jp[j]]], floor * bmx)
        J = max(abs(jlo[j]), abs(jhi[j]))
        tang = 1.0 / (2.0 * sqB * xr ** 1.5)
        rhs = 1.5 / (J * sqB * math.sqrt(xr))
        u, l = S0 + j, S0 + nj + j
        for a in range(3):
            C[u, a] = base[j, a] / J
            C[l, a] = -base[j, a] / J
        C[u, 2] += jhi[j] / J * tang
        C[l, 2] -= jlo[j] / J * tang
        h[u] = jhi[j] * rhs
        h[l] = -jlo[j] * rhs


@njit(cache=True)
def _jerk_update(x, sqB, jp, c2b, hiJ, loJ, sidx, C, h, s, S0, bpos):  # pragma: no cover - compiled
    """:func:`_jerk_sides` at the reference b = x (no floor) on sides set up by it before: only the
    coefficient on b_p and the right-hand side change (c2b = base[:, 2] / J, hiJ = hi / J, loJ = lo / J);
    the new slacks into s. Returns the smallest of them."""
    nj = jp.shape[0]
    low = np.inf
    K = bpos.shape[0] - 1
    tp, rp = np.empty(K + 1), np.empty(K + 1)
    for p in range(1, K):
        xr = x[bpos[p]]
        rt = math.sqrt(xr)
        rp[p] = 1.5 / (sqB * rt)
        tp[p] = rp[p] / (3.0 * xr)  # 1 / (2 sqB xr^1.5)
    for j in range(nj):
        tang, rhs = tp[jp[j]], rp[jp[j]]
        u, l = S0 + j, S0 + nj + j
        C[u, 2] = c2b[j] + hiJ[j] * tang
        C[l, 2] = -c2b[j] - loJ[j] * tang
        h[u] = hiJ[j] * rhs
        h[l] = -loJ[j] * rhs
        i0, i1, i2 = sidx[u, 0], sidx[u, 1], sidx[u, 2]
        e = C[u, 0] * x[i0] + C[u, 1] * x[i1]  # C[l, :2] = -C[u, :2]
        su = h[u] - (e + C[u, 2] * x[i2])
        sl = h[l] - (-e + C[l, 2] * x[i2])
        s[u], s[l] = su, sl
        low = min(low, su, sl)
    return low


@njit(cache=True)
def _band_positions(sidx, width):  # pragma: no cover - compiled
    """(S, 6) flat positions in the (n, width + 1) band of the entries (0,0), (1,1), (2,2), (1,0), (2,0),
    (2,1) of each side's c c^T (a slot pair with equal indices lands on the diagonal)."""
    S = sidx.shape[0]
    out = np.empty((S, 6), dtype=np.int64)
    for r in range(S):
        for k in range(6):
            a = k if k < 3 else (1 if k == 3 else 2)
            b = k if k < 3 else (0 if k < 5 else 1)
            i, j = sidx[r, a], sidx[r, b]
            hi, lo = max(i, j), min(i, j)
            out[r, k] = hi * (width + 1) + (hi - lo)
    return out


@njit(cache=True)
def _slacks(x, sidx, C, h, s, lo, hi):  # pragma: no cover - compiled
    """s = h - C x for the sides lo..hi-1; returns the smallest."""
    low = np.inf
    for i in range(lo, hi):
        v = h[i] - (C[i, 0] * x[sidx[i, 0]] + C[i, 1] * x[sidx[i, 1]] + C[i, 2] * x[sidx[i, 2]])
        s[i] = v
        if v < low:
            low = v
    return low


@njit(cache=True)
def _assemble(x, F, C, s, lam, bpos, ds, K, eq_pos, eq_idx, eq_val, isvar, M, g):  # pragma: no cover
    """The KKT band: Hessian of the time + sum (lambda / s) c c^T (F: each side's band positions,
    :func:`_band_positions`), the equalities with a tiny negative diagonal; g the time's gradient.
    Factorises M in place; returns (D (NaN first entry: failed), the duality gap sum lambda s)."""
    n = x.shape[0]
    M[:, :] = 0.0
    g[:] = 0.0
    _objective(x, bpos, ds, K, M, g)
    Mf = M.reshape(-1)
    gap = 0.0
    for i in range(F.shape[0]):
        w = lam[i] / s[i]
        gap += lam[i] * s[i]
        c0, c1, c2 = C[i, 0], C[i, 1], C[i, 2]
        Mf[F[i, 0]] += w * c0 * c0
        Mf[F[i, 1]] += w * c1 * c1
        Mf[F[i, 2]] += w * c2 * c2
        Mf[F[i, 3]] += w * c0 * c1
        Mf[F[i, 4]] += w * c0 * c2
        Mf[F[i, 5]] += w * c1 * c2
    big = 0.0
    for i in range(n):
        if isvar[i] and M[i, 0] > big:
            big = M[i, 0]
    for i in range(n):
        if isvar[i]:
            M[i, 0] += 1e-14 * big + 1e-300
    for q in range(eq_pos.shape[0]):
        for a in range(eq_idx.shape[1]):
            if eq_val[q, a] != 0.0:
                _add(M, eq_pos[q], eq_idx[q, a], eq_val[q, a])
        M[eq_pos[q], 0] = -1e-12 / (big + 1e-300)
    return _ldl(M), gap


@njit(cache=True)
def _eq_rhs(x, rhs, eq_pos, eq_idx, eq_val, isvar):  # pragma: no cover - compiled
    for q in range(eq_pos.shape[0]):
        res = 0.0
        for a in range(eq_idx.shape[1]):
            res += eq_val[q, a] * x[eq_idx[q, a]]
        rhs[eq_pos[q]] = -res


@njit(cache=True)
def _solve(x, sidx, F, C, h, bpos, ds, K, eq_pos, eq_idx, eq_val, isvar, jp, c2b, hiJ, loJ, S0,
           rtol, sqB):  # pragma: no cover - compiled
    """Mehrotra's primal-dual interior-point method from the strictly feasible x (module docstring),
    the jerk rows re-linearised at every iterate once the first linearisation's problem is solved
    to RELIN_GAP. Returns (status, iterations, re-linearisations, times per iteration (scaled));
    status 0 ok, 1 a KKT factorisation failed, 2 no convergence in MAX_ITER."""
    n = x.shape[0]
    S = sidx.shape[0]
    s, lam, dsv, dlv, tau = np.empty(S), np.empty(S), np.empty(S), np.empty(S), np.empty(S)
    M = np.zeros((n, W + 1))
    g = np.zeros(n)
    _slacks(x, sidx, C, h, s, 0, S)
    T = _time(x, bpos, ds, K)
    mu0 = MU0 * T / S
    for i in range(S):
        lam[i] = mu0 / s[i]
    hist = np.zeros(MAX_ITER + 1)
    relin = 0
    phase2 = False
    for it in range(MAX_ITER):
        T = _time(x, bpos, ds, K)
        hist[it] = T
        D, gap = _assemble(x, F, C, s, lam, bpos, ds, K, eq_pos, eq_idx, eq_val, isvar, M, g)
        if not phase2 and gap <= RELIN_GAP * T:
            phase2 = True
        if phase2 and gap <= GAP * T and it >= 1 and abs(hist[it - 1] - T) <= rtol * T:
            return 0, it, relin, hist[: it + 1]
        if not np.isfinite(D[0]):
            return 1, it, relin, hist[: it + 1]
        # predictor (affine scaling: tau = 0)
        rhs = -g
        _eq_rhs(x, rhs, eq_pos, eq_idx, eq_val, isvar)
        dxa = _ldl_solve(M, D, rhs)
        for i in range(n):
            if not isvar[i]:
                dxa[i] = 0.0
        ap, ad, s1, s2, s3 = 1.0, 1.0, 0.0, 0.0, 0.0
        for i in range(S):
            d = -(C[i, 0] * dxa[sidx[i, 0]] + C[i, 1] * dxa[sidx[i, 1]] + C[i, 2] * dxa[sidx[i, 2]])
            dl_ = -lam[i] * (1.0 + d / s[i])
            if d < 0.0:
                ap = min(ap, -s[i] / d)
            if dl_ < 0.0:
                ad = min(ad, -lam[i] / dl_)
            s1 += s[i] * dl_
            s2 += lam[i] * d
            s3 += d * dl_
            dsv[i], dlv[i] = d, dl_
        mu = gap / S
        g_aff = gap + ad * s1 + ap * s2 + ap * ad * s3
        sigma = min(1.0, max(g_aff / gap, 0.0) ** 3)
        # corrector: tau = sigma mu - ds_aff dlambda_aff
        rhs = -g
        _eq_rhs(x, rhs, eq_pos, eq_idx, eq_val, isvar)
        for i in range(S):
            t_ = sigma * mu - dsv[i] * dlv[i]
            tau[i] = t_
            f = t_ / s[i]
            rhs[sidx[i, 0]] -= f * C[i, 0]
            rhs[sidx[i, 1]] -= f * C[i, 1]
            rhs[sidx[i, 2]] -= f * C[i, 2]
        dx = _ldl_solve(M, D, rhs)
        for i in range(n):
            if not isvar[i]:
                dx[i] = 0.0
        ap, ad = 1.0, 1.0
        for i in range(S):
            d = -(C[i, 0] * dx[sidx[i, 0]] + C[i, 1] * dx[sidx[i, 1]] + C[i, 2] * dx[sidx[i, 2]])
            dl_ = (tau[i] - lam[i] * s[i] - lam[i] * d) / s[i]
            if d < 0.0:
                ap = min(ap, -s[i] / d)
            if dl_ < 0.0:
                ad = min(ad, -lam[i] / dl_)
            dsv[i], dlv[i] = d, dl_
        ap, ad = min(1.0, STEP * ap), min(1.0, STEP * ad)
        for i in range(n):
            x[i] += ap * dx[i]
        for i in range(S):
            s[i] += ap * dsv[i]
            lam[i] += ad * dlv[i]
        if phase2:
            # convex-concave step at the new iterate (strictly feasible: it stays so)
            low = _jerk_update(x, sqB, jp, c2b, hiJ, loJ, sidx, C, h, s, S0, bpos)
            relin += 1
            if not low > 0.0:
                return 1, it, relin, hist[: it + 1]
    return 2, MAX_ITER, relin, hist


@njit(cache=True)
def _prune2d(CA, CB, H, bcap, keep):  # pragma: no cover - compiled
    """Drop the redundant sides of each point's polygon {(a, b) : CA a + CB b <= H, 0 <= b <= bcap}
    (CA, CB, H (P, m)): keep[p, i] stays True only where side i's line meets the polygon of the others
    (with a small tolerance, so a doubtful side is kept). keep enters True for the sides to consider."""
    P, m = CA.shape
    for p in range(P):
        for i in range(m):
            if not keep[p, i]:
                continue
            ca, cb, hh = CA[p, i], CB[p, i], H[p, i]
            if ca == 0.0:
                continue  # a bound on b alone: kept
            blo, bhi = 0.0, bcap[p]
            scale = 1.0 + abs(hh / ca)
            for j in range(m):
                if j == i or not keep[p, j]:
                    continue
                # on the line a = (hh - cb b) / ca: CA_j a + CB_j b <= H_j
                coef = CB[p, j] - CA[p, j] * cb / ca
                rhs = H[p, j] - CA[p, j] * hh / ca
                if coef > 1e-300:
                    bhi = min(bhi, rhs / coef)
                elif coef < -1e-300:
                    blo = max(blo, rhs / coef)
                elif rhs < -1e-12 * scale:
                    blo, bhi = 1.0, 0.0
                if blo > bhi + 1e-9 * (1.0 + abs(bhi)):
                    break
            if blo > bhi + 1e-9 * (1.0 + abs(bhi)):
                keep[p, i] = False


def _speed_change_bound(rows, bcap: NDArray) -> NDArray[np.float64]:
    """(K+1,) a bound on |s''| at each grid point from the row limits there with s'^2 <= bcap
    (|A a| <= max(|lo|, |hi|) + |C| + |Bq| bcap for every row); inf where none bounds it."""
    out = np.full(len(bcap), np.inf)
    if rows is None:
        return out
    shape = rows.A.shape
    lo, hi = np.broadcast_to(rows.lo, shape), np.broadcast_to(rows.hi, shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = (np.maximum(np.abs(lo), np.abs(hi)) + np.abs(rows.C) + np.abs(rows.Bq) * bcap[:, None]) / np.abs(rows.A)
    lim = np.where(np.abs(rows.A) > 0, lim, np.inf)
    return np.min(lim, axis=1)


def _jerk_needed(dq, ddq, dddq, bounds, bcap, amax) -> NDArray[np.bool_]:
    """(P, n): whether joint i's jerk row at these P points can bind. With a' = ds''/ds the same for
    every joint on the interval, the row lo_i <= sqrt(b) (q'_i a' + r_i) <= hi_i (r_i = 3 q''_i a +
    q'''_i b) is an interval for a' of centre c_i and half-width w_i; the narrowest joint m's interval
    lies inside that of joint i for every b <= bcap, |a| <= amax when |c_i - c_m| <= w_i - w_m there,
    which holds when |gamma| + sqrt(bcap) (|alpha| amax + |beta| bcap) <= delta (gamma, delta: the
    differences of the bounds' centres and half-widths over |q'|; alpha, beta: of 3 q''/q' and
    q'''/q'). Such a row is implied by row m and dropped; a joint with q'_i = 0 is always kept."""
    lo, hi = bounds[0][None, :], bounds[1][None, :]
    moving = dq != 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(moving, (hi - lo) / (2.0 * np.abs(dq)), np.inf)
        cen = np.where(moving, (lo + hi) / (2.0 * dq), 0.0)
        al, be = np.where(moving, 3.0 * ddq / dq, 0.0), np.where(moving, dddq / dq, 0.0)
    m = np.argmin(w, axis=1)
    P = np.arange(dq.shape[0])
    gam = np.abs(cen - cen[P, m][:, None])
    delta = w - w[P, m][:, None]
    with np.errstate(invalid="ignore"):
        slack = gam + np.sqrt(bcap)[:, None] * (np.abs(al - al[P, m][:, None]) * amax[:, None]
                                                + np.abs(be - be[P, m][:, None]) * bcap[:, None])
    implied = moving & (delta > 0) & (slack <= delta * (1.0 - 1e-9))
    implied[P, m] = False
    return ~implied


def _layout(K: int):
    """Positions of b_p, a_p (p = 0..K; ends unused) in the point-by-point vector, the equality rows'
    positions, and the vector's length."""
    p = np.arange(K + 1)
    off = 3 * (p - 1) + (p > 1)  # point 1 carries two equalities (start, trapezoid 1)
    bpos, apos = off.copy(), off + 1
    bpos[0] = bpos[K] = apos[0] = apos[K] = 0  # unused (fixed at zero): never referenced with a nonzero coefficient
    n = 3 * (K - 1) + 1
    return bpos, apos, n


def _start(s: NDArray, ds: NDArray, K: int):
    """A smooth rest-to-rest (b, a) on the grid (K+1,), exact in the discretisation: s'' = cos(pi s)
    inside, the constant-jerk start, and the end solved so that the last interval is a constant-jerk stop."""
    b, a = np.zeros(K + 1), np.zeros(K + 1)
    b[1] = 2.0 / np.pi * np.sin(np.pi * s[1])
    a[1] = 2.0 * b[1] / (3.0 * ds[0])
    a[2:K - 1] = np.cos(np.pi * s[2:K - 1])
    if K > 3:
        steps = (a[1:K - 2] + a[2:K - 1]) * ds[1:K - 2]
        b[2:K - 1] = b[1] + np.cumsum(steps)
    k = K - 2
    b[K - 1] = (b[k] + a[k] * ds[k]) / (1.0 + 2.0 * ds[k] / (3.0 * ds[K - 1]))
    a[K - 1] = -2.0 * b[K - 1] / (3.0 * ds[K - 1])
    return b, a


def ipm_jerk(s, pd, rows, mrows, d3, bmax, jerk_bounds, b_ref, lower_bound, rtol=1e-3, prune_mid=True):
    """The jerk-limited profile on grid `s` (K+1,) (module docstring).

    pd: path data at the grid (q', q''), rows / mrows: the stacked row limits at the grid points and
    at the interval midpoints (:class:`trajopt.constraints.Rows` or None), d3: q''' per interval
    (K, n), bmax: (K+1,) the largest s'^2 at the grid points (inf: none), jerk_bounds: list of (2, n)
    [lower; upper] per jerk limit (rad/s^3), b_ref: (K+1,) the jerk-free optimum, lower_bound its time.
    Returns (b, a, newton steps, relinearisations, history of times (s), solve time (s)).
    Raises IpmFailure when no strictly feasible start exists or the method does not converge.
    """
    t_start = time.perf_counter()
    K = len(s) - 1
    ds = np.diff(s)
    B = float(np.median(b_ref[1:-1])) if np.any(b_ref[1:-1] > 0) else 1.0
    bpos, apos, n = _layout(K)
    inner = np.arange(1, K)
    ki = np.arange(1, K - 1)
    I3, V3, LO, HI = [], [], [], []  # rows lo <= v . x[idx] <= hi (before the jerk rows)

    def add(cols, vals, lo, hi):
        m = len(lo)
        cols = [np.broadcast_to(c, (m,)) for c in cols]
        vals = [np.broadcast_to(np.asarray(vv, dtype=float), (m,)) for vv in vals]
        while len(cols) < 3:
            cols.append(cols[0])
            vals.append(np.zeros(m))
        I3.append(np.stack(cols, axis=1))
        V3.append(np.stack(vals, axis=1))
        LO.append(np.broadcast_to(np.asarray(lo, dtype=float), (m,)))
        HI.append(np.broadcast_to(np.asarray(hi, dtype=float), (m,)))

    # 0 <= b_p <= bmax_p (and the constant-jerk ends' box on b_1, b_{K-1})
    cap = bmax[inner] / B
    cap = np.where(np.isfinite(cap), cap, np.inf)
    dq = pd.dq
    for c in jerk_bounds:
        for j, (p_end, p_in, d) in enumerate(((0, 1, ds[0]), (K, K - 1, ds[K - 1]))):
            dq0 = dq[p_end]
            side = np.where(dq0 > 0, c[1], -c[0])
            with np.errstate(divide="ignore"):
                box = np.min((9.0 * d * d * side / (2.0 * np.abs(dq0))) ** (2.0 / 3.0))
            if np.isfinite(box):
                i = p_in - 1
                cap[i] = min(cap[i], box / B)
    add([bpos[inner]], [1.0], np.zeros(K - 1), cap)
    # b >= 0 at the midpoint of every interior interval
    add([bpos[ki], apos[ki], apos[ki + 1]], [1.0, 0.75 * ds[ki], 0.25 * ds[ki]], np.zeros(ki.size), np.full(ki.size, np.inf))

    def row_sides(R_, pts, bcap2d):
        """The upper and lower sides CA a + CB b <= H of the rows R_ at points pts in their own (a, b)
        (scaled, each row normalised by its larger bound), the redundant ones dropped (_prune2d)."""
        shape = R_.A.shape
        lo, hi = np.broadcast_to(R_.lo, shape)[pts], np.broadcast_to(R_.hi, shape)[pts]
        A_, Bq_, C_ = B * R_.A[pts], B * R_.Bq[pts], R_.C[pts]
        sc = 1.0 / np.maximum(np.maximum(np.abs(lo), np.abs(hi)), 1e-300)
        CA = np.ascontiguousarray(np.concatenate([A_ * sc, -A_ * sc], axis=1))
        CB = np.ascontiguousarray(np.concatenate([Bq_ * sc, -Bq_ * sc], axis=1))
        H = np.ascontiguousarray(np.concatenate([(hi - C_) * sc, (C_ - lo) * sc], axis=1))
        keep = (CA != 0.0) | (CB != 0.0)  # a joint at rest reads 0 <= h (checked before solving)
        _prune2d(CA, CB, H, np.ascontiguousarray(bcap2d, dtype=float), keep)
        pp, ii = np.nonzero(keep)
        return pp, CA[pp, ii], CB[pp, ii], H[pp, ii]

    capB = np.full(K + 1, np.inf)
    capB[inner] = cap
    if rows is not None:
        pp, ca, cb, hh = row_sides(rows, inner, capB[inner])
        p = inner[pp]
        add([apos[p], bpos[p]], [ca, cb], np.full(p.size, -np.inf), hh)
    if mrows is not None:
        # at the midpoint of interval k: b_mid = b_k + ds (3 a_k + a_{k+1}) / 4, a_mid = (a_k + a_{k+1}) / 2;
        # b_mid is not bounded by a row: the pruning assumes b_mid <= 4 max(cap_k, cap_{k+1}) and the
        # solution is checked against every dropped side
        mcap = 4.0 * np.maximum(capB[ki], capB[ki + 1]) if prune_mid else np.full(ki.size, np.inf)
        pp, ca, cb, hh = row_sides(mrows, ki, mcap)
        k = ki[pp]
        add([bpos[k], apos[k], apos[k + 1]], [cb, 0.5 * ca + 0.75 * ds[k] * cb, 0.5 * ca + 0.25 * ds[k] * cb],
            np.full(k.size, -np.inf), hh)
    # jerk rows: L = q' a' + 3 q'' a_p + q''' b_p at both ends p of every interval, 1 <= p <= K-1
    ap_k, ap_k1 = -1.0 / ds, 1.0 / ds
    ap_k[0], ap_k1[0] = 0.0, 1.0 / (3.0 * ds[0])
    ap_k[K - 1], ap_k1[K - 1] = -1.0 / (3.0 * ds[K - 1]), 0.0
    kk = np.arange(K)
    jb, jpp, jl, jh, jc = [], [], [], [], []
    amax = _speed_change_bound(rows, capB * B)
    for c in jerk_bounds:
        for e in (0, 1):
            k = kk[(kk + e >= 1) & (kk + e <= K - 1)]
            p = k + e
            needed = _jerk_needed(dq[p], pd.ddq[p], d3[k], c, capB[p] * B, amax[p])
            for i in range(dq.shape[1]):
                c0 = B * dq[p, i] * ap_k[k]
                c1 = B * dq[p, i] * ap_k1[k]
                if e == 0:
                    c0 = c0 + 3.0 * B * pd.ddq[p, i]
                else:
                    c1 = c1 + 3.0 * B * pd.ddq[p, i]
                c2 = B * d3[k, i]
                keep = needed[:, i] & ((c0 != 0) | (c1 != 0) | (c2 != 0))  # a joint at rest has no jerk
                jb.append(np.column_stack([c0, c1, c2])[keep])
                jpp.append(p[keep])
                jl.append(np.full(keep.sum(), c[0, i]))
                jh.append(np.full(keep.sum(), c[1, i]))
                jc.append(np.column_stack([np.where(k[keep] >= 1, apos[k[keep]], apos[p[keep]]),
                                           np.where(k[keep] + 1 <= K - 1, apos[np.minimum(k[keep] + 1, K)], apos[p[keep]]),
                                           bpos[p[keep]]]))
    jbase = np.concatenate(jb) if jb else np.zeros((0, 3))
    jp = np.concatenate(jpp).astype(np.int64) if jpp else np.zeros(0, np.int64)
    jlo = np.concatenate(jl) if jl else np.zeros(0)
    jhi = np.concatenate(jh) if jh else np.zeros(0)
    jcols = np.concatenate(jc).astype(np.int64) if jc else np.zeros((0, 3), np.int64)
    # sides c . x <= h: the rows' upper and lower sides (absent sides dropped), then the jerk rows' upper
    # and lower sides (a coefficient on a_0 or a_K is zero: ap_k[0] = ap_k1[K-1] = 0; those slots point at a_p)
    idx, v = np.concatenate(I3), np.concatenate(V3)
    hl, hu = np.concatenate(LO), np.concatenate(HI)
    up, dn = np.isfinite(hu), np.isfinite(hl)
    nj = len(jp)
    sidx = np.ascontiguousarray(np.concatenate([idx[up], idx[dn], jcols, jcols]), dtype=np.int64)
    C = np.ascontiguousarray(np.concatenate([v[up], -v[dn], np.zeros((2 * nj, 3))]))
    h = np.concatenate([hu[up], -hl[dn], np.zeros(2 * nj)])
    S0 = int(up.sum() + dn.sum())
    xref = np.zeros(n)
    xref[bpos[inner]] = np.asarray(b_ref, dtype=float)[inner] / B
    _jerk_sides(xref, REF_FLOOR, math.sqrt(B), jbase, jp, jlo, jhi, sidx, C, h, S0, bpos)
    # equalities: a_1 - 2 b_1 / (3 ds_0) = 0; b_{k+1} - b_k - (a_k + a_{k+1}) ds_k = 0 (k = 1..K-2);
    # a_{K-1} + 2 b_{K-1} / (3 ds_{K-1}) = 0
    E = K
    eq_pos = np.empty(E, dtype=np.int64)
    eq_idx = np.zeros((E, 4), dtype=np.int64)
    eq_val = np.zeros((E, 4))
    eq_pos[0] = bpos[1] + 2
    eq_idx[0, :2], eq_val[0, :2] = (apos[1], bpos[1]), (1.0, -2.0 / (3.0 * ds[0]))
    if K > 2:
        k = ki
        eq_pos[1:K - 1] = apos[k] + 1 + (k == 1)
        eq_idx[1:K - 1] = np.column_stack([bpos[k + 1], bpos[k], apos[k], apos[k + 1]])
        eq_val[1:K - 1] = np.column_stack([np.ones(k.size), -np.ones(k.size), -ds[k], -ds[k]])
    eq_pos[K - 1] = apos[K - 1] + 1
    eq_idx[K - 1, :2], eq_val[K - 1, :2] = (apos[K - 1], bpos[K - 1]), (1.0, 2.0 / (3.0 * ds[K - 1]))
    isvar = np.zeros(n, dtype=np.bool_)
    isvar[bpos[inner]] = True
    isvar[apos[inner]] = True
    # the strictly feasible start: the smooth profile scaled down (every row's slack is linear in the scale)
    b0, a0 = _start(s, ds, K)
    x0 = np.zeros(n)
    x0[bpos[inner]], x0[apos[inner]] = b0[inner], a0[inner]
    if np.any(b0[inner] <= 0) or np.any(b0[ki] + ds[ki] * (3 * a0[ki] + a0[ki + 1]) / 4 <= 0):
        raise IpmFailure("jerk-limited retiming: no smooth start profile on this grid")
    S = len(h)
    s0, s1 = np.empty(S), np.empty(S)
    _slacks(np.zeros(n), sidx, C, h, s0, 0, S)
    _slacks(x0, sidx, C, h, s1, 0, S)
    d = s1 - s0  # slack(eps) = s0 + eps d
    if np.any(s0 < 0) or np.any((s0 == 0) & (d <= 0)):
        raise IpmFailure("jerk-limited retiming: no strictly feasible start (a limit holds only with equality at rest)")
    neg = d < 0
    eps_max = float(np.min(s0[neg] / -d[neg])) if neg.any() else np.inf
    x = EPS0 * min(eps_max, 1e6) * x0
    Jv = np.maximum(np.abs(jlo), np.abs(jhi))
    F = _band_positions(sidx, W)
    status, steps, relin, hist = _solve(x, sidx, F, C, h, bpos, ds, K, eq_pos, eq_idx, eq_val, isvar, jp,
                                        np.ascontiguousarray(jbase[:, 2] / Jv), jhi / Jv, jlo / Jv, S0, rtol,
                                        math.sqrt(B))
    if status != 0:
        raise IpmFailure(f"jerk-limited retiming: the interior-point method {'failed in a Newton step' if status == 1 else 'did not converge'}"
                         f" after {steps} steps")
    b, a = np.zeros(K + 1), np.zeros(K + 1)
    b[inner], a[inner] = x[bpos[inner]] * B, x[apos[inner]] * B
    if prune_mid and mrows is not None:
        # the midpoint rows were pruned assuming b_mid <= mcap: check every one of them at the solution
        bm = b[ki] + ds[ki] * (3.0 * a[ki] + a[ki + 1]) / 4.0
        am = 0.5 * (a[ki] + a[ki + 1])
        val = mrows.A[ki] * am[:, None] + mrows.Bq[ki] * bm[:, None] + mrows.C[ki]
        shape = mrows.A.shape
        lo, hi = np.broadcast_to(mrows.lo, shape)[ki], np.broadcast_to(mrows.hi, shape)[ki]
        tol = 1e-7 * np.maximum(np.abs(lo), np.abs(hi))
        if np.any((val > hi + tol) | (val < lo - tol)) or np.any(bm > 4.0 * np.maximum(capB[ki], capB[ki + 1]) * B):
            return ipm_jerk(s, pd, rows, mrows, d3, bmax, jerk_bounds, b_ref, lower_bound, rtol, prune_mid=False)
    return b, a, int(steps), int(relin), [float(h) / np.sqrt(B) for h in hist], time.perf_counter() - t_start
