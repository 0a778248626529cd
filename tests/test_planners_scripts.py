"""scripts/plan.py and scripts/benchmark.py as a user runs them."""

from __future__ import annotations

import json
import math
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

import scenes
from envs import World
from planners.io import read_path_csv

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "scripts" / "plan.py"
BENCH = ROOT / "scripts" / "benchmark.py"


def run(script, *args, cwd):
    return subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


@pytest.fixture
def query(tmp_path):
    (tmp_path / "start").write_text(f"{-math.pi!r} 0 0 0 0 0\n")
    (tmp_path / "goal").write_text(f"{math.pi!r}, 0, 0, 0, 0, 0\n")
    return tmp_path


def test_plan_script_writes_a_valid_path(query):
    out = run(PLAN, "--scene", "benchmark", "--start", "start", "--goal", "goal", "--seed", "1",
              "--out", "validPath.csv", cwd=query)
    assert out.returncode == 0, out.stderr
    assert "Exact solution" in out.stdout and "wrote validPath.csv" in out.stdout
    P = read_path_csv(query / "validPath.csv", n=6)
    assert len(P) >= 20 and P[0, 0] == -math.pi and P[-1, 0] == math.pi
    with World("irb140", scenes.load("benchmark")) as world:
        assert all(world.motion_valid(a, b, math.radians(0.2)) for a, b in zip(P[:-1], P[1:]))
    assert "leak" not in out.stderr
    assert "re-checked at 0.2 deg by fast" in out.stdout  # the fast backend's own dense re-check


@pytest.mark.parametrize(
    "start_text, expect",
    [
        ("0 0 zero 0 0 0\n", "start, line 1: 'zero' is not a number"),
        ("0 1.9 -2.5 0 0 0\n", "start configuration is invalid: collision: link_4 touches crate"),
    ],
)
def test_plan_script_bad_input_is_one_line_and_writes_nothing(query, start_text, expect):
    (query / "start").write_text(start_text)
    out = run(PLAN, "--scene", "benchmark", "--start", "start", "--goal", "goal", "--out", "validPath.csv",
              cwd=query)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], out.stderr
    assert "Traceback" not in out.stderr
    assert not (query / "validPath.csv").exists()
    assert sorted(os.listdir(query)) == ["goal", "start"]


def test_plan_script_goal_pose(query):
    out = run(PLAN, "--scene", "benchmark", "--start", "start", "--goal-pose", "0.45", "0.3", "0.7", "0", "90", "0",
              "--degrees", "--out", "pose.csv", "--seed", "2", cwd=query)
    # --degrees applies to the start file too: -3.14 deg is a valid start
    assert out.returncode == 0, out.stderr
    assert len(read_path_csv(query / "pose.csv")) >= 20


WALLED = """
name = "walled"
unit = "m"
[[object]]
name = "floor"
type = "box"
role = "floor"
size = [4.0, 4.0, 0.05]
position = [0.0, 0.0, -0.025]
[[object]]
name = "wall_high"
type = "box"
role = "wall"
size = [1.85, 0.02, 1.81]
position = [1.075, 0.0, 1.095]
[[object]]
name = "wall_low"
type = "box"
role = "wall"
size = [1.8, 0.02, 0.19]
position = [1.1, 0.0, 0.095]
"""


def test_plan_script_no_exact_solution_exits_1_and_writes_nothing(query):
    (query / "walled.toml").write_text(WALLED)  # link 1 hits the wall for q1 in [-90, 90] deg
    (query / "start").write_text("-135 0 0 0 0 0")
    (query / "goal").write_text("135 0 0 0 0 0")
    out = run(PLAN, "--scene", "walled.toml", "--start", "start", "--goal", "goal", "--degrees", "--time", "0.5",
              "--planner", "KPIECE1", "--out", "none.csv", cwd=query)
    assert out.returncode == 1
    assert "Approximate solution" in out.stdout
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "no exact solution" in lines[0] and "Traceback" not in out.stderr
    assert not (query / "none.csv").exists()


def test_benchmark_script_writes_log_db_json_png(query):
    out = run(BENCH, "--scene", "benchmark", "--start", "start", "--goal", "goal", "--planners",
              "RRTConnect,KPIECE1,LazyRRT", "--runs", "2", "--time", "1", "--out", "bench", "--quiet", cwd=query)
    assert out.returncode == 0, out.stderr
    folder = query / "bench"
    for suffix in (".log", ".db", ".json", "_times.png"):
        assert (folder / f"cellplan{suffix}").stat().st_size > 0
    assert "Table 4.1" in out.stdout and "Table 3.3" in out.stdout
    assert "LazyRRT" in out.stdout and "not exposed" in out.stdout
    data = json.loads((folder / "cellplan.json").read_text())
    assert len(data["runs"]["ompl"]["RRTConnect"]) == 2 and len(data["runs"]["own"]["KPIECE1"]) == 2
    assert data["summary"]["RRTConnect"]["own"]["checks_mean"] > 0
    assert (folder / "cellplan.log").read_text().startswith("OMPL version 2.0.1")
    with sqlite3.connect(folder / "cellplan.db") as db:  # Planner Arena's database
        names = {r[0] for r in db.execute("select name from plannerConfigs")}
        assert names == {"geometric_RRTConnect", "geometric_KPIECE1"}
        assert db.execute("select count(*) from runs").fetchone()[0] == 4
    assert (folder / "cellplan_times.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "leak" not in out.stderr


def test_benchmark_script_times_the_whole_call_and_re_checks_with_pybullet(query):
    out = run(BENCH, "--scene", "benchmark", "--start", "start", "--goal", "goal", "--planners", "RRTConnect",
              "--runs", "3", "--time", "5", "--checker", "fast", "--no-ompl", "--out", "whole", "--quiet", cwd=query)
    assert out.returncode == 0, out.stderr
    assert "The whole call" in out.stdout and "re-checked by bullet at 0.2 deg" in out.stdout
    data = json.loads((query / "whole" / "cellplan.json").read_text())
    own = data["summary"]["RRTConnect"]["own"]
    assert data["config"]["checker"] == "fast" and data["config"]["verifier"] == "fast"
    assert data["config"]["recheck"] == "bullet" and own["rechecked"] == own["recheck_accepted"] == 3
    assert own["call_median"] > own["time_median"] > 0
    assert all(r["verifier"] == "fast" and r["call_time"] > r["planning_time"] for r in data["runs"]["own"]["RRTConnect"])
