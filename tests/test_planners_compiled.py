"""The whole ``plan()`` call at compiled speed: the dense re-check and the smoothing's edge checks as
batches giving the motion-by-motion answers, smoothing and interpolation in numpy giving OMPL's own
states, the fast backend verifying its own paths (PyBullet's pass on request), kept OMPL set-ups that
change no seeded result, and ``plan_many`` over processes in query order."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import ompl.geometric as og
import pytest

import envs
import planners
from planners.batch_checks import edges_valid, segments_valid
from planners.ompl_setup import make_planner, make_setup, seed_ompl, set_query
from planners.postprocess import states
from planners.setup_cache import borrowed_setup, kept_count, release_all
from planners.smoothing import interpolate, smooth_bspline

START = np.array([-math.pi, 0, 0, 0, 0, 0])
GOAL = np.array([math.pi, 0, 0, 0, 0, 0])
DENSE = math.radians(0.2)


@pytest.fixture(scope="module")
def fast():
    with envs.make_checker("irb140", "clouded", backend="fast") as checker:
        yield checker


@pytest.fixture(scope="module")
def world():
    with envs.World("irb140", "clouded") as w:
        yield w


def _raw_solutions(checker, seeds):
    """OMPL's unsimplified RRTConnect solutions of the thesis query, as (PathGeometric, setup)."""
    out = []
    for seed in seeds:
        seed_ompl(seed)
        setup = make_setup(checker, planners.PLANNING_RESOLUTION, planner="RRTConnect")
        set_query(setup, START, [GOAL])
        setup.ss.setPlanner(make_planner(setup, "RRTConnect"))
        setup.ss.setup()
        setup.ss.solve(10.0)
        assert setup.ss.haveExactSolutionPath()
        out.append((setup.ss.getSolutionPath(), setup))
    return out


class _NumpySmoothing:
    """The fast checker without its compiled smoothing: ``smooth_bspline`` then runs in numpy."""

    def __init__(self, checker):
        self._checker = checker
        self.abilities = dataclasses.replace(checker.abilities, compiled_smoothing=False)

    def __getattr__(self, name):
        return getattr(self._checker, name)


def test_numpy_and_compiled_smoothing_and_interpolation_give_ompls_own_states(fast):
    for path, setup in _raw_solutions(fast, range(4)):
        P = states(path, 6)
        compiled = smooth_bspline(fast, P, planners.PLANNING_RESOLUTION)  # one kernel call
        ours_smooth, ours_interp = smooth_bspline(_NumpySmoothing(fast), P, planners.PLANNING_RESOLUTION), interpolate(P, 40)
        og.PathSimplifier(setup.si).smoothBSpline(path)  # OMPL's, through the same whole-edge validator
        assert np.array_equal(ours_smooth, states(path, 6)) and len(ours_smooth) > len(P)
        assert np.array_equal(compiled, ours_smooth)
        theirs = og.PathGeometric(setup.si, [setup.state(q) for q in P])
        theirs.interpolate(40)
        assert ours_interp.shape == (40, 6) and np.array_equal(ours_interp, states(theirs, 6))
        setup.release()


def test_batched_motion_checks_decide_as_motion_by_motion_checks(fast, world, rng):
    lo, hi = fast.robot.lower, fast.robot.upper
    A = rng.uniform(lo, hi, size=(60, 6))
    B = np.clip(A + rng.normal(scale=0.3, size=A.shape), lo, hi)
    setup = make_setup(fast, 0.05)
    expected_edges = np.array([setup.si.checkMotion(setup.state(a), setup.state(b)) for a, b in zip(A, B)])
    setup.release()
    assert 0 < expected_edges.sum() < len(A)  # both verdicts occur
    np.testing.assert_array_equal(edges_valid(fast, A, B, 0.05), expected_edges)
    np.testing.assert_array_equal(edges_valid(world, A, B, 0.05), expected_edges)  # World: edge by edge
    P = np.concatenate([A[:1], B])  # a path of 60 segments
    expected = np.array([fast.motion_valid(a, b, DENSE) for a, b in zip(P[:-1], P[1:])])
    assert 0 < expected.sum() < len(expected)
    before = fast.checks
    np.testing.assert_array_equal(segments_valid(fast, P, DENSE), expected)  # one batch, swept with proven skips
    assert fast.checks - before >= len(P) - 1
    np.testing.assert_array_equal(segments_valid(world, P, DENSE), expected)


def test_the_fast_backend_verifies_its_own_paths_and_pybullet_on_request(fast, world):
    own = planners.plan(fast, START, GOAL, seed=2)
    assert own.solved and own.verifier == "fast" and 0 < own.checks_by_step["verify"] < 1800  # proven skips
    assert own.path.shape[0] >= 20 and np.array_equal(own.path[0], START) and np.array_equal(own.path[-1], GOAL)
    assert all(world.motion_valid(a, b, DENSE) for a, b in zip(own.path[:-1], own.path[1:]))
    by_bullet = planners.plan(fast, START, GOAL, seed=2, verifier="bullet")
    assert by_bullet.solved and by_bullet.verifier == "bullet"
    np.testing.assert_array_equal(by_bullet.path, own.path)  # the same path, passed by PyBullet too
    assert "re-checked at 0.2 deg by fast" in own.report()


