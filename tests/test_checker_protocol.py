"""Planners depend on the ``envs.CollisionChecker`` protocol only: a pure-Python stand-in checker (a
sphere obstacle in joint space, no PyBullet, no world) that declares no whole-edge checks, no compiled
batches and no verifier plans, seeds, benchmarks and verifies through ``planners`` like a ``World``
does; what a checker can do is read from its declared ``abilities``, never probed."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import envs
import planners
import scenes
from envs import Abilities, Robot
from planners import plan
from planners.postprocess import length

DENSE = math.radians(0.2)
START = np.array([-1.2, 0.0, 0.0, 0.0, 0.0, 0.0])
GOAL = np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0])


class SphereChecker:
    """A ``CollisionChecker`` in pure Python: a configuration is valid inside the robot's joint limits
    and outside a ball of ``radius`` rad around ``centre`` in joint space (Euclidean over all joints).
    It has the protocol's members and nothing else, so any other attribute a planner asked for would
    raise ``AttributeError``; its ``abilities`` declare nothing beyond the protocol (no ``edge_valid``,
    a plain numpy batch, no second backend to verify its paths)."""

    __slots__ = ("robot", "scene", "checks", "centre", "radius", "closed")
    abilities = Abilities()

    def __init__(self, robot: Robot, centre=(0.0,) * 6, radius: float = 0.6):
        self.robot = robot
        self.scene = scenes.Scene("joint-space sphere", ())
        self.checks = 0
        self.centre, self.radius = np.asarray(centre, dtype=float), float(radius)
        self.closed = False

    def _q(self, q) -> np.ndarray:
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.robot.dof,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"a configuration must be {self.robot.dof} finite numbers; got {q!r}")
        return arr

    def _free(self, Q: np.ndarray) -> np.ndarray:
        inside_limits = np.all((Q >= self.robot.lower) & (Q <= self.robot.upper), axis=-1)
        return inside_limits & (np.linalg.norm(Q - self.centre, axis=-1) > self.radius)

    def set_scene(self, scene) -> None:
        self.scene = scene if isinstance(scene, scenes.Scene) else scenes.load(scene)

    def is_valid(self, q) -> bool:
        self.checks += 1
        return bool(self._free(self._q(q)))

    def is_valid_batch(self, Q) -> np.ndarray:
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.robot.dof or not np.all(np.isfinite(Q)):
            raise ValueError(f"a batch must be finite (m, {self.robot.dof}); got shape {Q.shape}")
        self.checks += len(Q)
        return self._free(Q)

    def motion_valid(self, q0, q1, resolution: float = 0.01) -> bool:
        a, b = self._q(q0), self._q(q1)
        steps = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / resolution)))
        Q = a + (b - a) * (np.arange(steps + 1)[:, None] / steps)
        self.checks += len(Q)
        return bool(np.all(self._free(Q)))

    def why_invalid(self, q) -> str | None:
        q = self._q(q)
        if self._free(q):
            return None
        return f"inside the sphere of radius {self.radius} rad around {self.centre.tolist()}"

    def clearance(self, q, max_distance: float = 1.0) -> float:  # rad in joint space, for this stand-in
        return min(float(np.linalg.norm(self._q(q) - self.centre)) - self.radius, max_distance)

    def close(self) -> None:
        self.closed = True

    def __enter__(self) -> "SphereChecker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@pytest.fixture(scope="module")
def robot():
    return Robot.load("irb140")


def assert_clear_path(checker: SphereChecker, r, start, goal):
    """Exactly from start to goal, every state and every segment (at 0.2 deg) outside the sphere."""
    P = r.path
    assert r.solved and len(P) >= 20
    assert np.array_equal(P[0], start) and np.array_equal(P[-1], goal)
    assert np.all(np.linalg.norm(P - checker.centre, axis=1) > checker.radius)
    assert all(checker.motion_valid(a, b, DENSE) for a, b in zip(P[:-1], P[1:]))


def test_the_stand_in_is_a_collision_checker(robot):
    checker = SphereChecker(robot)
    assert isinstance(checker, envs.CollisionChecker)
    assert not checker.abilities.edge_checks and not checker.abilities.batch_checks
    assert checker.abilities.verify_with is None and not hasattr(checker, "edge_valid")
    assert not checker.motion_valid(START, GOAL, DENSE)  # the straight segment crosses the sphere
    assert checker.is_valid(START) and checker.is_valid(GOAL) and not checker.is_valid(np.zeros(6))


@pytest.mark.parametrize("planner", ["RRTConnect", "BITstar", "KPIECE1", "PRM", "RRT"])
def test_planners_plan_around_a_sphere_with_a_pure_python_checker(robot, planner):
    checker = SphereChecker(robot)
    before = checker.checks
    r = plan(checker, START, GOAL, planner=planner, time_limit=30.0, seed=3)
    assert r.checks == checker.checks - before  # the checker's own count, nothing else
    assert r.verifier == "SphereChecker"  # no second backend: the checker re-checked its own path
    assert_clear_path(checker, r, START, GOAL)
    assert r.checks_by_step["planning"] > 0 and r.checks_by_step["verify"] > 0
    # Going around the sphere is longer than the blocked straight segment (2.4 rad).
    assert length(r.path) > 2.4 + 0.1


def test_the_same_seed_gives_the_same_path_with_the_stand_in(robot):
    a = plan(SphereChecker(robot), START, GOAL, seed=11)
    b = plan(SphereChecker(robot), START, GOAL, seed=11)
    assert a.solved and np.array_equal(a.path, b.path) and a.checks == b.checks


def test_an_invalid_start_is_refused_with_the_checkers_reason(robot):
    with pytest.raises(planners.InvalidQuery, match="start configuration is invalid: inside the sphere"):
        plan(SphereChecker(robot), np.zeros(6), GOAL)


class Uniform:
    """A sampler: ``draw(n)`` uniform configurations in the joint limits."""

    def __init__(self, robot: Robot, seed: int = 0):
        self.robot, self.rng = robot, np.random.default_rng(seed)

    def draw(self, n: int) -> np.ndarray:
        return self.rng.uniform(self.robot.lower, self.robot.upper, (n, self.robot.dof))


@pytest.mark.parametrize("planner", ["PRM", "RRT"])  # a ValidStateSampler, and the lazy roadmap
def test_seeding_uses_the_protocol_only(robot, planner):
    checker = SphereChecker(robot)
    r = plan(checker, START, GOAL, planner=planner, time_limit=30.0, seed=1, sampler=Uniform(robot))
    assert_clear_path(checker, r, START, GOAL)
    assert r.sampler_calls > 0 and r.seeding


def test_the_verifier_re_checks_the_returned_path(robot):
    planning = SphereChecker(robot)
    verifier = SphereChecker(robot)  # the same cell, another checker object
    r = plan(planning, START, GOAL, seed=3, verifier=verifier)
    # The dense re-check ran on the verifier only, and its checks are counted.
    assert verifier.checks == r.checks_by_step["verify"] > 0
    assert r.checks == planning.checks + verifier.checks
    assert_clear_path(verifier, r, START, GOAL)


class WallChecker(SphereChecker):
    """Invalid wherever |q1| < 0.1 rad: no path from q1 = -1.2 to q1 = 1.2 passes it."""

    __slots__ = ()

    def _free(self, Q: np.ndarray) -> np.ndarray:
        return np.abs(Q[..., 0]) >= 0.1


def test_a_named_verifier_backend_is_built_for_the_call_and_closed_after_it(robot, monkeypatch):
    import planners.request

    built = []

    def recording(checker, backend=None):  # the factory's own function; the result is only recorded
        built.append(envs.make_verifier(checker, backend))
        return built[-1]

    monkeypatch.setattr(planners.request, "make_verifier", recording)
    checker = SphereChecker(robot)
    r = plan(checker, START, GOAL, seed=3, verifier="bullet")
    assert r.solved and r.verifier == "bullet" and len(built) == 1
    world = built[0]
    assert isinstance(world, envs.World) and world.robot is robot
    assert r.checks == checker.checks + world.checks and world.checks == r.checks_by_step["verify"] > 0
    with pytest.raises(RuntimeError, match="closed"):  # plan() closed what it built
        world.is_valid(START)


class BulletVerified(SphereChecker):
    """The stand-in, declaring that PyBullet must re-verify its paths (as an approximate backend would)."""

    __slots__ = ()
    abilities = Abilities(verify_with="bullet")


def test_a_declared_verifier_backend_re_checks_every_path(robot):
    r = plan(BulletVerified(robot), START, GOAL, seed=3)
    assert r.solved and r.verifier == "bullet" and r.checks_by_step["verify"] > 0
    # Asking for the checker's own re-check by its object overrides the declaration.
    own = BulletVerified(robot)
    assert plan(own, START, GOAL, seed=3, verifier=own).verifier == "BulletVerified"


def test_a_path_the_verifier_rejects_is_never_returned(robot):
    free = SphereChecker(robot, radius=0.0)  # nothing in the way while planning
    wall = WallChecker(robot)
    r = plan(free, START, GOAL, seed=1, verifier=wall)
    assert r.exact and not r.solved and r.path.shape == (0, 6)
    assert r.status == "Exact solution (failed the dense re-check)"
    assert r.checks_by_step["verify"] > 0 and r.checks == free.checks + wall.checks
    assert any("could not be re-planned" in n for n in r.notes)
    # Without the verifier the same query is solved: the verifier decided.
    assert plan(SphereChecker(robot, radius=0.0), START, GOAL, seed=1).solved


def test_a_verifier_for_another_robot_is_refused(robot):
    class FiveJoints:
        dof = 5

    class Other(SphereChecker):
        __slots__ = ()

    other = Other(robot)
    other.robot = FiveJoints()
    with pytest.raises(ValueError, match="verifier checks a 5-joint robot"):
        plan(SphereChecker(robot), START, GOAL, verifier=other)


def test_benchmark_runs_on_the_stand_in(robot, tmp_path):
    from planners.benchmark import run_benchmark

    result = run_benchmark(SphereChecker(robot), START, GOAL, ["RRTConnect", "PRM"], runs=2, time_limit=10.0,
                           out_dir=str(tmp_path), use_ompl=True, progress=False, scene_name="sphere")
    summary = result.summary()
    assert summary["RRTConnect"]["own"]["not_found"] == 0 and summary["PRM"]["ompl"]["runs"] == 2
    assert (tmp_path / "cellplan.json").is_file() and (tmp_path / "cellplan.db").is_file()


def test_a_benchmark_checks_its_query_once_not_per_run(robot, tmp_path, monkeypatch):
    import planners.request
    from planners.benchmark import run_benchmark

    asked = []
    check = planners.request.check_configuration
    monkeypatch.setattr(planners.request, "check_configuration", lambda c, q, which: asked.append(which) or check(c, q, which))
    checker = SphereChecker(robot)
    result = run_benchmark(checker, START, GOAL, ["RRTConnect", "RRT"], runs=3, time_limit=10.0,
                           out_dir=str(tmp_path), use_ompl=False, progress=False)
    assert asked == ["start", "goal"]  # the start and the goal, once for six runs
    own = result.summary()["RRTConnect"]["own"]
    assert own["runs"] == 3 and own["not_found"] == 0 and own["call_median"] >= own["time_median"] > 0


def test_planners_build_no_world_at_import_nor_for_planner_params():
    script = textwrap.dedent(
        """
        import envs.collision.bullet.world

        def refuse(*args, **kwargs):
            raise AssertionError("a World was built")

        envs.collision.bullet.world.World.__init__ = refuse
        import planners
        print(sorted(planners.planner_params("RRTConnect")), planners.planner_params("AORRTC"))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("]")[0] == "['intermediate_states', 'range'"
    assert "{'range': ''}" in out.stdout
