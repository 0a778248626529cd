"""Batched inverse dynamics of a robot file's arm: a compiled (numba) recursive Newton-Euler.

The model is the one the URDF generator writes (``envs/robot.py``): link i moves with joint i and its
frame is DH frame i-1 turned by q_i + offset_i about its z axis, so the transform from link i-1 to
link i is ``Tz(d_{i-1}) Tx(a_{i-1}) Rx(alpha_{i-1}) Rz(q_i + offset_i)`` (just ``Rz(q_1 + offset_1)``
for link 1), every joint turns about its own z axis, and each link carries the file's mass, centre of
mass and inertia about the centre of mass in its frame (the payload of ``Robot.with_payload`` is
already merged into the last link). The base is fixed; gravity is g = 9.81 m/s^2 along -z of the base,
as in ``envs.World``. Units: rad, rad/s, rad/s^2 in, N m out.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:  # pragma: no cover
    from envs.robot.model import Robot

__all__ = ["GRAVITY", "DynamicsParameters", "parameters", "inverse_dynamics"]

#: m/s^2 along -z of the base (the same value as ``envs.collision.bullet.world.GRAVITY``).
GRAVITY = 9.81


class DynamicsParameters:
    """The arrays the kernel needs, (n, ...) one row per moving link i = 1..n (frame i = link i):
    ``p`` (n, 3) origin of frame i in frame i-1 (m), ``ca``/``sa`` (n,) cos/sin of the fixed rotation
    Rx(alpha_{i-1}) before the joint, ``offset`` (n,) rad, ``mass`` (n,) kg, ``com`` (n, 3) m,
    ``inertia`` (n, 3, 3) kg m^2 about the centre of mass."""

    __slots__ = ("p", "ca", "sa", "offset", "mass", "com", "inertia")

    def __init__(self, robot: "Robot") -> None:
        n = robot.dof
        self.p = np.zeros((n, 3))
        self.ca = np.ones(n)
        self.sa = np.zeros(n)
        for i in range(1, n):
            self.p[i] = (robot.a[i - 1], 0.0, robot.d[i - 1])
            self.ca[i], self.sa[i] = math.cos(robot.alpha[i - 1]), math.sin(robot.alpha[i - 1])
        self.offset = np.ascontiguousarray(robot.offset, dtype=float)
        moving = robot.links[1:]
        self.mass = np.array([link.mass for link in moving], dtype=float)
        self.com = np.ascontiguousarray([link.com for link in moving], dtype=float)
        self.inertia = np.ascontiguousarray([link.inertia for link in moving], dtype=float)


def parameters(robot: "Robot") -> DynamicsParameters:
    """The kernel's arrays for ``robot`` (see :class:`DynamicsParameters`)."""
    return DynamicsParameters(robot)


