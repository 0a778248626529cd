"""C2 path parametrisation q(s), s in [0, 1], through a planner's joint-space states.

The planner returns a polyline of states (N, n) whose straight segments it checked for collision.
:class:`Path` fits a cubic spline over the normalised chord length (cumulative joint-space
Euclidean distance divided by the total), so s = 0 at the first state and s = 1 at the last, and
|q'(s)| is close to the path length L (rad) everywhere. The spline deviates from the polyline near
corners: :attr:`Path.max_deviation` says by how much, and the caller must re-check the spline for
collisions (see :func:`trajopt.check_trajectory`).
"""

from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from .spline import evaluate, fit_cubic

__all__ = ["Path"]

BoundaryCondition = Literal["tangent", "natural", "not-a-knot"]


def _validate_states(states: ArrayLike) -> NDArray[np.float64]:
    """Return `states` as a float (N, n) array or raise ValueError naming the problem."""
    try:
        arr = np.asarray(states, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"path states must be a numeric (N, n) array: {exc}") from None
    if arr.ndim != 2:
        raise ValueError(
            f"path states must be a 2-D array of shape (N, n), got {arr.ndim}-D with shape {arr.shape}"
        )
    if arr.shape[1] < 1:
        raise ValueError(f"path states must have at least one joint column, got shape {arr.shape}")
    if arr.shape[0] < 2:
        raise ValueError(f"a path needs at least two states, got {arr.shape[0]}")
    if not np.isfinite(arr.sum()) and not np.isfinite(arr).all():  # (a finite sum: every value is finite)
        row, col = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"path state {row} has a non-finite value ({arr[row, col]}) for joint {col + 1}"
        )
    return arr


def _segments(states: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N-1,) Euclidean lengths (rad) of the polyline's segments."""
    d = states[1:] - states[:-1]
    return np.sqrt(np.sum(d * d, axis=1))


def _drop_short_segments(states: NDArray[np.float64], min_segment: float,
                         step: Optional[NDArray[np.float64]] = None) -> NDArray[np.float64]:
    """Remove states closer than `min_segment` (rad) to the previous kept state (`step`: the segment
    lengths, when known).

    The first and last states are always kept exactly: when the last state is too close to the
    previous kept one, that one is dropped instead.
    """
    if step is None:
        step = _segments(states)
    if step.min(initial=np.inf) > min_segment:
        return states  # every state is far enough from its predecessor, which is kept
    kept = [0]
    for i in range(1, len(states)):
        if np.linalg.norm(states[i] - states[kept[-1]]) > min_segment:
            kept.append(i)
    last = len(states) - 1
    if kept[-1] != last:
        if len(kept) > 1:
            kept[-1] = last
        else:
            kept.append(last)
    return states[kept]


def _split_long_segments(states: NDArray[np.float64], max_segment: float) -> NDArray[np.float64]:
    """Insert evenly spaced states on every segment longer than `max_segment` (rad)."""
    out = [states[:1]]
    for a, b in zip(states[:-1], states[1:]):
        m = max(1, int(np.ceil(np.linalg.norm(b - a) / max_segment)))
        u = np.arange(1, m + 1)[:, None] / m
        out.append(a + u * (b - a))
    return np.vstack(out)


