"""Joint limits for retiming: velocity (rad/s), acceleration (rad/s^2), torque (N m)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Limits"]

LimitSpec = Union[ArrayLike, Sequence[ArrayLike], None]


def _bounds(name: str, unit: str, spec: LimitSpec, zero_inside: bool) -> Optional[NDArray[np.float64]]:
    """Parse a limit into a (2, n) array [lower; upper] or None.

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


@dataclass(frozen=True, init=False)
class Limits:
    """Joint limits, each optional.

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

    Attributes
    ----------
    velocity, acceleration, torque: (2, n) arrays [lower; upper] (velocity already scaled), or None.
    n_dof: the number of joints, or None if no limit is given.
    """

    velocity: Optional[NDArray[np.float64]]
    acceleration: Optional[NDArray[np.float64]]
    torque: Optional[NDArray[np.float64]]
    velocity_scale: float

    def __init__(
        self,
        velocity: LimitSpec = None,
        acceleration: LimitSpec = None,
        torque: LimitSpec = None,
        velocity_scale: float = 1.0,
    ) -> None:
        try:
            scale = float(velocity_scale)
        except (TypeError, ValueError):
            raise ValueError(f"velocity_scale must be a number in (0, 1], got {velocity_scale!r}") from None
        if not (np.isfinite(scale) and 0.0 < scale <= 1.0):
            raise ValueError(f"velocity_scale must be in (0, 1], got {velocity_scale}")
        vel = _bounds("velocity", "rad/s", velocity, zero_inside=True)
        acc = _bounds("acceleration", "rad/s^2", acceleration, zero_inside=True)
        tau = _bounds("torque", "N m", torque, zero_inside=False)
        if vel is None and scale != 1.0:
            raise ValueError("velocity_scale < 1 needs velocity limits to scale")
        sizes = {k: v.shape[1] for k, v in (("velocity", vel), ("acceleration", acc), ("torque", tau)) if v is not None}
        if len(set(sizes.values())) > 1:
            raise ValueError(f"limits disagree on the number of joints: {sizes}")
        if vel is not None:
            vel = vel * scale
        object.__setattr__(self, "velocity", vel)
        object.__setattr__(self, "acceleration", acc)
        object.__setattr__(self, "torque", tau)
        object.__setattr__(self, "velocity_scale", scale)

    @property
    def n_dof(self) -> Optional[int]:
        for arr in (self.velocity, self.acceleration, self.torque):
            if arr is not None:
                return int(arr.shape[1])
        return None

    def check_dof(self, n: int) -> None:
        """Raise ValueError unless every given limit has `n` entries."""
        for name, arr in (("velocity", self.velocity), ("acceleration", self.acceleration), ("torque", self.torque)):
            if arr is not None and arr.shape[1] != n:
                raise ValueError(f"{name} limits have {arr.shape[1]} joints but the path has {n}")

    def torque_scale(self) -> Optional[NDArray[np.float64]]:
        """(n,) max(|lower|, |upper|) of the torque limits (N m), used to normalise torques."""
        if self.torque is None:
            return None
        return np.max(np.abs(self.torque), axis=0)
