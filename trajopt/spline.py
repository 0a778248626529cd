"""A C2 cubic spline through knots, fitted and evaluated in compiled code (numba).

Same spline as ``scipy.interpolate.CubicSpline`` with clamped ("tangent": given end slopes) or natural
end conditions, without its per-call Python overhead: the fit is one tridiagonal solve for the slopes
at the knots (Thomas algorithm, diagonally dominant, so no pivoting is needed), and one evaluation
returns q, q', q'' and q''' together at any points. Coefficients are stored as scipy's PPoly does,
c (4, M-1, n): on piece i, q(x) = c0 t^3 + c1 t^2 + c2 t + c3 with t = x - x_i.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["fit_cubic", "evaluate"]


@njit(cache=True)
def _fit(x, y, clamped, m0, m1):  # pragma: no cover - compiled
    M, n = y.shape
    h = x[1:] - x[:-1]
    delta = np.empty((M - 1, n))
    for i in range(M - 1):
        for j in range(n):
            delta[i, j] = (y[i + 1, j] - y[i, j]) / h[i]
    # rows of the tridiagonal system sub * m_{i-1} + diag * m_i + sup * m_{i+1} = rhs
    sub, diag, sup = np.zeros(M), np.ones(M), np.zeros(M)
    rhs = np.empty((M, n))
    if clamped:
        rhs[0, :] = m0
        rhs[M - 1, :] = m1
    else:
        diag[0], sup[0] = 2.0, 1.0
        diag[M - 1], sub[M - 1] = 2.0, 1.0
        for j in range(n):
            rhs[0, j] = 3.0 * delta[0, j]
            rhs[M - 1, j] = 3.0 * delta[M - 2, j]
    for i in range(1, M - 1):
        sub[i], diag[i], sup[i] = h[i], 2.0 * (h[i - 1] + h[i]), h[i - 1]
        for j in range(n):
            rhs[i, j] = 3.0 * (h[i] * delta[i - 1, j] + h[i - 1] * delta[i, j])
    # Thomas algorithm, all columns at once
    cp = np.empty(M)
    dp = np.empty((M, n))
    cp[0] = sup[0] / diag[0]
    for j in range(n):
        dp[0, j] = rhs[0, j] / diag[0]
    for i in range(1, M):
        den = diag[i] - sub[i] * cp[i - 1]
        cp[i] = sup[i] / den
        for j in range(n):
            dp[i, j] = (rhs[i, j] - sub[i] * dp[i - 1, j]) / den
    m = np.empty((M, n))
    m[M - 1, :] = dp[M - 1, :]
    for i in range(M - 2, -1, -1):
        for j in range(n):
            m[i, j] = dp[i, j] - cp[i] * m[i + 1, j]
    c = np.empty((4, M - 1, n))
    for i in range(M - 1):
        for j in range(n):
            c[0, i, j] = (m[i, j] + m[i + 1, j] - 2.0 * delta[i, j]) / (h[i] * h[i])
            c[1, i, j] = (3.0 * delta[i, j] - 2.0 * m[i, j] - m[i + 1, j]) / h[i]
            c[2, i, j] = m[i, j]
            c[3, i, j] = y[i, j]
    return c


@njit(cache=True)
def _evaluate(x, c, s, order):  # pragma: no cover - compiled
    P = x.shape[0] - 1
    n = c.shape[2]
    N = s.shape[0]
    out = np.empty((order + 1, N, n))
    for k in range(N):
        v = min(max(s[k], x[0]), x[P])  # clipped to the knots' range (NaN stays NaN: the caller checks)
        # the piece: x_i <= v < x_{i+1} (the last piece includes its right end)
        lo, hi = 0, P
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if v >= x[mid]:
                lo = mid
            else:
                hi = mid
        i = lo
        t = v - x[i]
        for j in range(n):
            c0, c1, c2, c3 = c[0, i, j], c[1, i, j], c[2, i, j], c[3, i, j]
            out[0, k, j] = ((c0 * t + c1) * t + c2) * t + c3
            if order >= 1:
                out[1, k, j] = (3.0 * c0 * t + 2.0 * c1) * t + c2
            if order >= 2:
                out[2, k, j] = 6.0 * c0 * t + 2.0 * c1
            if order >= 3:
                out[3, k, j] = 6.0 * c0
    return out


def fit_cubic(x: NDArray[np.float64], y: NDArray[np.float64], end_slopes=None) -> NDArray[np.float64]:
    """Coefficients c (4, M-1, n) of the C2 cubic spline through (x, y) (x (M,) increasing, y (M, n)):
    clamped with ``end_slopes = (q'(x_0), q'(x_end))`` ((n,) each), natural (q'' = 0 at the ends) with None."""
    x = np.ascontiguousarray(x, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    n = y.shape[1]
    if end_slopes is None:
        return _fit(x, y, False, np.zeros(n), np.zeros(n))
    return _fit(x, y, True, np.ascontiguousarray(end_slopes[0], dtype=float),
                np.ascontiguousarray(end_slopes[1], dtype=float))


def evaluate(x: NDArray[np.float64], c: NDArray[np.float64], s: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """(order + 1, N, n): q, q', q'', q''' (up to `order`) of the spline (x, c) at the N points s (each
    clipped to [x_0, x_end])."""
    return _evaluate(x, c, np.ascontiguousarray(s, dtype=float).reshape(-1), int(order))
