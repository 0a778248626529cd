"""Retimed trajectory: s(t) with piecewise-constant s'' on the grid, sampled exactly."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from .dynamics import InverseDynamics, batch_inverse_dynamics
from .limits import Limits
from .path import Path
from .samples import Samples

__all__ = ["Samples", "Trajectory"]  # Samples (cellio.Motion) re-exported from trajopt.samples


@dataclass
class Trajectory:
    """Solution of :func:`trajopt.retime`.

    s: (K+1,) grid; b: (K+1,) s'^2 at the grid (1/s^2); a: (K,) s'' on each interval (1/s^2);
    t: (K+1,) time at each grid point (s). status: solver status name ("Solved", ...);
    solve_time: solver time (s); setup_time: path dynamics + problem assembly (s);
    iterations: solver iterations; objective: the solver's objective (s, includes the energy
    term when gamma > 0; NaN for the fast method). method: "fast" (reachability) or "socp";
    grid_note: what grid was used and why (automatic / as asked, refinements).
    """

    path: Path
    limits: Limits
    s: NDArray[np.float64]
    b: NDArray[np.float64]
    a: NDArray[np.float64]
    t: NDArray[np.float64]
    status: str
    solve_time: float
    setup_time: float
    iterations: int
    objective: float
    gamma: float = 0.0
    solver: str = "clarabel"
    method: str = "socp"
    grid_note: str = ""
    inverse_dynamics: Optional[InverseDynamics] = None
    batched: Optional[bool] = None

    @classmethod
    def from_profile(cls, path: Path, limits: Limits, s: NDArray, b: NDArray, **info) -> "Trajectory":
        """Build from s'^2 values `b` (K+1,) on grid `s` (K+1,): a_k = (b_{k+1} - b_k) / (2 ds_k),
        t_{k+1} - t_k = 2 ds_k / (sqrt(b_k) + sqrt(b_{k+1})) (exact for constant s'')."""
        s = np.asarray(s, dtype=float)
        b = np.maximum(np.asarray(b, dtype=float), 0.0)
        ds = np.diff(s)
        root = np.sqrt(b)
        den = root[:-1] + root[1:]
        if np.any(den <= 0):
            k = int(np.flatnonzero(den <= 0)[0])
            raise ValueError(
                f"the speed profile stops on interval {k} (s = {s[k]:.4g}..{s[k + 1]:.4g}): infinite duration"
            )
        t = np.concatenate([[0.0], np.cumsum(2.0 * ds / den)])
        a = np.diff(b) / (2.0 * ds)
        return cls(path=path, limits=limits, s=s, b=b, a=a, t=t, **info)

    @property
    def duration(self) -> float:
        """Traversal time T (s)."""
        return float(self.t[-1])

    @property
    def n_dof(self) -> int:
        return self.path.n_dof

    def state_at(self, t: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """(s, s', s'') at times `t` (M,), exact for the piecewise-constant s'':
        on interval k, s = s_k + sqrt(b_k) tau + a_k tau^2 / 2 with tau = t - t_k."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.a) - 1)
        tau = t - self.t[k]
        v0 = np.sqrt(self.b[k])
        a = self.a[k]
        s = np.clip(self.s[k] + v0 * tau + 0.5 * a * tau**2, self.s[k], self.s[k + 1])
        sd = np.maximum(v0 + a * tau, 0.0)
        return s, sd, a.copy()

    def check_samples(self):
        """(s, s', s'', s''' or None, interval) at the points of the sampled limit check
        (:func:`trajopt.grid.check_points`), exact for the constant s'' of each interval."""
        from .grid import check_points

        sp, kk = check_points(self.s, self.path.knots)
        bs = np.maximum(self.b[kk] + 2.0 * self.a[kk] * (sp - self.s[kk]), 0.0)
        return sp, np.sqrt(bs), self.a[kk], None, kk

    def sample(self, dt: float = 1e-3, with_torque: bool = True) -> Samples:
        """Sample at t = 0, dt, 2 dt, ... and at t = duration (s).

        qd = q'(s) s', qdd = q'(s) s'' + q''(s) s'^2; tau from inverse_dynamics on the sampled
        (q, qd, qdd) when it was given and `with_torque`.
        """
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        T = self.duration
        t = np.arange(0.0, T, dt)
        if t.size == 0 or T - t[-1] > 1e-12:
            t = np.append(t, T)
        return self.sample_at(t, with_torque=with_torque)

    def sample_at(self, t: NDArray[np.float64], with_torque: bool = True) -> Samples:
        """Sample at the given times (s), shape (M,); see :meth:`sample`."""
        t = np.asarray(t, dtype=float)
        s, sd, sdd = self.state_at(t)
        q, dq, ddq = self.path.derivatives(s, 2)
        qd = dq * sd[:, None]
        qdd = dq * sdd[:, None] + ddq * (sd**2)[:, None]
        tau = None
        if with_torque and self.inverse_dynamics is not None:
            tau = batch_inverse_dynamics(self.inverse_dynamics, q, qd, qdd, batched=self.batched)
        return Samples(t=t, q=q, qd=qd, qdd=qdd, tau=tau, s=s, sd=sd, sdd=sdd)

    def save_csv(self, path: "str | os.PathLike", dt: float = 1e-3) -> str:
        """Sample at `dt` (s) and write the CSV atomically; returns the path."""
        return self.sample(dt).save_csv(path)

    def velocity_limit_curve(self, s: Optional[NDArray[np.float64]] = None) -> NDArray[np.float64]:
        """Max s' allowed by the speed limits at `s` (default: the grid); inf where unbounded."""
        s = self.s if s is None else np.asarray(s, dtype=float)
        bmax, _ = self.limits.speed_bound(*self.path.derivatives(s, 1))
        return np.sqrt(bmax)

    def __repr__(self) -> str:
        return (
            f"Trajectory(duration={self.duration:.6g} s, grid={len(self.s)}, method={self.method!r}, status={self.status!r}, "
            f"solve_time={self.solve_time * 1e3:.3g} ms, iterations={self.iterations})"
        )
