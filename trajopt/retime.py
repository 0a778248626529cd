"""retime(): time(-energy)-optimal speed along a path under velocity, acceleration, torque limits."""

from __future__ import annotations

import time
import warnings
from typing import Literal, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dynamics import InverseDynamics, PathDynamics, path_dynamics
from .limits import Limits
from .path import Path
from .socp import KIND_NAMES, Socp, build_socp, max_boundary_speed, solve_socp, velocity_bound, velocity_points
from .trajectory import Trajectory

__all__ = ["retime", "make_grid", "DEFAULT_GRID"]

DEFAULT_GRID = 200
_END_LEVELS = 3
_OK = ("Solved", "AlmostSolved", "optimal", "optimal_inaccurate")
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible", "infeasible", "infeasible_inaccurate")
_USABLE = ("InsufficientProgress", "MaxIterations", "MaxTime")


def make_grid(grid: Union[int, ArrayLike, None], knots: Optional[NDArray[np.float64]] = None) -> NDArray[np.float64]:
    """Grid s_0 = 0 < ... < s_K = 1.

    An int N gives N points uniform in s, with each interior spline knot in `knots` replacing
    the uniform point nearest to it (so no interval straddles a knot, where the third derivative
    of q jumps), plus 3 points subdividing the first and the last interval geometrically (at 1/4,
    1/16, 1/64 of it), where the motion starts or ends slowly: N + 6 points in all (more if two
    knots share a nearest point). An array is used as given (must start at 0, end at 1 and
    increase strictly). None -> DEFAULT_GRID points.
    """
    if grid is None:
        grid = DEFAULT_GRID
    if np.ndim(grid) == 0:
        try:
            N = int(grid)
        except (TypeError, ValueError):
            raise ValueError(f"grid must be an int (number of points) or an array of s values, got {grid!r}") from None
        if N != grid or N < 2:
            raise ValueError(f"grid must have at least 2 points, got {grid}")
        s = np.linspace(0.0, 1.0, N)
        if knots is not None and len(knots) > 2 and N > 2:
            inner = np.asarray(knots[1:-1], dtype=float)
            idx = np.clip(np.rint(inner * (N - 1)).astype(int), 1, N - 2)
            used: set[int] = set()
            extra = []
            for i, kn in zip(idx, inner):
                if i in used:
                    extra.append(kn)
                else:
                    used.add(int(i))
                    s[i] = kn
            s = np.unique(np.concatenate([s, extra]))
        # near rest the speed is low and a constant s'' over a whole interval is far from the
        # ideal: subdivide the first and last interval geometrically (1/4, 1/16, 1/64 of it)
        f = 4.0 ** -np.arange(1, _END_LEVELS + 1)
        s = np.unique(np.concatenate([s, s[1] * f, 1.0 - (1.0 - s[-2]) * f]))
        return s
    s = np.asarray(grid, dtype=float)
    if s.ndim != 1 or s.size < 2 or not np.all(np.isfinite(s)):
        raise ValueError("grid array must be 1-D, finite, with at least 2 values")
    if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise ValueError("grid array must start at 0, end at 1 and increase strictly")
    return s


def _speed(name: str, v: float) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number (path speed s', 1/s), got {v!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and >= 0 (path speed s', 1/s), got {v}")
    return v


def _check_gravity(pd: PathDynamics, limits: Limits) -> None:
    """Raise if the gravity torque alone violates a torque limit at some grid point."""
    if limits.torque is None or pd.g is None:
        return
    lo, hi = limits.torque
    over = (pd.g > hi[None, :]) | (pd.g < lo[None, :])
    if over.any():
        k, j = (int(x) for x in np.argwhere(over)[0])
        bound = hi[j] if pd.g[k, j] > hi[j] else lo[j]
        nk = int(over[:, j].sum())
        raise ValueError(
            f"infeasible torque limits: gravity torque of joint {j + 1} is {pd.g[k, j]:.6g} N m at "
            f"s = {pd.s[k]:.4g} (grid index {k}), beyond its limit {bound:.6g} N m "
            f"({nk} of {len(pd.s)} grid points); the arm cannot even hold still there"
        )


