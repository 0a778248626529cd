"""A robot read from a URDF in both collision backends: mesh links (the fast backend's convex hulls
against PyBullet's), the shipped Panda in a published MotionBenchMaker scene, published problems
planned and re-checked densely by PyBullet, pybullet_data's KUKA iiwa with no code of its own, and
scripts/bench_mbm.py end to end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import planners
import scenes
from envs import Robot
from envs.collision.bullet.world import World
from envs.collision.fast import FastChecker
from planners.mbm_bench import path_accepted
from planners.mbm_problems import MbmError, read_folder
from scenes import Scene, SceneObject
from test_urdf_robot import toy  # noqa: F401 (the fixture; pytest puts tests/ on sys.path)

ROOT = Path(__file__).resolve().parents[1]
MBM = ROOT / "tests" / "data" / "mbm_panda"


def _box(name: str, position, size) -> SceneObject:
    return SceneObject(name=name, type="box", size=tuple(size), position=tuple(position))


def test_mesh_links_agree_with_pybullet(toy):  # noqa: F811
    robot = Robot.load(toy / "toy.urdf", srdf=toy / "toy.srdf", hold={"grip": 0.4})
    scene = Scene("boxes", (_box("a", (0.25, 0.0, 0.3), (0.1, 0.3, 0.1)), _box("b", (-0.1, 0.25, 0.25), (0.1, 0.1, 0.4))))
    rng = np.random.default_rng(2)
    Q = rng.uniform(robot.lower, robot.upper, size=(600, robot.dof))
    with World(robot, scene) as world, FastChecker(robot, scene) as fast:
        a, b = fast.is_valid_batch(Q), world.is_valid_batch(Q)
        assert 0.2 < b.mean() < 0.95  # both outcomes occur
        # The fast backend checks the mesh hull exactly, PyBullet sweeps it by its 1 mm margin: where
        # only the fast backend says valid, PyBullet's contact is within that margin (2 mm: two meshes).
        for q in Q[a & ~b]:
            assert min(c.distance for c in world.contacts(q)) > -0.00201
        assert np.mean(a == b) > 0.99
        # The mesh cube on l3 (5 x 10 x 10 cm) pushed into box "a" and pulled out of it along the slide.
        hits = [fast.why_invalid(q) for q in Q[~a]]
        assert any("l2b" in h or "l3" in h for h in hits if h)


def test_panda_in_a_published_scene_differs_from_pybullet_only_within_its_margin():
    robot = Robot.load("panda")
    scene = scenes.load(str(MBM / "box_panda" / "scene0001.yaml"))
    rng = np.random.default_rng(4)
    Q = rng.uniform(robot.lower, robot.upper, size=(1500, 7))
    with World(robot, scene) as world, FastChecker(robot, scene) as fast:
        a, b = fast.is_valid_batch(Q), world.is_valid_batch(Q)
        assert 0.3 < b.mean() < 0.95
        for q in Q[a & ~b]:  # only within PyBullet's 1 mm mesh margins (the exact hulls do not touch)
            assert min(c.distance for c in world.contacts(q)) > -0.00201
    assert np.sum(~a & b) <= 3  # fast alone invalid: grazing contacts only


def test_published_problems_load_and_plan_with_paths_pybullet_accepts():
    robot = Robot.load("panda")
    problems = read_folder(MBM, robot)
    assert sorted(p.family for p in problems) == sorted(
        ["bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "table_pick", "table_under_pick"])
    fast = FastChecker(robot, problems[0].scene)
    with World(robot, problems[0].scene) as world:
        for k, problem in enumerate(problems[3:]):  # box, table_pick, table_under_pick
            fast.set_scene(problem.scene)
            world.set_scene(problem.scene)
            assert world.is_valid(problem.start) and world.is_valid(problem.goal)
            result = planners.plan(fast, problem.start, problem.goal, time_limit=2.0, seed=k)
            assert result.solved, problem.request
            np.testing.assert_allclose(result.path[[0, -1]], [problem.start, problem.goal], atol=1e-9)
            assert path_accepted(world, result.path)


def test_request_that_misses_a_joint_names_it(tmp_path):
    robot = Robot.load("panda")
    folder = tmp_path / "box_panda"
    folder.mkdir()
    text = (MBM / "box_panda" / "request0001.yaml").read_text().replace("joint_name: panda_joint3", "joint_name: nothing")
    (folder / "request0001.yaml").write_text(text)
    (folder / "scene0001.yaml").write_text((MBM / "box_panda" / "scene0001.yaml").read_text())
    with pytest.raises(MbmError, match="panda_joint3"):
        read_folder(tmp_path, robot)
    with pytest.raises(MbmError, match="no requestNNNN"):
        read_folder(ROOT / "scenes", robot)


def test_the_shipped_published_archive_reads_family_by_family(tmp_path):
    robot = Robot.load("panda")
    problems = read_folder("published", robot, limit=2)
    assert len(problems) == 12 and [p.index for p in problems[:2]] == [1, 2]
    assert problems[0].start.shape == (7,) and len(problems[0].scene.objects) > 3
    broken = tmp_path / "broken.tar.bz2"
    broken.write_bytes(b"not an archive")
    with pytest.raises(MbmError, match="cannot unpack"):
        read_folder(broken, robot)


def test_kuka_iiwa_from_pybullet_data_loads_and_plans():
    import pybullet_data

    robot = Robot.load(os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf"))
    assert robot.dof == 7 and all(s.kind == "mesh" for link in robot.links for s in link.shapes)
    scene = scenes.load(str(MBM / "table_pick_panda" / "scene0001.yaml"))
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, size=(400, 7))
    with World(robot, scene) as world, FastChecker(robot, scene) as fast:
        a, b = fast.is_valid_batch(Q), world.is_valid_batch(Q)
        for q in Q[a & ~b]:  # only within PyBullet's mesh margins
            assert min(c.distance for c in world.contacts(q)) > -0.00201
    # Planned 2 mm clear of contact, so that PyBullet, sweeping each mesh by 1 mm, accepts the path.
    with World(robot, scene) as world, FastChecker(robot, scene, margin=0.002) as fast:
        start, goal = Q[a & b & fast.is_valid_batch(Q)][:2]
        result = planners.plan(fast, start, goal, time_limit=2.0, seed=1)
        assert result.solved and path_accepted(world, result.path)


@pytest.mark.slow
def test_bench_mbm_script_writes_the_table_and_json(tmp_path):
    out = tmp_path / "mbm.json"
    run = subprocess.run([sys.executable, "scripts/bench_mbm.py", "--mbm", str(MBM), "--limit", "1", "--time", "1",
                          "--kernel-configs", "600", "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    total = data["summary"]["all"]
    assert total["total"] == 6 and total["valid"] == 6 and total["bullet_accepts"] == total["solved"] >= 5
    assert "solved/valid/total" in run.stdout and "bookshelf_thin" in run.stdout
    call, planning = total["call_time"], total["planning_time"]  # the whole plan() call beside planning alone
    assert call["median"] >= planning["median"] > 0 and call["p95"] >= call["median"]
    assert "VAMP (published" in run.stdout and "planning + simplification median 0.099 ms" in run.stdout
    bad = subprocess.run([sys.executable, "scripts/bench_mbm.py", "--mbm", str(tmp_path / "none")], cwd=ROOT,
                         capture_output=True, text=True)
    assert bad.returncode == 1 and "no such folder" in bad.stderr and "Traceback" not in bad.stderr


FIXED_TO_ROOT = """<?xml version="1.0"?>
<robot name="pedestal">
  <link name="world"/>
  <link name="pedestal"><collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0.15 0 0.2"/><geometry><box size="0.3 0.05 0.05"/></geometry></collision></link>
  <joint name="bolted" type="fixed"><parent link="world"/><child link="pedestal"/><origin xyz="0.5 0 0"/></joint>
  <joint name="turn" type="revolute"><parent link="pedestal"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""


def test_links_fixed_to_the_root_are_the_base_in_both_backends(tmp_path):
    (tmp_path / "pedestal.urdf").write_text(FIXED_TO_ROOT)
    robot = Robot.load(tmp_path / "pedestal.urdf")
    np.testing.assert_allclose(robot.frames(robot.home, ["pedestal"])[0, :3, 3], [0.5, 0.0, 0.0])
    touching = Scene("s", (_box("b", (0.55, 0.0, 0.0), (0.1, 0.1, 0.1)),))
    for backend in (World, FastChecker):
        with pytest.raises(ValueError, match="intersects the robot's base"):
            backend(robot, touching)
    beside = Scene("s", (_box("b", (0.5, 0.3, 0.2), (0.1, 0.1, 0.1)),))
    Q = np.linspace(-3, 3, 301)[:, None]
    with World(robot, beside) as world, FastChecker(robot, beside) as fast:
        valid = world.is_valid_batch(Q)
        assert 0.5 < valid.mean() < 1.0  # the arm sweeps through the box
        np.testing.assert_array_equal(fast.is_valid_batch(Q), valid)
