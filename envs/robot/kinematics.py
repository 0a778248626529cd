"""Analytic inverse kinematics (the robot's kinematics beside ``envs.robot``'s forward kinematics) for a 6-joint arm with a spherical wrist (ABB IRB140 and kin).

Which robots: the structure is read from the robot's standard DH table
(``T_{i-1,i} = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``) and checked by
``check_structure``: six revolute joints, ``alpha_1 = alpha_3 = alpha_4 = alpha_5 = +-90 deg``,
``alpha_2 = 0`` (joints 2 and 3 parallel), and a spherical wrist ``a_4 = a_5 = a_6 = 0``, ``d_5 = 0``
(axes 4, 5, 6 meet in the wrist centre). Any ``a_1``, ``a_2``, ``a_3``, ``d_1``, ``d_4``, ``d_6``,
shoulder offset ``d_2 + d_3``, ``alpha_6`` and joint offsets are handled. ``irb140`` passes; so does
``irb140-thesis`` (its ``d_6 = 0`` puts the flange in the wrist centre, which is still a spherical
wrist: the IK is exact for that model's own ``fk``). Anything else raises ``IKError`` naming the
first DH entry that breaks the structure.

Solutions: up to 8 geometric branches (shoulder left/right x elbow up/down x wrist flip). With
``equivalents=True`` (default) every branch is returned in each of its ``q_i + 2 pi k`` forms that lie
inside the joint limits, so joints with more than 360 degrees of travel (IRB140 joint 4: +-200 deg,
joint 6: +-400 deg) give several rows for one branch, and joint 1 at exactly +-180 deg gives both.
With ``equivalents=False`` each branch gives one row, the in-limit form closest to ``near`` (so at
most 8 rows). Rows are sorted by joint-space distance to ``near`` (default: the home pose q = 0).
Every row lies inside the limits (inclusive) and satisfies ``robot.fk(q) == T`` to about 1e-12
(each analytic solution is polished by a Gauss-Newton step when needed). At singularities (wrist
centre on axis 1, q5 = 0) one representative of the continuum is returned (q4 = 0 at the wrist
singularity). An unreachable pose gives an empty (0, 6) array; ``why_unreachable`` says why.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from envs.robot.errors import IKError
from envs.robot.transforms import rot_x as _rx
from envs.robot.transforms import rot_z as _rz

_TOL = 1e-9
_HALF_PI = math.pi / 2


def check_structure(robot) -> None:
    """Raise ``IKError`` unless ``robot``'s DH table is one ``ik`` solves (see the module docstring)."""
    if robot.tree is not None:
        raise IKError(f"robot {robot.name!r} comes from a URDF and has no DH table: it has no analytic IK here")
    if robot.dof != 6:
        raise IKError(f"robot {robot.name!r}: analytic IK needs 6 joints, it has {robot.dof}")
    d, a, alpha = robot.d, robot.a, robot.alpha

    def is_right(x: float) -> bool:
        return abs(abs(x) - _HALF_PI) < _TOL

    for i in (0, 2, 3, 4):
        if not is_right(alpha[i]):
            raise IKError(
                f"robot {robot.name!r} has no analytic IK here: alpha_{i + 1} = {math.degrees(alpha[i]):.4g} deg "
                "must be +-90 deg"
            )
    if abs(alpha[1]) > _TOL:
        raise IKError(
            f"robot {robot.name!r} has no analytic IK here: alpha_2 = {math.degrees(alpha[1]):.4g} deg must be 0 "
            "(joints 2 and 3 parallel)"
        )
    for name, value in (("a_4", a[3]), ("a_5", a[4]), ("a_6", a[5]), ("d_5", d[4])):
        if abs(value) > _TOL:
            raise IKError(
                f"robot {robot.name!r} has no spherical wrist: {name} = {value:.6g} m must be 0 "
                "(axes 4, 5 and 6 must meet in one point)"
            )
    if abs(a[1]) < _TOL or math.hypot(a[2], d[3]) < _TOL:
        raise IKError(f"robot {robot.name!r}: upper arm (a_2) and forearm (a_3, d_4) must have non-zero length")


