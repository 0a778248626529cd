"""The env's seams: named robot frames, keep-out boxes from the robot's geometry, an env that runs on
any CollisionChecker, and PyBullet imported only by the backend and the renderer."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import envs
import scenes
from envs import Abilities, ArmReachEnv, CollisionChecker, World
from envs.collision.bullet.client import pybullet as p

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------- named frames
def test_named_frames_are_the_link_frames_flange_wrist_centre_and_shoulder(robot, rng):
    q = rng.uniform(robot.lower, robot.upper, (5, 6))
    names = [link.name for link in robot.links]
    np.testing.assert_allclose(robot.frames(q, names), robot.link_frames(q), atol=1e-14)
    dh = robot.dh_frames(q)
    frames = robot.frames(q, ["tool0", "flange", "wrist", "shoulder"])
    np.testing.assert_allclose(frames[:, 0], robot.fk(q), atol=1e-14)
    np.testing.assert_allclose(frames[:, 1], robot.fk(q), atol=1e-14)
    # The wrist centre: the flange pulled back by d6 along its own z axis (the last three axes meet there).
    centre = robot.fk(q)[:, :3, 3] - robot.d[5] * robot.fk(q)[:, :3, 2]
    np.testing.assert_allclose(frames[:, 2, :3, 3], centre, atol=1e-12)
    np.testing.assert_allclose(frames[:, 3, :3, 3], dh[:, 1, :3, 3], atol=1e-14)  # on joint 2's axis
    np.testing.assert_allclose(robot.frames(np.zeros(6), ["shoulder"])[0, :3, 3], [0.07, 0.0, 0.352], atol=1e-12)
    with pytest.raises(ValueError, match="has no frame 'elbow'; frames: base_link, link_1"):
        robot.frame_index("elbow")


# ---------------------------------------------------------------------- keep-out boxes
def test_keep_out_boxes_are_each_links_exact_bounds_at_home(robot):
    boxes = np.array(robot.keep_out_boxes(margin=0.0))
    assert boxes.shape == (7, 2, 3)
    # A wall just outside a box face clears its link; one just inside it touches the link.
    with World(robot, scenes.Scene("empty", ())) as world:
        for link in range(7):
            for axis in range(3):
                for side, sign in ((0, -1.0), (1, 1.0)):
                    gaps = []
                    for shift in (0.002, -0.005):
                        face = boxes[link, side, axis] + sign * shift
                        centre, size = np.zeros(3), np.full(3, 3.0)
                        centre[axis], size[axis] = face + sign * 0.5, 1.0
                        wall = scenes.SceneObject("wall", "box", tuple(size), tuple(centre), role="floor")
                        world.set_scene(scenes.Scene("wall", (wall,)))
                        (body,) = world._body_names
                        found = p.getClosestPoints(world.robot_id, body, 0.5, linkIndexA=link - 1,
                                                   physicsClientId=world.client)
                        gaps.append(min(pt[8] for pt in found))
                    assert gaps[0] > 0 and gaps[1] < 0, (robot.links[link].name, axis, side, gaps)
    grown = np.array(robot.keep_out_boxes(margin=0.05))
    np.testing.assert_allclose(grown[:, 0], boxes[:, 0] - 0.05)
    np.testing.assert_allclose(grown[:, 1], boxes[:, 1] + 0.05)
    with pytest.raises(ValueError, match="keep-out margin must be a non-negative number"):
        robot.keep_out_boxes(-1.0)


def test_the_default_keep_out_covers_the_irb140s_own_boxes(robot):
    # KEEP_OUT (hand-sized, kept so that seeded scenes stay the same) holds every box the robot derives,
    # apart from what lies below the floor.
    legacy = np.array(scenes.KEEP_OUT)
    pts = np.random.default_rng(0).uniform([-0.4, -0.4, 0.0], [0.8, 0.4, 1.0], (20000, 3))

    def inside(boxes):
        return np.any(np.all((pts[:, None] >= boxes[:, 0]) & (pts[:, None] <= boxes[:, 1]), axis=-1), axis=1)

    derived = inside(np.array(robot.keep_out_boxes()))
    assert derived.any() and not np.any(derived & ~inside(legacy))


def _key(scene):
    """What makes two scenes the same cell (scene objects compare by identity)."""
    return [(o.name, o.type, o.size, o.position, o.orientation, o.role) for o in scene.objects]


@pytest.mark.parametrize("family", scenes.families())
def test_random_scenes_keep_out_of_the_boxes_they_are_given(robot, family):
    boxes = robot.keep_out_boxes()
    for seed in range(20):
        scene = scenes.random_scene(family, seed, keep_out=boxes)
        assert all(o.role == "floor" or not scenes.intersects_keep_out(o, boxes) for o in scene.objects)
        assert _key(scenes.random_scene(family, seed)) == _key(scenes.random_scene(family, seed, keep_out=scenes.KEEP_OUT))
    with pytest.raises(ValueError, match="keep_out must be \\(lower, upper\\) corner pairs"):
        scenes.random_scene(family, 0, keep_out=[((0, 0, 0), (-1, 1, 1))])


def test_the_env_draws_random_scenes_clear_of_its_robot_and_v0_keeps_its_boxes():
    import gymnasium as gym

    env = ArmReachEnv(scene="random", family="shelf")
    v0 = gym.make("cellplan/IRB140Reach-v0", scene="random", family="shelf")
    try:
        assert env.keep_out == env.robot.keep_out_boxes()
        assert v0.unwrapped.keep_out == scenes.KEEP_OUT
        env.reset(seed=4)
        v0.reset(seed=4)
        seed = env.world.scene.metadata["seed"]
        assert _key(env.world.scene) == _key(scenes.random_scene("shelf", seed, keep_out=env.robot.keep_out_boxes()))
        v0_seed = v0.unwrapped.world.scene.metadata["seed"]
        assert _key(v0.unwrapped.world.scene) == _key(scenes.random_scene("shelf", v0_seed))
    finally:
        env.close()
        v0.close()


# ---------------------------------------------------------------------- any collision checker
class ProtocolOnly:
    """A collision checker that offers the ``CollisionChecker`` members and nothing else (it asks a
    World, but the env cannot reach anything beyond the protocol through it); its abilities declare
    nothing beyond the protocol."""

    abilities = Abilities()
    MEMBERS = {"robot", "scene", "checks", "set_scene", "is_valid", "is_valid_batch", "motion_valid",
               "why_invalid", "clearance", "close", "__enter__", "__exit__"}

    def __init__(self, robot, scene, **options):
        object.__setattr__(self, "_world", World(robot, scene, **options))

    def __getattr__(self, name):
        if name not in self.MEMBERS:
            raise AttributeError(f"{name!r} is not part of the CollisionChecker protocol")
        return getattr(self._world, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def test_the_env_runs_on_a_checker_that_offers_only_the_protocol(monkeypatch):
    import envs.gym.arm_env as arm_env

    monkeypatch.setattr(arm_env, "make_checker", lambda robot, scene, backend, **kw: ProtocolOnly(robot, scene, **kw))
    env = ArmReachEnv(scene="random", family="conveyor", blocked_fraction=1.0, render_mode="rgb_array",
                      render_size=(64, 48))
    try:
        assert isinstance(env.unwrapped.world, CollisionChecker) and not isinstance(env.world, World)
        for seed in range(3):
            _, info = env.reset(seed=seed)
            assert info["blocked"] and env.world.is_valid(info["start"]) and env.world.is_valid(info["goal"])
            for _ in range(5):
                *_, info = env.step(env.action_space.sample())
        assert env.render().shape == (48, 64, 3)  # the renderer builds its own PyBullet world
    finally:
        env.close()
    with pytest.raises(ValueError, match="dynamic=True needs a backend that simulates motors"):
        ArmReachEnv(dynamic=True)


def _module_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_only_the_pybullet_backend_and_the_renderer_import_pybullet():
    importers = {
        str(path.relative_to(ROOT))
        for package in ("envs", "scenes", "planners", "learning", "trajopt", "cellio")
        for path in (ROOT / package).rglob("*.py")
        if _module_imports(path) & {"pybullet", "envs.collision.bullet.client"}
    }
    assert importers <= {"envs/collision/bullet/client.py", "envs/collision/bullet/world.py",
                         "envs/collision/bullet/bodies.py", "envs/show/render.py", "envs/show/playback.py",
                         "envs/show/gui.py", "envs/gym/render.py"}
    backend = {"pybullet", "envs.collision.bullet.client", "envs.collision.bullet.world",
               "envs.collision.bullet.bodies", "envs.show.playback", "envs.show.viewer", "envs.show.gui"}
    for env_module in ("envs/gym/arm_env.py", "envs/gym/reach_env.py", "envs/gym/actions.py",
                       "envs/gym/observation.py", "envs/gym/tasks/reach.py", "envs/gym/tasks/__init__.py"):
        assert not _module_imports(ROOT / env_module) & backend, env_module


def test_importing_the_env_loads_no_pybullet_until_a_pybullet_world_is_built():
    import subprocess
    import sys

    code = (
        "import sys\nimport envs.gym.reach_env, envs.gym.tasks, envs.gym.observation\n"
        "print('pybullet' in sys.modules)\n"
        "env = envs.gym.reach_env.ArmReachEnv()\nprint('pybullet' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]  # the default backend is PyBullet's World