def _check_boundary_speed(pd: PathDynamics, limits: Limits, start_b: float, end_b: float) -> None:
    bmax, joint = velocity_bound(pd.dq, limits.velocity)
    for name, idx, bb in (("start_speed", 0, start_b), ("end_speed", len(pd.s) - 1, end_b)):
        if bb > bmax[idx] * (1 + 1e-9):
            raise ValueError(
                f"{name} s' = {np.sqrt(bb):.6g} 1/s exceeds the velocity limit of joint "
                f"{joint[idx] + 1} at s = {pd.s[idx]:g} (grid index {idx}): at most s' = "
                f"{np.sqrt(bmax[idx]):.6g} 1/s there"
            )


def _binding(prob: Socp, x_b: NDArray, s: NDArray, near: int) -> str:
    """Describe the active acceleration/torque row closest to grid index `near` in an LP solution."""
    m = prob.n_zero + prob.n_nonneg
    slack = prob.h[prob.n_zero : m] - prob.A[prob.n_zero : m, : prob.K + 1] @ (x_b / prob.B)
    active = np.flatnonzero((slack < 1e-5) & (prob.rows_kind >= 1))
    if active.size == 0:
        return ""
    r = active[np.argmin(np.abs(prob.rows_point[active] - near))]
    k = int(prob.rows_point[r])
    side = "upper" if prob.rows_side[r] > 0 else "lower"
    return (
        f"; the binding constraint is the {side} {KIND_NAMES[int(prob.rows_kind[r])]} limit of joint "
        f"{int(prob.rows_joint[r]) + 1} at s = {s[k]:.4g} (grid index {k})"
    )


def _diagnose(prob: Socp, pd: PathDynamics, status: str, start_b: float, end_b: float) -> str:
    """Explain a primal-infeasible retiming (a boundary speed the limits cannot meet)."""
    K = prob.K
    for which, name, bb, idx in ((0, "start_speed", start_b, 0), (1, "end_speed", end_b, K)):
        if bb <= 0:
            continue
        st, bmax, xb = max_boundary_speed(prob, which)
        if st in _OK and bmax < bb:
            return (
                f"{name} s' = {np.sqrt(bb):.6g} 1/s cannot be met: the limits allow at most "
                f"s' = {np.sqrt(max(bmax, 0.0)):.6g} 1/s at s = {pd.s[idx]:g} (grid index {idx}) "
                f"{'to still stop or reach the end speed' if which == 0 else 'from the start speed'}"
                + _binding(prob, xb, pd.s, idx)
            )
    return f"retiming is infeasible (solver status {status})"


