"""Time-optimal retiming for gamma = 0 by reachability analysis (Pham & Pham's TOPP-RA), compiled.

The discretisation is the SOCP's (:mod:`trajopt.socp`): grid s_0..s_K, b_k = s'^2, a_k = s'' constant on
interval k, a_k = (b_{k+1} - b_k) / (2 ds_k). On interval k every limit is linear in (x, y) = (b_k,
b_{k+1}) / B (B a typical s'^2, for conditioning): every row lo <= A a + Bq b + C <= hi of the row
limits (:mod:`trajopt.constraints`: acceleration qdd = q' a + q'' b, torque tau = m a + c b + g, any
other) at both ends of the interval (b_k at its start, b_{k+1} at its end, both with a_k),
the velocity bound b <= bmax at the grid points, and (1 - u) x + u y <= bmax(s_u) / B at the interior
velocity points of :func:`trajopt.velocity.velocity_points`. So interval k is a convex polygon P_k in
(x, y), and:

- backward pass: the controllable set K_K = {end}; K_k = {x : (x, y) in P_k for some y in K_{k+1}} is
  an interval [lo_k, hi_k], found by two-variable LPs (maximise and, when needed, minimise x over P_k
  with y boxed to K_{k+1}), solved exactly by Seidel's incremental algorithm (each new violated row:
  the optimum moves onto that row's line, a one-variable LP over the rows seen so far), warm-started
  with the row that bound the previous stage;
- forward pass: x_0 = start, x_{k+1} = the largest y in K_{k+1} with (x_k, y) in P_k (one variable:
  the tightest row bound).

Rows whose two coefficients vanish (a joint at rest, a zero path derivative) are dropped exactly:
they read 0 <= h, which the gravity check before solving guarantees. Every row is scaled to a unit
largest coefficient. Rows are coded for diagnostics: (end * R + r) * 2 + side with end 0 = the
interval's start point, r the row of the stacked row limits (:meth:`trajopt.Limits.rows`, R of them),
side 0 = upper, 1 = lower; -1 for the velocity bound at the grid point; -2 for the controllable set of
the next stage.

The greedy pass is optimal where every row is monotone (lattice: a row alpha x + beta y <= h with
alpha, beta of opposite signs or one zero). Near a joint's reversal (q'_i = 0 with q''_i != 0) an
acceleration or torque row at the interval's far end can have alpha, beta > 0, so a faster b_k costs
b_{k+1}; :mod:`trajopt.polish` then moves the greedy profile to the optimum at those stages.
"""

from __future__ import annotations


import numpy as np
from numba import njit

__all__ = ["reach", "ROW_GRID_VELOCITY", "ROW_NEXT_STAGE", "FAIL_NONE"]

ROW_GRID_VELOCITY = -1
ROW_NEXT_STAGE = -2
#: status codes of :func:`reach`
FAIL_NONE, FAIL_EMPTY, FAIL_START_HIGH, FAIL_START_LOW = 0, 1, 2, 3
_BIG = 1e9  # stands in for an absent bound (scaled s'^2 is O(1))
_TOL = 1e-9
_EPS = 1e-12


@njit(cache=True)
def _stage_rows(k, ds, B, A, Bq, C, LO, HI, ra, rb, rh, rc):  # pragma: no cover - compiled
    """Rows alpha x + beta y <= h of interval k into ra, rb, rh (codes in rc); returns their count."""
    cnt = 0
    R = A.shape[1]
    w = B / (2.0 * ds)
    for e in range(2):
        p = k + e
        for r in range(R):
            la, lb, off = A[p, r], Bq[p, r], C[p, r]
            # value = la (y - x) B / (2 ds) + lb B (x or y) + off
            if e == 0:
                al, be = -la * w + lb * B, la * w
            else:
                al, be = -la * w, la * w + lb * B
            sc = max(abs(al), abs(be))
            if sc <= 0.0:
                continue  # 0 <= h: exact, nothing to bound
            base = (e * R + r) * 2
            ra[cnt], rb[cnt], rh[cnt], rc[cnt] = al / sc, be / sc, (HI[p, r] - off) / sc, base
            cnt += 1
            ra[cnt], rb[cnt], rh[cnt], rc[cnt] = -al / sc, -be / sc, (off - LO[p, r]) / sc, base + 1
            cnt += 1
    return cnt


