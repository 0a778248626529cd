"""World's life cycle and limits: a clear error after close(), no temporary folders left behind, closing
one world leaves what another needs, and joint limits compared within float32 rounding."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import envs.collision.bullet.world
import scenes
from envs import World
from envs.collision.protocol import limit_bounds
from envs.collision.errors import WorldClosedError

REPO = Path(__file__).resolve().parents[1]
Q_HIT = np.radians([0.0, 60.0, 0.0, 0.0, 0.0, 0.0])  # leans into the table scene's table


def _closed_world(robot) -> World:
    with World(robot, scenes.load("table")) as world:
        assert world.is_valid(np.zeros(6))
    return world


@pytest.mark.parametrize(
    "call",
    [
        lambda w: w.is_valid(np.zeros(6)),
        lambda w: w.is_valid(np.full(6, 10.0)),  # outside the limits: still "closed", not False
        lambda w: w.is_valid_unchecked([0.0] * 6),
        lambda w: w.is_valid_batch(np.zeros((2, 6))),
        lambda w: w.motion_valid(np.zeros(6), np.full(6, 0.1)),
        lambda w: w.why_invalid(np.zeros(6)),
        lambda w: w.contacts(np.zeros(6)),
        lambda w: w.clearance(np.zeros(6)),
        lambda w: w.inverse_dynamics(np.zeros(6), np.zeros(6), np.zeros(6)),
        lambda w: w.set_configuration(np.zeros(6)),
        lambda w: w.set_scene("table"),
        lambda w: w.client,
        lambda w: w.start_motors(np.zeros(6)),
        lambda w: w.drive(np.zeros(6), np.zeros(6), np.zeros(6), 1),
    ],
)
def test_a_closed_world_says_it_is_closed(robot, call):
    world = _closed_world(robot)
    with pytest.raises(WorldClosedError, match=r"this World \(robot 'irb140', scene 'table'\) is closed"):
        call(world)
    assert world.closed
    world.close()  # idempotent


def test_closing_one_world_leaves_what_another_world_needs(robot, monkeypatch):
    """Both worlds load the same URDF and unit-mesh files; after one closes, the other still rebuilds
    its simulation from them (forced here) and gives the same answers."""
    scene = scenes.load("table").with_objects([
        scenes.SceneObject("post", "cylinder", (0.05, 0.4), position=(-0.6, 0.6, 0.2)),
        scenes.SceneObject("ball", "sphere", (0.05,), position=(-0.6, -0.6, 0.2)),
    ])
    first, second = World(robot, scene), World(robot, scene)
    try:
        before = [second.is_valid(np.zeros(6)), second.is_valid(Q_HIT)]
        assert before == [True, False]
        first.close()
        monkeypatch.setattr(envs.collision.bullet.world, "_REBUILD_AFTER_SHAPES", 0)  # the next set_scene resets and reloads
        rebuilds = second.rebuilds
        second.set_scene(scene)
        assert second.rebuilds == rebuilds + 1
        assert [second.is_valid(np.zeros(6)), second.is_valid(Q_HIT)] == before
        third = World(robot, scene)  # a new world after a close finds its files too
        assert [third.is_valid(np.zeros(6)), third.is_valid(Q_HIT)] == before
        third.close()
    finally:
        first.close()
        second.close()


_CHILD = """
import os, sys
import scenes
from envs import World
from cellio.tempfiles import temp_folder
scene = scenes.load("table").with_objects([
    scenes.SceneObject("post", "cylinder", (0.05, 0.4), position=(-0.6, 0.6, 0.2)),
    scenes.SceneObject("ball", "sphere", (0.05,), position=(-0.6, -0.6, 0.2)),
])
world = World("irb140", scene)
folder = temp_folder()
print(folder, sorted(os.listdir(folder)))
assert len(os.listdir(folder)) >= 3  # the URDF and both unit meshes were written there
if sys.argv[1] == "close":
    world.close()
"""


@pytest.mark.parametrize("ending", ["close", "no-close"])
def test_a_process_that_built_a_world_leaves_no_cellplan_folder(tmp_path, ending):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=str(REPO))
    run = subprocess.run([sys.executable, "-c", _CHILD, ending], env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    folder = run.stdout.split()[0]
    assert folder.startswith(str(tmp)) and "cellplan-" in folder  # it used the temp directory given
    assert [name for name in os.listdir(tmp) if name.startswith("cellplan")] == []


def test_float32_copies_of_the_limits_are_inside(make_world, robot):
    """Observations and samplers hold joint values in float32: a float32 copy of a limit rounds by up to
    1.2e-7 rad, and must count as the limit itself."""
    world = make_world(None)
    f32_moved = 0
    for i in range(robot.dof):
        for limit in (robot.lower[i], robot.upper[i]):
            exact = np.zeros(6)
            exact[i] = limit
            rounded = exact.astype(np.float32)
            f32_moved += float(rounded[i]) != limit and (float(rounded[i]) > robot.upper[i] or float(rounded[i]) < robot.lower[i])
            assert world.is_valid(rounded) == world.is_valid(exact), (i, limit)
            assert world.is_valid_batch(rounded[None])[0] == world.is_valid(exact)
    assert f32_moved >= 1  # some float32 copies do lie outside the float64 limits (pi rounds up)


def test_the_limit_tolerance_is_float32_rounding_and_no_more(make_world, robot):
    world = make_world(None)
    lo, hi = limit_bounds(robot.lower, robot.upper)
    spacing = 2.0**-23  # float32's relative spacing: 2.4e-7 rad at pi, 4.8e-7 rad at 400 deg
    assert np.all(hi - robot.upper <= spacing * np.abs(robot.upper)) and np.all(robot.lower - lo <= spacing * np.abs(robot.lower))
    assert np.all(hi > robot.upper) and np.all(lo < robot.lower)
    q = np.zeros(6)
    q[0] = robot.upper[0] + 1e-6  # a micro-radian over: outside
    assert not world.is_valid(q)
    assert world.why_invalid(q) == (
        f"joint 1 = {q[0]:.4f} rad (180.0 deg) is outside its limits [{robot.lower[0]:.4f}, {robot.upper[0]:.4f}] rad"
    )


@pytest.mark.parametrize("dynamic", [False, True])
def test_an_env_stepped_after_close_says_the_world_is_closed(dynamic):
    """Before: PyBullet's "Not connected to physics server"."""
    import gymnasium as gym

    env = gym.make("cellplan/IRB140Reach-v0", dynamic=dynamic)
    env.reset(seed=0)
    env.close()
    with pytest.raises(WorldClosedError, match="is closed"):
        env.step(env.action_space.sample())
