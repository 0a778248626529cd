"""The limits of a retiming: a list of limit objects (:mod:`trajopt.constraints`), with the per-joint
velocity (rad/s), acceleration (rad/s^2), torque (N m) and jerk (rad/s^3) limits built by name."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Optional

import numpy as np
from numpy.typing import NDArray

from .constraints import Constraint, JointAcceleration, JointJerk, JointTorque, JointVelocity, RowLimit, Rows
from .constraints.base import LimitSpec, joint_bounds

__all__ = ["Limits"]


@dataclass(frozen=True, init=False)
class Limits:
    """Joint limits, each optional, plus any other limit objects.

    Parameters
    ----------
    velocity:
        (n,) positive bounds |qd_i| <= v_i (rad/s), or a pair (lower, upper) with lower < 0 < upper.
    acceleration:
        (n,) positive bounds (rad/s^2), or a pair (lower, upper) with lower < 0 < upper.
    torque:
        (n,) positive bounds (N m), or a pair (lower, upper) with lower < upper.
    velocity_scale:
        Factor in (0, 1] applied to the velocity limits before solving (the thesis recommends
        running below the limit to keep control authority). Needs velocity limits.
    jerk:
        (n,) positive bounds (rad/s^3), or a pair with lower < 0 < upper: a jerk-limited retiming
        (:mod:`trajopt.jerk`).
    extra:
        More limit objects (:class:`trajopt.constraints.Constraint` subclasses), e.g. a cap on one
        joint's speed or a Cartesian speed.

    Attributes
    ----------
    velocity, acceleration, torque, jerk: (2, n) arrays [lower; upper] (velocity already scaled), or None.
    constraints: every limit object, the named ones first (what the solvers consume).
    n_dof: the number of joints, or None if no limit says.
    """

    velocity: Optional[NDArray[np.float64]]
    acceleration: Optional[NDArray[np.float64]]
    torque: Optional[NDArray[np.float64]]
    velocity_scale: float
    jerk: Optional[NDArray[np.float64]]
    constraints: tuple
    _speed_cache: Optional[tuple] = field(default=None, repr=False, compare=False)
    _rows_cache: Optional[tuple] = field(default=None, repr=False, compare=False)

    def __init__(
        self,
        velocity: LimitSpec = None,
        acceleration: LimitSpec = None,
        torque: LimitSpec = None,
        velocity_scale: float = 1.0,
        jerk: LimitSpec = None,
        extra: Iterable[Constraint] = (),
    ) -> None:
        try:
            scale = float(velocity_scale)
        except (TypeError, ValueError):
            raise ValueError(f"velocity_scale must be a number in (0, 1], got {velocity_scale!r}") from None
        if not (np.isfinite(scale) and 0.0 < scale <= 1.0):
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale}")
        vel = joint_bounds("velocity", "rad/s", velocity, zero_inside=True)
        acc = joint_bounds("acceleration", "rad/s^2", acceleration, zero_inside=True)
        tau = joint_bounds("torque", "N m", torque, zero_inside=False)
        jrk = joint_bounds("jerk", "rad/s^3", jerk, zero_inside=True)
        if vel is None and scale != 1.0:
            raise ValueError("velocity_scale < 1 needs velocity limits to scale")
        extra = tuple(extra)
        for c in extra:
            if not isinstance(c, Constraint):
                raise ValueError(f"extra limits must be trajopt.constraints.Constraint objects, got {type(c).__name__}")
        named = (("velocity", vel), ("acceleration", acc), ("torque", tau), ("jerk", jrk))
        sizes = {k: v.shape[1] for k, v in named if v is not None}
        sizes.update({type(c).__name__: c.n_dof for c in extra if c.n_dof is not None})
        if len(set(sizes.values())) > 1:
            raise ValueError(f"limits disagree on the number of joints: {sizes}")
        if vel is not None:
            vel = vel * scale
        built: list[Constraint] = []
        if vel is not None:
            built.append(JointVelocity(vel))
        if acc is not None:
            built.append(JointAcceleration(acc))
        if tau is not None:
            built.append(JointTorque(tau))
        if jrk is not None:
            built.append(JointJerk(jrk))
        for key, value in (("velocity", vel), ("acceleration", acc), ("torque", tau), ("velocity_scale", scale),
                           ("jerk", jrk), ("constraints", tuple(built) + extra), ("_speed_cache", None),
                           ("_rows_cache", None)):
            object.__setattr__(self, key, value)

    @classmethod
    def of(cls, limits: "Limits | Iterable[Constraint]") -> "Limits":
        """`limits` itself, or a Limits holding the given limit objects; ValueError for anything else."""
        if isinstance(limits, Limits):
            return limits
        if isinstance(limits, Constraint):
            return cls(extra=(limits,))
        try:
            items = tuple(limits)
        except TypeError:
            raise ValueError(f"limits must be a trajopt.Limits or a list of limit objects, got {type(limits).__name__}") from None
        return cls(extra=items)

    @property
    def n_dof(self) -> Optional[int]:
        for c in self.constraints:
            if c.n_dof is not None:
                return int(c.n_dof)
        return None

    def check_dof(self, n: int) -> None:
        """Raise ValueError unless every limit fits a path of `n` joints."""
        for c in self.constraints:
            c.check_dof(n)

    def of_order(self, order: int) -> tuple:
        """The limit objects of one order (1: speed, 2: rows, 3: jerk)."""
        return tuple(c for c in self.constraints if c.order == order)

    @property
    def needs_dynamics(self) -> bool:
        """Whether some limit uses the inverse dynamics (m, c, g)."""
        return any(c.needs_dynamics for c in self.constraints)

    def torque_scale(self) -> Optional[NDArray[np.float64]]:
        """(n,) max(|lower|, |upper|) of the torque limits (N m), used to normalise torques."""
        for c in self.constraints:
            if isinstance(c, JointTorque):
                return c.scale()
        return None

    def speed_bound(self, q: NDArray[np.float64], dq: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The largest s'^2 that every speed limit allows at M points ((M,), inf: none) and which row
        sets it ((M,) index into :meth:`speed_rows`, -1: none). The last three answers are kept for the
        same (unchanged) arrays: a solve asks for the grid's several times."""
        cache = self._speed_cache or ()
        for q0, dq0, ans in cache:
            if q0 is q and dq0 is dq:
                return ans
        speed = self.of_order(1)
        if len(speed) == 1:
            out = speed[0].speed_bound(q, dq)
        else:
            M = dq.shape[0]
            bmax, row = np.full(M, np.inf), np.full(M, -1, dtype=np.int64)
            base = 0
            for c in speed:
                b, r = c.speed_bound(q, dq)
                lower = b < bmax
                bmax = np.where(lower, b, bmax)
                row = np.where(lower & (r >= 0), base + r, row)
                base += len(c.joints)
            out = (bmax, row)
        object.__setattr__(self, "_speed_cache", ((q, dq, out),) + tuple(cache[:2]))
        return out

    def speed_rows(self) -> list[tuple[str, int]]:
        """(kind, joint 0-based or -1) of every speed-limit row, in the order of :meth:`speed_bound`."""
        return [(c.name, int(j)) for c in self.of_order(1) for j in c.joints]

    def row_limits(self) -> tuple[RowLimit, ...]:
        """The row limits (order 2: acceleration, torque, ...)."""
        return self.of_order(2)

    def rows(self, pd) -> tuple[Optional["Rows"], list[tuple[str, int]]]:
        """Every row limit's rows at the points of `pd` stacked side by side: a :class:`Rows` with A, Bq,
        C, lo, hi all (K+1, R) (None when there are no rows), and (kind, joint) per row. Limits that
        need dynamics are left out when `pd` has none (retime asks for inverse dynamics first). The last
        answer is kept for the same `pd` (a solve asks several times)."""
        last = self._rows_cache
        if last is not None and last[0] is pd:
            return last[1]
        parts, names = [], []
        for c in self.of_order(2):
            if c.needs_dynamics and pd.m is None:
                continue
            r = c.rows(pd)
            parts.append(r)
            names += [(c.name, int(j)) for j in c.joints]
        if not parts:
            out = (None, names)
        elif len(parts) == 1:
            r = parts[0]
            out = (Rows(*(np.ascontiguousarray(np.broadcast_to(np.asarray(getattr(r, key), dtype=float), r.A.shape))
                          for key in ("A", "Bq", "C", "lo", "hi"))), names)
        else:
            cat = [np.concatenate([np.broadcast_to(np.asarray(getattr(r, key), dtype=float), r.A.shape) for r in parts],
                                  axis=1) for key in ("A", "Bq", "C", "lo", "hi")]
            out = (Rows(*cat), names)
        object.__setattr__(self, "_rows_cache", (pd, out))
        return out
