"""The race between a from-anywhere reach policy and planning, on the same position-goal queries.

A query is one held-out episode of the policy's own task: the env (the policy's id and settings, reset
with seed ``seed + i``) draws the cell (the ``benchmark`` cell, or a new random shelf cell), a random
valid start (6,) rad and a goal position (3,) m (the flange position of a drawn configuration that no
method sees). Three methods answer it, in the same collision checker, each with its own clock from the
query in hand (the cell already loaded in the checker) to a motion that passed the dense re-check:

* ``policy alone``: the deterministic rollout (at most the training episodes' steps) until the flange is
  within the policy's goal tolerance (5 cm), then every step re-checked at 0.2 deg; solved when it
  reached and every step passes.
* ``policy+RRTConnect``: the rollout when it solved the query (its time), else RRTConnect seeded by the
  rollout's states (``RolloutSampler``: the lazy roadmap first) to an IK goal nearest the rollout's
  last state (the orientation the flange ended with); rollout, IK and planning timed together.
* ``RRTConnect``: RRTConnect to the analytic IK's branch nearest the start for the goal position with
  the start's flange orientation (other orientations tried in a fixed order when none of its
  branches is collision-free); IK and planning (with the thesis' simplification and the dense
  re-check) timed together.

Every motion is then, outside the clock, re-checked densely by a PyBullet ``World`` of the same cell
(``verified``), measured (joint-space length, rad; the flange's distance to the goal position at the
end, m) and retimed under the robot's default limits (``planners.retiming.retime_path``: velocity,
acceleration and torque; the duration in s).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from envs import IKError, Robot
from envs.robot.kinematics import ik
from learning.policy import Policy, Rollout, RolloutSampler
from planners import plan
from planners.postprocess import length as path_length
from planners.postprocess import segments_valid
from planners.resolutions import VERIFY_RESOLUTION

METHODS = ("policy alone", "policy+RRTConnect", "RRTConnect")
#: The cells a race runs in: name -> the env's scene keywords.
CELLS = {"benchmark": {"scene": "benchmark"}, "shelf": {"scene": "random", "family": "shelf"}}
#: Orientations tried after the hinted one when none of its IK branches is collision-free.
EXTRA_ORIENTATIONS = 64


@dataclass
class Outcome:
    """One method on one query. ``seconds``: query in hand to a re-checked motion (or to giving up);
    ``verified``: the motion passed PyBullet's dense re-check too (None: not solved); ``length`` rad,
    ``goal_error`` m (flange to goal position at the end), ``duration`` s after retiming (NaN: not
    solved or retiming failed, ``note`` says why); ``retimed``: the retimed trajectory exists and is
    collision-free sampled densely."""

    method: str
    query: int
    solved: bool
    seconds: float
    verified: bool | None = None
    length: float = math.nan
    goal_error: float = math.nan
    duration: float = math.nan
    retimed: bool = False
    note: str = ""


@dataclass
class Row:
    """A method's aggregate: success (solved and verified) and retimed (its trajectory too) over all
    queries; medians and p95 over its successes (NaN when none; the duration over the retimed ones)."""

    method: str
    queries: int
    success: float
    retimed: float
    time_median: float
    time_p95: float
    length_median: float
    duration_median: float
    goal_error_median: float
    outcomes: list[Outcome] = field(default_factory=list, repr=False)


def flange_orientation(robot: Robot, q: np.ndarray) -> np.ndarray:
    """The flange's rotation (3, 3) at ``q`` (rad)."""
    return robot.fk(np.asarray(q, float))[:3, :3]


def _orientations(hint: np.ndarray) -> list[np.ndarray]:
    """``hint`` first, then ``EXTRA_ORIENTATIONS`` fixed random rotations nearest ``hint`` first."""
    rng = np.random.default_rng(0)
    extra = []
    for _ in range(EXTRA_ORIENTATIONS):
        Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
        Q = Q @ np.diag(np.sign(np.diag(R)))
        extra.append(Q if np.linalg.det(Q) > 0 else -Q)
    angle = [math.acos(np.clip((np.trace(hint.T @ Q) - 1) / 2, -1, 1)) for Q in extra]
    return [hint] + [extra[i] for i in np.argsort(angle, kind="stable")]