@njit(cache=True)
def _line_lp(ra, rb, rh, order, upto, i, xlo, xhi, ylo, yhi, cx, cy):  # pragma: no cover - compiled
    """Optimise c.(x, y) on the line of row i within the box and rows order[:upto];
    returns (ok, x, y)."""
    a, b, h = ra[i], rb[i], rh[i]
    nn = a * a + b * b
    px, py = a * h / nn, b * h / nn
    dx, dy = -b, a
    tlo, thi = -np.inf, np.inf
    for lo_, hi_, p_, d_ in ((xlo, xhi, px, dx), (ylo, yhi, py, dy)):
        if abs(d_) > _EPS:
            t1, t2 = (lo_ - p_) / d_, (hi_ - p_) / d_
            if t1 > t2:
                t1, t2 = t2, t1
            tlo, thi = max(tlo, t1), min(thi, t2)
        elif p_ < lo_ - _TOL * (1.0 + abs(lo_)) or p_ > hi_ + _TOL * (1.0 + abs(hi_)):
            return False, 0.0, 0.0
    for m in range(upto):
        j = order[m]
        ad = ra[j] * dx + rb[j] * dy
        r = rh[j] - (ra[j] * px + rb[j] * py)
        if ad > _EPS:
            thi = min(thi, r / ad)
        elif ad < -_EPS:
            tlo = max(tlo, r / ad)
        elif r < -_TOL * (1.0 + abs(rh[j])):
            return False, 0.0, 0.0
    if tlo > thi + _TOL * (1.0 + abs(thi)):
        return False, 0.0, 0.0
    cd = cx * dx + cy * dy
    if cd > _EPS:
        t = thi
    elif cd < -_EPS:
        t = tlo
    else:
        t = thi if dy > 0 else tlo  # tie: the larger y
    if t > thi:
        t = thi
    return True, px + t * dx, py + t * dy


@njit(cache=True)
def _lp(ra, rb, rh, cnt, order, hint, xlo, xhi, ylo, yhi, cx):  # pragma: no cover - compiled
    """max cx * x (ties: max y) over the rows [:cnt] and the box, Seidel's incremental order with
    the row `hint` first. Returns (ok, x, y, binding row index or -1 for the box)."""
    m = 0
    if 0 <= hint < cnt:
        order[0] = hint
        m = 1
    for i in range(cnt):
        if i != hint:
            order[m] = i
            m += 1
    x = xhi if cx > 0 else xlo
    y = yhi
    bind = -1
    for q in range(cnt):
        i = order[q]
        if ra[i] * x + rb[i] * y <= rh[i] + _TOL * (1.0 + abs(rh[i])):
            continue
        ok, x, y = _line_lp(ra, rb, rh, order, q, i, xlo, xhi, ylo, yhi, cx, 0.0)
        if not ok:
            return False, 0.0, 0.0, -1
        bind = i
    return True, x, y, bind


@njit(cache=True)
def _build_rows(s, B, A, Bq, C, LO, HI, RA, RB, RH, RC, CNT):  # pragma: no cover - compiled
    """All stages' rows into the (K, 4R) arrays RA, RB, RH, RC (count per stage in CNT)."""
    for k in range(s.shape[0] - 1):
        CNT[k] = _stage_rows(k, s[k + 1] - s[k], B, A, Bq, C, LO, HI, RA[k], RB[k], RH[k], RC[k])


