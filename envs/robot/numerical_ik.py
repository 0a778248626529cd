"""Numerical inverse kinematics for robots without an analytic solver (a URDF robot such as the Panda,
any 7-joint arm, a DH table without a spherical wrist).

Damped least squares (Levenberg-Marquardt, compiled: ``envs.robot.chain_kernels``) on the robot's chain
(the same arithmetic as ``robot.fk`` and ``robot.jacobian``, ``chain_arrays``): the error is the
flange's position error (m) and its orientation error as a rotation vector (rad), both in the base
frame; each step is ``dq = J^T (J J^T + lambda^2 I)^-1 e`` (lambda = ``DAMPING`` far from the pose,
``1e-6`` once within a millimetre and a milliradian, so that the last steps are Gauss-Newton's), at most
``MAX_STEP`` rad long, and the result is clipped into the joint limits after every step (the limits
are respected, not penalised). The first attempt starts at ``near`` (when given), every other at a
uniform random configuration inside the limits drawn from ``seed``; the first attempt whose error is
within ``position_tol`` and ``orientation_tol`` is the answer.

``pose_solutions`` is what a pose goal goes through: the analytic IK (``envs.robot.kinematics``) where
the robot has one, else up to ``count`` distinct numerical solutions.
"""

from __future__ import annotations

import math

import numpy as np

from envs.robot import chain_kernels
from envs.robot.errors import IKError

DAMPING = 0.05  #: lambda far from the pose (m and rad mixed: the error vector's units)
MAX_STEP = 0.5  #: longest joint step of one iteration (rad, Euclidean norm)
POSITION_TOL = 1e-6  #: m
ORIENTATION_TOL = 1e-6  #: rad
RESTARTS = 200  #: attempts before giving up (near the Panda's joint limits 50 are not always enough)


def chain_arrays(robot) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The robot as the compiled kernels' chain (``envs.robot.chain_kernels``): (origins (n, 4, 4), axes
    (n, 3), prismatic (n,), tip (4, 4)), built once per robot. A URDF robot: its group joints' origins and
    axes and its tip link's pose on the last body. A DH robot: body i is URDF link frame i (DH frame
    i - 1 turned by q_i + offset_i about z), so joint i's origin is DH frame i - 1's fixed part
    ``Tz(d) Tx(a) Rx(alpha)`` times ``Rz(offset_i)`` and every axis is z."""
    cached = robot._kinematics_cache.get("ik_chain")
    if cached is not None:
        return cached
    n = robot.dof
    origins, axes, prismatic = np.empty((n, 4, 4)), np.empty((n, 3)), np.zeros(n)
    if robot.tree is not None:
        for i, joint in enumerate(robot.tree.joints):
            origins[i], axes[i], prismatic[i] = joint.origin, joint.axis, joint.kind == "prismatic"
        body, tip = robot._tree_frame("tool0")
        if body != n:
            raise IKError(f"robot {robot.name!r}: its tip link does not move with the last group joint; the numerical IK needs it to")
    else:
        from envs.robot.transforms import dh, rotz

        fixed = [np.eye(4)] + [dh(0.0, robot.d[i], robot.a[i], robot.alpha[i]) for i in range(n)]
        for i in range(n):
            origins[i], axes[i] = fixed[i] @ rotz(robot.offset[i]), (0.0, 0.0, 1.0)
        tip = fixed[n]
    out = (np.ascontiguousarray(origins), np.ascontiguousarray(axes), prismatic, np.ascontiguousarray(tip, dtype=float))
    return robot._kinematics_cache.setdefault("ik_chain", out)


def pose_error(robot, q: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(6,): the flange's position error (m) then orientation error (rotation vector, rad), base frame,
    from ``robot.fk(q)`` to the target ``T`` (4x4)."""
    cur = robot.fk(q)
    w = np.empty(3)
    chain_kernels.rotation_vector(np.ascontiguousarray(T[:3, :3] @ cur[:3, :3].T), w)
    return np.concatenate([T[:3, 3] - cur[:3, 3], w])


