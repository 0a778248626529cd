"""The motion type of the show room: ``cellio.Motion`` (joint positions over time; the one timed-motion
type of cellplan, re-exported here), its reader for a path or a trajectory CSV (``read_motion``), and
the frame times of a clip (``frame_times``). A leaf: it imports only ``cellio`` and numpy, so
rendering, the GUI, playback and the viewer all take it.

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

import numpy as np

from cellio import CsvFileError, CsvFileMissing, Motion, read_motion

__all__ = ["Motion", "MotionFileError", "MotionFileMissing", "frame_times", "read_motion"]

#: Errors in motion files (``cellio``'s one wording); the missing-file one is also a FileNotFoundError.
MotionFileError = CsvFileError
MotionFileMissing = CsvFileMissing


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Times (s) of the frames of a clip: k / fps for k = 0 .. floor(duration * fps) (+1e-9 slack)."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    count = int(math.floor(duration * fps + 1e-9)) + 1
    return np.arange(count) / float(fps)