@njit(cache=True)
def _reach(X, RA, RB, RH, RC, CNT, x0, xK, x, lo, hi, bind_back, bind_fwd, end_free):  # pragma: no cover
    """Backward controllable sets [lo, hi] then the greedy forward profile x (all (K+1,), scaled).
    Returns (status, stage): status FAIL_*; stage where it failed."""
    K = X.shape[0] - 1
    order = np.empty(RA.shape[1], dtype=np.int64)
    if end_free:
        lo[K], hi[K] = 0.0, X[K]
    else:
        lo[K], hi[K] = xK, xK
    hint = -1
    for k in range(K - 1, -1, -1):
        ra, rb, rh, cnt = RA[k], RB[k], RH[k], CNT[k]
        xmax = X[k]
        ok, xv, yv, bi = _lp(ra, rb, rh, cnt, order, hint, 0.0, xmax, lo[k + 1], hi[k + 1], 1.0)
        if not ok:
            return FAIL_EMPTY, k
        hi[k] = xv
        if bi >= 0:
            bind_back[k] = RC[k, bi]
            hint = bi
        else:
            bind_back[k] = ROW_GRID_VELOCITY if xv >= xmax else ROW_NEXT_STAGE
        origin_ok = lo[k + 1] <= 0.0
        if origin_ok:
            for i in range(cnt):
                if rh[i] < -_TOL:
                    origin_ok = False
                    break
        if origin_ok:
            lo[k] = 0.0
        else:
            ok, xv, yv, bi = _lp(ra, rb, rh, cnt, order, -1, 0.0, xmax, lo[k + 1], hi[k + 1], -1.0)
            if not ok:
                return FAIL_EMPTY, k
            lo[k] = xv
    if x0 > hi[0] * (1.0 + 1e-9) + _TOL:
        return FAIL_START_HIGH, 0
    if x0 < lo[0] * (1.0 - 1e-9) - _TOL:
        return FAIL_START_LOW, 0
    x[0] = x0
    for k in range(K):
        ra, rb, rh, cnt = RA[k], RB[k], RH[k], CNT[k]
        xk = x[k]
        yup, ylo = hi[k + 1], lo[k + 1]
        bf = ROW_NEXT_STAGE
        for i in range(cnt):
            r = rh[i] - ra[i] * xk
            if rb[i] > _EPS:
                v = r / rb[i]
                if v < yup:
                    yup = v
                    bf = RC[k, i]
        if yup < ylo:
            yup = ylo  # round-off: x_k is controllable, so K_{k+1} is reachable from it
        if yup < 0.0:
            yup = 0.0
        x[k + 1] = yup
        bind_fwd[k] = bf
    if not end_free:
        x[K] = xK
    return FAIL_NONE, -1


class Stages:
    """The rows of every interval (see the module docstring): RA, RB, RH (K, 4R) float, RC (K, 4R)
    codes, CNT (K,) counts; X (K+1,) the scaled velocity bound at the grid points (1e9: none); s.

    rows: the stacked row limits (:meth:`trajopt.Limits.rows`, A, Bq, C, lo, hi all (K+1, R)) or None.
    """

    def __init__(self, s, B, rows, X) -> None:
        K = len(s) - 1
        self.s = np.ascontiguousarray(s, dtype=float)
        self.X = np.where(np.isfinite(X), X, _BIG).astype(float)
        if rows is None:
            A = Bq = C = LO = HI = np.zeros((K + 1, 0))
        else:
            A, Bq, C, LO, HI = (np.ascontiguousarray(x, dtype=float) for x in (rows.A, rows.Bq, rows.C, rows.lo, rows.hi))
        R = 4 * A.shape[1]
        self.RA, self.RB, self.RH = np.empty((K, R)), np.empty((K, R)), np.empty((K, R))
        self.RC = np.empty((K, R), dtype=np.int64)
        self.CNT = np.empty(K, dtype=np.int64)
        _build_rows(self.s, float(B), A, Bq, C, LO, HI, self.RA, self.RB, self.RH, self.RC, self.CNT)


def reach(stages: Stages, x0: float, xK: float, end_free: bool = False, X_end: float | None = None):
    """Run the compiled passes on `stages`; x0, xK the scaled boundary s'^2; end_free: leave the end
    speed free (K_K = [0, X_end]).

    Returns (status, stage, x, lo, hi, bind_back, bind_fwd): x (K+1,) the profile (scaled), lo/hi
    the controllable sets, bind_* (K,) the row codes that bound each stage (module docstring).
    """
    K = len(stages.s) - 1
    X = stages.X
    if end_free:
        X = X.copy()
        X[K] = _BIG if X_end is None or not np.isfinite(X_end) else X_end
    x, lo, hi = np.zeros(K + 1), np.zeros(K + 1), np.zeros(K + 1)
    bind_back, bind_fwd = np.full(K, ROW_NEXT_STAGE, dtype=np.int64), np.full(K, ROW_NEXT_STAGE, dtype=np.int64)
    status, stage = _reach(X, stages.RA, stages.RB, stages.RH, stages.RC, stages.CNT, float(x0), float(xK),
                           x, lo, hi, bind_back, bind_fwd, bool(end_free))
    return int(status), int(stage), x, lo, hi, bind_back, bind_fwd
