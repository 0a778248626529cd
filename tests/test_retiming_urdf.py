"""Retiming a URDF robot's path (planners.retiming, cellplan retime --robot panda): velocity and effort
limits from the URDF, acceleration limits from the robot.toml shipped beside it (Franka's published
figures), torques from Pinocchio's inverse dynamics; the sampled trajectory meets every limit."""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import scenes
from envs import Robot
from envs.collision.factory import make_checker
from planners.io import write_path_csv
from planners.retiming import retime_path

PANDA = Path(__file__).resolve().parents[1] / "envs" / "robot" / "data" / "panda"
STATES = np.array([[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
                   [0.6, -0.3, 0.3, -1.9, 0.4, 1.9, 0.2],
                   [1.2, 0.2, -0.2, -1.2, -0.5, 2.4, -0.6]])


@pytest.fixture(scope="module")
def panda() -> Robot:
    return Robot.load("panda")


def test_the_pandas_limits_come_from_its_urdf_and_robot_file(panda):
    joints = {j.get("name"): j.find("limit") for j in ET.parse(PANDA / "panda.urdf").getroot().iter("joint")}
    assert np.array_equal(panda.max_velocity, [float(joints[n].get("velocity")) for n in panda.joint_names])
    assert np.array_equal(panda.max_torque, [float(joints[n].get("effort")) for n in panda.joint_names])
    toml = tomllib.loads((PANDA / "robot.toml").read_text())
    assert np.array_equal(panda.max_acceleration, toml["max_acceleration"])


def within(values: np.ndarray, bound: np.ndarray, tolerance: float = 0.005) -> float:
    """The worst |value| / bound over the samples; asserted at most 1 + tolerance."""
    worst = float(np.max(np.abs(values) / bound))
    assert worst <= 1.0 + tolerance, worst
    return worst


def test_a_panda_path_retimed_meets_its_sampled_limits(panda):
    with make_checker(panda, scenes.Scene("empty", ()), backend="fast") as checker:
        result = retime_path(checker, STATES)
    s = result.samples
    assert result.collision_free is True
    assert np.allclose(s.q[0], STATES[0]) and np.allclose(s.q[-1], STATES[-1], atol=1e-9)
    assert np.all(panda.within_limits(s.q))
    worst = [within(s.qd, panda.max_velocity), within(s.qdd, panda.max_acceleration),
             within(panda.inverse_dynamics(s.q, s.qd, s.qdd), panda.max_torque)]
    assert max(worst[:2]) > 0.99  # time-optimal: some limit is reached
    assert 0.2 < s.t[-1] < 5.0


def test_cellplan_retime_robot_panda_writes_seven_joint_columns(panda, tmp_path):
    from cellplan.cli import run

    write_path_csv(str(tmp_path / "p.csv"), STATES)
    out = tmp_path / "traj.csv"
    assert run("retime", [str(tmp_path / "p.csv"), "--robot", "panda", "--out", str(out), "--quiet"]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t"] + [f"{k}{j}" for k in ("q", "qd", "qdd", "tau") for j in range(1, 8)]
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    within(data[:, 8:15], panda.max_velocity)
    within(data[:, 15:22], panda.max_acceleration)
    within(data[:, 22:29], panda.max_torque)


@pytest.fixture(scope="module")
def panda_trajectory(panda, tmp_path_factory) -> Path:
    """The retimed three-state Panda path as a trajectory CSV (samples every 1 ms)."""
    out = tmp_path_factory.mktemp("panda") / "traj.csv"
    retime_path(panda, STATES).samples.save_csv(str(out))
    return out


def test_ros_export_of_a_panda_trajectory_has_the_urdfs_joint_names(panda, panda_trajectory, tmp_path, capsys):
    import yaml
    from cellplan.cli import run

    out = tmp_path / "traj.yaml"
    assert run("export", [str(panda_trajectory), "--robot", "panda", "--ros", str(out)]) == 0
    msg = yaml.safe_load(out.read_text())
    assert msg["joint_names"] == [f"panda_joint{j}" for j in range(1, 8)]
    points = msg["points"]
    assert np.allclose(points[0]["positions"], STATES[0]) and np.allclose(points[-1]["positions"], STATES[-1], atol=1e-9)
    assert all(len(p["positions"]) == len(p["velocities"]) == 7 for p in points)


def test_rapid_export_refuses_the_panda_in_one_sentence(panda_trajectory, tmp_path, capsys):
    from cellplan.cli import run

    mod, yml = tmp_path / "traj.mod", tmp_path / "traj.yaml"
    assert run("export", [str(panda_trajectory), "--robot", "panda", "--rapid", str(mod), "--ros", str(yml)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "robot 'panda' (Franka Emika Panda) is not an ABB arm" in err
    assert not mod.exists() and not yml.exists()
