"""The compiled fast backend (``envs.collision.fast.FastChecker``) against PyBullet's ``World``: the same answers
from the same files, raked motion checks, order independence, PyBullet's input errors, planning with
the fast backend verified by PyBullet."""

from __future__ import annotations

import math

import numpy as np
import pytest

import envs
import scenes
from envs.collision.agreement import MESH_SWEEP, MISS_DEPTH, compare, near_boundary
from envs.collision.fast import FastChecker
from planners import plan
from planners.motion_validator import LAST_VALID_PLANNERS, EdgeValidator
from planners.ompl_setup import make_setup
from scenes import Scene, SceneObject
from test_contact_contract import CASES as CONTRACT_CASES  # World's analytic cases (tests/ is on the path)

HOME = np.zeros(6)
START = np.array([-math.pi, 0, 0, 0, 0, 0])
GOAL = np.array([math.pi, 0, 0, 0, 0, 0])
VERIFY = math.radians(0.2)


@pytest.fixture
def make_fast(robot):
    def factory(scene="benchmark", **kw) -> FastChecker:
        return FastChecker(robot, scenes.load(scene) if isinstance(scene, str) else scene, **kw)

    return factory


def test_make_checker_builds_the_fast_backend_and_it_follows_the_protocol(robot):
    with envs.make_checker(robot, "benchmark", backend="fast") as checker:
        assert isinstance(checker, FastChecker) and isinstance(checker, envs.CollisionChecker)
        assert checker.is_valid(HOME) and checker.is_valid(START)
        assert checker.scene.name == "benchmark"


def test_agreement_with_pybullet_over_standard_and_random_scenes(robot):
    """Both directions on uniform configurations and on configurations bisected to each backend's
    collision boundary. The two contracts differ only where they say: PyBullet alone calls valid
    where its 1 mm margin rounds an edge (the exact overlap then stays under the rounding's geometric
    limit, 1.15 mm), and alone invalid within its 1 mm mesh sweep (or grazing, under 0.01 mm); the fast
    backend never calls valid where PyBullet penetrates deeper than that sweep. On uniform samples they
    differ on under 1% of the configurations."""
    rng = np.random.default_rng(7)
    cells = [scenes.load(n) for n in scenes.names()] + [scenes.random_scene(f, 3) for f in scenes.families()]
    differ = total = 0
    for scene in cells:
        Q = rng.uniform(robot.lower, robot.upper, size=(1500, robot.dof))
        with envs.World(robot, scene) as world, FastChecker(robot, scene) as fast:
            B = np.concatenate([near_boundary(world, rng, 20), near_boundary(fast, rng, 20)])
        uniform = compare(robot, scene, Q)
        for result in (uniform, compare(robot, scene, B)):
            assert result.deep_misses == 0, (scene.name, result.bullet_alarm_depths)
            counted = result.both_valid + result.both_invalid + result.bullet_misses + result.bullet_alarms
            assert counted == result.configs
            assert max(result.bullet_miss_depths, default=0.0) < 1.15e-3 + MISS_DEPTH - MESH_SWEEP
            for depth, kind in zip(result.bullet_alarm_depths, result.bullet_alarm_kinds):
                assert depth <= (MISS_DEPTH if kind == "mesh" else 1e-5), (scene.name, kind, depth)
        differ += uniform.bullet_misses + uniform.bullet_alarms
        total += uniform.configs
    print(f"the backends differ on {differ} of {total} uniform configurations ({differ / total:.4%})")
    assert differ / total < 0.01


def test_depth_and_pair_of_a_collision_match_pybullet(robot, make_fast):
    q = np.array([1.57, 1.2, 0.3, 0.0, 0.0, 0.0])  # the upper arm laid into the left pillar
    with envs.World(robot, "benchmark") as world:
        bullet = world.why_invalid(q)
        deepest = min(world.contacts(q), key=lambda c: c.distance)
    fast = make_fast("benchmark")
    assert fast.why_invalid(q) == bullet == "collision: link_3 touches pillar_left (penetration 50.5 mm)"
    kind, a, b, distance = fast.contacts(q)[0]
    assert (a, b) == (deepest.a, deepest.b)
    assert distance == pytest.approx(deepest.distance, abs=1e-5)


def test_joint_limits_are_inclusive_and_named_as_pybullet_names_them(robot, make_fast):
    fast = make_fast("table")
    q = HOME.copy()
    q[5] = robot.upper[5]  # turning the flange collides with nothing
    assert fast.is_valid(q)
    q[5] = np.float32(robot.upper[5])  # a float32 copy of the limit is inside, as for World
    assert fast.is_valid(q)
    q[5] = robot.upper[5] + 1e-5
    assert not fast.is_valid(q)
    with envs.World(robot, "table") as world:
        assert fast.why_invalid(q) == world.why_invalid(q)
    assert fast.why_invalid(q).startswith("joint 6 = ")


