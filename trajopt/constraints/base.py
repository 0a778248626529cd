"""The limit protocol: what a limit tells the solvers about a path's grid (toppra's constraint style).

Along a path q(s) with b = s'^2 (1/s^2) and a = s'' (1/s^2) a limit is one of:

- a **speed limit** (order 1, :class:`SpeedLimit`): at each point the largest b it allows,
  ``speed_bound(q, dq) -> (bmax, row)``; the solvers also check it inside the grid intervals;
- a **row limit** (order 2, :class:`RowLimit`): R rows ``lo <= A(s) a + Bq(s) b + C(s) <= hi`` at each
  point, ``rows(pd) -> Rows`` (acceleration: A = q', Bq = q'', C = 0; torque: A = m, Bq = c, C = g),
  enforced at both ends of every interval, so both solvers treat every row limit alike;
- a **jerk-type limit** (order 3): rows in the third time derivative, handled by :mod:`trajopt.jerk`.

Every row has a name (its kind, e.g. "torque") and a joint (0-based, -1: none): messages say "the
upper torque limit of joint 2". The sampled check (:func:`trajopt.grid.limit_excess`) asks each limit
for its values at sample points, :meth:`Constraint.sampled`; a row limit's default evaluates its rows
there. A new limit is one subclass: see ``tests/test_trajopt_constraints.py`` for one defined in a test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar, Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Constraint", "SpeedLimit", "RowLimit", "Rows", "Evaluation", "joint_bounds", "LimitSpec", "row_label"]

LimitSpec = Union[ArrayLike, Sequence[ArrayLike], None]


def row_label(kind: str, joint: int) -> str:
    """The words for one row: "torque limit of joint 2" (kind "torque", joint 1, 0-based; -1: none)."""
    return f"{kind} limit" + (f" of joint {joint + 1}" if joint >= 0 else "")


def joint_bounds(name: str, unit: str, spec: LimitSpec, zero_inside: bool) -> Optional[NDArray[np.float64]]:
    """Parse a per-joint limit into a (2, n) array [lower; upper] or None.

    `spec` is either an (n,) array of positive bounds (|x_i| <= v_i) or a pair (lower, upper) of
    (n,) arrays. With `zero_inside`, lower < 0 < upper is required (rest must be allowed).
    """
    if spec is None:
        return None
    try:
        if isinstance(spec, (tuple, list)) and len(spec) == 2 and np.ndim(spec[0]) == 1:
            lo, hi, pair = np.asarray(spec[0], dtype=float), np.asarray(spec[1], dtype=float), True
        elif isinstance(spec, np.ndarray) and spec.ndim == 2 and spec.shape[0] == 2:
            lo, hi, pair = spec[0].astype(float), spec[1].astype(float), True
        else:
            hi = np.asarray(spec, dtype=float)
            lo, pair = -hi, False
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"{name} limits must be an array of n numbers or a (lower, upper) pair: {exc}"
        ) from None
    if lo.shape != hi.shape:
        raise ValueError(
            f"{name} limits: lower and upper must have the same length, got {lo.shape} and {hi.shape}"
        )
    if hi.ndim != 1 or hi.size < 1:
        raise ValueError(f"{name} limits must be a 1-D array with one entry per joint, got shape {hi.shape}")
    for label, arr in (("lower", lo), ("upper", hi)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"{name} {label} limit of joint {bad[0] + 1} is not finite ({arr[bad[0]]})")
    if not pair:
        bad = np.flatnonzero(hi <= 0)
        if bad.size:
            raise ValueError(
                f"{name} limit of joint {bad[0] + 1} must be positive, got {hi[bad[0]]} {unit}"
            )
    else:
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            j = bad[0]
            raise ValueError(
                f"{name} limits of joint {j + 1}: lower ({lo[j]}) must be below upper ({hi[j]}) {unit}"
            )
        if zero_inside:
            bad = np.flatnonzero((lo >= 0) | (hi <= 0))
            if bad.size:
                j = bad[0]
                raise ValueError(
                    f"{name} limits of joint {j + 1} must satisfy lower < 0 < upper so the arm can "
                    f"be at rest, got ({lo[j]}, {hi[j]}) {unit}"
                )
    return np.vstack([lo, hi])


@dataclass(frozen=True)
class Rows:
    """R rows ``lo <= A a + Bq b + C <= hi`` at M points: A, Bq, C (M, R); lo, hi (R,) or (M, R)."""

    A: NDArray[np.float64]
    Bq: NDArray[np.float64]
    C: NDArray[np.float64]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]


@dataclass
class Evaluation:
    """A trajectory at M sample points, for :meth:`Constraint.sampled`: s, sd = s', sdd = s'' (M,);
    q, dq = q'(s), ddq = q''(s), qd, qdd (M, n); qddd (M, n) the joint jerk of a jerk-limited
    trajectory, else None. ``tau`` (M, n, N m) and ``pd`` (the path data at the
    points, :class:`trajopt.dynamics.PathDynamics`) are computed on first use."""

    s: NDArray[np.float64]
    sd: NDArray[np.float64]
    sdd: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    ddq: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    qddd: Optional[NDArray[np.float64]] = None
    _torque: Optional[Callable[[], NDArray[np.float64]]] = field(default=None, repr=False)
    _path_data: Optional[Callable[[], object]] = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def tau(self) -> NDArray[np.float64]:
        if "tau" not in self._cache:
            if self._torque is None:
                raise ValueError("this limit needs inverse_dynamics to be checked")
            self._cache["tau"] = self._torque()
        return self._cache["tau"]

    @property
    def pd(self):
        if "pd" not in self._cache:
            self._cache["pd"] = self._path_data()
        return self._cache["pd"]


class Constraint:
    """One limit along the path (module docstring). Subclass :class:`SpeedLimit` or :class:`RowLimit`.

    Attributes: ``name`` (its kind in messages, e.g. "velocity"), ``unit`` (of its values),
    ``order`` (1, 2 or 3), ``needs_dynamics`` (whether its rows use m, c, g), ``n_dof`` (joints, or
    None for any), ``joints`` (R,) the joint (0-based, -1: none) of each row.
    """

    name: ClassVar[str] = "limit"
    unit: ClassVar[str] = ""
    order: ClassVar[int] = 2
    needs_dynamics: ClassVar[bool] = False
    n_dof: Optional[int] = None

    @property
    def joints(self) -> NDArray[np.int64]:
        raise NotImplementedError

    def check_dof(self, n: int) -> None:
        """Raise ValueError unless the limit fits a path of `n` joints."""
        if self.n_dof is not None and self.n_dof != n:
            raise ValueError(f"{self.name} limits have {self.n_dof} joints but the path has {n}")

    def sampled(self, ev: Evaluation) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(values (M, R), lo, hi) at the samples of `ev`; a value outside [lo, hi] violates the limit."""
        raise NotImplementedError


