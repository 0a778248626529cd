"""The joint-CSV format of cellplan: one header line of column names, then one row of numbers per
sample (radians, rad/s, rad/s^2, N m, seconds). Read by ``read_csv`` with one wording for every error."""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cellio.atomic import PathLike, atomic_write_text


class CsvFileError(ValueError):
    """A CSV file that cannot be read as asked: the message names the file and, where it applies, the line."""


class CsvFileMissing(CsvFileError, FileNotFoundError):
    """The file does not exist (also a ``FileNotFoundError``)."""


@dataclass(frozen=True)
class CsvTable:
    """A CSV read by ``read_csv``: ``header`` (column names), ``data`` (R, C) float, ``lines`` (R,) the
    1-based line number of each row in the file (for error messages), ``source`` the file name."""

    header: tuple[str, ...]
    data: np.ndarray
    lines: tuple[int, ...]
    source: str

    def column(self, name: str) -> np.ndarray:
        """The column ``name`` as an (R,) array."""
        return self.data[:, self.header.index(name)]


def joint_header(prefix: str, n: int) -> list[str]:
    """``prefix1..prefixn``: e.g. ``joint_header("q", 6)`` -> q1..q6."""
    return [f"{prefix}{i}" for i in range(1, n + 1)]


def read_text(path: PathLike, what: str = "file") -> str:
    """The UTF-8 text of ``path``; ``CsvFileError`` (``CsvFileMissing`` for a missing file) with one
    sentence for a missing file, a folder, no permission or a file that is not text."""
    name = os.fspath(path)
    try:
        data = Path(name).read_bytes()
    except FileNotFoundError:
        raise CsvFileMissing(f"{name}: no such file") from None
    except IsADirectoryError:
        raise CsvFileError(f"{name}: is a folder, not a {what}") from None
    except PermissionError:
        raise CsvFileError(f"{name}: permission denied") from None
    except OSError as exc:
        raise CsvFileError(f"{name}: cannot be read ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8").lstrip("\ufeff")
    except UnicodeDecodeError:
        raise CsvFileError(f"{name}: not a text (UTF-8) {what}") from None


def read_csv(path: PathLike, expected: str = "q1,q2,...") -> CsvTable:
    """Read a CSV of numbers with a header line. ``expected`` only words the error for an empty file.

    Checked, each with one sentence naming the file and line: a missing/unreadable file, an empty file,
    an empty or repeated column name, a row with another number of values than the header, a value that
    is not a number or not finite, no rows after the header. What the columns must be (``q1..qn``, a
    ``t`` that increases) is the caller's check, on the returned ``CsvTable``."""
    name = os.fspath(path)
    lines = read_text(path, "CSV file").splitlines()
    if not lines or not lines[0].strip():
        raise CsvFileError(f"{name}, line 1: empty, expected a header such as {expected}")
    header = [c.strip() for c in lines[0].split(",")]
    if all(_is_number(c) for c in header):
        raise CsvFileError(f"{name}, line 1: numbers where the header belongs; the first line must name the "
                           f"columns, e.g. {expected}")
    seen: set[str] = set()
    for col in header:
        if not col:
            raise CsvFileError(f"{name}, line 1: empty column name in header {lines[0]!r}")
        if col in seen:
            raise CsvFileError(f"{name}, line 1: column {col!r} appears twice")
        seen.add(col)
    rows: list[list[float]] = []
    row_lines: list[int] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(header):
            count = f"{len(fields)} value" + ("" if len(fields) == 1 else "s")
            raise CsvFileError(f"{name}, line {lineno}: {count}, but the header has {len(header)} columns")
        row = []
        for col, field in zip(header, fields):
            text = field.strip()
            try:
                value = float(text)
            except ValueError:
                raise CsvFileError(f"{name}, line {lineno}: column {col}: {text!r} is not a number") from None
            if not math.isfinite(value):
                raise CsvFileError(f"{name}, line {lineno}: column {col}: {text!r} is not finite")
            row.append(value)
        rows.append(row)
        row_lines.append(lineno)
    if not rows:
        raise CsvFileError(f"{name}: no rows after the header")
    return CsvTable(tuple(header), np.array(rows, dtype=float), tuple(row_lines), name)


def write_csv(path: PathLike, header: list[str], data: np.ndarray) -> str:
    """Write ``data`` (R, C) under ``header`` (C names) with 17 significant digits, atomically; returns
    the path written."""
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ValueError(f"data must be (R, {len(header)}) for header {','.join(header)}; got shape {data.shape}")
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt="%.17g")
    return atomic_write_text(path, buf.getvalue(), encoding="ascii")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