@pytest.mark.parametrize("bad", [
    np.full(6, np.nan), np.zeros(5), np.zeros((2, 6)), ["a"] * 6, [0, 0, math.inf, 0, 0, 0],
])
def test_bad_input_raises_the_same_value_error_as_pybullet(robot, make_fast, bad):
    fast = make_fast("table")
    with envs.World(robot, "table") as world:
        for method in ("is_valid", "why_invalid", "clearance"):
            with pytest.raises(ValueError) as from_bullet:
                getattr(world, method)(bad)
            with pytest.raises(ValueError) as from_fast:
                getattr(fast, method)(bad)
            assert str(from_fast.value) == str(from_bullet.value)
        with pytest.raises(ValueError) as from_bullet:
            world.motion_valid(bad, HOME)
        with pytest.raises(ValueError) as from_fast:
            fast.motion_valid(bad, HOME)
        assert str(from_fast.value) == str(from_bullet.value)


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((3, 5)), np.full((3, 6), np.nan), [["a"] * 6]])
def test_bad_batches_raise_the_same_value_error_as_pybullet(robot, make_fast, bad):
    fast = make_fast("table")
    with envs.World(robot, "table") as world:
        with pytest.raises(ValueError) as from_bullet:
            world.is_valid_batch(bad)
        with pytest.raises(ValueError) as from_fast:
            fast.is_valid_batch(bad)
    assert str(from_fast.value) == str(from_bullet.value)


def test_answers_do_not_depend_on_the_order_of_calls(robot, make_fast, rng):
    fast = make_fast("clouded")
    Q = rng.uniform(robot.lower, robot.upper, size=(3000, robot.dof))
    first = fast.is_valid_batch(Q)
    assert 0.2 < first.mean() < 0.95  # both answers occur
    order = rng.permutation(len(Q))
    shuffled = np.empty_like(first)
    shuffled[order] = fast.is_valid_batch(Q[order])
    singles = np.array([fast.is_valid(q) for q in Q[::-1]])[::-1]
    # Another scene in between, then back: nothing is cached between calls.
    fast.set_scene(scenes.load("benchmark"))
    fast.is_valid_batch(Q[:500])
    fast.set_scene(scenes.load("clouded"))
    again = np.array([fast.is_valid(q) for q in Q])
    np.testing.assert_array_equal(first, shuffled)
    np.testing.assert_array_equal(first, singles)
    np.testing.assert_array_equal(first, again)


def test_batch_answers_are_the_same_on_one_thread_and_on_all(robot, make_fast, rng):
    from envs.collision.fast.checker import PARALLEL_ROWS

    one, many = make_fast("benchmark"), make_fast("benchmark", threads=2)
    Q = rng.uniform(robot.lower, robot.upper, size=(PARALLEL_ROWS + 100, robot.dof))
    np.testing.assert_array_equal(one.is_valid_batch(Q), many.is_valid_batch(Q))
    with pytest.raises(ValueError, match="threads must be a positive integer"):
        make_fast("benchmark", threads=0)


def test_checks_count_configurations(make_fast):
    fast = make_fast("table")
    fast.is_valid(HOME)
    fast.is_valid_batch(np.zeros((7, 6)))
    q1 = HOME.copy()
    q1[0] = 0.1
    assert fast.motion_valid(HOME, q1, resolution=0.01)
    assert fast.checks == 1 + 7 + 11  # a valid motion checks all 11 states, both ends included


def _bead_cell() -> Scene:
    # A 1 cm bead on the circle the flange sweeps when joint 1 turns with the arm stretched, at 37 deg:
    # only the 3 cm flange disc meets it, over about 3% of a -170 -> 170 deg sweep.
    a = math.radians(37)
    bead = SceneObject(name="bead", type="sphere", size=(0.01,), position=(0.51 * math.cos(a), 0.51 * math.sin(a), 0.712))
    return Scene("bead", (scenes.floor(), bead))