def check_pose(T) -> np.ndarray:
    """``T`` as a float (4, 4) array; ``IKError`` unless it is a finite rigid transform."""
    arr = np.asarray(T)
    if arr.dtype.kind not in "fiu" or arr.shape != (4, 4):
        raise IKError(f"a pose must be a numeric 4x4 matrix, got shape {arr.shape} and dtype {arr.dtype}")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise IKError("the pose contains NaN or infinity")
    if np.max(np.abs(arr[3] - [0, 0, 0, 1])) > 1e-9:
        raise IKError(f"the pose's last row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    R = arr[:3, :3]
    if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) < 0:
        raise IKError("the pose's rotation part is not a rotation matrix (R^T R != I or det R < 0)")
    return arr


def ik(robot, T, *, equivalents: bool = True, near=None) -> np.ndarray:
    """Joint vectors (k, 6) rad, inside the limits, whose flange pose ``robot.fk(q)`` is ``T`` (4x4, m).

    See the module docstring for which robots, how many rows and their order. ``near`` ((6,) rad,
    default zeros) orders the rows and picks the representative when ``equivalents=False``.
    Raises ``IKError`` for a robot without a spherical wrist or a malformed pose; returns an empty
    (0, 6) array for a pose out of reach or reachable only outside the joint limits.
    """
    check_structure(robot)
    T = check_pose(T)
    near = np.zeros(6) if near is None else np.asarray(near, dtype=float).reshape(6)
    branches = [_polish(robot, q, T) for q in _analytic(robot, T)]
    rows: list[np.ndarray] = []
    for q in branches:
        if q is None:
            continue
        forms = _in_limit_forms(q, robot.lower, robot.upper)
        if not forms:
            continue
        if not equivalents:
            forms = [min(forms, key=lambda f: float(np.linalg.norm(f - near)))]
        for f in forms:
            if not any(np.max(np.abs(f - r)) < 1e-9 for r in rows):
                rows.append(f)
    if not rows:
        return np.zeros((0, 6))
    out = np.array(rows)
    order = np.argsort(np.linalg.norm(out - near, axis=1), kind="stable")
    return out[order]


def why_unreachable(robot, T) -> str | None:
    """One sentence saying why ``ik(robot, T)`` is empty (out of reach, or only outside the joint
    limits), or None when it has solutions."""
    check_structure(robot)
    T = check_pose(T)
    if len(ik(robot, T)):
        return None
    branches = [q for q in _analytic(robot, T)]
    if not branches:
        w = _wrist_centre(robot, T)
        return (
            f"the pose is out of reach: its wrist centre ({w[0]:.3f}, {w[1]:.3f}, {w[2]:.3f}) m is outside "
            "the arm's workspace"
        )
    return f"all {len(branches)} inverse-kinematics solutions of the pose lie outside the joint limits"


# ---------------------------------------------------------------------- internals
def _wrist_centre(robot, T: np.ndarray) -> np.ndarray:
    al6 = robot.alpha[5]
    z5 = T[:3, :3] @ np.array([0.0, math.sin(al6), math.cos(al6)])
    return T[:3, 3] - robot.d[5] * z5