def test_kept_set_ups_change_no_seeded_result(world):
    fresh = envs.make_checker("irb140", "clouded", backend="fast")
    release_all()
    first = planners.plan(fresh, START, GOAL, seed=7)  # builds the set-up and keeps it
    assert kept_count(fresh) == 1
    again = planners.plan(fresh, START, GOAL, seed=7)  # on the kept set-up
    other = planners.plan(envs.make_checker("irb140", "clouded", backend="fast"), START, GOAL, seed=7)
    assert np.array_equal(first.path, again.path) and np.array_equal(first.path, other.path)
    assert first.checks == again.checks == other.checks
    assert not np.array_equal(planners.plan(fresh, START, GOAL, seed=8).path, first.path)
    # One query at a time: a set-up lent out is not lent again.
    with borrowed_setup(fresh, 0.05, False, "RRTConnect") as lent:
        with borrowed_setup(fresh, 0.05, False, "RRTConnect") as second:
            assert second is not lent
    release_all()
    assert kept_count(fresh) == 0


def test_plan_many_plans_in_query_order_with_per_query_seeds(fast):
    rng = np.random.default_rng(3)
    Q = rng.uniform(fast.robot.lower, fast.robot.upper, size=(400, 6))
    Q = Q[fast.is_valid_batch(Q)][:12]
    starts, goals = Q[:6], Q[6:]
    one = planners.plan_many(fast, starts, goals, processes=1, seed=10, time_limit=10.0)
    two = planners.plan_many(fast, starts, goals, processes=2, seed=10, time_limit=10.0)
    for i, (a, b) in enumerate(zip(one, two)):
        assert a.solved and b.solved and a.seed == b.seed == 10 + i
        assert np.array_equal(a.path[0], starts[i]) and np.array_equal(a.path[-1], goals[i])
        np.testing.assert_array_equal(a.path, b.path)
        np.testing.assert_array_equal(a.path, planners.plan(fast, starts[i], goals[i], seed=10 + i).path)


def test_plan_many_names_the_query_with_a_bad_start(fast):
    starts = np.array([START, [0.0, 2.5, 0, 0, 0, 0]])
    with pytest.raises(planners.InvalidQuery, match="query 1: start .* outside its limits"):
        planners.plan_many(fast, starts, np.array([GOAL, GOAL]), processes=1)
    with pytest.raises(ValueError, match=r"starts and goals must both be \(m, 6\)"):
        planners.plan_many(fast, starts, GOAL, processes=1)


class StatesOnly:
    """The fast backend declaring compiled state batches but no motion batches: planners then build
    the motions' states themselves (``planners.batch_checks.motion_states``)."""

    abilities = envs.Abilities(batch_checks=True)

    def __init__(self, inner):
        self._inner = inner

    def __getattr__(self, name):
        return getattr(self._inner, name)


def test_a_batch_of_states_decides_as_a_batch_of_motions(fast, rng):
    lo, hi = fast.robot.lower, fast.robot.upper
    P = rng.uniform(lo, hi, size=(41, 6))
    P[1:] = np.clip(P[:-1] + rng.normal(scale=0.3, size=(40, 6)), lo, hi)
    by_motion = segments_valid(fast, P, DENSE)
    assert 0 < by_motion.sum() < len(by_motion)
    np.testing.assert_array_equal(segments_valid(StatesOnly(fast), P, DENSE), by_motion)
    np.testing.assert_array_equal(edges_valid(StatesOnly(fast), P[:-1], P[1:], 0.05), edges_valid(fast, P[:-1], P[1:], 0.05))


def test_the_profile_splits_a_call_into_ompl_kernels_and_python(fast):
    from planners.profiling import profile_plan, table

    result = profile_plan(fast, START, GOAL, runs=3)
    assert result["solved"] == 3 and result["verifier"] == ["fast"]
    assert sum(result["shares"].values()) == pytest.approx(1.0)
    assert result["shares"]["kernels"] > 0.1 and result["shares"]["OMPL"] > 0 and result["shares"]["Python"] > 0
    assert {"planning", "smoothBSpline", "verify"} <= set(result["steps"])
    assert result["call"]["cpu_median_ms"] > result["steps"]["planning"] > 0
    assert result["edge_cost_us"]["through_ompl"] > 0 and "checkMotion" in table(result)


def test_plan_script_verifies_with_pybullet_on_request(tmp_path, capsys):
    from cellplan.commands.plan import main as plan_main
    from planners.io import read_path_csv

    (tmp_path / "start").write_text(" ".join(repr(float(v)) for v in START))
    (tmp_path / "goal").write_text(" ".join(repr(float(v)) for v in GOAL))
    paths = {}
    for verifier in (None, "bullet"):
        out = tmp_path / f"{verifier}.csv"
        argv = ["--scene", "benchmark", "--start", str(tmp_path / "start"), "--goal", str(tmp_path / "goal"),
                "--seed", "1", "--out", str(out)] + (["--verifier", verifier] if verifier else [])
        assert plan_main(argv) == 0
        paths[verifier] = read_path_csv(out, n=6)
        assert f"re-checked at 0.2 deg by {verifier or 'fast'}" in capsys.readouterr().out
    np.testing.assert_array_equal(paths[None], paths["bullet"])