def test_raked_motion_check_finds_a_thin_obstacle_between_valid_ends_early(robot, make_fast):
    fast = make_fast(_bead_cell())
    q0, q1 = HOME.copy(), HOME.copy()
    q0[0], q1[0] = math.radians(-170), math.radians(170)
    assert fast.is_valid(q0) and fast.is_valid(q1)
    steps = math.ceil(math.radians(340) / 0.001)
    Q = q0 + (q1 - q0) * (np.arange(steps + 1)[:, None] / steps)
    hit = np.flatnonzero(~fast.is_valid_batch(Q))
    assert 0 < len(hit) < 0.05 * steps  # a thin obstacle: a few percent of the states
    before = fast.checks
    assert not fast.motion_valid(q0, q1, resolution=0.001)
    used = fast.checks - before
    # The ends, then combs ever finer over the whole edge: the bead is met within a few combs, while a
    # sweep from the start would check every state up to the first hit.
    assert used < hit[0] / 10
    with envs.World(robot, _bead_cell()) as world:
        assert not world.motion_valid(q0, q1, resolution=0.001)
    # Checked at the ends only, the bead is missed by both backends.
    assert fast.motion_valid(q0, q1, resolution=math.radians(340))
    with envs.World(robot, _bead_cell()) as world:
        assert world.motion_valid(q0, q1, resolution=math.radians(340))


def test_clearance_is_a_lower_bound_close_to_pybullets(robot, make_fast, rng):
    fast = make_fast("table")
    with envs.World(robot, "table") as world:
        Q = rng.uniform(robot.lower, robot.upper, size=(300, robot.dof))
        Q = Q[world.is_valid_batch(Q)][:100]
        bullet = np.array([world.clearance(q, max_distance=0.5) for q in Q])
    ours = np.array([fast.clearance(q, max_distance=0.5) for q in Q])
    assert np.all(ours <= bullet + 1e-6)  # a lower bound of PyBullet's distance...
    assert np.all(ours >= bullet - 2e-3)  # ...within 2 mm (PyBullet's rounded edges lengthen its distances)
    q = np.radians([0, 60, -10, 0, 0, 0])
    assert fast.clearance(q) < 0


@pytest.mark.parametrize("backend", ["bullet", "fast"])
def test_a_refused_scene_leaves_the_scene_it_had(robot, rng, backend):
    """Before, World kept the refused scene: its name, and the block in the base made home invalid."""
    block = SceneObject(name="block", type="box", size=(0.2, 0.2, 0.2), position=(0.0, 0.0, 0.1))
    with envs.make_checker(robot, "table", backend=backend) as checker:
        Q = rng.uniform(robot.lower, robot.upper, size=(400, robot.dof))
        before = checker.is_valid_batch(Q)
        hit = next(q for q in Q if (checker.why_invalid(q) or "").startswith("collision: "))
        reason = checker.why_invalid(hit)  # a link in one of the table's objects
        with pytest.raises(ValueError, match="object 'block' intersects the robot's base"):
            checker.set_scene(Scene("bad", (scenes.floor(), block)))
        assert checker.scene.name == "table"
        assert checker.is_valid(HOME)
        assert checker.why_invalid(hit) == reason
        assert np.array_equal(checker.is_valid_batch(Q), before)


@pytest.mark.parametrize("backend", ["bullet", "fast"])
@pytest.mark.parametrize("bad", [-1.0, 0.0, float("nan"), float("inf"), "1"])
def test_clearance_refuses_a_max_distance_that_is_not_a_positive_number(robot, backend, bad):
    """Before, ``clearance(q, max_distance=-1)`` returned -1.0, which reads as 1 m of penetration."""
    with envs.make_checker(robot, "table", backend=backend) as checker:
        with pytest.raises(ValueError, match="max_distance must be a positive number of metres"):
            checker.clearance(HOME, max_distance=bad)
        assert 0.0 < checker.clearance(HOME, max_distance=0.5) <= 0.5


def test_an_object_in_the_base_is_refused_with_pybullets_sentence(robot):
    block = SceneObject(name="block", type="box", size=(0.2, 0.2, 0.2), position=(0.0, 0.0, 0.1))
    cell = Scene("bad", (scenes.floor(), block))
    with pytest.raises(ValueError) as from_fast:
        FastChecker(robot, cell)
    with pytest.raises(ValueError) as from_bullet:
        envs.World(robot, cell)
    assert str(from_fast.value).startswith("scene 'bad': object 'block' intersects the robot's base (distance -")
    assert str(from_bullet.value).startswith("scene 'bad': object 'block' intersects the robot's base (distance -")


