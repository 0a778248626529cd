"""A sampled trajectory (:class:`Samples`) and its CSV format (on the neutral ``cellio`` reader and writer).

CSV: one header line ``t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun]`` then one row per sample:
time (s), positions (rad), velocities (rad/s), accelerations (rad/s^2), torques (N m, optional).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np
from numpy.typing import NDArray

from cellio import CsvFileError, joint_header, read_csv, write_csv

__all__ = ["Samples", "save_csv", "load_csv"]

PathLike = Union[str, os.PathLike]


@dataclass
class Samples:
    """A sampled trajectory: t (M,) s; q (M, n) rad; qd (M, n) rad/s; qdd (M, n) rad/s^2;
    tau (M, n) N m or None; s, sd, sdd (M,) path coordinate and its time derivatives (or None);
    qddd (M, n) rad/s^3, the joint jerk of a jerk-limited trajectory (or None; not in the CSV)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    tau: Optional[NDArray[np.float64]] = None
    s: Optional[NDArray[np.float64]] = None
    sd: Optional[NDArray[np.float64]] = None
    sdd: Optional[NDArray[np.float64]] = None
    qddd: Optional[NDArray[np.float64]] = None

    def save_csv(self, path: "str | os.PathLike") -> str:
        """Write t,q..,qd..,qdd..[,tau..] to `path` atomically (:func:`save_csv`); returns the path."""
        return save_csv(self, path)


def _header(n: int, with_tau: bool) -> list[str]:
    cols = ["t"] + joint_header("q", n) + joint_header("qd", n) + joint_header("qdd", n)
    return cols + (joint_header("tau", n) if with_tau else [])


def save_csv(samples: Samples, path: PathLike) -> str:
    """Write `samples` as CSV (atomically); returns the path written."""
    n = samples.q.shape[1]
    cols = [samples.t[:, None], samples.q, samples.qd, samples.qdd]
    if samples.tau is not None:
        cols.append(samples.tau)
    return write_csv(path, _header(n, samples.tau is not None), np.hstack(cols))


def load_csv(path: PathLike) -> Samples:
    """Read a CSV written by :func:`save_csv`.

    Raises ``cellio.CsvFileError`` (a ValueError) naming the file and the (1-based) line for a bad
    header, a row with the wrong number of fields, a non-numeric or non-finite value, or times that
    decrease.
    """
    table = read_csv(path, expected="t,q1,...,qd1,...,qdd1,...")
    ncol = len(table.header)
    n = None
    for cand, with_tau in (((ncol - 1) // 4, True), ((ncol - 1) // 3, False)):
        if cand >= 1 and list(table.header) == _header(cand, with_tau):
            n, has_tau = cand, with_tau
            break
    if n is None:
        raise CsvFileError(
            f"{table.source}, line 1: header must be t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun], "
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
    return Samples(
        t=data[:, 0],
        q=data[:, 1 : 1 + n],
        qd=data[:, 1 + n : 1 + 2 * n],
        qdd=data[:, 1 + 2 * n : 1 + 3 * n],
        tau=data[:, 1 + 3 * n : 1 + 4 * n] if has_tau else None,
    )
