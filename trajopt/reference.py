"""Readable cvxpy model of exactly the SOCP in :mod:`trajopt.socp` (the reference, slower).

Unknowns on the grid s_0..s_K: b_k = s'^2, a_k = s'' per interval, c_k <= sqrt(b_k), d_k; minimise
T = sum 2 ds_k d_k. Same constraints as the direct Clarabel build, written one by one.
"""

from __future__ import annotations

import time
from typing import Optional

import cvxpy as cp
import numpy as np

from .dynamics import PathDynamics
from .limits import Limits
from .socp import SolveResult
from .velocity import VelocityPoints, velocity_caps

__all__ = ["solve_cvxpy"]


def solve_cvxpy(
    pd: PathDynamics,
    limits: Limits,
    gamma: float = 0.0,
    start_b: float = 0.0,
    end_b: float = 0.0,
    pd_mid: Optional[PathDynamics] = None,
    vel_points: Optional[VelocityPoints] = None,
    **solve_kw,
) -> SolveResult:
    """Build and solve the SOCP with cvxpy (Clarabel backend by default); arguments as
    :func:`trajopt.socp.build_socp`."""
    s = pd.s
    K = len(s) - 1
    n = pd.dq.shape[1]
    ds = np.diff(s)
    b = cp.Variable(K + 1)
    a = cp.Variable(K)
    c = cp.Variable(K + 1)
    d = cp.Variable(K)
    cons = [b[0] == start_b, b[K] == end_b, b[1:K] >= 0, b[1:] - b[:-1] == 2 * cp.multiply(ds, a)]
    bmax, _ = velocity_caps(limits.speed_bound(pd.q, pd.dq), vel_points, start_b, end_b)  # interior checks folded in
    fin = np.isfinite(bmax)
    fin[[0, K]] = False  # the boundary speeds are checked before solving
    if fin.any():
        cons.append(b[fin] <= bmax[fin])
    # both ends of each interval: point k with (a_k, b_k), point k+1 with (a_k, b_{k+1});
    # optionally the midpoint with (a_k, (b_k + b_{k+1}) / 2); every row limit's rows lo <= A a + Bq b + C <= hi
    grid_rows, _ = limits.rows(pd)
    ends = [(grid_rows, np.arange(K), b[:-1]), (grid_rows, np.arange(1, K + 1), b[1:])]
    if pd_mid is not None:
        ends.append((limits.rows(pd_mid)[0], np.arange(K), (b[:-1] + b[1:]) / 2))
    for lim, p, bb in ends:
        if lim is None:
            continue
        for r in range(lim.A.shape[1]):
            expr = cp.multiply(lim.A[p, r], a) + cp.multiply(lim.Bq[p, r], bb) + lim.C[p, r]
            cons.extend([expr <= lim.hi[p, r], expr >= lim.lo[p, r]])
    # c_k <= sqrt(b_k):  ||(2 c_k, b_k - 1)|| <= b_k + 1 at interior points; c fixed at the ends
    cons += [c[0] == np.sqrt(start_b), c[K] == np.sqrt(end_b)]
    bi, ci = b[1:K], c[1:K]
    cons.append(cp.SOC(bi + 1, cp.vstack([2 * ci, bi - 1])))
    # d_k (c_k + c_{k+1}) >= 1 + energy:  ||(2, 2 w tau.., c_k + c_{k+1} - d_k)|| <= c_k + c_{k+1} + d_k
    csum = c[:-1] + c[1:]
    rows = [2 * np.ones(K)]
    if gamma > 0:
        tscale = limits.torque_scale()
        tscale = np.ones(n) if tscale is None else tscale
        w = 2 * np.sqrt(gamma / 2) / tscale
        for p, bb in ((np.arange(K), b[:-1]), (np.arange(1, K + 1), b[1:])):
            for i in range(n):
                tau = cp.multiply(pd.m[p, i], a) + cp.multiply(pd.c[p, i], bb) + pd.g[p, i]
                rows.append(w[i] * tau)
    rows.append(csum - d)
    cons.append(cp.SOC(csum + d, cp.vstack(rows)))
    prob = cp.Problem(cp.Minimize(2 * ds @ d), cons)
    t0 = time.perf_counter()
    solve_kw.setdefault("solver", cp.CLARABEL)
    prob.solve(**solve_kw)
    elapsed = time.perf_counter() - t0
    stats = prob.solver_stats
    bval = np.full(K + 1, np.nan) if b.value is None else np.asarray(b.value, dtype=float)
    return SolveResult(
        status=str(prob.status),
        b=bval,
        objective=float(prob.value) if prob.value is not None else float("nan"),
        solve_time=float(stats.solve_time) if stats.solve_time is not None else elapsed,
        iterations=int(stats.num_iters) if stats.num_iters is not None else -1,
        x=bval,
    )
