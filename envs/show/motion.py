"""The motion type of the show room: joint positions over time (``Motion``), read from a path or a
trajectory CSV (``read_motion``), and the frame times of a clip (``frame_times``). A leaf: it imports
only ``cellio`` and numpy, so rendering, the GUI, playback and the viewer all take it.

Files (radians, seconds):

* a *path* CSV has a header ``q1..qn`` and one row per state; it is played at a constant speed along
  its joint-space length (Euclidean norm of the joint displacement, rad/s);
* a *trajectory* CSV has a header with ``t`` and ``q1..qn`` (usually also ``qd*``, ``qdd*``, ``tau*``,
  which playback ignores); time must increase from row to row.

Errors in files are ``MotionFileError`` (a ``ValueError``) with one sentence naming the file, the line
and the value; a missing file is ``MotionFileMissing`` (also a ``FileNotFoundError``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from cellio import CsvFileError, CsvFileMissing, read_csv


#: Errors in motion files (``cellio``'s one wording); the missing-file one is also a FileNotFoundError.
MotionFileError = CsvFileError
MotionFileMissing = CsvFileMissing


@dataclass(frozen=True, eq=False)
class Motion:
    """Joint positions over time, read from a file.

    ``t`` (N,) seconds from 0, non-decreasing (strictly increasing for a trajectory file; a path's
    repeated states give repeated times); ``q`` (N, n) radians. ``timed`` tells whether the times came
    from the file (trajectory) or from a constant joint speed (path). ``source`` names the file.
    """

    t: np.ndarray
    q: np.ndarray
    source: str = ""
    timed: bool = True

    @property
    def duration(self) -> float:
        """Seconds from the first to the last state."""
        return float(self.t[-1])

    @property
    def dof(self) -> int:
        return int(self.q.shape[1])

    def at(self, times) -> np.ndarray:
        """q at ``times`` (scalar or (F,), seconds; clamped to [0, duration]): (n,) or (F, n) rad,
        linear between rows."""
        times = np.asarray(times, dtype=float)
        flat = np.clip(np.atleast_1d(times), 0.0, self.duration)
        out = np.empty((flat.size, self.dof))
        if len(self.t) == 1:
            out[:] = self.q[0]
        else:
            # searchsorted on the right edge keeps repeated times (paths with repeated states) consistent
            idx = np.clip(np.searchsorted(self.t, flat, side="right") - 1, 0, len(self.t) - 2)
            t0, t1 = self.t[idx], self.t[idx + 1]
            span = t1 - t0
            w = np.where(span > 0, (flat - t0) / np.where(span > 0, span, 1.0), 1.0)
            out[:] = self.q[idx] + w[:, None] * (self.q[idx + 1] - self.q[idx])
        return out[0] if times.ndim == 0 else out


def read_motion(path: str | os.PathLike, dof: int | None = None, speed: float = 1.0,
                robot_name: str = "the robot") -> Motion:
    """Read a path CSV (header ``q1..qn``) or a trajectory CSV (header with ``t``).

    ``dof``: the robot's number of joints; a file with another number of ``q`` columns is refused.
    ``speed`` (rad/s, > 0): joint-space speed at which a path (no ``t`` column) is played.
    ``robot_name`` only words the error for a wrong joint count.
    """
    name = os.fspath(path)
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be a positive number of rad/s, got {speed!r}")
    table = read_csv(name, expected="q1,...,q6 or t,q1,...,q6,...")
    header = list(table.header)
    qcols = {int(c[1:]): k for k, c in enumerate(header) if c[0] == "q" and c[1:].isdigit()}
    if not qcols:
        raise MotionFileError(f"{name}, line 1: no joint columns q1,q2,... in header {','.join(header)!r}")
    n_file = max(qcols)
    missing = [f"q{i}" for i in range(1, n_file + 1) if i not in qcols]
    if missing:
        raise MotionFileError(f"{name}, line 1: missing column {', '.join(missing)} (header {','.join(header)!r})")
    if dof is not None and n_file != dof:
        raise MotionFileError(
            f"{name}, line 1: has {n_file} joint columns (q1..q{n_file}) but {robot_name} has {dof} joints; "
            "is this file for another robot?"
        )
    timed = "t" in header
    cols = ([header.index("t")] if timed else []) + [qcols[i] for i in range(1, n_file + 1)]
    line_of_row = table.lines
    data = table.data[:, cols]
    if timed:
        t = data[:, 0]
        q = data[:, 1:]
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            k = int(bad[0]) + 1
            raise MotionFileError(
                f"{name}, line {line_of_row[k]}: time t = {t[k]:g} s does not increase "
                f"(line {line_of_row[k - 1]} has t = {t[k - 1]:g} s)"
            )
        t = t - t[0]
    else:
        q = data
        step = np.linalg.norm(np.diff(q, axis=0), axis=1)
        t = np.concatenate([[0.0], np.cumsum(step)]) / float(speed)
    return Motion(t=t, q=q, source=name, timed=timed)


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Times (s) of the frames of a clip: k / fps for k = 0 .. floor(duration * fps) (+1e-9 slack)."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    count = int(math.floor(duration * fps + 1e-9)) + 1
    return np.arange(count) / float(fps)
