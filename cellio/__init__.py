"""File helpers that every layer of cellplan uses, at the bottom of the import graph (numpy and the
standard library only): atomic writes and the joint-CSV format.

* ``atomic_path(target)``: a temporary file beside ``target`` that replaces it only when the block
  succeeds, so an interrupted or failed run never leaves a half-written file.
* ``read_csv(path, ...)``: one reader for every CSV of joint values (paths ``q1..qn``, trajectories
  ``t,q1..qn,qd1..,qdd1..,tau1..``), with one wording for every error: a ``CsvFileError`` (a
  ``ValueError``) naming the file and, where it applies, the 1-based line.
* ``read_manifest(folder, name, fmt, error, missing)``: the JSON manifest of a folder of generated files.
* ``write_json(path, data)``: strict JSON (NaN and infinities as ``null``), atomically.
* ``write_csv(path, header, data)``: the writer (17 significant digits, so values read back
  bit-identical), through ``atomic_path``.
* ``Motion``: the one timed-motion type (t, q and, where known, qd, qdd, tau), with its trajectory CSV
  (``read_trajectory`` / ``write_trajectory``) and ``read_motion`` (a path or a trajectory, for playback).
"""

from cellio.atomic import atomic_path, atomic_write_text
from cellio.jsonfile import json_safe, write_json
from cellio.manifest import read_manifest
from cellio.csvfile import CsvFileError, CsvFileMissing, CsvTable, joint_header, read_csv, read_text, write_csv
from cellio.motion import Motion, read_motion, read_trajectory, trajectory_header, write_trajectory

__all__ = [
    "CsvFileError", "CsvFileMissing", "CsvTable", "Motion", "atomic_path", "atomic_write_text", "joint_header", "json_safe", "read_csv",
    "read_manifest", "read_motion", "read_text", "read_trajectory", "trajectory_header", "write_csv", "write_json", "write_trajectory",
]
