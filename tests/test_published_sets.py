"""MotionBenchMaker's published Panda problems as problem sets (make-problems --mbm --split)."""

from __future__ import annotations

import tarfile

import pytest

from cellplan.commands.make_problems import main
from envs import make_checker
from planners.mbm_problems import published_archive
from planners.problem_files import load_problem_set


def _six_published(folder):
    """The first six table_pick request/scene pairs of the shipped archive, unpacked into ``folder``."""
    wanted = {f"problems/table_pick_panda/{kind}{i:04d}.yaml" for kind in ("request", "scene") for i in range(1, 7)}
    with tarfile.open(published_archive()) as archive:
        members = [m for m in archive.getmembers() if m.name in wanted]
        archive.extractall(folder, members=members, filter="data")
    assert len(members) == 12
    return folder / "problems"


@pytest.mark.slow  # the archive is read whole to find six problems (bz2)
def test_a_published_family_splits_into_disjoint_train_and_test_sets(tmp_path):
    source = _six_published(tmp_path / "mbm")
    for seed, name in ((0, "train"), (1, "test")):
        assert main(["--mbm", str(source), "--family", "table_pick", "--robot", "panda", "--split", "4",
                     "--seed", str(seed), "--out", str(tmp_path / name)]) == 0
    train, test = load_problem_set(tmp_path / "train"), load_problem_set(tmp_path / "test")
    assert [p.index for p in train.problems] == [1, 2, 3, 4] and [p.index for p in test.problems] == [5, 6]
    with make_checker("panda", backend="fast") as checker:
        for p in test.problems:
            checker.set_scene(p.scene)
            assert len(p.start) == 7 and checker.is_valid(p.start) and checker.is_valid(p.goal)
