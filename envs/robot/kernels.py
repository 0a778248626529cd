"""Compiled (numba, cached on disk) forward kinematics of a standard-DH arm: the DH frames of a batch
of configurations, the flange's geometric Jacobian, and the damped-least-squares step that moves the
flange by a Cartesian displacement (the Cartesian action of the envs). ``Robot.dh_frames``,
``Robot.fk`` and ``Robot.jacobian`` run on these kernels.

The DH table is an (n, 5) array, one row per joint: ``d`` (m), ``a`` (m), ``cos alpha``, ``sin alpha``,
``offset`` (rad) (``dh_table(robot)``); DH frame i = DH frame i-1 ``Rz(q_i + offset_i) Tz(d_i) Tx(a_i)
Rx(alpha_i)``, DH frame 0 the base. Frames are 4x4 homogeneous transforms in metres. The results equal the
numpy product ``frames[i] = frames[i-1] @ dh(...)`` to rounding (``tests/test_robot_kernels.py``: 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def dh_table(d: np.ndarray, a: np.ndarray, alpha: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """The kernels' (n, 5) float64 DH table from the robot's per-joint arrays (m, m, rad, rad)."""
    n = len(d)
    out = np.empty((n, 5))
    for i in range(n):
        out[i] = (float(d[i]), float(a[i]), math.cos(float(alpha[i])), math.sin(float(alpha[i])), float(offset[i]))
    return out


@njit(cache=True)
def chain(q, dh, F):
    """DH frames 0..n of one configuration ``q`` ((n,) rad) into ``F`` ((n+1, 4, 4))."""
    n = q.shape[0]
    for r in range(4):
        for c in range(4):
            F[0, r, c] = 1.0 if r == c else 0.0
    for i in range(n):
        th = q[i] + dh[i, 4]
        ct, st = math.cos(th), math.sin(th)
        d, a, ca, sa = dh[i, 0], dh[i, 1], dh[i, 2], dh[i, 3]
        # T = Rz(th) Tz(d) Tx(a) Rx(alpha), as envs.robot.transforms.dh builds it
        t00, t01, t02, t03 = ct, -st * ca, st * sa, a * ct
        t10, t11, t12, t13 = st, ct * ca, -ct * sa, a * st
        t21, t22, t23 = sa, ca, d
        for r in range(3):
            p0, p1, p2 = F[i, r, 0], F[i, r, 1], F[i, r, 2]
            F[i + 1, r, 0] = p0 * t00 + p1 * t10
            F[i + 1, r, 1] = p0 * t01 + p1 * t11 + p2 * t21
            F[i + 1, r, 2] = p0 * t02 + p1 * t12 + p2 * t22
            F[i + 1, r, 3] = p0 * t03 + p1 * t13 + p2 * t23 + F[i, r, 3]
        F[i + 1, 3, 0], F[i + 1, 3, 1], F[i + 1, 3, 2], F[i + 1, 3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True)
def chain_batch(Q, dh, out):
    """``chain`` of every row of ``Q`` ((m, n) rad) into ``out`` ((m, n+1, 4, 4))."""
    for k in range(Q.shape[0]):
        chain(Q[k], dh, out[k])


@njit(cache=True)
def jacobian_from(F, J):
    """The flange's geometric Jacobian ``J`` ((6, n): linear rows 0-2 in m/rad, angular rows 3-5) from
    the DH frames ``F`` ((n+1, 4, 4)): joint i turns about the z axis of DH frame i-1."""
    n = F.shape[0] - 1
    ex, ey, ez = F[n, 0, 3], F[n, 1, 3], F[n, 2, 3]
    for i in range(n):
        zx, zy, zz = F[i, 0, 2], F[i, 1, 2], F[i, 2, 2]
        rx, ry, rz = ex - F[i, 0, 3], ey - F[i, 1, 3], ez - F[i, 2, 3]
        J[0, i] = zy * rz - zz * ry
        J[1, i] = zz * rx - zx * rz
        J[2, i] = zx * ry - zy * rx
        J[3, i], J[4, i], J[5, i] = zx, zy, zz


@njit(cache=True)
def jacobian(q, dh, J):
    """The flange's geometric Jacobian at ``q`` ((n,) rad) into ``J`` ((6, n))."""
    F = np.empty((q.shape[0] + 1, 4, 4))
    chain(q, dh, F)
    jacobian_from(F, J)