def retime(
    path: Union[Path, ArrayLike],
    limits: Limits,
    inverse_dynamics: Optional[InverseDynamics] = None,
    gamma: float = 0.0,
    grid: Union[int, ArrayLike, None] = None,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
    solver: Literal["clarabel", "cvxpy"] = "clarabel",
    batched: Optional[bool] = None,
    midpoints: Union[bool, Literal["velocity"]] = "velocity",
    **solver_settings,
) -> Trajectory:
    """Time-optimal (gamma = 0) or time-energy-optimal (gamma > 0) retiming along `path`.

    Parameters
    ----------
    path: a :class:`Path`, or an (N, n) array of states (rad) that is fitted with ``Path(states)``.
    limits: :class:`Limits`; at least one of velocity, acceleration, torque.
    inverse_dynamics: ``f(q, qd, qdd) -> tau`` (rad, rad/s, rad/s^2 -> N m); per-state (n,) or
        batched (N, n) (see :mod:`trajopt.dynamics`; `batched` forces either). Needed for torque
        limits and gamma > 0.
    gamma: weight of the energy term sum_i integral (tau_i / tau_max_i)^2 dt (dimensionless,
        tau_max = max(|lower|, |upper|) of the torque limits, 1 N m when there are none), (5.14).
    grid: number of grid points (uniform in s with the spline knots snapped in, see
        :func:`make_grid`; default 200) or an array of s values.
    start_speed, end_speed: path speed s' (1/s, s in [0, 1]) at s = 0 and s = 1; default 0 (rest).
        Joint velocity there is q'(s) s'.
    solver: "clarabel" (direct sparse build) or "cvxpy" (the readable reference model).
    midpoints: extra checks inside the intervals, against overshoot between grid points.
        "velocity" (default): velocity also at every interval midpoint and where a joint's |q'|
        peaks inside an interval (acceleration and torque are checked at both interval ends);
        True: acceleration and torque also at the midpoints (3 more inverse-dynamics calls per
        interval when there are torque limits); False: velocity at grid points only.
    solver_settings: clarabel.DefaultSettings fields (solver="clarabel") or cvxpy solve kwargs.

    Returns a :class:`Trajectory` with ``status``, ``solve_time``, ``iterations``.

    Raises
    ------
    ValueError: bad input; gravity beyond a torque limit (joint, s and grid index named, found
        before solving); a boundary speed over the velocity limit or that the limits cannot stop
        from / reach (the largest feasible speed and the binding joint limit are named).
    RuntimeError: the solver failed for another reason (status in the message).
    """
    t0 = time.perf_counter()
    if not isinstance(path, Path):
        path = Path(path)
    if not isinstance(limits, Limits):
        raise ValueError(f"limits must be a trajopt.Limits, got {type(limits).__name__}")
    limits.check_dof(path.n_dof)
    if limits.velocity is None and limits.acceleration is None and limits.torque is None:
        raise ValueError("retime needs at least one of velocity, acceleration or torque limits")
    try:
        gamma = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma must be a number >= 0, got {gamma!r}") from None
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ValueError(f"gamma must be finite and >= 0, got {gamma}")
    if inverse_dynamics is None and limits.torque is not None:
        raise ValueError("torque limits need inverse_dynamics(q, qd, qdd) -> tau")
    if inverse_dynamics is None and gamma > 0:
        raise ValueError("gamma > 0 needs inverse_dynamics (the energy term uses torques)")
    if solver not in ("clarabel", "cvxpy"):
        raise ValueError(f"solver must be 'clarabel' or 'cvxpy', got {solver!r}")
    start_b = _speed("start_speed", start_speed) ** 2
    end_b = _speed("end_speed", end_speed) ** 2
    s = make_grid(grid, path.knots)
    pd = path_dynamics(path, s, inverse_dynamics, batched=batched)
    _check_gravity(pd, limits)
    _check_boundary_speed(pd, limits, start_b, end_b)
    if midpoints not in (True, False, "velocity"):
        raise ValueError(f"midpoints must be True, False or 'velocity', got {midpoints!r}")
    vel_points = velocity_points(path, s, limits.velocity) if midpoints else None
    pd_mid = None
    if midpoints is True and (limits.acceleration is not None or limits.torque is not None):
        id_mid = inverse_dynamics if limits.torque is not None else None
        pd_mid = path_dynamics(path, 0.5 * (s[:-1] + s[1:]), id_mid, batched=batched)
    prob = build_socp(pd, limits, gamma, start_b, end_b, pd_mid, vel_points)
    setup = time.perf_counter() - t0
    if solver == "clarabel":
        res = solve_socp(prob, **solver_settings)
    else:
        from .reference import solve_cvxpy

        res = solve_cvxpy(pd, limits, gamma, start_b, end_b, pd_mid, vel_points, **solver_settings)
    status = res.status
    if status in _INFEASIBLE:
        raise ValueError(_diagnose(prob, pd, status, start_b, end_b))
    if status not in _OK:
        if status in _USABLE and np.all(np.isfinite(res.b)):
            warnings.warn(f"retime: solver stopped with status {status}; the result may be inaccurate", RuntimeWarning)
        else:
            raise RuntimeError(f"retime: solver {solver} failed with status {status}")
    if not np.all(np.isfinite(res.b)):
        raise RuntimeError(f"retime: solver {solver} returned non-finite values (status {status})")
    b = np.clip(res.b, 0.0, prob.bmax)
    b[0], b[-1] = start_b, end_b
    return Trajectory.from_profile(
        path,
        limits,
        s,
        b,
        status=status,
        solve_time=res.solve_time,
        setup_time=setup,
        iterations=res.iterations,
        objective=res.objective,
        gamma=gamma,
        solver=solver,
        inverse_dynamics=inverse_dynamics,
        batched=batched,
    )
