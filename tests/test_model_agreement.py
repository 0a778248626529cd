"""Two collision models of one robot compared on published MotionBenchMaker problems
(planners.model_agreement, `cellplan compare-models`): a model against itself disagrees nowhere, the
Panda's meshes against VAMP's spheres are counted consistently, and mismatched robots are refused."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from envs import Robot
from planners import model_agreement
from planners.mbm_problems import read_folder

ROOT = Path(__file__).resolve().parents[1]
MBM = ROOT / "tests" / "data" / "mbm_panda"


def test_dense_states_keep_every_joint_step_within_the_resolution():
    path = np.array([[0.0, 0.0], [0.1, -0.02], [0.1, 0.3]])
    states = model_agreement.dense_states(path)
    assert np.array_equal(states[0], path[0]) and np.array_equal(states[-1], path[-1])
    assert np.abs(np.diff(states, axis=0)).max() <= math.radians(0.2) + 1e-12
    assert any(np.allclose(s, path[1]) for s in states)  # the waypoints themselves are checked


def test_a_model_against_itself_disagrees_nowhere_and_accepts_its_own_paths():
    panda = Robot.load("panda")
    problems = [p for p in read_folder(MBM, panda) if p.family in ("table_pick", "box")]
    summary = model_agreement.summarise(model_agreement.run(problems, panda, panda, configs=40, seed=3))["all"]
    assert summary["problems"] == 2 and summary["uniform_configs"] == 80
    assert summary["ends_first_only"] == summary["ends_second_only"] == 0
    assert summary["uniform_first_only"] == summary["uniform_second_only"] == 0
    assert summary["first_paths_solved"] == summary["second_paths_solved"] >= 1
    assert summary["first_paths_rejected"] == summary["second_paths_rejected"] == 0


def test_meshes_against_spheres_are_counted_per_configuration():
    panda, spheres = Robot.load("panda"), Robot.load("panda_spheres")
    problems = [p for p in read_folder(MBM, panda) if p.family == "table_pick"]
    (record,) = model_agreement.run(problems, panda, spheres, configs=60, seed=1)
    u = record["uniform"]
    assert u["both_valid"] + u["first_only"] + u["second_only"] <= 60
    assert 0 <= u["first_only_self"] <= u["first_only"] and 0 <= u["second_only_self"] <= u["second_only"]
    for name in ("first_path", "second_path"):
        if record[name]["solved"]:
            assert record[name]["other_accepts"] == (record[name]["other_invalid"] == 0)


def test_compare_models_refuses_two_different_robots_in_one_sentence(tmp_path, capsys):
    from cellplan.cli import main

    status = main(["compare-models", "--mbm", str(MBM), "--robot", "irb140", "--versus", "panda",
                   "--out", str(tmp_path / "m.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and len(err) == 1 and "not two models of one robot" in err[0]
    assert not (tmp_path / "m.json").exists()