@njit(cache=True)
def _solve3(A, b, y):
    """``y`` = A^-1 b for a symmetric positive definite 3x3 ``A`` (Cholesky)."""
    l00 = math.sqrt(A[0, 0])
    l10 = A[1, 0] / l00
    l20 = A[2, 0] / l00
    l11 = math.sqrt(A[1, 1] - l10 * l10)
    l21 = (A[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(A[2, 2] - l20 * l20 - l21 * l21)
    z0 = b[0] / l00
    z1 = (b[1] - l10 * z0) / l11
    z2 = (b[2] - l20 * z0 - l21 * z1) / l22
    y[2] = z2 / l22
    y[1] = (z1 - l21 * y[2]) / l11
    y[0] = (z0 - l10 * y[1] - l20 * y[2]) / l00


@njit(cache=True)
def cartesian_target(q, dx, dh, max_step, damping, iterations, out, F, J):
    """The configuration ``out`` ((n,) rad) that moves the flange origin by ``dx`` ((3,) m, base frame)
    from ``q``: damped least squares ``dq = J^T (J J^T + damping^2 I)^-1 e`` on the (3, n) position
    Jacobian, re-linearised ``iterations`` times at the new configuration, then the step scaled down as
    a whole so that no joint moves more than ``max_step`` ((n,) rad). ``F`` ((n+1, 4, 4)) and ``J``
    ((6, n)) are scratch."""
    _dls(q, dx, dh, max_step, max_step, False, max_step, damping, iterations, out, F, J)


@njit(cache=True)
def cartesian_target_locked(q, dx, dh, lower, upper, max_step, damping, iterations, out, F, J):
    """``cartesian_target`` within the joint limits ``lower`` / ``upper`` ((n,) rad; ``q`` inside them):
    a joint that the step would take past a limit is set to that limit and locked there, and the rest of
    the displacement is solved again with the other joints (one extra linearisation per joint locked), so
    that the flange keeps moving as asked where a clipped step would stall it."""
    _dls(q, dx, dh, lower, upper, True, max_step, damping, iterations, out, F, J)


@njit(cache=True)
def _dls(q, dx, dh, lower, upper, lock, max_step, damping, iterations, out, F, J):
    n = q.shape[0]
    chain(q, dh, F)
    gx, gy, gz = F[n, 0, 3] + dx[0], F[n, 1, 3] + dx[1], F[n, 2, 3] + dx[2]
    for i in range(n):
        out[i] = q[i]
    A = np.empty((3, 3))
    e = np.empty(3)
    y = np.empty(3)
    active = np.ones(n, np.bool_)
    d2 = damping * damping
    it, linearised = 0, True  # the first linearisation is at q, whose frames F already holds
    while it < iterations:
        if not linearised:
            chain(out, dh, F)
        linearised = False
        jacobian_from(F, J)
        for k in range(n):
            if not active[k]:
                J[0, k], J[1, k], J[2, k] = 0.0, 0.0, 0.0
        e[0], e[1], e[2] = gx - F[n, 0, 3], gy - F[n, 1, 3], gz - F[n, 2, 3]
        for r in range(3):
            for c in range(3):
                s = 0.0
                for k in range(n):
                    s += J[r, k] * J[c, k]
                A[r, c] = s + (d2 if r == c else 0.0)
        _solve3(A, e, y)
        for k in range(n):
            out[k] += J[0, k] * y[0] + J[1, k] * y[1] + J[2, k] * y[2]
        locked = False
        if lock:
            for k in range(n):
                if active[k] and (out[k] < lower[k] or out[k] > upper[k]):
                    out[k] = lower[k] if out[k] < lower[k] else upper[k]
                    active[k] = False
                    locked = True
        if not locked:  # a newly locked joint buys one more linearisation
            it += 1
    over = 0.0
    for k in range(n):
        over = max(over, abs(out[k] - q[k]) / max_step[k])
    if over > 1.0:
        for k in range(n):
            out[k] = q[k] + (out[k] - q[k]) / over


@njit(cache=True)
def cartesian_targets(Q, DX, dh, max_step, damping, iterations, out):
    """``cartesian_target`` of every row: ``Q`` (m, n) rad, ``DX`` (m, 3) m, into ``out`` (m, n)."""
    n = Q.shape[1]
    F = np.empty((n + 1, 4, 4))
    J = np.empty((6, n))
    for k in range(Q.shape[0]):
        _dls(Q[k], DX[k], dh, max_step, max_step, False, max_step, damping, iterations, out[k], F, J)


@njit(cache=True)
def cartesian_targets_locked(Q, DX, dh, lower, upper, max_step, damping, iterations, out):
    """``cartesian_target_locked`` of every row: ``Q`` (m, n) rad, ``DX`` (m, 3) m, into ``out`` (m, n)."""
    n = Q.shape[1]
    F = np.empty((n + 1, 4, 4))
    J = np.empty((6, n))
    for k in range(Q.shape[0]):
        _dls(Q[k], DX[k], dh, lower, upper, True, max_step, damping, iterations, out[k], F, J)


@njit(cache=True)
def flange_positions(Q, dh, out):
    """Flange origins ``out`` ((m, 3) m, base frame) of the rows of ``Q`` ((m, n) rad)."""
    n = Q.shape[1]
    F = np.empty((n + 1, 4, 4))
    for k in range(Q.shape[0]):
        chain(Q[k], dh, F)
        out[k, 0], out[k, 1], out[k, 2] = F[n, 0, 3], F[n, 1, 3], F[n, 2, 3]
