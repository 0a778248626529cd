"""Experience retrieval on a tiny library, and the checker that costs more per check."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

import scenes
from envs import make_checker
from envs.collision.costly import CostlyChecker, measure_cost
from learning.retrieval import ExperienceLibrary, LibraryFileError, RetrievalSampler, build_library, corners, fit
from planners import plan

START = np.array([-math.pi, 0, 0, 0, 0, 0])
GOAL = np.array([math.pi, 0, 0, 0, 0, 0])
DENSE = math.radians(0.2)


def _moved(scene, dx: float):
    """The benchmark cell with its objects shifted by dx (m) along x (a scene feature that varies)."""
    objects = [o if o.role == "floor" else replace(o, position=(o.position[0] + dx, *o.position[1:]))
               for o in scene.objects]
    return replace(scene, objects=tuple(objects))


@pytest.fixture(scope="module")
def tiny():
    """A fast checker and a library of three solved problems in the benchmark cell (the pillars block
    the straight segment of the first), each solved by RRTConnect."""
    base = scenes.load("benchmark")
    checker = make_checker("irb140", base, backend="fast")
    queries = [(START, GOAL, 0.0), (START + [0, 0.2, 0, 0, 0, 0], GOAL + [0, 0.2, 0, 0, 0, 0], 0.02),
               (START + [0.3, 0.1, 0, 0, 0, 0], GOAL - [0.3, -0.1, 0, 0, 0, 0], -0.02)]
    problems, paths = [], []
    for k, (start, goal, dx) in enumerate(queries):
        scene = _moved(base, dx)
        checker.set_scene(scene)
        result = plan(checker, start, goal, planner="RRTConnect", time_limit=5.0, seed=k + 1)
        assert result.solved
        problems.append(SimpleNamespace(scene=scene, start=start, goal=goal))
        paths.append(result.path)
    names = [o.name for o in base.objects if o.role != "floor"]
    library = build_library("irb140", "benchmark", problems, paths, names, (0, 3))
    yield checker, library, problems
    checker.close()


def test_an_identical_query_retrieves_its_own_experience(tiny):
    _, library, problems = tiny
    for i, p in enumerate(problems):
        assert library.nearest(p.start, p.goal, p.scene, k=1).tolist() == [i]


def test_a_retrieved_path_is_collision_free_when_checked_densely(tiny):
    checker, library, problems = tiny
    p = problems[0]
    checker.set_scene(p.scene)
    assert not checker.motion_valid(p.start, p.goal, DENSE)  # blocked: the pillars stand between
    sampler = RetrievalSampler(library, checker.robot, p.start, p.goal, p.scene, k=1)
    result = plan(checker, p.start, p.goal, planner="RRTConnect", time_limit=5.0, seed=1, sampler=sampler)
    assert result.solved and "lazy chain" in result.seeding
    assert result.sampler_calls == 0  # the experience's own path, nothing drawn
    assert all(checker.motion_valid(a, b, DENSE) for a, b in zip(result.path[:-1], result.path[1:]))
    np.testing.assert_array_equal(result.path[0], p.start)
    np.testing.assert_array_equal(result.path[-1], p.goal)


def test_fitted_weights_are_non_negative_and_the_library_file_round_trips(tiny, tmp_path):
    checker, library, problems = tiny
    fitted = fit(library, problems, checker, near=2, random=0)
    assert np.all(fitted.weights >= 0) and fitted.fit_report["pairs"] == 6
    fitted.save(tmp_path / "library.npz")
    back = ExperienceLibrary.load(tmp_path / "library.npz", checker.robot)
    np.testing.assert_array_equal(back.weights, fitted.weights)
    assert [len(p) for p in back.paths] == [len(p) for p in fitted.paths]
    (tmp_path / "bad.npz").write_bytes(b"not a library")
    with pytest.raises(LibraryFileError, match="not an experience library"):
        ExperienceLibrary.load(tmp_path / "bad.npz")


def test_corners_keep_the_ends_and_drop_states_on_a_line():
    line = np.linspace(np.zeros(6), np.ones(6), 20)
    bent = np.vstack([line, line[-1] + np.linspace(0, 1, 10)[1:, None] * np.array([1.0, -1, 0, 0, 0, 0])])
    assert len(corners(line)) == 2
    kept = corners(bent)
    assert len(kept) == 3
    np.testing.assert_allclose(kept[1], np.ones(6))


def test_a_costly_checker_gives_the_same_answers_and_spends_its_cost(tiny):
    checker, _, problems = tiny
    checker.set_scene(problems[0].scene)
    costly = CostlyChecker(checker, 300.0)
    assert costly.abilities == checker.abilities
    Q = np.random.default_rng(0).uniform(checker.robot.lower, checker.robot.upper, size=(20, 6))
    before = costly.checks
    assert [costly.is_valid(q) for q in Q] == [checker.is_valid(q) for q in Q]
    assert costly.edge_valid(START, GOAL, 0.05) == checker.edge_valid(START, GOAL, 0.05)
    assert costly.checks > before + 40
    # busy waiting: never less than the added cost (a lower bound, whatever the machine's load)
    assert measure_cost(costly, Q[:5], repeats=1) >= 300.0
    t0, c0 = time.perf_counter(), costly.checks
    costly.motion_valid(START, GOAL, 0.05)
    assert time.perf_counter() - t0 >= 300e-6 * (costly.checks - c0)
    with pytest.raises(ValueError, match="non-negative number of microseconds"):
        CostlyChecker(checker, -1)
    # every ability it declares is there, so the planners can use each (plan() smooths in one compiled call)
    for ability, method in (("edge_checks", "edge_valid"), ("motion_batches", "motions_valid"),
                            ("compiled_smoothing", "smooth_bspline"), ("state_callbacks", "state_callbacks")):
        assert getattr(costly.abilities, ability) == hasattr(costly, method), method
    import planners

    for problem in problems[:2]:
        checker.set_scene(problem.scene)
        assert planners.plan(CostlyChecker(checker, 0.0), problem.start, problem.goal, time_limit=2.0, seed=1).solved


def test_a_library_of_two_families_fits_a_gate_and_beyond_it_plans_plain_rrtconnect(tiny, tmp_path):
    checker, _, problems = tiny
    paths = [np.vstack([p.start, (p.start + p.goal) / 2 + [0, -1.0, 0.5, 0, 0, 0], p.goal]) for p in problems]
    library = build_library("irb140", "benchmark+other", problems, paths, (), (0, 3), source=[0, 0, 1])
    assert library.scene_code == "none" and library.scene.shape == (3, 0) and library.families == ("benchmark", "other")
    fitted = fit(library, problems, checker, near=2, random=0)
    gate = fitted.fit_report["gate"]
    assert math.isfinite(fitted.gate) and 0.0 <= gate["under_gate_share"] <= 1.0
    fitted.save(tmp_path / "library.npz")
    back = ExperienceLibrary.load(tmp_path / "library.npz", checker.robot)
    assert (back.gate, back.scene_code, back.source.tolist()) == (fitted.gate, "none", [0, 0, 1])
    # a query farther than the gate from every experience retrieves nothing and draws nothing: plain RRTConnect
    back.gate = -1.0
    p = problems[0]
    checker.set_scene(p.scene)
    sampler = RetrievalSampler(back, checker.robot, p.start, p.goal, p.scene)
    result = plan(checker, p.start, p.goal, planner="RRTConnect", time_limit=5.0, seed=1, sampler=sampler)
    assert sampler.gated and result.solved and result.sampler_calls == 0 and "fell back" in result.seeding
    assert all(checker.motion_valid(a, b, DENSE) for a, b in zip(result.path[:-1], result.path[1:]))
