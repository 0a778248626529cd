"""Atomic file writing and the trajectory CSV format.

CSV: one header line ``t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun]`` then one row per sample:
time (s), positions (rad), velocities (rad/s), accelerations (rad/s^2), torques (N m, optional).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Iterator, Union

import numpy as np

if TYPE_CHECKING:
    from .trajectory import Samples

__all__ = ["atomic_path", "save_csv", "load_csv"]

PathLike = Union[str, os.PathLike]


@contextlib.contextmanager
def atomic_path(target: PathLike) -> Iterator[str]:
    """Yield a temporary file name next to `target`; on success it replaces `target` atomically
    (os.replace), on error it is removed, so `target` is never half-written."""
    target = os.fspath(target)
    d = os.path.dirname(os.path.abspath(target))
    if not os.path.isdir(d):
        raise FileNotFoundError(f"{target}: the folder {d} does not exist")
    suffix = os.path.splitext(target)[1]  # kept, so writers that go by the suffix pick the format
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(target) + ".", suffix=suffix, dir=d)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private (0600); give it a normal file's mode
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _header(n: int, with_tau: bool) -> list[str]:
    cols = ["t"] + [f"q{i}" for i in range(1, n + 1)] + [f"qd{i}" for i in range(1, n + 1)]
    cols += [f"qdd{i}" for i in range(1, n + 1)]
    if with_tau:
        cols += [f"tau{i}" for i in range(1, n + 1)]
    return cols


def save_csv(samples: "Samples", path: PathLike) -> str:
    """Write `samples` as CSV (atomically); returns the path written."""
    n = samples.q.shape[1]
    cols = [samples.t[:, None], samples.q, samples.qd, samples.qdd]
    if samples.tau is not None:
        cols.append(samples.tau)
    data = np.hstack(cols)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="ascii", newline="\n") as fh:
            fh.write(",".join(_header(n, samples.tau is not None)) + "\n")
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")
            fh.flush()
            os.fsync(fh.fileno())
    return os.fspath(path)


def load_csv(path: PathLike) -> "Samples":
    """Read a CSV written by :func:`save_csv`.

    Raises ValueError naming the file and the (1-based) line for a bad header, a row with the
    wrong number of fields, a non-numeric or non-finite value, or times that decrease.
    """
    from .trajectory import Samples

    name = os.fspath(path)
    try:
        lines = FsPath(name).read_text(encoding="ascii").splitlines()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{name}: not an ASCII CSV file ({exc})") from None
    if not lines:
        raise ValueError(f"{name}, line 1: empty file, expected a header t,q1,...")
    header = [c.strip() for c in lines[0].split(",")]
    ncol = len(header)
    n = None
    for cand, with_tau in (((ncol - 1) // 4, True), ((ncol - 1) // 3, False)):
        if cand >= 1 and header == _header(cand, with_tau):
            n, has_tau = cand, with_tau
            break
    if n is None:
        raise ValueError(
            f"{name}, line 1: header must be t,q1..qn,qd1..qdn,qdd1..qddn[,tau1..taun], got {lines[0]!r}"
        )
    rows = []
    for ln, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != ncol:
            raise ValueError(f"{name}, line {ln}: expected {ncol} fields, got {len(fields)}")
        try:
            vals = [float(f) for f in fields]
        except ValueError:
            raise ValueError(f"{name}, line {ln}: non-numeric field in {line!r}") from None
        if not all(np.isfinite(vals)):
            raise ValueError(f"{name}, line {ln}: non-finite value in {line!r}")
        if rows and vals[0] < rows[-1][0]:
            raise ValueError(f"{name}, line {ln}: time {vals[0]} is before the previous row's {rows[-1][0]}")
        rows.append(vals)
    if not rows:
        raise ValueError(f"{name}, line 2: no data rows")
    data = np.asarray(rows)
    return Samples(
        t=data[:, 0],
        q=data[:, 1 : 1 + n],
        qd=data[:, 1 + n : 1 + 2 * n],
        qdd=data[:, 1 + 2 * n : 1 + 3 * n],
        tau=data[:, 1 + 3 * n : 1 + 4 * n] if has_tau else None,
    )
