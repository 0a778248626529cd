"""World.set_scene as the env uses it at every reset: the robot is kept and obstacle bodies are swapped;
validity must be exactly what a freshly built world says, and memory must stay bounded."""

from __future__ import annotations

import numpy as np
import pytest

import envs.collision.bullet.world as world_module
import scenes
from envs import World


def _scenes():
    out = [scenes.random_scene(f, s) for s in range(3) for f in scenes.families()]
    return out + [scenes.load(n) for n in ("benchmark", "clouded", "airbox")]


def _answers(world: World, qs: np.ndarray):
    return [world.is_valid(q) for q in qs], [round(world.clearance(q), 9) for q in qs[:5]]


def test_a_reused_world_answers_as_a_fresh_one(robot, rng):
    qs = rng.uniform(robot.lower, robot.upper, (150, 6))
    reused = World(robot, "table")
    try:
        for scene in _scenes():
            reused.set_scene(scene)
            with World(robot, scene) as fresh:
                assert _answers(reused, qs) == _answers(fresh, qs), scene.name
                q = qs[~np.array([fresh.is_valid(q) for q in qs])][0]
                assert reused.why_invalid(q) == fresh.why_invalid(q)
    finally:
        reused.close()


def test_set_scene_puts_the_robot_home_with_motors_off(robot):
    import pybullet as p

    with World(robot, "table") as world:
        world.set_configuration(np.full(6, 0.3))
        world.set_scene("benchmark")
        states = p.getJointStates(world.robot_id, list(range(6)), physicsClientId=world.client)
        assert [s[0] for s in states] == [0.0] * 6
        assert world.scene.name == "benchmark"
        assert p.getNumBodies(physicsClientId=world.client) == 1 + len(world.scene.objects)


def test_the_simulation_is_rebuilt_after_enough_shapes_and_answers_stay_the_same(robot, rng, monkeypatch):
    monkeypatch.setattr(world_module, "_REBUILD_AFTER_SHAPES", 25)
    qs = rng.uniform(robot.lower, robot.upper, (100, 6))
    with World(robot, "benchmark") as world:
        rebuilds = world.rebuilds
        for seed in range(8):
            world.set_scene(scenes.random_scene("conveyor", seed))
        assert world.rebuilds > rebuilds
        world.set_scene("benchmark")
        with World(robot, "benchmark") as fresh:
            assert _answers(world, qs) == _answers(fresh, qs)


def test_an_object_in_the_base_is_still_refused_and_the_world_recovers(robot):
    from scenes import Scene, SceneObject

    bad = Scene("bad", (scenes.floor(), SceneObject("block", "box", (0.3, 0.3, 0.3), (0.0, 0.0, 0.2))))
    with World(robot, "table") as world:
        with pytest.raises(ValueError, match="intersects the robot's base"):
            world.set_scene(bad)
        world.set_scene("table")
        assert world.is_valid(np.zeros(6))


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096 / 2**20


@pytest.mark.slow
def test_memory_stays_bounded_over_many_random_scenes(robot):
    pool = [scenes.random_scene(f, s) for s in range(20) for f in scenes.families()]
    with World(robot, "table") as world:
        for scene in pool:  # warm up allocator and caches
            world.set_scene(scene)
        before = _rss_mb()
        for i in range(1500):
            world.set_scene(pool[i % len(pool)])
        assert _rss_mb() - before < 10.0


def test_identical_objects_keep_their_bodies_and_the_rest_is_removed(robot):
    import pybullet as p

    with World(robot, scenes.random_scene("table", 0)) as world:
        floor = next(b for b, name in world._body_names.items() if name == "floor")
        world.set_scene(scenes.random_scene("shelf", 1))
        assert world._body_names[floor] == "floor"  # the same floor slab: kept
        assert p.getNumBodies(physicsClientId=world.client) == 1 + len(world.scene.objects)
        world.set_scene("airbox")  # meshes are made anew
        assert p.getNumBodies(physicsClientId=world.client) == 1 + sum(
            len(o.mesh.parts) if o.type == "mesh" else 1 for o in world.scene.objects
        )
        assert set(world._body_names.values()) == {o.name for o in world.scene.objects}
