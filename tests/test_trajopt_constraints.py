"""Limits as objects: limit classes defined here, in the test, are used by both solvers (the compiled
reachability and the SOCP) and met when the result is sampled densely."""

import numpy as np
import pytest

import trajopt
from trajopt import Limits, Path, retime
from trajopt.constraints import JointAcceleration, JointVelocity, RowLimit, Rows, SpeedLimit

V = np.array([1.0, 1.5, 2.0])
A = np.array([2.0, 3.0, 2.5])


class JointSpeedCap(SpeedLimit):
    """|qd_j| <= cap on one joint j (rad/s): a speed limit, s'^2 <= (cap / |q'_j(s)|)^2."""

    name, unit = "joint speed cap", "rad/s"

    def __init__(self, joint: int, cap: float) -> None:
        self.joint, self.cap = joint, cap

    @property
    def joints(self):
        return np.array([self.joint])

    def speed_bound(self, q, dq):
        with np.errstate(divide="ignore"):
            bmax = (self.cap / np.abs(dq[:, self.joint])) ** 2
        return bmax, np.where(np.isfinite(bmax), 0, -1)


class ScaledAcceleration(RowLimit):
    """-1 <= w qdd_j <= 1 on one joint j: a row limit with A = w q'_j, Bq = w q''_j, C = 0."""

    name, unit = "scaled acceleration", "1"

    def __init__(self, joint: int, weight: float) -> None:
        self.joint, self.weight = joint, weight

    @property
    def joints(self):
        return np.array([self.joint])

    def rows(self, pd):
        j, w = self.joint, self.weight
        return Rows(w * pd.dq[:, [j]], w * pd.ddq[:, [j]], np.zeros((len(pd.s), 1)), -1.0, 1.0)


@pytest.fixture(scope="module")
def path():
    rng = np.random.default_rng(4)
    return Path(np.cumsum(rng.uniform(-0.6, 0.6, (7, 3)), axis=0))


def _worst_qd_qdd(traj):
    sm = traj.sample(1e-3)
    return np.max(np.abs(sm.qd), axis=0), np.max(np.abs(sm.qdd), axis=0)


@pytest.mark.parametrize("method", ["fast", "socp"])
def test_a_speed_cap_defined_in_the_test_is_met_by_both_solvers(path, method):
    base = retime(path, Limits(V, A), method=method)
    capped = retime(path, Limits(V, A, extra=[JointSpeedCap(1, 0.3)]), method=method)
    qd, qdd = _worst_qd_qdd(capped)
    assert qd[1] <= 0.3 * 1.005
    assert np.all(qd <= V * 1.005) and np.all(qdd <= A * 1.005)
    assert qd[1] >= 0.3 * 0.99  # the cap binds somewhere
    assert capped.duration > 1.05 * base.duration


def test_both_solvers_agree_on_a_list_of_limit_objects(path):
    # a plain list of limit objects is accepted as well as a Limits
    limits = [JointVelocity(V), JointAcceleration(A), JointSpeedCap(1, 0.3), ScaledAcceleration(0, 4.0)]
    grid = trajopt.make_grid(300, path.knots)
    fast = retime(path, limits, grid=grid, refine=False, method="fast")
    socp = retime(path, limits, grid=grid, refine=False, method="socp")
    assert fast.duration == pytest.approx(socp.duration, rel=1e-4)
    again = retime(path, limits, grid=grid, refine=False, method="fast")
    np.testing.assert_array_equal(again.b, fast.b)  # same input, same result


@pytest.mark.parametrize("method", ["fast", "socp"])
def test_a_row_limit_defined_in_the_test_is_met_when_sampled(path, method):
    # |4 qdd_1| <= 1, i.e. joint 1's acceleration at most 0.25 rad/s^2, tighter than A[0] = 2
    traj = retime(path, Limits(V, A, extra=[ScaledAcceleration(0, 4.0)]), method=method)
    qd, qdd = _worst_qd_qdd(traj)
    assert qdd[0] <= 0.25 * 1.005
    assert qdd[0] >= 0.25 * 0.99
    assert np.all(qd <= V * 1.005) and np.all(qdd <= A * 1.005)
    assert "sampled limits met" in traj.grid_note


def test_the_stand_in_limit_is_named_when_it_makes_a_start_speed_infeasible(path):
    lim = Limits(acceleration=A, extra=[JointSpeedCap(1, 0.3)])
    with pytest.raises(ValueError, match=r"start_speed .* exceeds the joint speed cap limit of joint 2 at s = 0"):
        retime(path, lim, start_speed=5.0)


def test_limit_objects_must_agree_on_the_joints():
    with pytest.raises(ValueError, match="disagree on the number of joints"):
        Limits(V, extra=[JointAcceleration([1.0, 1.0])])
    with pytest.raises(ValueError, match="extra limits must be"):
        Limits(V, extra=[3.0])
    with pytest.raises(ValueError, match="acceleration limits have 2 joints but the path has 3"):
        retime(Path(np.eye(3)), [JointAcceleration([1.0, 1.0])])
