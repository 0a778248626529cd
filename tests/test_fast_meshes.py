"""The fast backend's robot mesh hulls: each inside its bounding capsule (the cull before GJK), and
the support points found by climbing the hull's edges decide as looking at every vertex does."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np

from envs import Robot
from envs.collision.fast import FastChecker, kernels
from planners.mbm_problems import read_folder

MBM = Path(__file__).resolve().parents[1] / "tests" / "data" / "mbm_panda"


def test_every_mesh_hull_is_inside_its_bounding_capsule():
    g = FastChecker("panda")._rg
    for s in range(len(g.link)):
        v = g.verts[int(g.dims[s, 0]): int(g.dims[s, 0] + g.dims[s, 1])]
        half, radius = g.dims[s, 2], g.dims[s, 3]
        along = np.clip(v[:, 2], -half, half)  # the capsule's axis is the shape frame's z axis
        assert np.all(np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + (v[:, 2] - along) ** 2) <= radius)
        assert radius < g.bound[s]  # tighter than the bounding sphere across the axis


def test_climbing_the_hulls_decides_as_scanning_every_vertex(rng):
    robot = Robot.load("panda")
    problem = read_folder(MBM, robot)[2]
    checker = FastChecker(robot, problem.scene)
    assert checker._verts.shape[1] > 3  # the neighbour table is there
    Q = rng.uniform(robot.lower, robot.upper, size=(3000, robot.dof))
    climbed, scanned = np.empty(len(Q), dtype=bool), np.empty(len(Q), dtype=bool)
    kernels.check_rows(Q, climbed, 0, len(Q), *checker._args)
    args = list(checker._args)
    names = list(inspect.signature(kernels.check_rows.py_func).parameters)[4:]  # after Q, out, start, stop
    args[names.index("verts")] = np.ascontiguousarray(checker._verts[:, :3])  # coordinates only: every vertex
    kernels.check_rows(Q, scanned, 0, len(Q), *args)
    assert 0.3 < climbed.mean() < 0.95
    np.testing.assert_array_equal(climbed, scanned)


def test_the_planners_callbacks_decide_as_is_valid_and_edge_valid(rng):
    """OMPL's callbacks on the fast backend (``state_callbacks``: packed arrays, each pair's separating
    direction remembered between calls) answer as ``is_valid`` and ``edge_valid`` (no memory) on a
    random walk through a published scene, where consecutive configurations are close as in a plan,
    and on uniform configurations."""
    from planners.ompl_setup import make_setup

    robot = Robot.load("panda")
    problem = read_folder(MBM, robot)[2]
    checker = FastChecker(robot, problem.scene, margin=0.002)
    setup = make_setup(checker, 0.05, planner="RRTConnect")
    span = robot.upper - robot.lower
    walk = np.asarray(problem.start) + np.cumsum(rng.normal(scale=0.03, size=(1500, robot.dof)) * span, axis=0)
    walk = robot.lower + np.abs((walk - robot.lower) % (2 * span) - span)  # reflected at the limits
    Q = np.vstack([walk, rng.uniform(robot.lower, robot.upper, size=(500, robot.dof))])
    states = [setup.state(q) for q in Q]
    got = np.array([setup.si.isValid(s) for s in states])
    expected = np.array([checker.is_valid(q) for q in Q])
    np.testing.assert_array_equal(got, expected)
    assert 0.2 < expected.mean() < 0.95
    edges = [k for k in range(len(walk) - 1) if expected[k]]  # OMPL's checkMotion assumes s1 valid
    moves = np.array([setup.si.checkMotion(states[k], states[k + 1]) for k in edges])
    np.testing.assert_array_equal(moves, [checker.edge_valid(Q[k], Q[k + 1], 0.05) for k in edges])
    assert 0 < moves.sum() < len(moves)
    axes = kernels.unpack(checker._F, checker._I)[28]
    assert np.count_nonzero(axes.any(axis=1)) > 10  # separating directions were remembered and used
    setup.release()
