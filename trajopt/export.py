"""A sampled trajectory onto a controller: an ABB RAPID module and a ROS ``trajectory_msgs/JointTrajectory``.

Everything here takes plain arrays (t (M,) s; q, qd, qdd, tau (M, n) in rad, rad/s, rad/s^2, N m) and the
limits the caller passes; nothing knows a robot model. Three steps:

* :func:`check_against_limits` refuses samples outside the joint ranges or beyond the velocity,
  acceleration or torque limits (one sentence naming the row, time, joint, value and limit).
* :func:`select_samples` keeps the fewest samples such that moving linearly in joint space from one kept
  sample to the next stays within ``tolerance`` (rad, on every joint) of every dropped sample (a greedy
  chord test on the dense samples; the first and the last sample are always kept).
* :func:`rapid_module` writes one ``CONST jointtarget`` per kept sample (ABB axis angles in degrees;
  external axes unused, 9E9) and a procedure that first moves to the start (``v100``, ``fine``) and then
  runs ``MoveAbsJ target\\NoEOffs, v1000\\T:=dt, z1, tool0`` through the rest, ``dt`` being the time since the
  previous target (the \\T times sum to the trajectory's duration; ``\\T`` overrides the speed data, and
  the last move ends ``fine``). :func:`ros_trajectory_yaml` writes a ROS 2 JointTrajectory message
  (``time_from_start`` as ``sec``/``nanosec``) at the same samples.
"""

from __future__ import annotations

import math
import re
from typing import Optional, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["check_against_limits", "select_samples", "rapid_module", "ros_trajectory", "ros_trajectory_yaml",
           "UNUSED_AXIS"]

#: RAPID's value for an unused external axis in a jointtarget.
UNUSED_AXIS = "9E9"
_KINDS = (("velocity", "rad/s"), ("acceleration", "rad/s^2"), ("torque", "N m"))


