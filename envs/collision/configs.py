"""Input checks for joint configurations, shared by every collision-checker backend (PyBullet's
``World`` and the compiled ``FastChecker``), so that all raise the same ``ValueError`` for NaN,
infinity, a wrong shape or a non-numeric value."""

from __future__ import annotations

import math

import numpy as np


def as_configuration(q, n: int) -> np.ndarray:
    """``q`` as a float (n,) array (rad); ValueError for a non-numeric dtype, another shape, or NaN or
    infinity."""
    arr = np.asarray(q)
    if arr.dtype.kind not in "fiu":
        raise ValueError(f"a configuration must be numeric; got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise ValueError(f"a configuration must have {n} joint values; got shape {arr.shape}")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"a configuration must be finite; got {arr.tolist()}")
    return arr


def as_configurations(Q, n: int) -> np.ndarray:
    """``Q`` as a C-contiguous float (m, n) array (rad): ValueError if it is not 2-D, else the error of
    ``as_configuration`` for its first bad row (what ``World.is_valid_batch`` raises)."""
    arr = np.asarray(Q)
    if arr.ndim != 2:
        raise ValueError(f"a batch of configurations must be (m, {n}); got shape {arr.shape}")
    if len(arr) == 0:
        return np.zeros((0, n))
    if arr.dtype.kind not in "fiu" or arr.shape[1] != n:
        as_configuration(arr[0], n)  # raises the row's error
    arr = np.ascontiguousarray(arr, dtype=float)
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        as_configuration(arr[int(np.flatnonzero(~finite)[0])], n)  # raises
    return arr


def limit_violation(q: np.ndarray, robot, lower: list[float], upper: list[float]) -> str | None:
    """The sentence ``why_invalid`` gives for the first joint of ``q`` (rad) outside ``lower``/``upper``
    (the checker's widened bounds), naming the robot file's limits; None when every joint is inside."""
    for i, (v, lo, hi) in enumerate(zip(q, lower, upper)):
        if not lo <= v <= hi:
            return (
                f"joint {i + 1} = {v:.4f} rad ({math.degrees(v):.1f} deg) is outside its limits "
                f"[{robot.lower[i]:.4f}, {robot.upper[i]:.4f}] rad"
            )
    return None


def contact_sentence(kind: str, a: str, b: str, distance: float, margin: float) -> str:
    """The sentence ``why_invalid`` gives for the worst contact: ``kind`` ("collision" or
    "self-collision") between parts ``a`` and ``b`` at signed ``distance`` (m, negative = penetration),
    invalid because it is below ``margin`` (m)."""
    if distance >= 0:
        return (f"{kind}: {a} is {distance * 1000:.1f} mm from {b}, closer than the margin of "
                f"{margin * 1000:.1f} mm")
    return f"{kind}: {a} touches {b} (penetration {-distance * 1000:.1f} mm)"
