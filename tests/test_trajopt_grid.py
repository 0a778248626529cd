"""The compiled spline, the vectorised grid and the grid at a cusp (a path out and back through a state)."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import trajopt
from trajopt import Limits, Path, retime
from trajopt.grid import _fill, refine, split_pieces


@pytest.mark.parametrize("bc", ["tangent", "natural", "not-a-knot"])
def test_the_compiled_spline_is_scipys_cubic_spline(bc):
    states = np.cumsum(np.random.default_rng(3).normal(size=(25, 4)), axis=0)
    p = Path(states, bc_type=bc)
    k = p.knots
    if bc == "tangent":
        bc = ((1, (states[1] - states[0]) / k[1]), (1, (states[-1] - states[-2]) / (1 - k[-2])))
    ref = CubicSpline(k, p.states, axis=0, bc_type=bc)
    s = np.linspace(0, 1, 2001)
    for order in range(4):
        scale = np.max(np.abs(ref(s, order)))
        np.testing.assert_allclose(p(s, order), ref(s, order), atol=1e-11 * scale)
    assert p.q(0.25).shape == (4,) and p.derivatives(s, 3).shape == (4, 2001, 4)


def test_fill_equals_linspace_and_keeps_every_knot():
    knots = np.array([0.0, 0.13, 0.37, 0.371, 1.0])
    pieces = np.array([3, 1, 5, 7])
    ref = np.concatenate([knots[:1]] + [np.linspace(knots[j], knots[j + 1], m + 1)[1:] for j, m in enumerate(pieces)])
    out = _fill(knots, pieces)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-15)
    assert np.all(np.isin(knots, out))


def test_refine_splits_by_the_expected_excess():
    s = np.array([0.0, 0.5, 1.0])
    assert list(split_pieces(np.array([1.063, 1.0]), 0.001)) == [8, 2]
    np.testing.assert_allclose(refine(s, np.array([True, False]), None, np.array([4, 2])),
                               [0.0, 0.125, 0.25, 0.375, 0.5, 1.0])


def test_a_cusp_gets_a_bounded_grid_and_meets_the_limits():
    # home -> pick -> home: q'(s) = 0 at the pick state; the grid used to divide by |q'| there
    home, pick = np.zeros(6), np.array([0.8, -0.4, 0.3, 0.0, 0.5, -0.2])
    p = Path([home, pick, home])
    assert np.allclose(p.dq(0.5), 0.0)
    s = trajopt.auto_grid(p)
    assert len(s) < 400
    v, a = np.full(6, 1.0), np.full(6, 2.0)
    traj = retime(p, Limits(v, a))
    sm = traj.sample(1e-3)
    assert np.max(np.abs(sm.qd) / v) <= 1.005 and np.max(np.abs(sm.qdd) / a) <= 1.005
    np.testing.assert_allclose(sm.q[-1], home, atol=1e-12)
    assert traj.duration == retime(p, Limits(v, a)).duration  # same input, same result


def test_a_refinement_round_reuses_path_data_and_checks_with_the_same_result_as_from_scratch():
    """The refinement keeps the previous grid's path data (q, q', q'', m, c, g) and the check results of
    unchanged intervals: both must equal what a fresh evaluation on the refined grid gives."""
    from trajopt.dynamics import extend_path_dynamics, path_dynamics
    from trajopt.grid import limit_excess

    rng = np.random.default_rng(5)
    path = Path(np.cumsum(rng.normal(scale=0.4, size=(30, 3)), axis=0))

    def inverse_dynamics(q, qd, qdd):  # a batched toy arm: inertia depends on q, velocity product terms, gravity
        return (2.0 + np.cos(q)) * qdd + 0.3 * qd * qd[..., ::-1] + 4.0 * np.sin(q)

    lim = Limits(velocity=np.full(3, 2.0), acceleration=np.full(3, 5.0), torque=np.full(3, 40.0))
    first = retime(path, lim, inverse_dynamics, grid=120, refine=False)
    ex = limit_excess(first)
    bad = ex.ratio > 1.002
    assert bad.any()  # the coarse grid overshoots somewhere, so there is a round to test
    s2 = refine(first.s, bad, path.knots, split_pieces(ex.ratio, 0.001))
    pd1 = path_dynamics(path, first.s, inverse_dynamics)
    pd2, fresh = extend_path_dynamics(path, pd1, s2, inverse_dynamics, True), path_dynamics(path, s2, inverse_dynamics)
    for name in ("q", "dq", "ddq", "m", "c", "g"):
        np.testing.assert_array_equal(getattr(pd2, name), getattr(fresh, name))
    second = retime(path, lim, inverse_dynamics, grid=s2, refine=False)
    again, full = limit_excess(second, ex), limit_excess(second)
    np.testing.assert_array_equal(again.ratio, full.ratio)
    assert (again.worst, again.kind, again.joint, again.s) == (full.worst, full.kind, full.joint, full.s)
    # and the default refined call meets the limits when sampled at 1 kHz
    traj = retime(path, lim, inverse_dynamics, grid=120)
    sm = traj.sample(1e-3)
    assert np.max(np.abs(sm.qdd) / 5.0) < 1.005 and np.max(np.abs(sm.qd) / 2.0) < 1.005
    assert np.max(np.abs(sm.tau) / 40.0) < 1.005


def test_the_compiled_joint_limit_check_equals_the_limit_objects_check():
    """The sampled check runs per-joint velocity, acceleration and torque limits in one compiled pass; the
    same limits as plain subclasses (checked through their ``sampled``) must give the same ratios, limit,
    joint and place."""
    from trajopt.constraints import JointAcceleration, JointTorque, JointVelocity
    from trajopt.grid import limit_excess

    class V(JointVelocity):
        pass

    class A(JointAcceleration):
        pass

    class T(JointTorque):
        pass

    path = Path(np.cumsum(np.random.default_rng(7).normal(scale=0.4, size=(20, 3)), axis=0))

    def inverse_dynamics(q, qd, qdd):
        return (2.0 + np.cos(q)) * qdd + 0.3 * qd * qd[..., ::-1] + 4.0 * np.sin(q)

    v, a, tau = np.full(3, 2.0), (np.full(3, -4.0), np.full(3, 5.0)), np.full(3, 30.0)
    named = retime(path, Limits(v, a, tau), inverse_dynamics, grid=80, refine=False)
    objects = retime(path, [V(v), A(a), T(tau)], inverse_dynamics, grid=80, refine=False)
    np.testing.assert_array_equal(named.b, objects.b)
    fast, generic = limit_excess(named), limit_excess(objects)
    np.testing.assert_allclose(fast.ratio, generic.ratio, rtol=1e-13, atol=0)
    assert fast.worst > 1.0 and (fast.kind, fast.joint, fast.s) == (generic.kind, generic.joint, generic.s)