def ik_goal(world, position: np.ndarray, orientation: np.ndarray, near: np.ndarray) -> np.ndarray | None:
    """A collision-free configuration (6,) rad whose flange is at ``position`` (3,) m: the analytic IK's
    branch nearest ``near`` for ``orientation`` (3, 3), else for the next orientation that has one
    (``_orientations``); None when none has."""
    for R in _orientations(orientation):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, position
        try:
            rows = ik(world.robot, T, near=near)
        except IKError:
            continue
        for q in rows:
            if world.is_valid(q):
                return q
    return None


def _dedupe(states: np.ndarray) -> np.ndarray:
    """``states`` without consecutive repeats (a refused step leaves the arm where it was)."""
    keep = np.ones(len(states), bool)
    keep[1:] = np.any(np.abs(np.diff(states, axis=0)) > 1e-12, axis=1)
    return states[keep]


def roll_out(policy: Policy, env, obs) -> tuple[np.ndarray, bool]:
    """The policy's deterministic rollout in ``env`` from its reset observation ``obs``: (states (T, 6)
    rad without repeats, the start first; reached the goal tolerance)."""
    states, reached, _ = policy.episode(env, obs, policy.max_steps)
    return _dedupe(states), reached


def _planned(world, start: np.ndarray, goal_q: np.ndarray | None, time_limit: float, seed: int, sampler=None):
    """(path or None, note) of RRTConnect from ``start`` to ``goal_q``, re-checked by ``world`` itself."""
    if goal_q is None:
        return None, "no collision-free IK solution for the goal position"
    result = plan(world, start, goal_q, planner="RRTConnect", time_limit=time_limit, seed=seed, sampler=sampler,
                  verifier=world)
    return (result.path if result.solved else None), ("" if result.solved else f"RRTConnect: {result.status}")


def race_query(policy: Policy, env, obs, time_limit: float, seed: int) -> dict[str, tuple]:
    """The three methods on the query ``env`` was just reset to (observation ``obs``), ``time_limit`` s of
    planning each, OMPL seed ``seed``: method -> (path (N, 6) rad or None, seconds, note)."""
    world, robot = env.unwrapped.world, env.unwrapped.robot
    start = env.unwrapped.configuration
    goal = np.asarray(env.unwrapped.task.desired_goal(env.unwrapped.goal_configuration), float)
    out: dict[str, tuple] = {}

    t0 = time.perf_counter()
    states, reached = roll_out(policy, env, obs)
    valid = bool(np.all(segments_valid(world, states, VERIFY_RESOLUTION))) if len(states) > 1 else True
    rollout_seconds = time.perf_counter() - t0
    solved = reached and valid
    note = f"rollout: {len(states) - 1} moves, reached {reached}, steps valid {valid}"
    out["policy alone"] = (states if solved else None, rollout_seconds, note)

    if solved:
        out["policy+RRTConnect"] = out["policy alone"]
    else:
        t0 = time.perf_counter()
        goal_q = ik_goal(world, goal, flange_orientation(robot, states[-1]), states[-1])
        rollout = Rollout(states=states, goal=goal_q if goal_q is not None else start, reached=reached, valid=valid,
                          joined=False, steps=len(states) - 1, goal_kind=policy.goal_kind)
        path, why = _planned(world, start, goal_q, max(time_limit - rollout_seconds, 1e-3), seed,
                             sampler=RolloutSampler(rollout, robot, lam=1.0, seed=seed))
        out["policy+RRTConnect"] = (path, rollout_seconds + time.perf_counter() - t0, "; ".join(filter(None, [note, why])))

    t0 = time.perf_counter()
    goal_q = ik_goal(world, goal, flange_orientation(robot, start), start)
    path, why = _planned(world, start, goal_q, time_limit, seed)
    out["RRTConnect"] = (path, time.perf_counter() - t0, why)
    return out


