"""planners.plan (module planners.planning): dense-checked paths on the standard scenes, seeds, input errors,
every planner of the bindings, pose goals, unreachable goals."""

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
from planners import InvalidQuery, PlannerParamError, UnknownPlanner, plan
from scenes import Scene, SceneObject

PI = math.pi
THESIS_START = [-PI, 0, 0, 0, 0, 0]
THESIS_GOAL = [PI, 0, 0, 0, 0, 0]
A = [-1.2, 0.3, -0.2, 0, 0.8, 0]
B = [1.2, 0.3, -0.2, 0, 0.8, 0]
C = [0.0, 0.6, 0.3, 0, -0.9, 0]
E = [-2.5, 0.2, -0.5, 1.0, 0.5, 0]
I_ = [-PI / 2, 0.5, -0.3, 0, 0.5, 0]
J = [PI / 2, 0.5, -0.3, 0, 0.5, 0]
EASY = ([0.5, 0.2, -0.3, 0, 0.5, 0], [-0.5, 0.1, 0.2, 0.5, -0.4, 1.0])  # in "table"

#: One query per standard scene; the straight segment is blocked in all but "table" (a table alone
#: blocks none of these).
QUERIES = {
    "benchmark": (THESIS_START, THESIS_GOAL),
    "clouded": (A, B),
    "conveyor": (I_, J),
    "airbox": (C, J),
    "table": (A, E),
}

DENSE = math.radians(0.2)


def dense_valid(world, P, step=DENSE) -> bool:
    """Every configuration on every segment, at most ``step`` rad apart per joint, passes is_valid."""
    for a, b in zip(P[:-1], P[1:]):
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / step))
        for t in np.linspace(0.0, 1.0, n + 1):
            if not world.is_valid(a + (b - a) * t):
                return False
    return True


def assert_good_path(world, result, start, goal, min_states=20):
    assert result.solved and result.exact, result.report()
    P = result.path
    assert P.ndim == 2 and P.shape[1] == 6 and len(P) >= min_states
    assert np.array_equal(P[0], np.asarray(start, dtype=float))
    assert np.array_equal(P[-1], np.asarray(goal, dtype=float))
    assert dense_valid(world, P)
    assert result.length == pytest.approx(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))


@pytest.mark.parametrize("scene", sorted(QUERIES))
def test_plans_are_collision_free_on_the_standard_scenes(make_world, scene):
    world = make_world(scene)
    start, goal = QUERIES[scene]
    assert world.is_valid(start) and world.is_valid(goal)
    if scene != "table":
        assert not world.motion_valid(start, goal)  # a real query: the straight segment collides
    checks0 = world.checks
    result = plan(world, start, goal, seed=1, time_limit=10.0)
    assert result.checks == world.checks - checks0 > 0
    assert_good_path(world, result, start, goal)
    assert result.status == "Exact solution"
    assert result.planner == "RRTConnect"
    assert result.states_before_simplify >= 2 and result.states_after_simplify >= 2
    assert set(result.step_times) >= {"reduceVertices", "collapseCloseVertices", "smoothBSpline", "verify"}
    assert result.simplify_time == pytest.approx(sum(result.step_times.values()))
    assert result.resolution == planners.DEFAULT_RESOLUTION
    assert result.resolution_fraction == pytest.approx(result.resolution / 18.31265, rel=1e-5)
    assert result.planning_time < 10.0


def test_same_seed_same_path_and_other_seeds_differ(make_world):
    world = make_world("benchmark")
    a = plan(world, THESIS_START, THESIS_GOAL, seed=7)
    b = plan(world, THESIS_START, THESIS_GOAL, seed=7)
    assert np.array_equal(a.path, b.path)
    assert a.states_before_simplify == b.states_before_simplify
    others = [plan(world, THESIS_START, THESIS_GOAL, seed=s).path for s in (8, 9, 10)]
    assert any(p.shape != a.path.shape or not np.array_equal(p, a.path) for p in others)


def test_options_min_states_simplify_and_params(make_world):
    world = make_world("clouded")
    r = plan(world, A, B, seed=2, min_states=80)
    assert len(r.path) >= 80 and r.solved
    raw = plan(world, A, B, seed=2, simplify=False)
    assert raw.solved and raw.simplified == "none" and raw.states_after_simplify == raw.states_before_simplify
    assert dense_valid(world, raw.path) and len(raw.path) >= 20
    om = plan(world, A, B, seed=2, simplify="ompl")
    assert om.solved and "simplifySolution" in om.step_times
    assert_good_path(world, om, A, B)
    ranged = plan(world, A, B, seed=2, range=0.5, planner="RRT", goal_bias=0.2)
    assert ranged.params["range"] == "0.5" and ranged.params["goal_bias"] == "0.2"
    fine = plan(world, A, B, seed=2, resolution=0.02)
    assert fine.resolution == 0.02 and fine.solved


