"""A sampled trajectory (:class:`Samples`, cellplan's one timed-motion type ``cellio.Motion``) and its
CSV format, on ``cellio``'s one reader and writer of it, under trajopt's names.

CSV: one header line ``t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun][,qddd1..qdddn]`` then one row per
sample: time (s), positions (rad), velocities (rad/s), accelerations (rad/s^2), torques (N m, optional),
the joint jerk (rad/s^3, a jerk-limited trajectory's samples only).
"""

from __future__ import annotations

from cellio import Motion, read_trajectory, write_trajectory
from cellio.atomic import PathLike

__all__ = ["Samples", "save_csv", "load_csv"]

#: A sampled trajectory: t (M,) s; q (M, n) rad; qd (M, n) rad/s; qdd (M, n) rad/s^2; tau (M, n) N m or
#: None; s, sd, sdd (M,) path coordinate and its time derivatives; qddd (M, n) rad/s^3 or None.
Samples = Motion


def save_csv(samples: Motion, path: PathLike) -> str:
    """Write `samples` as CSV (atomically); returns the path written (``cellio.write_trajectory``)."""
    return write_trajectory(samples, path)


def load_csv(path: PathLike) -> Motion:
    """Read a CSV written by :func:`save_csv` (``cellio.read_trajectory``).

    Raises ``cellio.CsvFileError`` (a ValueError) naming the file and the (1-based) line for a bad
    header, a row with the wrong number of fields, a non-numeric or non-finite value, or times that
    decrease.
    """
    return read_trajectory(path)
