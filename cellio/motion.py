"""The one motion type of cellplan: a timed motion of a robot's joints (``Motion``), with its two CSV
forms, read and written on the one joint-CSV reader (``read_csv``):

* a *trajectory* CSV: header ``t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun][,qddd1..qdddn]``, one row
  per sample (s, rad, rad/s, rad/s^2, N m, rad/s^3: the jerk of a jerk-limited trajectory); ``read_trajectory`` / ``write_trajectory`` (``trajopt.load_csv`` /
  ``save_csv``);
* a *path* CSV: header ``q1..qn``; ``read_motion`` reads either form for playback, timing a path at a
  constant joint-space speed.

The retimer samples into a ``Motion`` (``trajopt.Samples`` is this class), the export and the
renderers take one, and nothing has to go through a file to pass a motion on. Errors in files are
``CsvFileError`` (a ``ValueError``) naming the file, the line and the value.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numpy.typing import NDArray

from cellio.atomic import PathLike
from cellio.csvfile import CsvFileError, joint_header, read_csv, write_csv

__all__ = ["Motion", "read_motion", "read_trajectory", "trajectory_header", "write_trajectory"]


@dataclass(eq=False)
class Motion:
    """Joint positions over time, with their derivatives where known.

    ``t`` (M,) s from 0, non-decreasing; ``q`` (M, n) rad; ``qd`` (M, n) rad/s, ``qdd`` (M, n) rad/s^2
    and ``tau`` (M, n) N m, or None where not known (a path played for a show has only ``q``);
    ``s``, ``sd``, ``sdd`` (M,) the path coordinate and its time derivatives when the motion came from
    the retimer (else None); ``qddd`` (M, n) rad/s^3, the joint jerk where the retimer computed it (a
    jerk-limited trajectory; its CSV carries it as the last columns). ``source`` names where it came from (a file, or empty); ``timed`` tells whether the
    times are the motion's own (a trajectory) or made up from a constant joint speed (a path played
    back). Not frozen: a producer may fill in a field it computes afterwards (``qddd``, ``tau``).
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: Optional[NDArray[np.float64]] = None
    qdd: Optional[NDArray[np.float64]] = None
    tau: Optional[NDArray[np.float64]] = None
    s: Optional[NDArray[np.float64]] = None
    sd: Optional[NDArray[np.float64]] = None
    sdd: Optional[NDArray[np.float64]] = None
    qddd: Optional[NDArray[np.float64]] = None
    source: str = ""
    timed: bool = True

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample."""
        return float(self.t[-1] - self.t[0])

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return int(self.q.shape[1])

    def at(self, times) -> np.ndarray:
        """q at ``times`` (scalar or (F,), seconds from the first sample; clamped to [0, duration]):
        (n,) or (F, n) rad, linear between samples."""
        times = np.asarray(times, dtype=float)
        t = self.t - self.t[0]
        flat = np.clip(np.atleast_1d(times), 0.0, self.duration)
        out = np.empty((flat.size, self.dof))
        if len(t) == 1:
            out[:] = self.q[0]
        else:
            # searchsorted on the right edge keeps repeated times (paths with repeated states) consistent
            idx = np.clip(np.searchsorted(t, flat, side="right") - 1, 0, len(t) - 2)
            t0, t1 = t[idx], t[idx + 1]
            span = t1 - t0
            w = np.where(span > 0, (flat - t0) / np.where(span > 0, span, 1.0), 1.0)
            out[:] = self.q[idx] + w[:, None] * (self.q[idx + 1] - self.q[idx])
        return out[0] if times.ndim == 0 else out

    def save_csv(self, path: PathLike) -> str:
        """Write the trajectory CSV (``write_trajectory``) atomically; returns the path written."""
        return write_trajectory(self, path)


def trajectory_header(n: int, with_tau: bool, with_jerk: bool = False) -> list[str]:
    """``t,q1..qn,qd1..qdn,qdd1..qddn``, with ``with_tau`` then ``tau1..taun``, with ``with_jerk`` then
    ``qddd1..qdddn`` (the joint jerk of a jerk-limited trajectory, rad/s^3)."""
    cols = ["t"] + joint_header("q", n) + joint_header("qd", n) + joint_header("qdd", n)
    return cols + (joint_header("tau", n) if with_tau else []) + (joint_header("qddd", n) if with_jerk else [])


def write_trajectory(motion: Motion, path: PathLike) -> str:
    """Write ``motion`` (it must have ``qd`` and ``qdd``) as a trajectory CSV, atomically; returns the
    path written."""
    if motion.qd is None or motion.qdd is None:
        raise ValueError("a trajectory CSV needs velocities and accelerations; this motion has only positions")
    n = motion.dof
    cols = [np.asarray(motion.t)[:, None], motion.q, motion.qd, motion.qdd]
    if motion.tau is not None:
        cols.append(motion.tau)
    if motion.qddd is not None:
        cols.append(motion.qddd)
    return write_csv(path, trajectory_header(n, motion.tau is not None, motion.qddd is not None), np.hstack(cols))


def read_trajectory(path: PathLike) -> Motion:
    """Read a trajectory CSV (the header of ``trajectory_header``, the one ``write_trajectory`` writes).

    ``CsvFileError`` naming the file and the (1-based) line for a bad header, a row with the wrong
    number of fields, a non-numeric or non-finite value, or times that decrease."""
    table = read_csv(path, expected="t,q1,...,qd1,...,qdd1,...")
    ncol = len(table.header)
    n = has_tau = has_jerk = None
    for blocks, with_tau, with_jerk in ((5, True, True), (4, True, False), (4, False, True), (3, False, False)):
        cand = (ncol - 1) // blocks
        if cand >= 1 and list(table.header) == trajectory_header(cand, with_tau, with_jerk):
            n, has_tau, has_jerk = cand, with_tau, with_jerk
            break
    if n is None:
        raise CsvFileError(
            f"{table.source}, line 1: header must be t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun][,qddd1..qdddn], "
            f"got {','.join(table.header)!r}"
        )
    data = table.data
    back = np.nonzero(np.diff(data[:, 0]) < 0)[0]
    if back.size:
        k = int(back[0]) + 1
        raise CsvFileError(
            f"{table.source}, line {table.lines[k]}: time {data[k, 0]:g} s is before the previous row's "
            f"{data[k - 1, 0]:g} s"
        )
    return Motion(
        t=data[:, 0],
        q=data[:, 1 : 1 + n],
        qd=data[:, 1 + n : 1 + 2 * n],
        qdd=data[:, 1 + 2 * n : 1 + 3 * n],
        tau=data[:, 1 + 3 * n : 1 + 4 * n] if has_tau else None,
        qddd=data[:, ncol - n :] if has_jerk else None,
        source=table.source,
    )


def read_motion(path: PathLike, dof: int | None = None, speed: float = 1.0,
                robot_name: str = "the robot") -> Motion:
    """Read a path CSV (header ``q1..qn``) or a trajectory CSV (header with ``t``) for playback.

    ``dof``: the robot's number of joints; a file with another number of ``q`` columns is refused.
    ``speed`` (rad/s, > 0): joint-space speed (Euclidean norm of the joint displacement) at which a
    path (no ``t`` column) is played. ``robot_name`` only words the error for a wrong joint count. A
    trajectory's time must increase from row to row; it is shifted to start at 0.
    """
    name = os.fspath(path)
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be a positive number of rad/s, got {speed!r}")
    table = read_csv(name, expected="q1,...,q6 or t,q1,...,q6,...")
    header = list(table.header)
    qcols = {int(c[1:]): k for k, c in enumerate(header) if c[0] == "q" and c[1:].isdigit()}
    if not qcols:
        raise CsvFileError(f"{name}, line 1: no joint columns q1,q2,... in header {','.join(header)!r}")
    n_file = max(qcols)
    missing = [f"q{i}" for i in range(1, n_file + 1) if i not in qcols]
    if missing:
        raise CsvFileError(f"{name}, line 1: missing column {', '.join(missing)} (header {','.join(header)!r})")
    if dof is not None and n_file != dof:
        raise CsvFileError(
            f"{name}, line 1: has {n_file} joint columns (q1..q{n_file}) but {robot_name} has {dof} joints; "
            "is this file for another robot?"
        )
    timed = "t" in header
    cols = ([header.index("t")] if timed else []) + [qcols[i] for i in range(1, n_file + 1)]
    data = table.data[:, cols]
    if timed:
        t, q = data[:, 0], data[:, 1:]
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            k = int(bad[0]) + 1
            raise CsvFileError(
                f"{name}, line {table.lines[k]}: time t = {t[k]:g} s does not increase "
                f"(line {table.lines[k - 1]} has t = {t[k - 1]:g} s)"
            )
        t = t - t[0]
    else:
        q = data
        step = np.linalg.norm(np.diff(q, axis=0), axis=1)
        t = np.concatenate([[0.0], np.cumsum(step)]) / float(speed)
    return Motion(t=t, q=q, source=name, timed=timed)
