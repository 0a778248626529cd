"""Forward kinematics of a URDF robot's joint chain for the compiled kernels (numba): body frame
``i + 1`` = body frame ``i`` @ joint origin @ joint motion, with the chain table of
``envs.collision.fast.geometry.urdf_robot_geometry`` (columns: origin 3 x 4 row-major, axis (3,), kind)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def chain_frames(q, chain, L):
    """Body frames 0..n of configuration ``q`` into ``L`` ((n+1, 3, 4): rotation | origin), metres."""
    for r in range(3):
        for c in range(4):
            L[0, r, c] = 1.0 if r == c else 0.0
    for i in range(q.shape[0]):
        # M = origin @ motion (3 x 4), motion a turn about or a slide along the unit axis
        x, y, z = chain[i, 12], chain[i, 13], chain[i, 14]
        m00 = m11 = m22 = 1.0
        m01 = m02 = m10 = m12 = m20 = m21 = 0.0
        tx = ty = tz = 0.0
        if chain[i, 15] == 0.0:
            c, s = math.cos(q[i]), math.sin(q[i])
            v = 1.0 - c
            m00, m01, m02 = c + x * x * v, x * y * v - z * s, x * z * v + y * s
            m10, m11, m12 = y * x * v + z * s, c + y * y * v, y * z * v - x * s
            m20, m21, m22 = z * x * v - y * s, z * y * v + x * s, c + z * z * v
        else:
            tx, ty, tz = x * q[i], y * q[i], z * q[i]
        for r in range(3):
            o0, o1, o2, o3 = chain[i, 4 * r], chain[i, 4 * r + 1], chain[i, 4 * r + 2], chain[i, 4 * r + 3]
            # row r of origin @ motion
            a0 = o0 * m00 + o1 * m10 + o2 * m20
            a1 = o0 * m01 + o1 * m11 + o2 * m21
            a2 = o0 * m02 + o1 * m12 + o2 * m22
            a3 = o0 * tx + o1 * ty + o2 * tz + o3
            # L[i + 1] row r = L[i] @ (origin @ motion): needs all rows of M, so stage in L[i + 1] first
            L[i + 1, r, 0], L[i + 1, r, 1], L[i + 1, r, 2], L[i + 1, r, 3] = a0, a1, a2, a3
        r00 = r01 = r02 = r03 = r10 = r11 = r12 = r13 = r20 = r21 = r22 = r23 = 0.0
        for r in range(3):
            p0, p1, p2, p3 = L[i, r, 0], L[i, r, 1], L[i, r, 2], L[i, r, 3]
            b0 = p0 * L[i + 1, 0, 0] + p1 * L[i + 1, 1, 0] + p2 * L[i + 1, 2, 0]
            b1 = p0 * L[i + 1, 0, 1] + p1 * L[i + 1, 1, 1] + p2 * L[i + 1, 2, 1]
            b2 = p0 * L[i + 1, 0, 2] + p1 * L[i + 1, 1, 2] + p2 * L[i + 1, 2, 2]
            b3 = p0 * L[i + 1, 0, 3] + p1 * L[i + 1, 1, 3] + p2 * L[i + 1, 2, 3] + p3
            if r == 0:
                r00, r01, r02, r03 = b0, b1, b2, b3
            elif r == 1:
                r10, r11, r12, r13 = b0, b1, b2, b3
            else:
                r20, r21, r22, r23 = b0, b1, b2, b3
        L[i + 1, 0, 0], L[i + 1, 0, 1], L[i + 1, 0, 2], L[i + 1, 0, 3] = r00, r01, r02, r03
        L[i + 1, 1, 0], L[i + 1, 1, 1], L[i + 1, 1, 2], L[i + 1, 1, 3] = r10, r11, r12, r13
        L[i + 1, 2, 0], L[i + 1, 2, 1], L[i + 1, 2, 2], L[i + 1, 2, 3] = r20, r21, r22, r23