def measure(method: str, index: int, answer: tuple, goal: np.ndarray, verifier, world) -> Outcome:
    """An ``Outcome`` of ``answer`` (path or None, seconds, note): PyBullet's dense re-check, length,
    goal error and the retimed duration of a solved path."""
    from planners.retiming import retime_path

    path, seconds, note = answer
    if path is None:
        return Outcome(method, index, False, seconds, note=note)
    verified = bool(np.all(segments_valid(verifier, path, VERIFY_RESOLUTION)))
    if not verified:
        note = "; ".join(filter(None, [note, "PyBullet's dense re-check rejected the motion"]))
    error = float(np.linalg.norm(world.robot.fk(path[-1])[:3, 3] - goal))
    duration, retimed = math.nan, False
    try:
        result = retime_path(world, path)
        retimed = bool(result.collision_free)
        duration = float(result.trajectory.duration) if retimed else math.nan
        if not retimed:
            note = "; ".join(filter(None, [note, "retimed trajectory not collision-free when sampled"]))
    except (ValueError, RuntimeError) as exc:  # a retiming failure is reported, not raised
        note = "; ".join(filter(None, [note, f"retiming failed: {exc}"]))
    return Outcome(method, index, verified, seconds, verified, path_length(path), error, duration,
                   retimed and verified, note)


def race_env(policy: Policy, cells: str, backend: str = "fast"):
    """The env that draws the race's queries and runs the policy: the policy's env settings with random
    starts, in ``cells`` ("benchmark" or "shelf"), collision checks by ``backend``. ``ValueError`` for a
    joint-goal policy, unknown cells, or observations that do not fit the policy."""
    from envs.gym.reach_env import ArmReachEnv, ArmReachFlatEnv

    if cells not in CELLS:
        raise ValueError(f"cells {cells!r} is not one of {', '.join(CELLS)}")
    if policy.goal_kind != "position":
        raise ValueError(f"{policy.path}: the race needs a position-goal policy (v1/v2 ids); this one has "
                         f"{policy.goal_kind!r} goals")
    kwargs = {**policy.env_kwargs, **CELLS[cells], "backend": backend, "start": "random"}
    env = (ArmReachFlatEnv if policy.flat else ArmReachEnv)(robot=policy.robot, **kwargs)
    if env.observation_space != policy.model.observation_space:
        env.close()
        raise ValueError(f"{policy.path}: trained on observations {policy.model.observation_space}, the race's env "
                         f"gives {env.observation_space}")
    return env


def race(policy: Policy, cells: str, queries: int, seed: int, time_limit: float, backend: str = "fast",
         progress: bool = False) -> tuple[list[Row], list[dict]]:
    """The race on ``queries`` held-out queries (env seeds ``seed`` .. ``seed + queries - 1``) in
    ``cells`` ("benchmark" or "shelf"), collision checks by ``backend``; returns the rows (``METHODS``'
    order) and the queries (scene name, start, goal position). One query before them (seed ``seed - 1``)
    warms the compiled kernels up and is not recorded."""
    from tqdm import tqdm

    from envs import make_checker

    env = race_env(policy, cells, backend)
    outcomes: dict[str, list[Outcome]] = {m: [] for m in METHODS}
    drawn: list[dict] = []
    try:
        with make_checker(policy.robot, env.unwrapped.world.scene, backend="bullet") as verifier:
            obs, _ = env.reset(seed=seed - 1)  # a warm-up query, not recorded: the compiled kernels' first calls
            goal = np.asarray(env.unwrapped.task.desired_goal(env.unwrapped.goal_configuration), float)
            verifier.set_scene(env.unwrapped.world.scene)
            for method, answer in race_query(policy, env, obs, time_limit, 0).items():
                measure(method, -1, answer, goal, verifier, env.unwrapped.world)
            for i in tqdm(range(queries), desc="race", unit="query", disable=not progress, file=sys.stderr):
                obs, _ = env.reset(seed=seed + i)
                world = env.unwrapped.world
                if verifier.scene is not world.scene:
                    verifier.set_scene(world.scene)
                goal = np.asarray(env.unwrapped.task.desired_goal(env.unwrapped.goal_configuration), float)
                drawn.append({"seed": seed + i, "scene": world.scene.name, "start": env.unwrapped.configuration.tolist(),
                              "goal_position": goal.tolist()})
                for method, answer in race_query(policy, env, obs, time_limit, i + 1).items():
                    outcomes[method].append(measure(method, i, answer, goal, verifier, world))
    finally:
        env.close()
    return [summarise(m, outcomes[m]) for m in METHODS], drawn