class Path:
    """Cubic-spline path q(s) through joint-space states, s in [0, 1].

    Parameters
    ----------
    states:
        (N, n) joint positions (rad), N >= 2, all finite.
    bc_type:
        ``"tangent"`` (default): q'(0) and q'(1) point along the first and last polyline segment,
        so the spline leaves the start and reaches the goal along the segments the planner checked;
        ``"natural"``: q''(0) = q''(1) = 0; ``"not-a-knot"``: scipy's default.
    min_segment:
        States closer than this (rad, Euclidean in joint space) to the previous kept state are
        dropped, which removes repeated states and zero-length segments (default 1e-9 rad).
    max_segment:
        If given (rad), longer segments are split into equal straight pieces no longer than this
        before fitting, so the spline follows the checked polyline more closely (corner rounding
        stays near the corners; see :attr:`max_deviation`) at the cost of more knots.

    Attributes
    ----------
    knots: (M,) s values of the kept states, 0 = knots[0] < ... < knots[-1] = 1.
    states: (M, n) the kept states (rad).
    length: total polyline length L (rad).
    max_deviation: max over s of ||q(s) - q_lin(s)||_2 (rad), q_lin the polyline at the same s.
    n_dof: number of joints n.

    Raises
    ------
    ValueError: fewer than two states, non-2-D input, no joint column, NaN/inf, or all states
        coinciding (zero-length path).
    """

    def __init__(
        self,
        states: ArrayLike,
        bc_type: BoundaryCondition = "tangent",
        min_segment: float = 1e-9,
        max_segment: Optional[float] = None,
    ) -> None:
        arr = _validate_states(states)
        if not (np.isfinite(min_segment) and min_segment >= 0):
            raise ValueError(f"min_segment must be finite and >= 0, got {min_segment}")
        seg = _segments(arr)
        kept = _drop_short_segments(arr, min_segment, seg)
        if max_segment is not None:
            if not (np.isfinite(max_segment) and max_segment > 0):
                raise ValueError(f"max_segment must be a positive number of radians, got {max_segment}")
            kept = _split_long_segments(kept, float(max_segment))
        if kept is not arr:
            arr, seg = kept, _segments(kept)
        length = float(seg.sum())
        if len(arr) < 2 or length <= min_segment or not seg.min(initial=np.inf) > 0:
            raise ValueError(
                "path has zero length: all states coincide (within "
                f"{min_segment:g} rad), there is nothing to retime"
            )
        knots = np.concatenate([[0.0], np.cumsum(seg) / length])
        knots[-1] = 1.0
        if bc_type == "tangent":
            t0 = (arr[1] - arr[0]) / (knots[1] - knots[0])
            t1 = (arr[-1] - arr[-2]) / (knots[-1] - knots[-2])
            coef = fit_cubic(knots, arr, (t0, t1))
        elif bc_type == "natural":
            coef = fit_cubic(knots, arr)
        elif bc_type == "not-a-knot":
            coef = np.ascontiguousarray(CubicSpline(knots, arr, axis=0, bc_type=bc_type).c)
        else:
            raise ValueError(f"bc_type must be 'tangent', 'natural' or 'not-a-knot', got {bc_type!r}")
        self.states: NDArray[np.float64] = arr
        self.knots: NDArray[np.float64] = knots
        self.length: float = length
        self.n_dof: int = arr.shape[1]
        self.bc_type: str = bc_type
        self._coef: NDArray[np.float64] = coef
        self._max_deviation: Optional[float] = None

    @property
    def max_deviation(self) -> float:
        """Max over s of ||q(s) - q_lin(s)||_2 (rad), q_lin the polyline at the same s (computed on first use)."""
        if self._max_deviation is None:
            self._max_deviation = self._deviation()
        return self._max_deviation

    def _deviation(self, per_segment: int = 32) -> float:
        """Max Euclidean distance (rad) between the spline and the polyline at equal s."""
        u = np.linspace(0.0, 1.0, per_segment + 1)[1:-1]
        s = (self.knots[:-1, None] + np.diff(self.knots)[:, None] * u[None, :]).ravel()
        a, b = self.states[:-1], self.states[1:]
        lin = (a[:, None, :] + u[None, :, None] * (b - a)[:, None, :]).reshape(-1, self.n_dof)
        if s.size == 0:
            return 0.0
        return float(np.sqrt(np.max(np.sum((self.q(s) - lin) ** 2, axis=1))))

    @staticmethod
    def _s(s: ArrayLike) -> NDArray[np.float64]:
        """`s` as a float array, checked finite (the compiled evaluation clips it to [0, 1])."""
        arr = np.asarray(s, dtype=float)
        if not np.isfinite(arr.sum()) and not np.isfinite(arr).all():  # (a finite sum: every value is finite)
            raise ValueError("path coordinate s must be finite")
        return arr

    def derivatives(self, s: ArrayLike, order: int = 2) -> NDArray[np.float64]:
        """q, q', q'', q''' up to `order` (0..3) at s in one compiled pass: (order + 1, K, n) for s of
        shape (K,), (order + 1, n) for a scalar s (rad per unit s to the power of the derivative)."""
        arr = self._s(s)
        out = evaluate(self.knots, self._coef, arr, order)
        return out[:, 0, :] if arr.ndim == 0 else out.reshape((order + 1,) + arr.shape + (self.n_dof,))

    def _one(self, s: ArrayLike, order: int) -> NDArray[np.float64]:
        arr = self._s(s)
        out = evaluate(self.knots, self._coef, arr, order)[order]
        return out[0] if arr.ndim == 0 else out.reshape(arr.shape + (self.n_dof,))

    def q(self, s: ArrayLike) -> NDArray[np.float64]:
        """Joint positions (rad): s of shape (K,) gives (K, n); a scalar s gives (n,)."""
        return self._one(s, 0)

    def dq(self, s: ArrayLike) -> NDArray[np.float64]:
        """First derivative q'(s) (rad per unit s), same shapes as :meth:`q`."""
        return self._one(s, 1)

    def ddq(self, s: ArrayLike) -> NDArray[np.float64]:
        """Second derivative q''(s) (rad per unit s squared), same shapes as :meth:`q`."""
        return self._one(s, 2)

    def dddq(self, s: ArrayLike) -> NDArray[np.float64]:
        """Third derivative q'''(s) (rad per unit s cubed, constant on each piece), same shapes as :meth:`q`."""
        return self._one(s, 3)

    def __call__(self, s: ArrayLike, order: int = 0) -> NDArray[np.float64]:
        """q(s) for order 0, q'(s) for 1, q''(s) for 2, q'''(s) for 3 (toppra's path protocol)."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0, 1, 2 or 3, got {order}")
        return self._one(s, order)

    def __repr__(self) -> str:
        return (
            f"Path(n_dof={self.n_dof}, states={len(self.states)}, length={self.length:.4g} rad, "
            f"max_deviation={self.max_deviation:.3g} rad)"
        )