def test_pose_goal(make_world, robot):
    world = make_world("clouded")
    q_goal = np.array(B)
    T = robot.fk(q_goal)
    for kwargs in ({"goal_pose": T}, {"goal": T}):
        r = plan(world, A, seed=3, **kwargs)
        assert r.solved
        assert np.allclose(robot.fk(r.path[-1]), T, atol=1e-9)
        assert np.array_equal(r.goal, r.path[-1])
        assert dense_valid(world, r.path)
    with pytest.raises(InvalidQuery, match="goal pose is unreachable"):
        plan(world, A, goal_pose=planners.pose_matrix(3.0, 0, 0.5, 0, 0, 0))
    with pytest.raises(ValueError, match="not both"):
        plan(world, A, B, goal_pose=T)


@pytest.mark.parametrize(
    "start, goal, match",
    [
        ([0, 0, 0, 0, 0], B, r"^start must have 6 joint values"),
        ([0, 0, 0, 0, 0, 0, 0], B, r"^start must have 6 joint values"),
        ([0, 0, math.nan, 0, 0, 0], B, r"^start joint 3 is nan"),
        (A, [0, 0, 0, 0, 0, math.inf], r"^goal joint 6 is inf"),
        (A, [0, 3.0, 0, 0, 0, 0], r"^goal configuration is invalid: joint 2 = 3\.0000 rad .* outside its limits"),
        (A, "abc", r"^goal must be 6 numbers"),
    ],
)
def test_bad_queries_are_refused_before_planning(make_world, start, goal, match):
    world = make_world("clouded")
    checks = world.checks
    with pytest.raises(InvalidQuery, match=match) as info:
        plan(world, start, goal)
    assert info.value.which in ("start", "goal")
    assert world.checks - checks <= 2  # the start and goal checks at most: no planning happened


def test_start_in_collision_names_the_link_pair(make_world):
    world = make_world("benchmark")
    folded = [0.0, 1.9, -2.5, 0, 0, 0]  # forearm folded into the crate
    reason = world.why_invalid(folded)
    assert reason is not None
    with pytest.raises(InvalidQuery, match=r"^start configuration is invalid: collision: link_\d touches crate"):
        plan(world, folded, THESIS_GOAL)
    tucked = [0.0, -1.0, -3.9, 0, 0, 0]  # arm leaned back, forearm folded down onto the base
    with pytest.raises(InvalidQuery, match=r"^goal configuration is invalid: self-collision: base_link touches link_6"):
        plan(world, THESIS_START, tucked)


def test_unknown_planner_and_parameters(make_world):
    world = make_world("table")
    with pytest.raises(UnknownPlanner, match="valid planners: RRT, RRTConnect, KPIECE1"):
        plan(world, *EASY, planner="RRTconnekt")
    with pytest.raises(UnknownPlanner, match="did you mean 'RRTConnect'"):
        plan(world, *EASY, planner="rrtconnect")
    with pytest.raises(UnknownPlanner, match="not exposed by the OMPL 2.0.1 Python bindings"):
        plan(world, *EASY, planner="LazyRRT")
    with pytest.raises(PlannerParamError, match=r"no parameter 'rnage'; valid parameters: intermediate_states, range"):
        plan(world, *EASY, rnage=1.0)
    with pytest.raises(PlannerParamError, match="must be a number"):
        plan(world, *EASY, range="far")
    with pytest.raises(PlannerParamError, match="boolean"):
        plan(world, *EASY, planner="RRT", intermediate_states="maybe")
    with pytest.raises(PlannerParamError, match="no setter"):
        plan(world, *EASY, planner="BFMT", balanced=True)
    for bad in ({"time_limit": 0}, {"time_limit": math.nan}, {"min_states": 1}, {"resolution": -1},
                {"simplify": "yes"}, {"seed": 1.5}):
        with pytest.raises(ValueError):
            plan(world, *EASY, **bad)
    with pytest.raises(ValueError, match=r"simplify must be True, False, 'thesis' or 'ompl', got 'yes'"):
        plan(world, *EASY, simplify="yes")
    assert "range" in planners.planner_params("RRTConnect")
    assert "num_samples" in planners.planner_params("FMT")


# FMT and BFMT sample a fixed batch first; fewer samples keep this test fast.
_FAST = {"FMT": {"num_samples": 150}, "BFMT": {"num_samples": 150}}


@pytest.mark.parametrize("name", planners.PLANNERS)
def test_every_planner_of_the_bindings_runs(make_world, name):
    world = make_world("table")
    start, goal = A, E
    # Every planner returns at its first exact solution, so the limit is only a ceiling: generous, so
    # that a loaded machine cannot turn a solvable query into a "Timeout" (FMT and BFMT did at 2 s).
    r = plan(world, start, goal, planner=name, time_limit=60.0, seed=5, **_FAST.get(name, {}))
    assert r.planner == name and r.status
    if r.solved:
        assert_good_path(world, r, start, goal)
    else:
        assert r.path.shape == (0, 6)
    assert r.solved, f"{name}: {r.status}"