class SpeedLimit(Constraint):
    """A first-order limit: a largest s'^2 at each point, from q and q' there."""

    order = 1

    def speed_bound(self, q: NDArray[np.float64], dq: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """(bmax (M,) the largest s'^2 allowed, 1/s^2, inf where unbounded; row (M,) which row sets it,
        -1 if none) at M points with positions q and path derivatives dq (M, n)."""
        raise NotImplementedError

    def sampled(self, ev: Evaluation):
        """The speed as a fraction of the largest allowed one (values in [-1, 1] are within the limit),
        reported on the row that sets the bound."""
        bmax, row = self.speed_bound(ev.q, ev.dq)
        R = len(self.joints)
        vals = np.zeros((len(ev.s), R))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(bmax) & (bmax > 0), ev.sd / np.sqrt(bmax), np.where(ev.sd > 0, np.inf, 0.0))
        hit = row >= 0
        vals[np.flatnonzero(hit), row[hit]] = ratio[hit]
        one = np.ones(R)
        return vals, -one, one


class RowLimit(Constraint):
    """A second-order limit: rows lo <= A(s) s'' + Bq(s) s'^2 + C(s) <= hi (see :class:`Rows`)."""

    order = 2
    #: what C alone is called in the message when it is outside [lo, hi] (the arm at rest), e.g. "gravity torque"
    rest_name: ClassVar[str] = ""

    def rows(self, pd) -> Rows:
        """The rows at the points of `pd` (:class:`trajopt.dynamics.PathDynamics`, K+1 points)."""
        raise NotImplementedError

    def sampled(self, ev: Evaluation):
        r = self.rows(ev.pd)
        return r.A * ev.sdd[:, None] + r.Bq * (ev.sd**2)[:, None] + r.C, r.lo, r.hi