def solve(robot, T, *, near=None, seed: int = 0, restarts: int = RESTARTS, iterations: int = 100,
          position_tol: float = POSITION_TOL, orientation_tol: float = ORIENTATION_TOL) -> np.ndarray:
    """A joint vector ((n,) rad, inside the limits) whose flange pose ``robot.fk(q)`` is ``T`` (4x4, m)
    to ``position_tol`` m and ``orientation_tol`` rad, from at most ``restarts`` attempts (the first at
    ``near`` if given, the rest random, drawn from ``seed``).

    Raises ``IKError`` (one sentence: the attempts and the smallest error reached) when none converges.
    """
    return solutions(robot, T, near=near, seed=seed, count=1, restarts=restarts, iterations=iterations,
                     position_tol=position_tol, orientation_tol=orientation_tol)[0]


def solutions(robot, T, *, near=None, seed: int = 0, count: int = 1, restarts: int = RESTARTS, iterations: int = 100,
              position_tol: float = POSITION_TOL, orientation_tol: float = ORIENTATION_TOL) -> np.ndarray:
    """Up to ``count`` distinct solutions ((k, n) rad, k >= 1, more than 1e-3 rad apart), the one
    from ``near`` first (if it converged), from at most ``restarts`` attempts; see ``solve``. Raises
    ``IKError`` when no attempt converges."""
    from envs.robot.kinematics import check_pose

    T = check_pose(T)
    if restarts < 1 or count < 1:
        raise ValueError(f"restarts and count must be at least 1, got {restarts} and {count}")
    rng = np.random.default_rng(seed)
    lower, upper = robot.lower, robot.upper
    origins, axes, prismatic, tip = chain_arrays(robot)
    err = np.empty(6)
    found: list[np.ndarray] = []
    best = (math.inf, math.inf)
    for attempt in range(restarts):
        if attempt == 0 and near is not None:
            q0 = np.clip(np.asarray(near, dtype=float).reshape(robot.dof), lower, upper)
        else:
            q0 = rng.uniform(lower, upper)
        q = np.array(q0, dtype=float)
        chain_kernels.attempt(q, T, origins, axes, prismatic, tip, lower, upper, iterations, position_tol,
                           orientation_tol, DAMPING, MAX_STEP, err)
        dp, dw = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        if dp <= position_tol and dw <= orientation_tol:
            if not any(np.max(np.abs(q - f)) < 1e-3 for f in found):
                found.append(q)
                if len(found) >= count:
                    break
        elif dp + dw < sum(best):
            best = (dp, dw)
    if not found:
        raise IKError(
            f"numerical IK for robot {robot.name!r} found no configuration within the joint limits reaching the "
            f"pose in {restarts} attempts (closest: {best[0] * 1e3:.4g} mm and {math.degrees(best[1]):.3g} deg off)"
        )
    return np.array(found)


def has_analytic_ik(robot) -> bool:
    """Whether ``envs.robot.kinematics.ik`` solves this robot (6 joints, spherical wrist, DH table)."""
    from envs.robot.kinematics import check_structure

    try:
        check_structure(robot)
    except IKError:
        return False
    return True


def pose_solutions(robot, T, *, near=None, seed: int = 0, count: int = 8) -> np.ndarray:
    """Joint vectors (k, n) rad reaching the flange pose ``T`` (4x4, m), nearest to ``near`` first:
    every analytic solution where the robot has an analytic IK (an empty array when the pose is out of
    reach), else up to ``count`` numerical ones (``solutions``; ``IKError`` when none converges)."""
    if has_analytic_ik(robot):
        from envs.robot.kinematics import ik

        return ik(robot, T, near=near)
    found = solutions(robot, T, near=near, seed=seed, count=count)
    if near is not None:
        found = found[np.argsort(np.linalg.norm(found - np.asarray(near, dtype=float), axis=1), kind="stable")]
    return found