def summarise(method: str, runs: list[Outcome]) -> Row:
    """The row of ``method`` over its outcomes."""
    won = [r for r in runs if r.solved]

    def median(values):
        values = [v for v in values if not math.isnan(v)]
        return float(np.median(values)) if values else math.nan

    return Row(method=method, queries=len(runs), success=len(won) / max(len(runs), 1),
               retimed=sum(r.retimed for r in runs) / max(len(runs), 1),
               time_median=median([r.seconds for r in won]),
               time_p95=float(np.percentile([r.seconds for r in won], 95)) if won else math.nan,
               length_median=median([r.length for r in won]), duration_median=median([r.duration for r in won]),
               goal_error_median=median([r.goal_error for r in won]), outcomes=runs)


def head_to_head(rows: list[Row], a: str = "policy alone", b: str = "RRTConnect") -> dict:
    """On the queries both ``a`` and ``b`` solved: how many, and the share where ``a`` was faster and
    shorter in joint space; on those both also retimed, the share where ``a``'s trajectory was quicker;
    and the queries only one of them solved."""
    by = {r.method: {o.query: o for o in r.outcomes} for r in rows}
    both = [q for q in by[a] if by[a][q].solved and by[b][q].solved]
    retimed = [q for q in both if by[a][q].retimed and by[b][q].retimed]

    def share(key, among):
        return float(np.mean([getattr(by[a][q], key) < getattr(by[b][q], key) for q in among])) if among else math.nan

    return {"methods": [a, b], "both_solved": len(both), "faster": share("seconds", both),
            "shorter": share("length", both), "both_retimed": len(retimed),
            "quicker_trajectory": share("duration", retimed),
            "only_" + a: sum(by[a][q].solved and not by[b][q].solved for q in by[a]),
            "only_" + b: sum(by[b][q].solved and not by[a][q].solved for q in by[a])}


def table(rows: list[Row]) -> str:
    """The race as a fixed-width text table (times in s, lengths in rad, goal error in mm)."""
    lines = [f"{'method':<20}{'queries':>8}{'success':>8}{'retimed':>8}{'time med':>10}{'time p95':>10}{'len med':>9}"
             f"{'traj s med':>11}{'goal mm':>8}"]
    for r in rows:
        lines.append(f"{r.method:<20}{r.queries:>8}{r.success:>8.0%}{r.retimed:>8.0%}{r.time_median:>10.3f}{r.time_p95:>10.3f}"
                     f"{r.length_median:>9.2f}{r.duration_median:>11.2f}{r.goal_error_median * 1e3:>8.0f}")
    return "\n".join(lines)


def to_json(rows: list[Row], queries: list[dict], settings: dict) -> dict:
    """Settings, the queries, the rows with their outcomes, and the head-to-head counts."""
    return {"settings": settings, "queries": queries,
            "rows": [{**{k: v for k, v in asdict(r).items() if k != "outcomes"},
                      "outcomes": [asdict(o) for o in r.outcomes]} for r in rows],
            "head_to_head": head_to_head(rows)}