def check_against_limits(
    t: NDArray, q: NDArray, lower: NDArray, upper: NDArray, *, qd: Optional[NDArray] = None,
    qdd: Optional[NDArray] = None, tau: Optional[NDArray] = None, max_velocity: Optional[NDArray] = None,
    max_acceleration: Optional[NDArray] = None, max_torque: Optional[NDArray] = None,
    tolerance: float = 0.01, source: str = "trajectory",
) -> None:
    """Raise ValueError (one sentence, naming the 1-based sample) unless every sample is within the joint ranges ``lower``..``upper``
    (rad, 1e-9 rad of rounding allowed) and ``|qd|``, ``|qdd|``, ``|tau|`` are within ``1 + tolerance``
    times the given limits ((n,) positive). Times must start at 0 and increase strictly."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    n = len(lower)
    if q.ndim != 2 or q.shape[1] != n:
        raise ValueError(f"{source} has {q.shape[-1] if q.ndim == 2 else '?'} joints but the robot has {n}: "
                         f"it is a trajectory for another robot")
    if len(t) < 2:
        raise ValueError(f"{source} has {len(t)} sample(s): at least 2 are needed")
    if abs(t[0]) > 1e-9:
        raise ValueError(f"{source} starts at t = {t[0]:g} s, not at 0")
    steps = np.flatnonzero(np.diff(t) <= 0)
    if steps.size:
        k = int(steps[0]) + 1
        raise ValueError(f"{source}, sample {k + 1}: time {t[k]:g} s does not increase (previous sample {t[k - 1]:g} s)")
    for bound, side, bad in ((np.asarray(lower), "below its lower", q < np.asarray(lower) - 1e-9),
                             (np.asarray(upper), "above its upper", q > np.asarray(upper) + 1e-9)):
        if bad.any():
            k, j = (int(x) for x in np.argwhere(bad)[0])
            raise ValueError(f"{source}, sample {k + 1} (t = {t[k]:.4f} s): joint {j + 1} at {math.degrees(q[k, j]):.3f} deg "
                             f"is {side} limit {math.degrees(bound[j]):.3f} deg")
    for (kind, unit), values, limit in zip(_KINDS, (qd, qdd, tau), (max_velocity, max_acceleration, max_torque)):
        if values is None or limit is None:
            continue
        ratio = np.abs(np.asarray(values, dtype=float)) / np.asarray(limit, dtype=float)
        if np.any(ratio > 1.0 + tolerance):
            k, j = (int(x) for x in np.unravel_index(np.argmax(ratio), ratio.shape))
            value = float(values[k][j])
            shown = f"{value:.6g} {unit}" + (f" ({math.degrees(value):.1f} {unit.replace('rad', 'deg')})" if kind != "torque" else "")
            raise ValueError(f"{source}, sample {k + 1} (t = {t[k]:.4f} s): joint {j + 1} {kind} {shown} is "
                             f"{ratio[k, j]:.3f} times its limit {limit[j]:.6g} {unit} (more than {tolerance:.1%} over)")


def select_samples(t: NDArray, q: NDArray, tolerance: float) -> tuple[NDArray[np.int64], float]:
    """Indices of the samples to keep (first and last included) so that joint-space linear interpolation
    between kept samples deviates from every sample of ``q`` (M, n) by at most ``tolerance`` rad on every
    joint; and the largest deviation (rad) of the result. ``t`` (M,) s gives the interpolation parameter."""
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive number of radians, got {tolerance}")
    t, q = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
    m = len(t)
    keep, i, worst = [0], 0, 0.0
    while i < m - 1:
        j, best, best_dev = i + 1, i + 1, 0.0
        while j < m:
            if j > i + 1:
                u = (t[i + 1 : j] - t[i]) / (t[j] - t[i])
                chord = q[i] + u[:, None] * (q[j] - q[i])
                dev = float(np.abs(chord - q[i + 1 : j]).max())
                if dev > tolerance:
                    break
            else:
                dev = 0.0
            best, best_dev = j, dev
            j += 1
        keep.append(best)
        worst = max(worst, best_dev)
        i = best
    return np.asarray(keep, dtype=np.int64), worst


def _rapid_name(name: str, what: str) -> str:
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,31}", name):
        raise ValueError(f"{what} {name!r} is not a RAPID identifier (a letter, then letters, digits or _, at most 32)")
    return name


def _comment(text: str) -> str:
    """``text`` as one line of a RAPID comment: printable ASCII only (anything else, newlines included,
    becomes ``?``), so a file name cannot break the module or add lines to it."""
    return "".join(c if " " <= c <= "~" else "?" for c in str(text))


#: The shortest move a RAPID ``\\T`` can state (it is written with 4 decimals), s.
MIN_MOVE_TIME = 0.0001


def rapid_module(t: NDArray, q: NDArray, *, module: str = "CellplanTrajectory", proc: str = "RunTrajectory",
                 tool: str = "tool0", zone: str = "z1", notes: Sequence[str] = (),
                 lower: Optional[NDArray] = None, upper: Optional[NDArray] = None) -> str:
    """The text of a RAPID module (.mod) for samples ``t`` (K,) s and ``q`` (K, n<=6) rad (already checked
    and selected). ``notes``: extra comment lines for the header. With the joint ranges ``lower``,
    ``upper`` (rad), a value that the 4-decimal rounding would put past a range end is rounded inwards.
    See the module docstring."""
    module, proc, tool = _rapid_name(module, "module name"), _rapid_name(proc, "procedure name"), _rapid_name(tool, "tool")
    t, q = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
    if q.shape[1] > 6:
        raise ValueError(f"a RAPID jointtarget holds 6 robot axes, the trajectory has {q.shape[1]}")
    deg = np.round(np.degrees(q), 4)
    for bound, inward, sign in ((lower, np.ceil, 1.0), (upper, np.floor, -1.0)):
        if bound is None:
            continue
        edge = inward(np.degrees(np.asarray(bound, dtype=float)) * 1e4) / 1e4
        if np.any(sign * (deg - edge) < -2e-4):
            raise ValueError("a sample is outside the joint range given to rapid_module: check it first")
        deg = np.maximum(deg, edge) if sign > 0 else np.minimum(deg, edge)
    short = np.flatnonzero(np.diff(t) < MIN_MOVE_TIME - 5e-9)
    if short.size:
        k = int(short[0]) + 1
        raise ValueError(f"move {k} (to target {k + 1}) takes {t[k] - t[k - 1]:.3g} s, shorter than the {MIN_MOVE_TIME} s "
                         "a RAPID \\T can state: the trajectory is too short or too densely sampled to export")
    width = max(4, len(str(len(t) - 1)))
    names = [f"p{k:0{width}d}" for k in range(len(t))]
    lines = [f"MODULE {module}", "    ! Written by cellplan (scripts/export.py): a time-optimal trajectory as joint moves."]
    lines += [f"    ! {_comment(note)}" for note in notes]
    lines += [f"    ! {len(t)} jointtargets, ABB axis angles in degrees; duration {t[-1] - t[0]:.4f} s.",
              f"    ! {proc} moves to the first target at v100 and stops, then reaches each next target in the \\T",
              "    ! time (s) after the previous one, blended in zone " + zone + ", and stops at the last. Run it at 100%",
              "    ! speed override; \\T overrides the speed data."]
    for name, row, tk in zip(names, deg, t):
        axes = ",".join(f"{v:.4f}" for v in row) + "".join(",0.0000" for _ in range(6 - len(row)))
        lines.append(f"    CONST jointtarget {name}:=[[{axes}],[{','.join([UNUSED_AXIS] * 6)}]]; ! t = {tk:.4f} s")
    lines.append(f"    PROC {proc}()")
    lines.append(f"        MoveAbsJ {names[0]}\\NoEOffs, v100, fine, {tool};")
    for k in range(1, len(t)):
        z = "fine" if k == len(t) - 1 else zone
        lines.append(f"        MoveAbsJ {names[k]}\\NoEOffs, v1000\\T:={t[k] - t[k - 1]:.4f}, {z}, {tool};")
    lines += ["    ENDPROC", "ENDMODULE"]
    return "\n".join(lines) + "\n"


def ros_trajectory(t: NDArray, q: NDArray, qd: NDArray, qdd: NDArray, joint_names: Sequence[str]) -> dict:
    """A ROS 2 ``trajectory_msgs/JointTrajectory`` as plain data (rad, rad/s, rad/s^2; sec/nanosec)."""
    if len(joint_names) != np.shape(q)[1]:
        raise ValueError(f"{len(joint_names)} joint names for {np.shape(q)[1]} joints")
    points = []
    for tk, a, b, c in zip(np.asarray(t, dtype=float), q, qd, qdd):
        ns = int(round(tk * 1e9))
        points.append({"positions": [float(x) for x in a], "velocities": [float(x) for x in b],
                       "accelerations": [float(x) for x in c], "effort": [],
                       "time_from_start": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}})
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
            "joint_names": [str(n) for n in joint_names], "points": points}


def _yaml_quoted(name: str) -> str:
    """A YAML single-quoted scalar (``'`` doubled), so that every joint name reads back as that string."""
    if any(c in str(name) for c in "\n\r"):
        raise ValueError(f"joint name {name!r} contains a line break")
    return "'" + str(name).replace("'", "''") + "'"


def ros_trajectory_yaml(message: dict) -> str:
    """YAML text of :func:`ros_trajectory`'s message (block style, floats exact to 17 digits), loadable by
    ``yaml.safe_load`` and by ``ros2 topic pub --once /topic trajectory_msgs/msg/JointTrajectory "$(cat f)"``."""
    def floats(xs) -> str:
        return "[" + ", ".join(repr(float(x)) for x in xs) + "]"

    lines = ["header:", "  stamp: {sec: 0, nanosec: 0}", "  frame_id: ''",
             "joint_names: [" + ", ".join(_yaml_quoted(n) for n in message["joint_names"]) + "]", "points:"]
    for p in message["points"]:
        ts = p["time_from_start"]
        lines += [f"- positions: {floats(p['positions'])}", f"  velocities: {floats(p['velocities'])}",
                  f"  accelerations: {floats(p['accelerations'])}", "  effort: []",
                  f"  time_from_start: {{sec: {ts['sec']}, nanosec: {ts['nanosec']}}}"]
    return "\n".join(lines) + "\n"
