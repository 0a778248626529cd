"""retime(): time(-energy)-optimal speed along a path under velocity, acceleration, torque limits."""

from __future__ import annotations

import time
import warnings
from typing import Literal, Optional, Union

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from .dynamics import InverseDynamics, PathDynamics, extend_path_dynamics, path_dynamics
from .limits import Limits
from .path import Path
from .grid import DEFAULT_GRID, auto_grid, limit_excess, make_grid, split_pieces
from .grid import refine as _refine
from .constraints import row_label
from .socp import Socp, build_socp, max_boundary_speed, solve_socp
from .velocity import velocity_points
from .trajectory import Trajectory

__all__ = ["retime", "make_grid", "DEFAULT_GRID", "MAX_REFINEMENTS"]

_OK = ("Solved", "AlmostSolved", "optimal", "optimal_inaccurate")
_INFEASIBLE = ("PrimalInfeasible", "AlmostPrimalInfeasible", "infeasible", "infeasible_inaccurate")
_USABLE = ("InsufficientProgress", "MaxIterations", "MaxTime")
#: refinement rounds at most (each halves the intervals where a sampled limit is exceeded)
MAX_REFINEMENTS = 12
#: a refinement round also splits the neighbours of a split interval whose sampled ratio is above this
#: (mean rounds over 96 bench cases 1.48 -> 1.23, 0.5% more points)
NEIGHBOUR_RATIO = 0.99


def _speed(name: str, v: float) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number (path speed s', 1/s), got {v!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and >= 0 (path speed s', 1/s), got {v}")
    return v


@njit(cache=True)
def _rest_violations(C, lo, hi, first, count):  # pragma: no cover - compiled
    """Per row r of the stacked (K+1, R) rows: the first grid point where C alone is outside [lo, hi]
    (-1: none) and how many such points there are."""
    for r in range(C.shape[1]):
        first[r], count[r] = -1, 0
        for k in range(C.shape[0]):
            if C[k, r] > hi[k, r] or C[k, r] < lo[k, r]:
                if first[r] < 0:
                    first[r] = k
                count[r] += 1


def _check_rest(pd: PathDynamics, limits: Limits) -> None:
    """Raise if a row limit is violated at rest (s' = s'' = 0: its offset C alone, e.g. the gravity
    torque) at some grid point: no speed profile can meet it there. Names the first limit (in the
    order of ``limits.constraints``) that is, at its first grid point and joint."""
    rows, _ = limits.rows(pd)
    if rows is None:
        return
    R = rows.C.shape[1]
    first, count = np.empty(R, dtype=np.int64), np.empty(R, dtype=np.int64)
    _rest_violations(rows.C, rows.lo, rows.hi, first, count)
    if not (first >= 0).any():
        return
    base = 0
    for c in limits.row_limits():
        if c.needs_dynamics and pd.m is None:
            continue
        width = len(c.joints)
        block = first[base : base + width]
        base += width
        if not (block >= 0).any():
            continue
        i = int(np.argmin(np.where(block >= 0, block, np.iinfo(np.int64).max)))
        k, col = int(block[i]), base - width + i
        Ck, lo, hi = rows.C[k, col], rows.lo[k, col], rows.hi[k, col]
        bound = hi if Ck > hi else lo
        j = int(c.joints[i])
        what = (c.rest_name or f"{c.name} at rest") + (f" of joint {j + 1}" if j >= 0 else "")
        raise ValueError(
            f"infeasible {c.name} limits: {what} is {Ck:.6g} {c.unit} at "
            f"s = {pd.s[k]:.4g} (grid index {k}), beyond its limit {bound:.6g} {c.unit} "
            f"({int(count[col])} of {len(pd.s)} grid points); the arm cannot even hold still there"
        )


def _check_boundary_speed(pd: PathDynamics, limits: Limits, start_b: float, end_b: float) -> None:
    bmax, row = limits.speed_bound(pd.q, pd.dq)
    names = limits.speed_rows()
    for name, idx, bb in (("start_speed", 0, start_b), ("end_speed", len(pd.s) - 1, end_b)):
        if bb > bmax[idx] * (1 + 1e-9):
            raise ValueError(
                f"{name} s' = {np.sqrt(bb):.6g} 1/s exceeds the {row_label(*names[row[idx]])} at s = {pd.s[idx]:g} "
                f"(grid index {idx}): at most s' = {np.sqrt(bmax[idx]):.6g} 1/s there"
            )


