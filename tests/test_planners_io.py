"""planners.io: start/goal files and path CSVs, with errors that name the file and line."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from planners import FileFormatError
from planners.io import atomic_path, read_joint_file, read_path_csv, write_joint_file, write_path_csv


def _write(tmp_path, name, text, mode="w"):
    path = tmp_path / name
    if mode == "wb":
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text",
    ["-3.14159 0 0 0 0 0\n", "-3.14159,0,0,0,0,0", "# start\n-3.14159\n0\n0 0\n\n0, 0  # six\n", "-3.14159;0;0;0;0;0"],
)
def test_joint_file_formats(tmp_path, text):
    q = read_joint_file(_write(tmp_path, "start", text))
    assert q.shape == (6,) and q[0] == -3.14159 and not q[1:].any()


def test_joint_file_in_degrees(tmp_path):
    q = read_joint_file(_write(tmp_path, "goal", "180 0 -90 0 45 0"), degrees=True)
    assert np.allclose(q, [math.pi, 0, -math.pi / 2, 0, math.pi / 4, 0])


@pytest.mark.parametrize(
    "text, match",
    [
        ("1 2 3 x 5 6\n", r"start, line 1: 'x' is not a number"),
        ("1 2 3\n4 5 nan\n", r"start, line 2: 'nan' is not a finite number"),
        ("1 2 3 4 5\n", r"start: expected 6 joint values \(radians\), found 5"),
        ("1 2 3 4 5 6 7\n", r"found 7"),
        ("", r"found 0"),
        (b"\xff\xfe\x00binary", r"not a text \(UTF-8\) file"),
    ],
)
def test_joint_file_errors_name_file_and_line(tmp_path, text, match):
    path = _write(tmp_path, "start", text, "wb" if isinstance(text, bytes) else "w")
    with pytest.raises(FileFormatError, match=match):
        read_joint_file(path)


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(FileFormatError, match="no such file"):
        read_joint_file(tmp_path / "nope")
    with pytest.raises(FileFormatError, match="is a folder"):
        read_joint_file(tmp_path)


def test_path_csv_round_trip_is_exact(tmp_path, rng):
    P = rng.uniform(-3, 3, size=(25, 6))
    out = tmp_path / "validPath.csv"
    write_path_csv(out, P)
    assert out.read_text().splitlines()[0] == "q1,q2,q3,q4,q5,q6"
    assert np.array_equal(read_path_csv(out, n=6), P)
    assert [f for f in os.listdir(tmp_path) if f != "validPath.csv"] == []  # no temporary left


def test_joint_file_round_trip(tmp_path):
    q = np.array([-math.pi, 0.1, 0.2, -0.3, 1e-17, 2.5])
    write_joint_file(tmp_path / "start", q)
    assert np.array_equal(read_joint_file(tmp_path / "start"), q)


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "line 1: empty"),
        ("a,b\n1,2\n", r"line 1: header must be q1"),
        ("q1,q2\n1,2\n3\n", r"line 3: 1 value, but the header has 2 columns"),
        ("q1,q2\n1,x\n", r"line 2: column q2: 'x' is not a number"),
        ("q1,q2\n1,inf\n", r"line 2: column q2: 'inf' is not finite"),
        ("q1,q2\n", "no rows after the header"),
    ],
)
def test_path_csv_errors(tmp_path, text, match):
    with pytest.raises(FileFormatError, match=match):
        read_path_csv(_write(tmp_path, "p.csv", text))


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            with open(tmp, "w") as fh:
                fh.write("partial")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]
    with pytest.raises(FileFormatError, match="does not exist"):
        write_path_csv(tmp_path / "missing" / "p.csv", np.zeros((2, 6)))


def test_a_path_csv_without_its_header_says_so(tmp_path):
    # hostile report M5: a headerless path CSV said "line 1: column '0' appears twice"
    from planners.io import read_path_csv

    path = tmp_path / "p.csv"
    path.write_text("0,0,0,0,0,0\n0.1,0,0,0,0,0\n")
    with pytest.raises(ValueError, match="p.csv, line 1: numbers where the header belongs"):
        read_path_csv(path, n=6)
