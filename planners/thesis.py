"""The thesis' retiming experiment (section 5.5), reproduced: the full turn of joint 1 over the table
(Figures 5.3-5.9) and a planned path through the obstacle-clouded cell (Figures 5.10-5.16), retimed
time-optimally under torque limits only (no velocity or acceleration limit, as the thesis did).

Two dynamic models are compared on the same path:

* ``"six-joint"``: the full six-joint rigid-body dynamics of the robot file (PyBullet inverse dynamics).
* ``"three-link"``: the thesis' simplification (section 5.4): only joints 1-3 move and are retimed; the
  path's joints 4-6 are replaced by the start's values and held there, so the wrist, flange and payload
  ride on link 3 as one rigid body. The torques of joints 1-3 are those of the full model with the wrist
  locked (which is exactly the three-link arm's inverse dynamics).

``run_thesis`` plans (or, on the table, takes the straight line), retimes with both models and measures
what the thesis states: the share of time at least one torque is at its limit (within 1%), the longest
interval with none at its limit, the durations, and whether the clouded path is slower. Units: rad, s,
N m. Figures are drawn by :mod:`planners.thesis_figures`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import scenes
import trajopt
from envs import Robot, World
from planners.planning import plan
from planners.resolutions import VERIFY_RESOLUTION
from planners.retiming import retime_path, robot_limits

#: The thesis' two cells (Figure 5.3: only a table; Figure 5.10: obstacle-clouded).
THESIS_SCENES = ("table", "clouded")
#: The two dynamic models compared (see the module docstring).
MODELS = ("six-joint", "three-link")
#: Relative distance to a torque bound within which the torque counts as "at its limit" (maxed out).
ACTIVE_TOLERANCE = 0.01
#: Where the demo's 6 kg payload sits: its centre of gravity 0.08 m past the flange along the tool axis
#: (m, flange frame). There its static torque about axis 5 is 8.56 N m, ABB's wrist-torque rating for the
#: IRB 140 (8.58 N m, product specification 3HAC041346-001): the farthest out a 6 kg load may sit.
PAYLOAD_OFFSET = (0.0, 0.0, 0.08)


@dataclass
class ThesisRun:
    """One retimed path under torque limits only.

    ``path``: (N, 6) the planned states (for the three-link model: joints 4-6 held at the start's values);
    ``trajectory`` and ``samples`` (every ``dt`` s) over the retimed joints (6 or 3); ``limits``: the
    torque-only limits used; ``collision_free``: the sampled six-joint motion re-checked in the scene;
    ``torque_active``: share of the samples with at least one torque within 1% of its limit;
    ``longest_gap``: the longest interval (s) with no torque at its limit; ``active_joints``: (n,) share
    of the samples at which each joint's torque is at its limit.
    """

    scene: str
    model: str
    path: np.ndarray
    trajectory: trajopt.Trajectory
    samples: trajopt.Samples
    limits: trajopt.Limits
    collision_free: bool
    torque_active: float
    longest_gap: float
    active_joints: np.ndarray = field(repr=False)

    @property
    def duration(self) -> float:
        """Traversal time (s)."""
        return self.trajectory.duration

    def record(self) -> dict:
        """The measured numbers as plain data (for JSON)."""
        return {
            "scene": self.scene, "model": self.model, "duration_s": self.duration,
            "torque_active_share": self.torque_active, "longest_gap_s": self.longest_gap,
            "active_share_per_joint": [float(x) for x in self.active_joints],
            "collision_free": self.collision_free, "solver_status": self.trajectory.status,
            "grid_points": len(self.trajectory.s), "path_states": len(self.path),
            "peak_speed_rad_s": [float(x) for x in np.abs(self.samples.qd).max(axis=0)],
            "peak_path_speed": float(np.sqrt(self.trajectory.b.max())),
            "active_set_switches": active_set_switches(self.samples, self.limits),
        }


def thesis_query(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The thesis' start and goal: joint 1 from -pi to pi, every other joint at 0 (rad)."""
    start, goal = robot.home.copy(), robot.home.copy()
    start[0], goal[0] = -math.pi, math.pi
    return start, goal


def thesis_path(world: World, planner: str = "RRTConnect", seed: int = 1, time_limit: float = 30.0) -> np.ndarray:
    """The path of the thesis' query in ``world``: the straight line in joint space when it is
    collision-free (the table cell, Figure 5.3), else a planned, simplified path (Figure 5.10).
    Returns (N, 6) rad. Raises RuntimeError when the planner finds no exact solution."""
    start, goal = thesis_query(world.robot)
    if world.motion_valid(start, goal):
        return np.linspace(start, goal, 20)
    result = plan(world, start, goal, planner=planner, time_limit=time_limit, seed=seed)
    if not (result.solved and result.exact):
        raise RuntimeError(f"{planner} found no path for the thesis' query in {time_limit:g} s (seed {seed})")
    return result.path


def torque_only_limits(robot: Robot, joints: int = 6) -> trajopt.Limits:
    """The robot's torque limits of its first ``joints`` joints, with no velocity or acceleration limit."""
    return trajopt.Limits(torque=robot.max_torque[:joints])


def locked_wrist_dynamics(world: World, wrist: np.ndarray):
    """Inverse dynamics of the three-link arm: joints 1-3 of ``world``'s robot with joints 4-6 locked
    at ``wrist`` (3,) rad. A batched ``f(q, qd, qdd) -> tau`` on (M, 3) arrays (rad, rad/s, rad/s^2 -> N m)."""
    wrist = np.asarray(wrist, dtype=float)

    def inverse_dynamics(q, qd, qdd):
        q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
        fixed = np.broadcast_to(wrist, (q.shape[0], 3))
        zero = np.zeros_like(fixed)
        tau = world.inverse_dynamics(np.hstack([q, fixed]), np.hstack([qd, zero]), np.hstack([qdd, zero]))
        return tau[:, :3]

    return inverse_dynamics


def torque_activity(samples: trajopt.Samples, limits: trajopt.Limits,
                    tolerance: float = ACTIVE_TOLERANCE) -> tuple[float, float, np.ndarray]:
    """How much of the time the torques are maxed out.

    Returns (share of samples with at least one torque within ``tolerance`` (relative) of its bound,
    the longest interval in s with none there, (n,) per-joint shares). The gap is measured from the
    last active sample before it to the first active sample after it (or the trajectory's ends)."""
    lo, hi = limits.torque
    tau = samples.tau
    near = (tau >= hi - tolerance * np.abs(hi)) | (tau <= lo + tolerance * np.abs(lo))
    active = near.any(axis=1)
    t = samples.t
    longest, k, m = 0.0, 0, len(t)
    while k < m:
        if active[k]:
            k += 1
            continue
        j = k
        while j < m and not active[j]:
            j += 1
        left = t[k - 1] if k > 0 else t[0]
        right = t[j] if j < m else t[-1]
        longest = max(longest, float(right - left))
        k = j
    return float(active.mean()), longest, near.mean(axis=0)


def active_set_switches(samples: trajopt.Samples, limits: trajopt.Limits, tolerance: float = ACTIVE_TOLERANCE) -> int:
    """How often the set of joints whose torque is at a limit (which joint, which side) changes along
    the samples, ignoring samples where none is (the thesis' "switches between the active torque
    constraints")."""
    lo, hi = limits.torque
    tau = samples.tau
    code = (tau >= hi - tolerance * np.abs(hi)).astype(int) - (tau <= lo + tolerance * np.abs(lo)).astype(int)
    rows = [tuple(r) for r in code if np.any(r)]
    return int(sum(a != b for a, b in zip(rows, rows[1:])))


def retime_thesis(world: World, scene: str, path: np.ndarray, model: str, grid: int | None = None,
                  dt: float = 1e-3) -> ThesisRun:
    """Retime ``path`` (N, 6) under torque limits only with the ``model`` dynamics (see ``MODELS``),
    sample it every ``dt`` s, re-check the sampled motion in ``world`` and measure the torque activity."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    robot = world.robot
    path = np.asarray(path, dtype=float)
    if model == "six-joint":
        states, wrist = path, None
        dynamics = world.inverse_dynamics
        limits = torque_only_limits(robot, 6)
        valid = world.is_valid
    else:
        wrist = path[0, 3:].copy()
        states = path[:, :3]
        path = np.hstack([states, np.broadcast_to(wrist, (len(states), 3))])
        dynamics = locked_wrist_dynamics(world, wrist)
        limits = torque_only_limits(robot, 3)

        def valid(q):
            return world.is_valid(np.concatenate([q, wrist]))

    spline = trajopt.fit_checked_path(states, valid, resolution=VERIFY_RESOLUTION)
    traj = trajopt.retime(spline, limits, inverse_dynamics=dynamics, grid=grid)
    samples = traj.sample(dt)
    ok, _ = trajopt.check_trajectory(traj, valid, dt=dt, resolution=VERIFY_RESOLUTION)
    share, gap, per_joint = torque_activity(samples, limits)
    return ThesisRun(scene, model, path, traj, samples, limits, ok, share, gap, per_joint)


def run_thesis(robot: Robot | str = "irb140", planner: str = "RRTConnect", seed: int = 1,
               time_limit: float = 30.0, grid: int | None = None, models=MODELS) -> dict[str, dict[str, ThesisRun]]:
    """The whole experiment: for each of ``THESIS_SCENES``, the path of the thesis' query retimed with
    each of ``models``. Returns ``{scene: {model: ThesisRun}}``."""
    if not isinstance(robot, Robot):
        robot = Robot.load(robot)
    runs: dict[str, dict[str, ThesisRun]] = {}
    for name in THESIS_SCENES:
        with World(robot, scenes.load(name)) as world:
            path = thesis_path(world, planner=planner, seed=seed, time_limit=time_limit)
            runs[name] = {m: retime_thesis(world, name, path, m, grid=grid) for m in models}
    return runs


def thesis_summary(runs: dict[str, dict[str, ThesisRun]]) -> dict:
    """The thesis' statements next to what was measured, as plain data: per scene and model the
    numbers of :meth:`ThesisRun.record`, and per model whether the clouded path is slower."""
    out: dict = {"runs": [run.record() for by_model in runs.values() for run in by_model.values()],
                 "clouded_slower": {}}
    if set(THESIS_SCENES) <= set(runs):
        for model in runs["table"]:
            if model in runs["clouded"]:
                free, clouded = runs["table"][model].duration, runs["clouded"][model].duration
                out["clouded_slower"][model] = {"table_s": free, "clouded_s": clouded, "slower": clouded > free,
                                                "ratio": clouded / free}
    return out


def summary_text(summary: dict) -> str:
    """A table of the measured numbers and one line per model on the clouded path's duration."""
    lines = [f"{'scene':<9}{'model':<12}{'duration':>10}{'torque active':>15}{'longest gap':>13}  collision-free",
             "-" * 75]
    for r in summary["runs"]:
        lines.append(f"{r['scene']:<9}{r['model']:<12}{r['duration_s']:>9.3f}s{r['torque_active_share']:>14.1%}"
                     f"{r['longest_gap_s'] * 1e3:>10.1f} ms  {r['collision_free']}")
    for model, c in summary["clouded_slower"].items():
        verdict = "slower" if c["slower"] else "NOT slower"
        lines.append(f"{model}: the clouded path ({c['clouded_s']:.3f} s) is {verdict} than the free one "
                     f"({c['table_s']:.3f} s), ratio {c['ratio']:.2f}")
    return "\n".join(lines)


#: A stretched-arm lift (rad): the arm pointing backwards (q1 = 180 deg), the forearm in line with the
#: upper arm (q3 = -90 deg), joint 2 swinging from -60 to 80 deg; collision-free in ``benchmark``. Where
#: a real arm is torque-limited: the full payload far out, moved against gravity.
LIFT = (np.radians([180.0, -60.0, -90.0, 0.0, 0.0, 0.0]), np.radians([180.0, 80.0, -90.0, 0.0, 0.0, 0.0]))


def binding_limits(robot: Robot, path: np.ndarray, scene: str, payload: float = 6.0,
                   offset=PAYLOAD_OFFSET, tolerance: float = ACTIVE_TOLERANCE, label: str = "") -> dict:
    """Which limit binds along ``path`` (N, 6) in ``scene`` when the robot carries ``payload`` kg at
    ``offset`` (m, flange frame), retimed under all of the robot's velocity, acceleration and torque
    limits. Returns the duration (s) and, per limit kind, the share of the samples at which some joint
    is within ``tolerance`` of that limit and the per-joint shares (``planners.retiming.active_limits``
    semantics)."""
    loaded = robot.with_payload(payload, tuple(offset))
    with World(loaded, scenes.load(scene)) as world:
        retimed = retime_path(world, path)
        limits = robot_limits(world)
    sm = retimed.samples
    per_joint = {}
    for kind, values, bound in (("velocity", sm.qd, limits.velocity), ("acceleration", sm.qdd, limits.acceleration),
                                ("torque", sm.tau, limits.torque)):
        lo, hi = bound
        near = (values >= hi - tolerance * np.abs(hi)) | (values <= lo + tolerance * np.abs(lo))
        per_joint[kind] = [float(x) for x in near.mean(axis=0)]
    return {"path": label, "scene": scene, "payload_kg": payload, "payload_offset_m": list(offset),
            "duration_s": retimed.trajectory.duration, "active_share": retimed.active, "active_per_joint": per_joint,
            "peak_torque_over_limit": [float(x) for x in np.abs(sm.tau).max(axis=0) / loaded.max_torque],
            "collision_free": retimed.collision_free}


def binding_study(robot: Robot, scene: str, demo_path: np.ndarray, payloads=(0.0, 6.0)) -> list[dict]:
    """:func:`binding_limits` on the demo's path and on the stretched-arm ``LIFT`` (straight in joint
    space), without and with the payload: one row per (path, payload)."""
    lift = np.linspace(LIFT[0], LIFT[1], 20)
    return [binding_limits(robot, path, scene, payload=m, label=label)
            for label, path in (("demo", demo_path), ("lift", lift)) for m in payloads]


def binding_text(rows: list[dict]) -> str:
    """A table of :func:`binding_limits` results (one row per payload)."""
    lines = [f"{'path':<6}{'payload':>8}{'duration':>10}{'velocity':>10}{'accel':>8}{'torque':>8}{'any':>7}"
             "  torque-active joints (share); peak |tau| / limit"]
    for r in rows:
        a = r["active_share"]
        joints = ", ".join(f"{j + 1}: {v:.0%}" for j, v in enumerate(r["active_per_joint"]["torque"]) if v > 0) or "none"
        peak = " ".join(f"{x:.2f}" for x in r["peak_torque_over_limit"])
        lines.append(f"{r['path']:<6}{r['payload_kg']:>6.1f}kg{r['duration_s']:>9.3f}s{a['velocity']:>10.0%}"
                     f"{a['acceleration']:>8.0%}{a['torque']:>8.0%}{a['any']:>7.0%}  {joints}; {peak}")
    return "\n".join(lines)


#: The jerk limit of the thesis' jerk figure (rad/s^3, every joint): the IRB 140 publishes none; under it
#: the table turn's 110 rad/s^2 ramps up in 55 ms.
THESIS_JERK = 2000.0


def retime_thesis_jerk(world: World, run: ThesisRun, jerk: float = THESIS_JERK,
                       dt: float = 1e-3) -> tuple[trajopt.Trajectory, trajopt.Samples]:
    """The six-joint ``run``'s path retimed again under its torque limits and a jerk limit of ``jerk``
    rad/s^3 on every joint (the jerk-limited method, the same automatic grid and refinement); returns the
    trajectory and its samples every ``dt`` s (with the joint jerk ``qddd``)."""
    limits = trajopt.Limits(torque=run.limits.torque, jerk=np.full(run.limits.torque.shape[1], jerk))
    traj = trajopt.retime(run.trajectory.path, limits, inverse_dynamics=world.inverse_dynamics)
    return traj, traj.sample(dt)


def jerk_record(run: ThesisRun, traj: trajopt.Trajectory, samples: trajopt.Samples) -> dict:
    """The jerk-limited retiming next to the torque-only one, as plain data."""
    lim = traj.limits
    return {"scene": run.scene, "jerk_limit_rad_s3": float(lim.jerk[1, 0]), "duration_s": traj.duration,
            "torque_only_duration_s": run.duration, "longer_by": traj.duration / run.duration - 1.0,
            "solver": traj.solver, "grid": traj.grid_note,
            "worst_torque_ratio": float(np.max(np.abs(samples.tau) / lim.torque[1])),
            "worst_jerk_ratio": float(np.max(np.abs(samples.qddd) / lim.jerk[1])),
            "torque_only_peak_jerk_rad_s3": float(np.max(np.abs(np.diff(run.samples.qdd, axis=0))
                                                         / np.diff(run.samples.t)[:, None]))}