def test_aorrtc_straight_segment_workaround(make_world):
    world = make_world("table")
    assert world.motion_valid(*EASY)
    r = plan(world, *EASY, planner="AORRTC", time_limit=1.0, seed=1)
    assert r.solved and any("AORRTC" in n for n in r.notes)
    assert_good_path(world, r, *EASY)


def _walled_scene() -> Scene:
    """A wall in front of the robot that link 1 hits for every q1 in [-90, 90] deg; joint 1 stops at
    +-180 deg (no wrap), so q1 = -135 deg and q1 = +135 deg are both valid but not connected."""
    def box(name, lo, hi):
        lo, hi = np.array(lo, float), np.array(hi, float)
        return SceneObject(name, "box", tuple(hi - lo), tuple((hi + lo) / 2), role="wall")

    return Scene("walled", (
        scenes.load("table")["floor"],
        box("wall_high", [0.15, -0.01, 0.19], [2.0, 0.01, 2.0]),
        box("wall_low", [0.20, -0.01, 0.0], [2.0, 0.01, 0.19]),
    ))


@pytest.mark.parametrize("name", ["RRTConnect", "KPIECE1", "PRM"])
def test_unreachable_goal_is_not_solved(make_world, name):
    world = make_world(_walled_scene())
    start, goal = [-3 * PI / 4, 0, 0, 0, 0, 0], [3 * PI / 4, 0, 0, 0, 0, 0]
    assert world.is_valid(start) and world.is_valid(goal)
    assert not world.is_valid([0, 0.3, -2.0, 0, 0, 0])  # link 1 itself is in the wall at q1 = 0
    r = plan(world, start, goal, planner=name, time_limit=1.0, seed=1)  # returns when the limit is spent
    assert not r.solved and not r.exact
    assert r.path.shape == (0, 6)
    assert r.status in ("Timeout", "Approximate solution")
    if name == "KPIECE1":
        assert r.status == "Approximate solution"  # reported, never accepted (thesis 3.4.4)


def test_repair_replans_a_colliding_segment(make_world):
    from planners import Plan, PlanRequest
    from planners.planning import solve
    from planners.postprocess import repair

    world = make_world("benchmark")
    P = np.array([THESIS_START, THESIS_GOAL], dtype=float)  # straight through the pillars
    note = Plan(path=P, solved=False, exact=True, status="", planner="RRTConnect", planning_time=0.0)
    request = PlanRequest(checker=world, start=P[0], goals=(P[-1],), time_limit=5.0, resolution=0.05,
                          verify_resolution=DENSE)
    fixed = repair(request, P, [0], note, solve)
    assert fixed is not None and np.array_equal(fixed[0], P[0]) and np.array_equal(fixed[-1], P[-1])
    assert dense_valid(world, fixed)
    assert "re-planned" in note.notes[-1]


def test_no_nanobind_leak_warnings_at_exit(tmp_path):
    script = textwrap.dedent(
        """
        import math, planners, scenes
        from envs import World
        world = World("irb140", scenes.load("benchmark"))
        r = planners.plan(world, [-math.pi, 0, 0, 0, 0, 0], [math.pi, 0, 0, 0, 0, 0], seed=1)
        r2 = planners.plan(world, [-math.pi, 0, 0, 0, 0, 0], [math.pi, 0, 0, 0, 0, 0], planner="BITstar", seed=1)
        print(r.solved, r2.solved)
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True"]
    assert "leak" not in out.stderr, out.stderr


def test_a_smoothed_path_that_fails_the_dense_check_is_never_returned(make_world, monkeypatch):
    import planners.postprocess as post

    world = make_world("benchmark")
    real = post.bad_segments
    calls = []

    def fail_first(world_, P, step):  # pretend the smoothed path grazes an obstacle
        calls.append(len(P))
        return [0] if len(calls) == 1 else real(world_, P, step)

    monkeypatch.setattr(post, "bad_segments", fail_first)
    r = plan(world, THESIS_START, THESIS_GOAL, seed=4)
    assert len(calls) == 2 and r.solved
    assert r.simplified.endswith("(smoothing rejected)") and "failed the dense re-check" in r.notes[0]
    assert r.states_after_simplify == calls[1]
    assert_good_path(world, r, THESIS_START, THESIS_GOAL)


def test_a_time_limit_beyond_a_week_is_refused_not_a_timeout():
    # hostile report M3: --time 1e30 overflowed OMPL's clock and reported 'Timeout' at once
    with envs.make_checker("irb140", "benchmark", backend="fast") as checker:
        with pytest.raises(ValueError, match="time_limit must be at most 604800 s"):
            planners.plan(checker, np.zeros(6), np.full(6, 0.1), time_limit=1e30)
