"""The gamma = 0 retiming by reachability (:mod:`trajopt.reachability`, then :mod:`trajopt.polish`
where a limit is not monotone) on the SOCP's discretisation: data preparation, the calls into the
compiled passes, and the diagnosis of infeasible limits in the same words as the SOCP's."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from .constraints import Rows, row_label
from .dynamics import PathDynamics
from .limits import Limits
from .velocity import VelocityPoints, velocity_caps

__all__ = ["FastResult", "solve_fast", "typical_speed"]


@dataclass
class FastResult:
    """b = s'^2 on the grid (K+1,) (1/s^2), the compiled passes' time (s) and the stages (K)."""

    b: NDArray[np.float64]
    solve_time: float
    stages: int


def typical_speed(pd: PathDynamics, rows: Optional[Rows], bmax: NDArray[np.float64]) -> float:
    """Order of magnitude of s'^2 on this path from whichever limits are given (the scale B)."""
    from .socp import _scale_estimate

    return _scale_estimate(pd, rows, bmax)


def _describe(code: int, k: int, pd: PathDynamics, vj: NDArray, speed_rows: list, row_names: list) -> str:
    """'; the binding constraint is the ...' for a row code of stage k (see reachability)."""
    s = pd.s
    if code == -1:
        if vj[k] < 0:
            return ""
        kind, j = speed_rows[vj[k]]
        return f"; the binding constraint is the {row_label(kind, j)} at s = {s[k]:.4g} (grid index {k})"
    R = len(row_names)
    side, rest = code % 2, code // 2
    r, end = rest % R, rest // R
    p = k + end
    kind, j = row_names[r]
    return f"; the binding constraint is the {'lower' if side else 'upper'} {row_label(kind, j)} at s = {s[p]:.4g} (grid index {p})"


def _first_row(binds: NDArray, ks) -> tuple[int, int]:
    for k in ks:
        if binds[k] != -2:
            return int(binds[k]), int(k)
    return -2, -1


def solve_fast(
    pd: PathDynamics, limits: Limits, start_b: float, end_b: float, vel_points: Optional[VelocityPoints]
) -> FastResult:
    """Time-optimal b on the grid of `pd` under `limits` (see :mod:`trajopt.reachability`).

    Raises ValueError when the boundary speeds cannot be met, naming the largest feasible speed and
    the binding limit (joint, kind, place on the path), as :func:`trajopt.retime` does for the SOCP.
    """
    from .polish import polish
    from .reachability import FAIL_NONE, FAIL_START_HIGH, Stages, reach

    K = len(pd.s) - 1
    bmax, vj = velocity_caps(limits.speed_bound(pd.q, pd.dq), vel_points, start_b, end_b)
    rows, names = limits.rows(pd)
    B = typical_speed(pd, rows, bmax)
    X = bmax / B
    X[0] = X[K] = np.inf  # the boundary speeds are fixed (and checked against bmax before)
    t0 = time.perf_counter()
    stages = Stages(pd.s, B, rows, X)
    ctx = dict(pd=pd, vj=vj, speed_rows=limits.speed_rows(), row_names=names)
    status, stage, x, lo, hi, bb, bf = reach(stages, start_b / B, end_b / B)
    if status == FAIL_NONE:
        polish(stages, lo, hi, x)
        b = x * B
        b[0], b[-1] = start_b, end_b
        return FastResult(b=b, solve_time=time.perf_counter() - t0, stages=K)
    if status == FAIL_START_HIGH:
        code, k = _first_row(bb, range(K))
        why = _describe(code, k, **ctx) if k >= 0 else ""
        raise ValueError(
            f"start_speed s' = {np.sqrt(start_b):.6g} 1/s cannot be met: the limits allow at most "
            f"s' = {np.sqrt(max(hi[0] * B, 0.0)):.6g} 1/s at s = {pd.s[0]:g} (grid index 0) to still stop "
            f"or reach the end speed" + why
        )
    st2, _, x2, _, _, _, bf2 = reach(stages, start_b / B, 0.0, end_free=True, X_end=bmax[K] / B)
    if st2 == FAIL_NONE and x2[K] * B < end_b:
        code, k = _first_row(bf2, range(K - 1, -1, -1))
        why = _describe(code, k, **ctx) if k >= 0 else ""
        raise ValueError(
            f"end_speed s' = {np.sqrt(end_b):.6g} 1/s cannot be met: the limits allow at most "
            f"s' = {np.sqrt(max(x2[K] * B, 0.0)):.6g} 1/s at s = {pd.s[K]:g} (grid index {K}) from the "
            f"start speed" + why
        )
    raise ValueError(
        f"retiming is infeasible: no speed profile meets the limits between s = {pd.s[max(stage, 0)]:.4g} "
        f"and s = {pd.s[min(max(stage, 0) + 1, K)]:.4g} (grid index {max(stage, 0)}) with the given boundary speeds"
    )