def test_edge_validator_is_installed_for_fast_checkers_except_the_kpiece_planners(make_fast):
    fast = make_fast("benchmark")
    setup = make_setup(fast, planner="RRTConnect")
    assert isinstance(setup.validator, EdgeValidator)
    assert make_setup(fast, planner="LBKPIECE1").validator is None
    assert {"KPIECE1", "BKPIECE1", "LBKPIECE1"} == LAST_VALID_PLANNERS
    with envs.World(fast.robot, "benchmark") as world:
        assert make_setup(world, planner="RRTConnect").validator is None
    # One edge is one call, with OMPL's own states: blocked by the pillars, free with the arm folded.
    si = setup.si
    assert not si.checkMotion(setup.state(START), setup.state(GOAL))
    folded = [np.array([a, -0.5, -2.0, 0, 0, 0]) for a in (-math.pi, math.pi)]
    assert si.checkMotion(setup.state(folded[0]), setup.state(folded[1])) == fast.motion_valid(*folded, 0.05)
    assert setup.validator.calls == 2
    setup.release()


@pytest.mark.parametrize("planner", ["RRTConnect", "RRT", "KPIECE1"])
def test_planning_with_the_fast_backend_returns_paths_pybullet_accepts(robot, make_fast, planner):
    fast = make_fast("benchmark")
    with envs.World(robot, "benchmark") as world:
        for seed in range(2):
            result = plan(fast, START, GOAL, planner=planner, time_limit=20.0, seed=seed)
            assert result.solved, result.report()
            assert result.checks_by_step["verify"] > 0
            assert all(world.motion_valid(a, b, VERIFY) for a, b in zip(result.path[:-1], result.path[1:]))


def test_a_path_pybullet_rejects_is_never_returned(robot, make_fast):
    # The fast checker does not know the pillars; the PyBullet verifier does. Whatever the planner
    # finds through them is caught by the verifier: either repaired into a path PyBullet accepts or
    # not returned, with a note saying so.
    no_pillars = Scene("no-pillars", tuple(o for o in scenes.load("benchmark").objects if o.role != "pillar"))
    fast = make_fast(no_pillars)
    with envs.World(robot, "benchmark") as verifier:
        result = plan(fast, START, GOAL, planner="RRTConnect", time_limit=2.0, seed=0, verifier=verifier)
        assert result.notes, result.report()
        if result.solved:
            assert all(verifier.motion_valid(a, b, VERIFY) for a, b in zip(result.path[:-1], result.path[1:]))
        else:
            assert len(result.path) == 0


