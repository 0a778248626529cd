"""Jerk-limited retiming (trajopt.jerk): the real solver on small grids, limits met when sampled at 1 kHz."""

import numpy as np
import pytest

from trajopt import Limits, Path, retime
from trajopt.jerk import JerkTrajectory

V = np.array([1.0, 1.5, 2.0])
A = np.array([2.0, 3.0, 2.5])
J = np.array([6.0, 8.0, 8.0])


def inverse_dynamics(q, qd, qdd):
    """A stand-in arm: diagonal inertia, a velocity coupling and gravity on joint 2 (N m)."""
    q, qd, qdd = (np.atleast_2d(x) for x in (q, qd, qdd))
    tau = qdd * np.array([2.0, 1.5, 0.5]) + 0.1 * qd * qd[:, ::-1]
    tau[:, 1] += 9.81 * 0.8 * np.cos(q[:, 1])
    return tau


@pytest.fixture(scope="module")
def path():
    rng = np.random.default_rng(4)
    return Path(np.cumsum(rng.uniform(-0.6, 0.6, (6, 3)), axis=0))


@pytest.fixture(scope="module")
def jerk_traj(path):
    return retime(path, Limits(V, A, jerk=J), grid=80)


def test_jerk_limited_trajectory_meets_every_limit_at_1khz(path, jerk_traj):
    assert isinstance(jerk_traj, JerkTrajectory) and jerk_traj.method == "jerk"
    sm = jerk_traj.sample(1e-3)
    assert np.max(np.abs(sm.qd) / V) <= 1.01
    assert np.max(np.abs(sm.qdd) / A) <= 1.01
    assert np.max(np.abs(sm.qddd) / J) <= 1.01
    assert np.max(np.abs(sm.qddd) / J) >= 0.95  # the jerk limit binds
    # the jerk is the derivative of the sampled acceleration (no steps in qdd)
    fd = np.diff(sm.qdd, axis=0) / np.diff(sm.t)[:, None]
    assert np.max(np.abs(fd) / J) <= 1.02
    np.testing.assert_allclose(sm.q[[0, -1]], path.q(np.array([0.0, 1.0])), atol=1e-12)
    np.testing.assert_allclose(sm.qd[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(sm.qdd[[0, -1]], 0.0, atol=1e-9)


def test_the_gap_to_the_jerk_free_optimum_is_reported(path, jerk_traj):
    free = retime(path, Limits(V, A), grid=jerk_traj.s)
    assert jerk_traj.duration > free.duration
    assert 0.0 < jerk_traj.optimality_gap < 0.5
    hist = jerk_traj.jerk.history
    assert all(b <= a * (1 + 1e-6) for a, b in zip(hist, hist[1:]))  # every round is no slower
    again = retime(path, Limits(V, A, jerk=J), grid=80)
    assert again.duration == jerk_traj.duration  # same input, same result


def test_jerk_with_torque_limits_and_gamma(path):
    tau = np.array([3.0, 9.0, 1.0])
    lim = Limits(V, A, torque=tau, jerk=J)
    fastest = retime(path, lim, inverse_dynamics, grid=60)
    sm = fastest.sample(1e-3)
    assert np.max(np.abs(sm.tau) / tau) <= 1.01 and np.max(np.abs(sm.qddd) / J) <= 1.01
    calm = retime(path, lim, inverse_dynamics, grid=60, gamma=1.0)
    assert calm.duration > fastest.duration


@pytest.mark.parametrize("kw, words", [
    (dict(start_speed=0.1), "rest to rest"), (dict(method="fast"), "method='jerk'"),
    (dict(solver="cvxpy"), "method='jerk'"),
])
def test_bad_jerk_arguments(path, kw, words):
    with pytest.raises(ValueError, match=words):
        retime(path, Limits(V, A, jerk=J), **kw)
    with pytest.raises(ValueError, match="jerk limit of joint 2 must be positive"):
        Limits(V, jerk=[1.0, -1.0, 1.0])


def test_the_compiled_method_agrees_with_the_clarabel_reference(path):
    """The default jerk method (compiled interior point) and the Clarabel sequence of SOCPs solve the same
    convex-concave procedure on the same grid: both feasible when sampled, durations within 0.2%."""
    lim = Limits(V, A, jerk=J)
    fast = retime(path, lim, grid=60, refine=False)
    ref = retime(path, lim, grid=60, refine=False, method="jerk-socp")
    assert fast.method == "jerk" and fast.solver == "interior-point" and ref.solver == "clarabel"
    assert abs(fast.duration / ref.duration - 1.0) < 2e-3
    for traj in (fast, ref):
        sm = traj.sample(1e-3)
        assert max(np.max(np.abs(sm.qd) / V), np.max(np.abs(sm.qdd) / A), np.max(np.abs(sm.qddd) / J)) <= 1.01
    with pytest.raises(ValueError, match="time-optimal only"):
        retime(path, lim, inverse_dynamics, grid=60, method="jerk", gamma=0.5)


def test_the_trajectory_csv_carries_the_jerk(jerk_traj, tmp_path):
    from trajopt import load_csv

    sm = jerk_traj.sample(0.01)
    back = load_csv(sm.save_csv(tmp_path / "jerk.csv"))
    assert (tmp_path / "jerk.csv").read_text().splitlines()[0].endswith("qddd1,qddd2,qddd3")
    np.testing.assert_allclose(back.qddd, sm.qddd, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(back.qdd, sm.qdd, rtol=1e-9, atol=1e-9)
    assert back.tau is None
