"""Problem sets at scale (planners.problem_generation, planners.problem_files.ProblemSetWriter,
`cellplan make-problems --processes`): two processes draw the same set as one, bit for bit; a run
interrupted part-way resumes into the same set; an unfinished set of another seed is refused."""

from __future__ import annotations

import json

import pytest

from envs import Robot, make_checker
from planners.problem_files import PROGRESS, ProblemSetError, ProblemSetWriter, load_problem_set, write_problem_set
from planners.problem_generation import draw, processes_for
from planners.problem_sets import ProblemSpec, generate


def _files(folder) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _write(out, spec, robot, indices, processes, asked=None):
    writer = ProblemSetWriter(out, spec, 5, robot.name)
    for index, result in draw(spec, robot, "fast", 5, [i for i in indices if i not in writer.done], processes):
        writer.add(index, result)
    return writer.finish(asked) if asked is not None else writer


def test_two_processes_draw_the_same_set_as_one_and_an_interrupted_run_resumes(tmp_path):
    robot = Robot.load("irb140")
    spec = ProblemSpec.for_family("box")
    one = _write(tmp_path / "one", spec, robot, range(12), 1, asked=12)
    two = _write(tmp_path / "two", spec, robot, range(12), 2, asked=12)
    assert one["hash"] == two["hash"] and one["written"] >= 6 and sum(one["skipped"].values()) == 12 - one["written"]
    assert _files(tmp_path / "one") == _files(tmp_path / "two")
    assert load_problem_set(tmp_path / "two").manifest["hash"] == one["hash"]  # the loader's own hash check
    with make_checker(robot, backend="fast") as checker:  # the same set as drawn and written in one go
        problems, skipped = generate(spec, robot, checker, 12, 5)
    assert write_problem_set(tmp_path / "whole", problems, skipped, spec, 5, 12, robot.name)["hash"] == one["hash"]

    # interrupted after 5 problems: the journal and their files stay, no manifest
    part = _write(tmp_path / "part", spec, robot, range(5), 1)
    part._journal.close()
    assert (tmp_path / "part" / PROGRESS).is_file() and not (tmp_path / "part" / "manifest.json").exists()
    resumed = ProblemSetWriter(tmp_path / "part", spec, 5, robot.name)
    assert sorted(resumed.done) == list(range(5))
    resumed._journal.close()
    assert _write(tmp_path / "part", spec, robot, range(12), 2, asked=12)["hash"] == one["hash"]
    assert _files(tmp_path / "part") == _files(tmp_path / "one")  # journal gone, same files

    # an unfinished set of another seed is refused, not mixed in
    other = _write(tmp_path / "other", spec, robot, range(2), 1)
    other._journal.close()
    with pytest.raises(ProblemSetError, match="an unfinished set of another"):
        ProblemSetWriter(tmp_path / "other", spec, 6, robot.name)
    assert json.loads((tmp_path / "other" / PROGRESS).read_text().splitlines()[0])["seed"] == 5


def test_processes_are_capped_by_the_set_size():
    assert processes_for(10, 8) == 1 and processes_for(100, 8) == 2 and processes_for(10_000, 2) == 2
    with pytest.raises(ValueError, match="processes must be a positive integer"):
        processes_for(100, 0)
