"""Rotations and homogeneous transforms shared by the robot model, its URDF writer, the analytic IK
and the env: one home for them. Metres and radians; 4x4 homogeneous transforms, batched over leading
axes where the signature says so.

The two quaternion helpers that scene files need (``quaternion_from_rpy``, ``quaternion_matrix``) are
defined in ``scenes.model`` (scenes sit below envs and read their poses with them) and re-exported here.
"""

from __future__ import annotations

import math

import numpy as np

from scenes.model import quaternion_from_rpy, quaternion_matrix

__all__ = [
    "dh", "frame_along", "pose_matrix", "quaternion_from_rpy", "quaternion_matrix", "rot_x", "rot_z", "rotz",
    "rpy_from_matrix",
]


def dh(theta: np.ndarray, d: float, a: float, alpha: float) -> np.ndarray:
    """The standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha): theta (...,) rad -> (..., 4, 4)."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    out = np.zeros(theta.shape + (4, 4))
    out[..., 0, 0] = ct
    out[..., 0, 1] = -st * ca
    out[..., 0, 2] = st * sa
    out[..., 0, 3] = a * ct
    out[..., 1, 0] = st
    out[..., 1, 1] = ct * ca
    out[..., 1, 2] = -ct * sa
    out[..., 1, 3] = a * st
    out[..., 2, 1] = sa
    out[..., 2, 2] = ca
    out[..., 2, 3] = d
    out[..., 3, 3] = 1.0
    return out


def rotz(theta: np.ndarray) -> np.ndarray:
    """Rotation about z as a 4x4 transform: theta (...,) rad -> (..., 4, 4)."""
    return dh(theta, 0.0, 0.0, 0.0)


def rot_z(t: float) -> np.ndarray:
    """3x3 rotation about z by ``t`` rad."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(t: float) -> np.ndarray:
    """3x3 rotation about x by ``t`` rad."""
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def frame_along(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """A 4x4 frame centred between p0 and p1 with its z axis along p1 - p0."""
    axis = p1 - p0
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2] = x, y, z
    frame[:3, 3] = 0.5 * (p0 + p1)
    return frame


def rpy_from_matrix(rot: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed-axis x-y-z, R = Rz(yaw) Ry(pitch) Rx(roll)) of a 3x3 rotation."""
    pitch = math.asin(-max(-1.0, min(1.0, rot[2, 0])))
    if abs(rot[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(rot[2, 1], rot[2, 2])
        yaw = math.atan2(rot[1, 0], rot[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = math.atan2(-rot[0, 1], rot[1, 1])
    return roll, pitch, yaw


def pose_matrix(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    """4x4 pose from a position (m) and roll, pitch, yaw (rad): R = Rz(yaw) Ry(pitch) Rx(roll), as URDF."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = (x, y, z)
    return T
