"""Compiled (numba, cached on disk) kinematics of a joint chain, for robots without a DH table (a URDF
robot; ``envs.robot.kernels`` is the DH robots'): the flange pose and geometric Jacobian, one
damped-least-squares IK attempt (``envs.robot.numerical_ik``), the flange positions of a batch and the
Cartesian step of the envs' Cartesian action (``envs.gym.actions``). ``numerical_ik.chain_arrays(robot)``
builds the chain.

A chain is ``origins`` ((n, 4, 4): joint i's fixed transform from body i to its joint frame, m),
``axes`` ((n, 3): the joint axis in its joint frame, unit), ``prismatic`` ((n,): 1.0 for a sliding
joint, 0.0 for a turning one) and ``tip`` ((4, 4): the flange in body n's frame): body i + 1 = body i
``origins[i]`` times the joint's motion (a turn of ``q_i`` rad about, or a slide of ``q_i`` m along, its
axis), body 0 the base, exactly as ``Robot.fk`` composes a URDF robot's chain.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def pose_jacobian(q, origins, axes, prismatic, tip, R, p, J):
    """Flange rotation ``R`` ((3, 3)), position ``p`` ((3,) m) and Jacobian ``J`` ((6, n): linear rows
    then angular, base frame) of the chain at ``q`` ((n,))."""
    n = q.shape[0]
    Rb = np.eye(3)
    pb = np.zeros(3)
    A = np.empty((n, 3))
    O = np.empty((n, 3))
    M = np.empty((3, 3))
    pj = np.empty(3)
    Rj = np.empty((3, 3))
    a = np.empty(3)
    for i in range(n):
        for r in range(3):
            pj[r] = pb[r] + Rb[r, 0] * origins[i, 0, 3] + Rb[r, 1] * origins[i, 1, 3] + Rb[r, 2] * origins[i, 2, 3]
            for c in range(3):
                Rj[r, c] = Rb[r, 0] * origins[i, 0, c] + Rb[r, 1] * origins[i, 1, c] + Rb[r, 2] * origins[i, 2, c]
        for r in range(3):
            a[r] = Rj[r, 0] * axes[i, 0] + Rj[r, 1] * axes[i, 1] + Rj[r, 2] * axes[i, 2]
        A[i] = a
        O[i] = pj
        if prismatic[i] > 0.5:
            pb = pj + a * q[i]
            Rb = Rj.copy()
        else:
            x, y, z = axes[i, 0], axes[i, 1], axes[i, 2]
            c, s = math.cos(q[i]), math.sin(q[i])
            t = 1.0 - c
            M[0, 0], M[0, 1], M[0, 2] = c + t * x * x, t * x * y - s * z, t * x * z + s * y
            M[1, 0], M[1, 1], M[1, 2] = t * x * y + s * z, c + t * y * y, t * y * z - s * x
            M[2, 0], M[2, 1], M[2, 2] = t * x * z - s * y, t * y * z + s * x, c + t * z * z
            pb = pj.copy()
            Rb = Rj @ M
    for r in range(3):
        p[r] = pb[r] + Rb[r, 0] * tip[0, 3] + Rb[r, 1] * tip[1, 3] + Rb[r, 2] * tip[2, 3]
        for c in range(3):
            R[r, c] = Rb[r, 0] * tip[0, c] + Rb[r, 1] * tip[1, c] + Rb[r, 2] * tip[2, c]
    for i in range(n):
        a = A[i]
        if prismatic[i] > 0.5:
            J[0, i], J[1, i], J[2, i] = a[0], a[1], a[2]
            J[3, i] = J[4, i] = J[5, i] = 0.0
        else:
            r0, r1, r2 = p[0] - O[i, 0], p[1] - O[i, 1], p[2] - O[i, 2]
            J[0, i] = a[1] * r2 - a[2] * r1
            J[1, i] = a[2] * r0 - a[0] * r2
            J[2, i] = a[0] * r1 - a[1] * r0
            J[3, i], J[4, i], J[5, i] = a[0], a[1], a[2]


@njit(cache=True)
def rotation_vector(R, out):
    """The rotation vector ``out`` ((3,) rad: axis times angle, angle in [0, pi]) of the rotation ``R``."""
    cos = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0
    cos = min(1.0, max(-1.0, cos))
    angle = math.acos(cos)
    sx, sy, sz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    if angle < 1e-7:
        out[0], out[1], out[2] = 0.5 * sx, 0.5 * sy, 0.5 * sz
    elif math.pi - angle > 1e-4:
        f = angle / (2.0 * math.sin(angle))
        out[0], out[1], out[2] = f * sx, f * sy, f * sz
    else:  # near a half turn: the axis from (R + I) / 2's largest diagonal column
        k = 0
        for j in range(1, 3):
            if R[j, j] > R[k, k]:
                k = j
        bkk = max((R[k, k] + 1.0) / 2.0, 1e-300)
        ax = np.empty(3)
        for j in range(3):
            ax[j] = ((R[j, k] + (1.0 if j == k else 0.0)) / 2.0) / math.sqrt(bkk)
        if sx * ax[0] + sy * ax[1] + sz * ax[2] < 0.0:
            ax = -ax
        norm = math.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        for j in range(3):
            out[j] = angle * ax[j] / norm


@njit(cache=True)
def attempt(q, target, origins, axes, prismatic, tip, lower, upper, iterations, position_tol, orientation_tol,
            damping, max_step, err):
    """One damped-least-squares descent from ``q`` ((n,), updated in place) to the flange pose
    ``target`` (4x4): at most ``iterations`` steps ``dq = J^T (J J^T + lambda^2 I)^-1 e`` (lambda =
    ``damping`` until within 1 mm and 1 mrad, then 1e-6), each at most ``max_step`` long (Euclidean),
    clipped into [``lower``, ``upper``]. ``err`` ((6,)) ends as the pose error (position m, rotation
    vector rad). Returns the number of steps taken."""
    n = q.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    J = np.empty((6, n))
    w = np.empty(3)
    eye6 = np.eye(6)
    Rt = np.ascontiguousarray(target[:3, :3])
    steps = 0
    for it in range(iterations + 1):
        pose_jacobian(q, origins, axes, prismatic, tip, R, p, J)
        rotation_vector(Rt @ R.T, w)
        for j in range(3):
            err[j] = target[j, 3] - p[j]
            err[3 + j] = w[j]
        dp = math.sqrt(err[0] ** 2 + err[1] ** 2 + err[2] ** 2)
        dw = math.sqrt(err[3] ** 2 + err[4] ** 2 + err[5] ** 2)
        if (dp <= position_tol and dw <= orientation_tol) or it == iterations:
            break
        lam2 = 1e-12 if (dp < 1e-3 and dw < 1e-3) else damping * damping
        dq = J.T @ np.linalg.solve(J @ J.T + lam2 * eye6, err)
        norm = math.sqrt(np.sum(dq * dq))
        if norm > max_step:
            dq *= max_step / norm
        for j in range(n):
            q[j] = min(max(q[j] + dq[j], lower[j]), upper[j])
        steps += 1
    return steps


@njit(cache=True)
def flange_positions(Q, origins, axes, prismatic, tip, out):
    """Flange origins ``out`` ((m, 3) m, base frame) of the rows of ``Q`` ((m, n))."""
    n = Q.shape[1]
    R = np.empty((3, 3))
    p = np.empty(3)
    J = np.empty((6, n))
    for k in range(Q.shape[0]):
        pose_jacobian(np.ascontiguousarray(Q[k]), origins, axes, prismatic, tip, R, p, J)
        out[k, 0], out[k, 1], out[k, 2] = p[0], p[1], p[2]


@njit(cache=True)
def cartesian_target(q, dx, origins, axes, prismatic, tip, max_step, damping, iterations, out):
    """``envs.robot.kernels.cartesian_target`` on a chain: the configuration ``out`` ((n,)) that moves
    the flange origin by ``dx`` ((3,) m, base frame) from ``q``: damped least squares ``dq = J^T (J J^T +
    damping^2 I)^-1 e`` on the (3, n) position Jacobian, re-linearised ``iterations`` times, then the
    step scaled down as a whole so that no joint moves more than ``max_step`` ((n,))."""
    n = q.shape[0]
    R = np.empty((3, 3))
    p = np.empty(3)
    J = np.empty((6, n))
    for i in range(n):
        out[i] = q[i]
    pose_jacobian(out, origins, axes, prismatic, tip, R, p, J)
    g = p + dx
    d2 = damping * damping
    for it in range(iterations):
        if it > 0:
            pose_jacobian(out, origins, axes, prismatic, tip, R, p, J)
        Jp = np.ascontiguousarray(J[:3])
        y = np.linalg.solve(Jp @ Jp.T + d2 * np.eye(3), g - p)
        for k in range(n):
            out[k] += Jp[0, k] * y[0] + Jp[1, k] * y[1] + Jp[2, k] * y[2]
    over = 0.0
    for k in range(n):
        over = max(over, abs(out[k] - q[k]) / max_step[k])
    if over > 1.0:
        for k in range(n):
            out[k] = q[k] + (out[k] - q[k]) / over