@njit(cache=True)
def _rnea(p, ca, sa, offset, mass, com, inertia, g, Q, QD, QDD, out):  # pragma: no cover - compiled
    N, n = Q.shape
    R = np.empty((n, 3, 3))  # R[i]: frame i in frame i-1 (columns = axes of frame i)
    F = np.empty((n, 3))
    Nm = np.empty((n, 3))
    for k in range(N):
        # forward: velocities and accelerations of frame i, expressed in frame i
        w0, w1, w2 = 0.0, 0.0, 0.0
        e0, e1, e2 = 0.0, 0.0, 0.0  # angular acceleration
        a0, a1, a2 = 0.0, 0.0, g  # linear acceleration of the origin (gravity as a base acceleration)
        for i in range(n):
            th = Q[k, i] + offset[i]
            ct, st = math.cos(th), math.sin(th)
            c, s = ca[i], sa[i]
            # R = Rx(alpha) Rz(theta)
            R[i, 0, 0], R[i, 0, 1], R[i, 0, 2] = ct, -st, 0.0
            R[i, 1, 0], R[i, 1, 1], R[i, 1, 2] = c * st, c * ct, -s
            R[i, 2, 0], R[i, 2, 1], R[i, 2, 2] = s * st, s * ct, c
            px, py, pz = p[i, 0], p[i, 1], p[i, 2]
            # acceleration of the new origin in frame i-1
            bx = a0 + (e1 * pz - e2 * py) + (w1 * (w0 * py - w1 * px) - w2 * (w2 * px - w0 * pz))
            by = a1 + (e2 * px - e0 * pz) + (w2 * (w1 * pz - w2 * py) - w0 * (w0 * py - w1 * px))
            bz = a2 + (e0 * py - e1 * px) + (w0 * (w2 * px - w0 * pz) - w1 * (w1 * pz - w2 * py))
            r = R[i]
            # rotate into frame i (R^T v)
            a0 = r[0, 0] * bx + r[1, 0] * by + r[2, 0] * bz
            a1 = r[0, 1] * bx + r[1, 1] * by + r[2, 1] * bz
            a2 = r[0, 2] * bx + r[1, 2] * by + r[2, 2] * bz
            pw0 = r[0, 0] * w0 + r[1, 0] * w1 + r[2, 0] * w2
            pw1 = r[0, 1] * w0 + r[1, 1] * w1 + r[2, 1] * w2
            pw2 = r[0, 2] * w0 + r[1, 2] * w1 + r[2, 2] * w2
            pe0 = r[0, 0] * e0 + r[1, 0] * e1 + r[2, 0] * e2
            pe1 = r[0, 1] * e0 + r[1, 1] * e1 + r[2, 1] * e2
            pe2 = r[0, 2] * e0 + r[1, 2] * e1 + r[2, 2] * e2
            qd, qdd = QD[k, i], QDD[k, i]
            w0, w1, w2 = pw0, pw1, pw2 + qd
            # e = R^T e_prev + qdd z + (R^T w_prev) x (qd z)
            e0 = pe0 + pw1 * qd
            e1 = pe1 - pw0 * qd
            e2 = pe2 + qdd
            cx, cy, cz = com[i, 0], com[i, 1], com[i, 2]
            acx = a0 + (e1 * cz - e2 * cy) + (w1 * (w0 * cy - w1 * cx) - w2 * (w2 * cx - w0 * cz))
            acy = a1 + (e2 * cx - e0 * cz) + (w2 * (w1 * cz - w2 * cy) - w0 * (w0 * cy - w1 * cx))
            acz = a2 + (e0 * cy - e1 * cx) + (w0 * (w2 * cx - w0 * cz) - w1 * (w1 * cz - w2 * cy))
            m = mass[i]
            F[i, 0], F[i, 1], F[i, 2] = m * acx, m * acy, m * acz
            I = inertia[i]
            iw0 = I[0, 0] * w0 + I[0, 1] * w1 + I[0, 2] * w2
            iw1 = I[1, 0] * w0 + I[1, 1] * w1 + I[1, 2] * w2
            iw2 = I[2, 0] * w0 + I[2, 1] * w1 + I[2, 2] * w2
            Nm[i, 0] = I[0, 0] * e0 + I[0, 1] * e1 + I[0, 2] * e2 + (w1 * iw2 - w2 * iw1)
            Nm[i, 1] = I[1, 0] * e0 + I[1, 1] * e1 + I[1, 2] * e2 + (w2 * iw0 - w0 * iw2)
            Nm[i, 2] = I[2, 0] * e0 + I[2, 1] * e1 + I[2, 2] * e2 + (w0 * iw1 - w1 * iw0)
        # backward: forces f and moments nm on link i from link i-1, in frame i
        f0, f1, f2 = 0.0, 0.0, 0.0
        n0, n1, n2 = 0.0, 0.0, 0.0
        for i in range(n - 1, -1, -1):
            if i + 1 < n:
                r = R[i + 1]
                # child's force and moment in this frame: R_{i+1} v
                g0 = r[0, 0] * f0 + r[0, 1] * f1 + r[0, 2] * f2
                g1 = r[1, 0] * f0 + r[1, 1] * f1 + r[1, 2] * f2
                g2 = r[2, 0] * f0 + r[2, 1] * f1 + r[2, 2] * f2
                m0 = r[0, 0] * n0 + r[0, 1] * n1 + r[0, 2] * n2
                m1 = r[1, 0] * n0 + r[1, 1] * n1 + r[1, 2] * n2
                m2 = r[2, 0] * n0 + r[2, 1] * n1 + r[2, 2] * n2
                px, py, pz = p[i + 1, 0], p[i + 1, 1], p[i + 1, 2]
                m0 += py * g2 - pz * g1
                m1 += pz * g0 - px * g2
                m2 += px * g1 - py * g0
            else:
                g0 = g1 = g2 = 0.0
                m0 = m1 = m2 = 0.0
            Fx, Fy, Fz = F[i, 0], F[i, 1], F[i, 2]
            cx, cy, cz = com[i, 0], com[i, 1], com[i, 2]
            f0, f1, f2 = g0 + Fx, g1 + Fy, g2 + Fz
            n0 = Nm[i, 0] + m0 + (cy * Fz - cz * Fy)
            n1 = Nm[i, 1] + m1 + (cz * Fx - cx * Fz)
            n2 = Nm[i, 2] + m2 + (cx * Fy - cy * Fx)
            out[k, i] = n2


def inverse_dynamics(params: DynamicsParameters, Q, QD, QDD, gravity: float = GRAVITY) -> np.ndarray:
    """Joint torques (N m), shape (N, n), for positions ``Q`` (rad), velocities ``QD`` (rad/s) and
    accelerations ``QDD`` (rad/s^2), each (N, n) (an (n,) row gives an (n,) result).

    Raises ValueError for mismatched shapes, a wrong joint count or a non-finite value.
    """
    n = params.mass.shape[0]
    arrays = [np.asarray(x, dtype=float) for x in (Q, QD, QDD)]
    single = arrays[0].ndim == 1
    if not (arrays[0].shape == arrays[1].shape == arrays[2].shape) or arrays[0].shape[-1:] != (n,) \
            or arrays[0].ndim > 2:
        raise ValueError(
            f"q, qd, qdd must all be ({n},) or (N, {n}); got {arrays[0].shape}, {arrays[1].shape}, {arrays[2].shape}"
        )
    Q2, QD2, QDD2 = (np.ascontiguousarray(x.reshape(-1, n)) for x in arrays)
    for name, x in (("q", Q2), ("qd", QD2), ("qdd", QDD2)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} must be finite (found NaN or infinity)")
    out = np.empty_like(Q2)
    _rnea(params.p, params.ca, params.sa, params.offset, params.mass, params.com, params.inertia,
          float(gravity), Q2, QD2, QDD2, out)
    return out[0] if single else out