def _analytic(robot, T: np.ndarray) -> list[np.ndarray]:
    """All geometric branches (up to 8), joint values in (-pi, pi], limits not applied."""
    d, a, al, off = robot.d, robot.a, robot.alpha, robot.offset
    R06 = T[:3, :3]
    w = _wrist_centre(robot, T)
    s1 = math.copysign(1.0, math.sin(al[0]))
    s3 = math.copysign(1.0, math.sin(al[2]))
    s4 = math.copysign(1.0, math.sin(al[3]))
    s5 = math.copysign(1.0, math.sin(al[4]))
    d_off = d[1] + d[2]
    r = math.hypot(w[0], w[1])
    phi = math.atan2(w[1], w[0])
    if r < 1e-12:
        # Wrist centre on axis 1: any theta_1 works when d_off = 0; take the two that keep the arm
        # pointing along +x and -x.
        if abs(d_off) > 1e-12:
            return []
        theta1s = [0.0, math.pi]
    else:
        k = d_off / (s1 * r)
        if abs(k) > 1.0 + 1e-12:
            return []
        k = max(-1.0, min(1.0, k))
        base = math.asin(k)
        theta1s = [phi + base, phi + math.pi - base]
    L3 = math.hypot(a[2], d[3])
    beta = math.atan2(-d[3] * s3, a[2])
    out = []
    for t1 in theta1s:
        R01 = _rz(t1) @ _rx(al[0])
        o1 = np.array([a[0] * math.cos(t1), a[0] * math.sin(t1), d[0]])
        p = R01.T @ (w - o1)
        px, py = p[0], p[1]
        D = (px * px + py * py - a[1] ** 2 - L3**2) / (2 * a[1] * L3)
        if abs(D) > 1.0 + 1e-12:
            continue
        D = max(-1.0, min(1.0, D))
        g0 = math.acos(D)
        for gamma in ((g0, -g0) if g0 > 1e-12 else (g0,)):
            t2 = math.atan2(py, px) - math.atan2(L3 * math.sin(gamma), a[1] + L3 * math.cos(gamma))
            t3 = gamma - beta
            R03 = R01 @ _rz(t2) @ _rx(al[1]) @ _rz(t3) @ _rx(al[2])
            M = R03.T @ R06 @ _rx(al[5]).T
            h = math.hypot(M[0, 2], M[1, 2])
            if h < 1e-12:
                wrists = [(0.0, math.atan2(0.0, -s4 * s5 * M[2, 2]))]
            else:
                wrists = []
                for sigma in (1.0, -1.0):
                    t5 = math.atan2(sigma * h, -s4 * s5 * M[2, 2])
                    t4 = math.atan2(sigma * s5 * M[1, 2], sigma * s5 * M[0, 2])
                    wrists.append((t4, t5))
            for t4, t5 in wrists:
                B = (_rz(t4) @ _rx(al[3]) @ _rz(t5) @ _rx(al[4])).T @ M
                t6 = math.atan2(B[1, 0], B[0, 0])
                theta = np.array([t1, t2, t3, t4, t5, t6])
                out.append(_wrap(theta - off))
    return out


def _wrap(q: np.ndarray) -> np.ndarray:
    return (q + math.pi) % (2 * math.pi) - math.pi


def _in_limit_forms(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> list[np.ndarray]:
    """All q + 2 pi k (per joint) inside [lower, upper]; values within 1e-10 rad of a limit are put on it."""
    per_joint = []
    two_pi = 2 * math.pi
    for v, lo, hi in zip(q, lower, upper):
        k_lo = math.ceil((lo - 1e-10 - v) / two_pi)
        k_hi = math.floor((hi + 1e-10 - v) / two_pi)
        values = [min(max(v + k * two_pi, lo), hi) for k in range(k_lo, k_hi + 1)]
        if not values:
            return []
        per_joint.append(values)
    return [np.array(c) for c in itertools.product(*per_joint)]


def _pose_error(robot, q: np.ndarray, T: np.ndarray) -> np.ndarray:
    cur = robot.fk(q)
    dp = T[:3, 3] - cur[:3, 3]
    Rerr = T[:3, :3] @ cur[:3, :3].T  # rotation taking current to target, base frame
    dw = 0.5 * np.array([Rerr[2, 1] - Rerr[1, 2], Rerr[0, 2] - Rerr[2, 0], Rerr[1, 0] - Rerr[0, 1]])
    return np.concatenate([dp, dw])


def _polish(robot, q: np.ndarray, T: np.ndarray, tol: float = 1e-13) -> np.ndarray | None:
    """Gauss-Newton refinement of an analytic solution (needed near stretched or singular poses);
    None if it does not converge to the pose (a spurious branch)."""
    err = _pose_error(robot, q, T)
    for _ in range(8):
        if np.max(np.abs(err)) < tol:
            break
        frames = robot.dh_frames(q)
        p = frames[-1, :3, 3]
        J = np.empty((6, 6))
        for i in range(6):
            z, o = frames[i, :3, 2], frames[i, :3, 3]
            J[:3, i] = np.cross(z, p - o)
            J[3:, i] = z
        dq = np.linalg.lstsq(J, err, rcond=1e-10)[0]
        q = q + dq
        err = _pose_error(robot, q, T)
    if np.max(np.abs(err)) > 1e-9:
        return None
    return _wrap(q)
