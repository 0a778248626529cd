"""Straight motions checked with proven skips (``envs.collision.fast.sweep``, the dense re-check's
kernel): the same verdicts as checking every state, with fewer states checked, on the IRB140's
capsules and the Panda's mesh hulls; and the bound the skips rest on (how far a joint motion can move
any point of a shape) holds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from envs import Robot
from envs.collision.fast import FastChecker, kernels, sweep
from planners.mbm_problems import read_folder

DENSE = math.radians(0.2)
MBM = Path(__file__).resolve().parents[1] / "tests" / "data" / "mbm_panda"


@pytest.fixture(scope="module")
def panda():
    robot = Robot.load("panda")
    problem = read_folder(MBM, robot)[0]  # a bookshelf
    return FastChecker(robot, problem.scene, margin=0.002)


def _dense_motions(checker, rng, count, scale):
    lo, hi = checker.robot.lower, checker.robot.upper
    A = rng.uniform(lo, hi, size=(count, checker.robot.dof))
    B = np.clip(A + rng.normal(scale=scale, size=A.shape), lo, hi)
    steps = np.maximum(1, np.ceil(np.abs(B - A).max(axis=1) / DENSE)).astype(np.int64)
    return A, B, steps


@pytest.mark.parametrize("which", ["irb140", "panda"])
def test_swept_motions_decide_as_checking_every_state(which, panda, rng):
    checker = FastChecker("irb140", "clouded") if which == "irb140" else panda
    A, B, steps = _dense_motions(checker, rng, 150, 0.15)
    every = np.empty(len(A), dtype=bool)
    every_states = kernels.check_motions(A, B, steps, every, *checker._args)  # raked, each state checked
    before = checker.checks
    swept = checker.motions_valid(A, B, steps)
    assert 20 < every.sum() < len(A) - 20  # both verdicts, many times
    np.testing.assert_array_equal(swept, every)
    assert checker.checks - before < every_states / 2  # the skipped states were proven, not checked



@pytest.mark.parametrize("which", ["irb140", "panda"])
def test_a_path_swept_with_shared_vertices_decides_as_checking_every_state(which, panda, rng):
    checker = FastChecker("irb140", "clouded") if which == "irb140" else panda
    lo, hi = checker.robot.lower, checker.robot.upper
    P = rng.uniform(lo, hi, size=checker.robot.dof) + np.cumsum(rng.normal(scale=0.08, size=(120, checker.robot.dof)),
                                                                  axis=0)  # a random walk
    P[60:62, 1] = hi[1] + 0.01  # two vertices past a joint limit
    A, B = P[:-1], P[1:]
    steps = np.maximum(1, np.ceil(np.abs(B - A).max(axis=1) / DENSE)).astype(np.int64)
    every = np.empty(len(A), dtype=bool)
    kernels.check_motions(A, B, steps, every, *checker._args)
    separate = np.empty(len(A), dtype=bool)
    sweep.sweep_motions(A, B, steps, separate, sweep.SKIP_CAP, checker._reach, *checker._args)
    assert 10 < every.sum() < len(A) - 10 and (~((P >= lo) & (P <= hi)).all(axis=1)).any()
    np.testing.assert_array_equal(checker.motions_valid(A, B, steps), every)  # the path: sweep.sweep_path
    np.testing.assert_array_equal(separate, every)

def test_reach_bounds_how_far_a_joint_motion_moves_any_point(panda, rng):
    g, reach = panda._rg, panda._reach
    n, S = panda.robot.dof, len(g.link)
    L, C, R = np.empty((n + 1, 3, 4)), np.zeros((S, 3)), np.zeros((S, 3, 3))

    def points(q):  # every hull vertex of every shape, posed (the hulls are the solids)
        kernels.link_frames(q, g.dh, L)
        kernels.pose_shapes(L, g.link, g.local, C, R, g.kind)
        return [g.verts[int(g.dims[s, 0]): int(g.dims[s, 0] + g.dims[s, 1])] @ R[s].T + C[s] for s in range(S)]

    worst = 0.0
    for _ in range(200):
        a = rng.uniform(g.lower, g.upper)
        b = a + rng.normal(scale=0.02, size=n)
        for s, (pa, pb) in enumerate(zip(points(a), points(b))):
            if g.link[s] == 0:
                continue  # the base does not move
            moved = np.linalg.norm(pb - pa, axis=1).max()
            worst = max(worst, moved / (np.abs(b - a) @ reach[:, s]))
    assert 0.2 < worst <= 1.0  # a bound, and not a loose one
