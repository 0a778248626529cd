"""The thesis' retiming experiment (planners.thesis, demo.py --thesis): torque limits only, the six-joint
dynamics against the three-link model, and which limit binds with the 6 kg payload."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import scenes
import trajopt
from envs import Robot, World
from planners.thesis import (LIFT, binding_limits, retime_thesis, thesis_path, thesis_query, thesis_summary,
                             torque_activity)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.load("irb140")


@pytest.fixture(scope="module")
def table_runs(robot):
    with World(robot, scenes.load("table")) as world:
        path = thesis_path(world)
        return {m: retime_thesis(world, "table", path, m, grid=1000) for m in ("six-joint", "three-link")}


def test_table_path_is_the_thesis_full_turn(robot, table_runs):
    start, goal = thesis_query(robot)
    path = table_runs["six-joint"].path
    assert np.allclose(path[0], start) and np.allclose(path[-1], goal)
    assert np.ptp(path[:, 1:], axis=0).max() == 0.0  # only joint 1 moves (Figure 5.3)


def test_some_torque_is_maxed_out_at_least_95_percent_of_the_time_on_the_table(robot, table_runs):
    for run in table_runs.values():
        assert run.torque_active >= 0.95
        assert run.longest_gap <= 0.01 * run.duration
        assert run.collision_free
    six = table_runs["six-joint"]
    # torque limits only: joint 1 runs far past its data-sheet speed, which the thesis did not limit either
    assert np.abs(six.samples.qd[:, 0]).max() > 2 * robot.max_velocity[0]
    assert six.trajectory.limits.velocity is None and six.trajectory.limits.acceleration is None
    # the saturated joints are 1 (accelerating, braking) and 2 (carrying the centrifugal load of the turn)
    assert six.active_joints[0] > 0.3 and six.active_joints[1] > 0.3
    assert np.abs(six.samples.tau).max(axis=0)[0] == pytest.approx(robot.max_torque[0], rel=1e-3)


def test_three_link_model_holds_the_wrist_and_matches_on_the_table(table_runs):
    three, six = table_runs["three-link"], table_runs["six-joint"]
    assert three.samples.q.shape[1] == 3 and np.ptp(three.path[:, 3:], axis=0).max() == 0.0
    # the wrist does not move on the full turn, so the two models agree
    assert three.duration == pytest.approx(six.duration, rel=1e-3)


def test_torque_activity_measures_share_and_longest_gap():
    t = np.arange(0.0, 1.0001, 0.1)
    tau = np.zeros((len(t), 2))
    tau[:3, 0] = 10.0  # at the upper limit for 0.0-0.2 s
    tau[7:, 1] = -5.0  # at the lower limit from 0.7 s on
    samples = trajopt.Samples(t=t, q=np.zeros_like(tau), qd=np.zeros_like(tau), qdd=np.zeros_like(tau), tau=tau)
    share, gap, per_joint = torque_activity(samples, trajopt.Limits(torque=[10.0, 5.0]))
    assert share == pytest.approx(7 / 11) and gap == pytest.approx(0.5)  # from 0.2 s to 0.7 s
    assert per_joint == pytest.approx([3 / 11, 4 / 11])


@pytest.mark.slow
def test_clouded_path_retimed_and_compared(robot, table_runs):
    with World(robot, scenes.load("clouded")) as world:
        path = thesis_path(world, seed=1, time_limit=120.0)
        runs = {m: retime_thesis(world, "clouded", path, m, grid=1000) for m in ("six-joint", "three-link")}
    six = runs["six-joint"]
    assert six.collision_free and six.torque_active >= 0.95
    assert np.ptp(path[:, 1:3], axis=0).min() > 0.1  # the path leaves the plane of the full turn
    summary = thesis_summary({"table": table_runs, "clouded": runs})
    c = summary["clouded_slower"]["six-joint"]
    assert c["slower"] == (six.duration > table_runs["six-joint"].duration)
    assert c["ratio"] == pytest.approx(six.duration / table_runs["six-joint"].duration)


def test_torque_binds_only_with_the_payload_on_the_stretched_lift(robot):
    lift = np.linspace(LIFT[0], LIFT[1], 20)
    empty = binding_limits(robot, lift, "benchmark", payload=0.0)
    loaded = binding_limits(robot, lift, "benchmark", payload=6.0)
    assert empty["active_share"]["torque"] == 0.0
    assert loaded["active_share"]["torque"] > 0.2
    assert loaded["duration_s"] > empty["duration_s"]
    assert max(loaded["peak_torque_over_limit"]) <= 1.01


def test_retime_py_payload_is_the_payload_tables(tmp_path):
    # hostile report (c) 9: retime.py --payload put the load 0.10 m past the flange where the README's
    # table (binding_limits, 0.08 m) did: the lift took 1.068 s against the table's 0.985 s
    lift = np.linspace(LIFT[0], LIFT[1], 20)
    path = tmp_path / "lift.csv"
    path.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(",".join(repr(float(v)) for v in q) + "\n" for q in lift))
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "retime.py"), str(path), "--scene", "benchmark",
                          "--payload", "6", "--out", str(tmp_path / "t.csv"), "--quiet"],
                         capture_output=True, text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert run.returncode == 0, run.stderr
    table = binding_limits(Robot.load(), lift, "benchmark", payload=6.0)
    assert f"duration {table['duration_s']:.3f} s" in run.stdout
    assert trajopt.load_csv(tmp_path / "t.csv").t[-1] == pytest.approx(table["duration_s"], abs=2e-3)


@pytest.mark.slow
def test_demo_thesis_mode_writes_figures_and_summary(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run([sys.executable, str(ROOT / "scripts" / "demo.py"), "--thesis", "--out", str(tmp_path)],
                            capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr
    out = tmp_path / "thesis"
    figures = sorted(p.name for p in out.glob("fig5_*.png"))
    assert sorted(int(name.split("_")[1]) for name in figures) == [3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16]
    summary = json.loads((out / "summary.json").read_text())
    assert {(r["scene"], r["model"]) for r in summary["runs"]} == {
        (s, m) for s in ("table", "clouded") for m in ("six-joint", "three-link")}
    table = next(r for r in summary["runs"] if r["scene"] == "table" and r["model"] == "six-joint")
    assert table["torque_active_share"] >= 0.95
    assert set(summary["clouded_slower"]) == {"six-joint", "three-link"}
    assert {(r["path"], r["payload_kg"]) for r in summary["binding"]} == {
        (p, m) for p in ("demo", "lift") for m in (0.0, 6.0)}
    assert "torque active" in (out / "summary.txt").read_text()
    # the jerk figure: the six-joint path again with a jerk limit, which it meets when sampled at 1 kHz
    assert sorted(p.name for p in out.glob("jerk_*.png")) == ["jerk_clouded.png", "jerk_table.png"]
    for r in summary["jerk_limited"]:
        assert r["worst_jerk_ratio"] <= 1.005 and r["worst_torque_ratio"] <= 1.005
        assert r["duration_s"] > r["torque_only_duration_s"]
