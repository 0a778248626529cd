"""Training on a MotionBenchMaker-style problem set and comparing on a held-out one (scripts end to end)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from envs import Robot, World
from learning.dataset import iter_problems, load_dataset
from learning.problem_set_learning import SET_GRID, labelling_report, make_set_dataset, merge_datasets
from planners.ompl_setup import DEFAULT_RESOLUTION
from planners.problem_files import load_problem_set, write_problem_set
from planners.problem_sets import ProblemSpec, generate

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    """A training set (seed 0) and a test set (seed 1) of the tall bookshelf, from one can to another,
    6 problems each."""
    folder = tmp_path_factory.mktemp("sets")
    robot = Robot.load()
    spec = ProblemSpec.for_family("bookshelf_tall", start="queries")
    with World(robot) as world:
        for name, seed in (("train", 0), ("test", 1)):
            problems, skipped = generate(spec, robot, world, 6, seed)
            write_problem_set(folder / name, problems, skipped, spec, seed, 6, robot.name)
    return folder


def test_a_labelled_problem_set_is_a_dataset_of_collision_free_paths(sets, tmp_path):
    problem_set = load_problem_set(sets / "train")
    robot = Robot.load()
    with World(robot) as world:
        make_set_dataset(problem_set, tmp_path / "ds", world, count=5, progress=False)
        dataset = load_dataset(tmp_path / "ds")
        assert dataset.manifest["config"]["family"] == "bookshelf_tall"
        assert dataset.manifest["train_scene_seeds"] == [0, problem_set.problems[4].index + 1]
        assert dataset.occupancy.shape[1] == SET_GRID.size and dataset.occupancy.sum() > 0
        # only the problems whose straight segment is blocked are labelled (and RRTConnect solves them)
        records = list(iter_problems(tmp_path / "ds"))
        for record, problem in zip(records, problem_set.problems):
            world.set_scene(problem.scene)
            free = world.motion_valid(problem.start, problem.goal, DEFAULT_RESOLUTION / np.sqrt(6))
            assert bool(record["found"]) == (not free)
            assert bool(record["solved"]) == bool(record["found"])
        labelled = [p for r, p in zip(records, problem_set.problems) if r["solved"]]
        assert len(labelled) >= 1 and len(dataset.starts) == len(labelled)
        # what could not be labelled is counted (none here), and the report says so
        assert dataset.manifest["unlabelled"] == {"count": 0, "blocked": len(labelled), "indices": [], "files": []}
        assert labelling_report(tmp_path / "ds").startswith(f"labelled {len(labelled)} of {len(labelled)} blocked")
        # two datasets side by side (several families' training data): every state keeps its own problem
        both = merge_datasets([dataset, dataset])
        assert len(both.starts) == 2 * len(dataset.starts) and both.manifest["config"]["family"].count("+") == 1
        np.testing.assert_array_equal(both.starts[both.owner], np.vstack([dataset.starts[dataset.owner]] * 2))
        for start, problem in zip(dataset.starts, labelled):
            np.testing.assert_allclose(start, problem.start)
        for k in np.unique(dataset.owner):  # owner k: the k-th labelled problem
            world.set_scene(labelled[k].scene)
            path = dataset.states[dataset.owner == k]
            assert all(world.motion_valid(a, b) for a, b in zip(path[:-1], path[1:]))


@pytest.mark.slow
def test_train_on_one_set_and_compare_on_a_held_out_one(sets, tmp_path):
    train = _script("train_sampler.py", "--problem-set", str(sets / "train"), "--problems", "6", "--epochs", "2",
                    "--out", str(tmp_path / "model"))
    assert train.returncode == 0, train.stderr
    out = tmp_path / "cmp.json"
    run = _script("compare.py", "--problem-set", str(sets / "test"), "--sampler", str(tmp_path / "model" / "sampler.pt"),
                  "--problems", "3", "--time", "2", "--json", str(out))
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    methods = [r["method"] for r in data["rows"]]
    assert methods == ["RRTConnect", "BITstar", "PRM", "CVAE-PRM", "uniform+RRTConnect", "CVAE+RRTConnect"]
    if data["blocked_rows"]:
        assert len(data["blocked_problems"]) == data["blocked_rows"][0]["problems"]
    assert data["problem_set"]["seed"] == 1 and data["settings"]["problems"] == 3
    for row in data["rows"]:
        assert len(row["outcomes"]) == 3 and [o["problem"] for o in row["outcomes"]] == [0, 1, 2]
    assert "CVAE-PRM" in run.stdout and "RRTConnect" in run.stdout
    # the training set itself is refused as a test set
    again = _script("compare.py", "--problem-set", str(sets / "train"), "--sampler", str(tmp_path / "model" / "sampler.pt"),
                    "--problems", "3", "--json", str(tmp_path / "x.json"))
    assert again.returncode == 1 and "overlap" in again.stderr and "Traceback" not in again.stderr
    assert not (tmp_path / "x.json").exists()


def test_compare_without_a_sampler_runs_the_classical_planners_only(sets, tmp_path):
    out = tmp_path / "c.json"
    run = _script("compare.py", "--problem-set", str(sets / "test"), "--problems", "2", "--time", "2", "--json", str(out))
    assert run.returncode == 0, run.stderr
    rows = json.loads(out.read_text())["rows"]
    assert [r["method"] for r in rows] == ["RRTConnect", "BITstar", "PRM"]
    assert all(r["problems"] == 2 for r in rows)


def test_a_folder_that_is_not_a_problem_set_is_one_sentence(tmp_path):
    run = _script("compare.py", "--problem-set", str(tmp_path), "--json", str(tmp_path / "c.json"))
    assert run.returncode == 1 and "not a problem set (no manifest.json)" in run.stderr and "Traceback" not in run.stderr
    run = _script("train_sampler.py", "--problem-set", str(tmp_path), "--problems", "3", "--out", str(tmp_path / "m"))
    assert run.returncode == 1 and "not a problem set" in run.stderr


@pytest.mark.slow
def test_object_pose_features_travel_from_dataset_to_model_file(sets, tmp_path):
    from learning.cvae import LearnedSampler, train
    from learning.encoding import POSE_FEATURES, object_pose_features

    problem_set = load_problem_set(sets / "train")
    robot = Robot.load()
    with World(robot) as world:
        make_set_dataset(problem_set, tmp_path / "ds", world, count=3, object_poses=True, progress=False)
    dataset = load_dataset(tmp_path / "ds")
    names = dataset.manifest["config"]["object_names"]
    assert "Can1" in names and "floor" not in names and "pedestal" not in names
    assert dataset.occupancy.shape[1] == SET_GRID.size + POSE_FEATURES * len(names)
    first = next(k for k, r in enumerate(iter_problems(tmp_path / "ds")) if r["solved"])  # the dataset's row 0
    scene = problem_set.problems[first].scene
    features = object_pose_features(scene, names)
    can = scene["Can1"]
    k = names.index("Can1")
    np.testing.assert_allclose(features[POSE_FEATURES * k:POSE_FEATURES * k + 3], can.position, atol=1e-6)
    np.testing.assert_allclose(dataset.occupancy[0, SET_GRID.size:], features, atol=1e-6)
    sampler = train(dataset, robot, epochs=1, seed=0, progress=False).sampler
    sampler.save(tmp_path / "m.pt")
    again = LearnedSampler.load(tmp_path / "m.pt", robot)
    assert again.object_names == tuple(names)
    np.testing.assert_allclose(again.encode(scene), dataset.occupancy[0], atol=1e-6)
    q = again.sample(16, problem_set.problems[first].start, problem_set.problems[first].goal, scene)
    assert q.shape == (16, 6) and np.all(q > robot.lower) and np.all(q < robot.upper)


def test_a_held_out_family_must_be_one_the_models_never_saw():
    from types import SimpleNamespace

    from learning.problem_set_learning import check_unseen_family

    trained = SimpleNamespace(family="bookshelf_tall+box")
    check_unseen_family(trained, SimpleNamespace(family="table_under_pick"))  # unseen: fine
    with pytest.raises(ValueError, match="trained on family 'box'"):
        check_unseen_family(trained, SimpleNamespace(family="box"), "experience library")