def test_the_fast_backend_loads_no_pybullet():
    import subprocess
    import sys

    code = ("import sys, numpy as np, envs\n"
            "c = envs.make_checker('irb140', 'airbox', backend='fast')\n"
            "c.is_valid_batch(np.zeros((3, 6))); c.why_invalid(np.ones(6)); c.clearance(np.zeros(6))\n"
            "print('pybullet' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_margin_means_what_it_means_for_pybullet(robot, make_fast, rng):
    fast = make_fast("clouded", margin=0.005)
    Q = rng.uniform(robot.lower, robot.upper, size=(1500, robot.dof))
    with envs.World(robot, "clouded", margin=0.005) as world:
        bullet = world.is_valid_batch(Q)
    ours = fast.is_valid_batch(Q)
    assert not np.any(ours & ~bullet)  # never valid where PyBullet finds a pair within 5 mm
    assert np.sum(~ours & bullet) <= 0.01 * np.sum(bullet)
    # and the margin matters: fewer configurations are valid than without it
    assert ours.sum() < make_fast("clouded").is_valid_batch(Q).sum()


def test_an_object_touching_the_base_is_allowed_as_in_pybullet(robot):
    base = robot.links[0].shapes[0]
    assert base.pose[0, 3] + base.dims[0] / 2 == pytest.approx(0.20)  # the base box's front face, m
    wall = SceneObject(name="wall", type="box", size=(1.8, 0.02, 0.19), position=(1.1, 0.0, 0.095))  # x from 0.20
    cell = Scene("touching", (scenes.floor(), wall))
    with envs.World(robot, cell):
        pass
    assert FastChecker(robot, cell).is_valid(HOME)
    pushed = Scene("pushed", (scenes.floor(), SceneObject(
        name="wall", type="box", size=(1.8, 0.02, 0.19), position=(1.098, 0.0, 0.095))))
    with pytest.raises(ValueError, match="intersects the robot's base"):
        envs.World(robot, pushed)
    with pytest.raises(ValueError, match="intersects the robot's base"):
        FastChecker(robot, pushed)


@pytest.mark.parametrize("case", sorted(CONTRACT_CASES))
def test_the_collision_contract_holds_as_for_pybullet(robot, case):
    """World's analytic cases (tests/test_contact_contract.py): touching allowed, penetration not, to
    the same tolerances, and clearance equal to the gap."""
    make, tol = CONTRACT_CASES[case]
    link = "link_4" if "link_4" in case else "link_6"
    fast = FastChecker(robot, Scene("gap", (make(tol),)))
    assert fast.is_valid(HOME) and fast.why_invalid(HOME) is None
    fast.set_scene(Scene("gap", (make(-tol),)))
    assert not fast.is_valid(HOME)
    assert fast.why_invalid(HOME).startswith(f"collision: {link} touches o")
    for gap in (0.002, 0.02):
        fast.set_scene(Scene("gap", (make(gap),)))
        assert fast.clearance(HOME) == pytest.approx(gap, abs=tol)


def test_the_edge_validator_checks_ompls_own_states_with_any_checker(robot, rng):
    """Over PyBullet (``motion_valid`` with a per-joint step chosen to give OMPL's state count) and over
    the fast backend (``edge_valid``), the whole-edge validator decides every edge as OMPL's default
    per-state validator does."""
    with envs.World(robot, "clouded") as world:
        fast = FastChecker(robot, "clouded")
        default = make_setup(world, 0.05, edge_checks=False)
        over_world = make_setup(world, 0.05, edge_checks=True)
        over_fast = make_setup(fast, 0.05)
        assert isinstance(over_world.validator, EdgeValidator) and isinstance(over_fast.validator, EdgeValidator)
        starts = rng.uniform(robot.lower, robot.upper, size=(400, robot.dof))
        starts = starts[world.is_valid_batch(starts)][:60]
        ends = np.clip(starts + rng.normal(scale=0.4, size=starts.shape), robot.lower, robot.upper)
        verdicts = []
        for a, b in zip(starts, ends):
            expected = default.si.checkMotion(default.state(a), default.state(b))
            assert over_world.si.checkMotion(over_world.state(a), over_world.state(b)) == expected
            assert over_fast.si.checkMotion(over_fast.state(a), over_fast.state(b)) == expected
            verdicts.append(expected)
        assert 0 < sum(verdicts) < len(verdicts)  # both answers occur
        for setup in (default, over_world, over_fast):
            setup.release()


def test_plan_script_plans_with_either_checker_to_the_same_path(tmp_path, capsys):
    from cellplan.commands.plan import main as plan_main

    (tmp_path / "start").write_text(" ".join(repr(float(v)) for v in START))
    (tmp_path / "goal").write_text(" ".join(repr(float(v)) for v in GOAL))
    paths = {}
    for checker in ("fast", "bullet"):
        out = tmp_path / f"{checker}.csv"
        argv = ["--scene", "benchmark", "--start", str(tmp_path / "start"), "--goal", str(tmp_path / "goal"),
                "--seed", "1", "--checker", checker, "--out", str(out)]
        assert plan_main(argv) == 0
        paths[checker] = np.loadtxt(out, delimiter=",", skiprows=1)
    assert "re-checked at 0.2 deg" in capsys.readouterr().out
    np.testing.assert_allclose(paths["fast"], paths["bullet"], atol=1e-12)


def test_gjk_triangle_step_survives_a_degenerate_simplex():
    """A GJK simplex with two equal support points (met by the Panda's exact mesh hulls at a contact
    boundary in a published table_under_pick scene) divided 0 by 0 in the compiled kernel and raised
    ZeroDivisionError out of ``is_valid``; the zero-length edge now falls back to its vertex."""
    from envs.collision.fast.gjk import _triangle

    W = np.zeros((8, 3))
    W[0] = W[1] = (1.0, 0.0, 0.0)  # a == b
    W[2] = (-1.0, 0.0, 0.0)
    x, y, z, mask = _triangle(W, 0, 1, 2)
    assert np.isfinite([x, y, z]).all() and (x, y, z) == (1.0, 0.0, 0.0) and mask == 3
    W[2] = (1.0, 0.0, 0.0)  # all three equal: no area
    assert _triangle(W, 0, 1, 2)[:3] == (1.0, 0.0, 0.0)


@pytest.mark.parametrize("backend", ["fast", "bullet"])
def test_a_motion_resolution_that_asks_for_billions_of_states_is_refused(backend):
    # hostile report: motion_valid(resolution=1e-12) filled 24 GB / ran for hours instead of saying so
    from envs import make_checker

    with make_checker("irb140", None, backend=backend) as checker:
        with pytest.raises(ValueError, match="would check 5e\\+11 states"):
            checker.motion_valid(np.zeros(6), np.r_[0.5, np.zeros(5)], 1e-12)
        with pytest.raises(ValueError, match="resolution must be a positive number"):
            checker.motion_valid(np.zeros(6), np.r_[0.5, np.zeros(5)], float("nan"))
        assert checker.motion_valid(np.zeros(6), np.r_[0.5, np.zeros(5)], 1e-3)