def _binding(prob: Socp, x_b: NDArray, s: NDArray, near: int) -> str:
    """Describe the active row closest to grid index `near` in an LP solution."""
    m = prob.n_zero + prob.n_nonneg
    slack = prob.h[prob.n_zero : m] - prob.A[prob.n_zero : m, : prob.K + 1] @ (x_b / prob.B)
    active = np.flatnonzero(slack < 1e-5)
    if active.size == 0:
        return ""
    r = active[np.argmin(np.abs(prob.rows_point[active] - near))]
    k = int(prob.rows_point[r])
    side = "upper" if prob.rows_side[r] > 0 else "lower"
    return (
        f"; the binding constraint is the {side} {row_label(*prob.labels[int(prob.rows_label[r])])} "
        f"at s = {s[k]:.4g} (grid index {k})"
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


def _check_arguments(path, limits, inverse_dynamics, gamma, solver, method, midpoints) -> tuple[Path, Limits, float, str]:
    """Validate retime's arguments; returns (path, limits, gamma, the method to use)."""
    if not isinstance(path, Path):
        path = Path(path)
    limits = Limits.of(limits)
    limits.check_dof(path.n_dof)
    if not limits.constraints:
        raise ValueError("retime needs at least one of velocity, acceleration or torque limits")
    try:
        gamma = float(gamma)
    except (TypeError, ValueError):
        raise ValueError(f"gamma must be a number >= 0, got {gamma!r}") from None
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ValueError(f"gamma must be finite and >= 0, got {gamma}")
    if inverse_dynamics is None and limits.needs_dynamics:
        names = sorted({c.name for c in limits.constraints if c.needs_dynamics})
        raise ValueError(f"{' and '.join(names)} limits need inverse_dynamics(q, qd, qdd) -> tau")
    if inverse_dynamics is None and gamma > 0:
        raise ValueError("gamma > 0 needs inverse_dynamics (the energy term uses torques)")
    if solver not in ("clarabel", "cvxpy"):
        raise ValueError(f"solver must be 'clarabel' or 'cvxpy', got {solver!r}")
    if midpoints not in (True, False, "velocity"):
        raise ValueError(f"midpoints must be True, False or 'velocity', got {midpoints!r}")
    if method not in ("auto", "fast", "socp", "jerk", "jerk-socp"):
        raise ValueError(f"method must be 'auto', 'fast', 'socp', 'jerk' or 'jerk-socp', got {method!r}")
    if limits.of_order(3) or method in ("jerk", "jerk-socp"):
        if not limits.of_order(3):
            raise ValueError(f"method={method!r} needs a jerk limit (trajopt.Limits(..., jerk=...))")
        if method not in ("auto", "jerk", "jerk-socp") or solver != "clarabel" or midpoints is not True and midpoints != "velocity":
            raise ValueError("jerk limits are solved by method='jerk' (compiled interior point, gamma = 0) or "
                             "method='jerk-socp' (a sequence of SOCPs with Clarabel, any gamma); "
                             f"got method={method!r}, solver={solver!r}, midpoints={midpoints!r}")
        if method == "jerk" and gamma > 0:
            raise ValueError("method='jerk' is time-optimal only (gamma = 0); the time-energy trade-off with a jerk "
                             "limit is method='jerk-socp' (or 'auto')")
        return path, limits, gamma, "jerk" if method == "jerk" or method == "auto" and gamma == 0 else "jerk-socp"
    if method == "fast" and (gamma > 0 or midpoints is True or solver == "cvxpy"):
        raise ValueError("method='fast' is time-optimal only: it needs gamma = 0, midpoints 'velocity' or False "
                         "and the default solver")
    if method == "auto":
        method = "fast" if gamma == 0 and midpoints is not True and solver == "clarabel" else "socp"
    return path, limits, gamma, method


def retime(
    path: Union[Path, ArrayLike],
    limits: Limits,
    inverse_dynamics: Optional[InverseDynamics] = None,
    gamma: float = 0.0,
    grid: Union[int, ArrayLike, None] = None,
    start_speed: float = 0.0,
    end_speed: float = 0.0,
    method: Literal["auto", "fast", "socp", "jerk", "jerk-socp"] = "auto",
    refine: bool = True,
    tolerance: float = 0.005,
    solver: Literal["clarabel", "cvxpy"] = "clarabel",
    batched: Optional[bool] = None,
    midpoints: Union[bool, Literal["velocity"]] = "velocity",
    **solver_settings,
) -> Trajectory:
    """Time-optimal (gamma = 0) or time-energy-optimal (gamma > 0) retiming along `path`.

    Parameters
    ----------
    path: a :class:`Path`, or an (N, n) array of states (rad) that is fitted with ``Path(states)``.
    limits: :class:`Limits` (at least one limit), or a list of limit objects
        (:mod:`trajopt.constraints`).
    inverse_dynamics: ``f(q, qd, qdd) -> tau`` (rad, rad/s, rad/s^2 -> N m); per-state (n,) or
        batched (N, n) (see :mod:`trajopt.dynamics`; `batched` forces either). A batched one is
        called once per solve for all grid points (and once per refinement check). Needed for
        torque limits and gamma > 0.
    gamma: weight of the energy term sum_i integral (tau_i / tau_max_i)^2 dt (dimensionless,
        tau_max = max(|lower|, |upper|) of the torque limits, 1 N m when there are none), (5.14).
    grid: None (default): the automatic grid of :func:`trajopt.grid.auto_grid` (the path's
        states, DEFAULT_GRID points or more where the path turns); an int: exactly that many points
        with the states among them (:func:`trajopt.grid.make_grid`; too few raise ValueError); an
        array of s values, used as given.
    start_speed, end_speed: path speed s' (1/s, s in [0, 1]) at s = 0 and s = 1; default 0 (rest).
        Joint velocity there is q'(s) s'.
    method: "auto" (default): with a jerk limit "jerk" for gamma = 0 and "jerk-socp" for gamma > 0;
        without one "fast" for gamma = 0, else "socp".
        "fast": the compiled reachability solver (:mod:`trajopt.reachability`), time-optimal on the
        SOCP's discretisation; "socp": the SOCP (Clarabel, or cvxpy with solver="cvxpy"); "jerk": the
        jerk-limited convex-concave procedure solved by the compiled interior-point method
        (:mod:`trajopt.jerk_ipm`, gamma = 0); "jerk-socp": the same procedure as a sequence of SOCPs
        with Clarabel (:mod:`trajopt.jerk`, the reference, any gamma). Both run rest to rest and
        return a :class:`trajopt.jerk.JerkTrajectory`.
    refine: after each solve, sample every interval (:func:`trajopt.grid.limit_excess`) and split
        those where a limit is exceeded by more than 0.4 `tolerance` (at their knots, else into pieces
        expected to bring the excess under 0.2 `tolerance`; their neighbours too where a sampled ratio is
        above NEIGHBOUR_RATIO), then solve again, until none is
        (at most MAX_REFINEMENTS rounds; a RuntimeWarning if a limit is still exceeded by more than
        `tolerance`). False: solve once on the grid. ``Trajectory.grid_note`` says what was done.
    tolerance: relative excess of a sampled limit that the refinement must remove (default 0.5%).
    solver: "clarabel" (direct sparse build) or "cvxpy" (the readable reference model), for the SOCP.
    midpoints: extra checks inside the intervals, against overshoot between grid points.
        "velocity" (default): velocity also at every interval midpoint and where a joint's |q'|
        peaks inside an interval (acceleration and torque are checked at both interval ends);
        True (SOCP only): acceleration and torque also at the midpoints; False: velocity at grid
        points only.
    solver_settings: clarabel.DefaultSettings fields (solver="clarabel") or cvxpy solve kwargs.

    Returns a :class:`Trajectory` with ``status``, ``solve_time``, ``iterations``, ``method``,
    ``grid_note``.

    Raises
    ------
    ValueError: bad input; a grid too coarse for the path; gravity beyond a torque limit (joint,
        s and grid index named, found before solving); a boundary speed over the velocity limit or
        that the limits cannot stop from / reach (the largest feasible speed and the binding joint
        limit are named).
    RuntimeError: the solver failed for another reason (status in the message).
    """
    t0 = time.perf_counter()
    path, limits, gamma, method = _check_arguments(path, limits, inverse_dynamics, gamma, solver, method, midpoints)
    start_b = _speed("start_speed", start_speed) ** 2
    end_b = _speed("end_speed", end_speed) ** 2
    if method in ("jerk", "jerk-socp") and (start_b > 0 or end_b > 0):
        raise ValueError(f"jerk-limited retiming runs from rest to rest: start_speed and end_speed must be 0, got "
                         f"{start_speed} and {end_speed}")
    if not (isinstance(tolerance, (int, float)) and 0 < tolerance < 1):
        raise ValueError(f"tolerance must be a relative excess in (0, 1), got {tolerance!r}")
    if grid is None:
        s = auto_grid(path)
        how = f"automatic grid of {len(s)} points ({len(path.knots)} path states, more where the path turns)"
    else:
        s = make_grid(grid, path.knots)
        how = f"grid of {len(s)} points" + (" as asked" if np.ndim(grid) else f" ({len(path.knots)} path states among them)")
    solve = dict(limits=limits, inverse_dynamics=inverse_dynamics, gamma=gamma, start_b=start_b, end_b=end_b,
                 method=method, solver=solver, batched=batched, midpoints=midpoints, settings=solver_settings)
    traj, pd = _solve_on(path, s, t0=t0, **solve)
    if not refine:
        traj.grid_note = how
        return traj
    if batched is None and pd.batched is not None:
        solve["batched"] = traj.batched = pd.batched  # tested once; the checks and re-solves reuse the answer
    return _refine_until_met(path, s, traj, pd, how, tolerance, solve, t0)


def _refine_until_met(path: Path, s: NDArray, traj: Trajectory, pd: PathDynamics, how: str, tolerance: float,
                      solve: dict, t0: float) -> Trajectory:
    """Split the intervals where the sampled trajectory exceeds a limit by more than 0.4 `tolerance`
    (:func:`trajopt.grid.refine`, :func:`trajopt.grid.split_pieces`), and their neighbours above
    NEIGHBOUR_RATIO, and solve again, until none does or
    MAX_REFINEMENTS rounds are done; notes it in grid_note. A refined grid keeps every point of the
    previous one, whose path data `pd` (q, q', q'', m, c, g) is reused: only the new points are evaluated."""
    first, total_time = len(s), traj.solve_time
    reasons, ex = [], None
    for rounds in range(MAX_REFINEMENTS + 1):
        ex = limit_excess(traj, ex)
        bad = ex.ratio > 1.0 + 0.4 * tolerance
        if not bad.any() or rounds == MAX_REFINEMENTS:
            break
        reasons.append(ex.describe())
        # the re-solve speeds the profile up beside the split intervals: split their neighbours too where
        # these are within NEIGHBOUR_RATIO of a limit already (else they tend to exceed in the next round)
        near = np.zeros_like(bad)
        near[1:] |= bad[:-1]
        near[:-1] |= bad[1:]
        split = bad | near & (ex.ratio > NEIGHBOUR_RATIO)
        s = _refine(s, split, path.knots, split_pieces(ex.ratio, 0.2 * tolerance))
        pd = extend_path_dynamics(path, pd, s, solve["inverse_dynamics"], solve["batched"])
        traj, pd = _solve_on(path, s, t0=time.perf_counter(), pd=pd, **solve)
        total_time += traj.solve_time
    traj.solve_time = total_time
    traj.setup_time = time.perf_counter() - t0 - total_time
    if reasons:
        how += f", refined {len(reasons)}x to {len(s)} points (first: {reasons[0]})"
    traj.grid_note = how + f"; sampled limits met to {max(ex.worst, 0.0):.4f}x"
    if ex.worst > 1.0 + tolerance:
        warnings.warn(f"retime: after {len(reasons)} refinements of the grid ({first} -> {len(s)} points) "
                      f"{ex.describe()}", RuntimeWarning, stacklevel=3)
    return traj


def _solve_on(path: Path, s: NDArray, *, limits: Limits, inverse_dynamics, gamma: float, start_b: float,
              end_b: float, method: str, solver: str, batched, midpoints, settings: dict, t0: float,
              pd: Optional[PathDynamics] = None) -> tuple[Trajectory, PathDynamics]:
    """One solve on grid `s` with the chosen method (path data `pd` on `s`: computed when None); returns
    the Trajectory and the path data."""
    if pd is None:
        pd = path_dynamics(path, s, inverse_dynamics, batched=batched)
    _check_rest(pd, limits)
    _check_boundary_speed(pd, limits, start_b, end_b)
    if method in ("jerk", "jerk-socp"):
        from .jerk import retime_jerk

        return retime_jerk(path, s, limits, inverse_dynamics, gamma, batched, t0, method=method, pd=pd), pd
    vel_points = velocity_points(path, s, limits, q=pd.q, dq=pd.dq, ddq=pd.ddq) if midpoints else None
    info = dict(gamma=gamma, inverse_dynamics=inverse_dynamics, batched=batched)
    if method == "fast":
        from .fast import solve_fast

        res = solve_fast(pd, limits, start_b, end_b, vel_points)
        setup = time.perf_counter() - t0 - res.solve_time
        return Trajectory.from_profile(path, limits, s, res.b, status="Solved", solve_time=res.solve_time,
                                       setup_time=setup, iterations=0, objective=float("nan"),
                                       solver="reachability", method="fast", **info), pd
    pd_mid = None
    if midpoints is True and limits.row_limits():
        id_mid = inverse_dynamics if limits.needs_dynamics else None
        pd_mid = path_dynamics(path, 0.5 * (s[:-1] + s[1:]), id_mid, batched=batched)
    prob = build_socp(pd, limits, gamma, start_b, end_b, pd_mid, vel_points)
    setup = time.perf_counter() - t0
    if solver == "clarabel":
        res = solve_socp(prob, **settings)
    else:
        from .reference import solve_cvxpy

        res = solve_cvxpy(pd, limits, gamma, start_b, end_b, pd_mid, vel_points, **settings)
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
    return Trajectory.from_profile(path, limits, s, b, status=status, solve_time=res.solve_time, setup_time=setup,
                                   iterations=res.iterations, objective=res.objective, solver=solver,
                                   method="socp", **info), pd
