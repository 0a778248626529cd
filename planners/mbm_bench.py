"""MotionBenchMaker's published problems planned one by one, summarised in the columns of VAMP's
``evaluate_mbm`` (behind ``scripts/bench_mbm.py``).

Per problem: whether its start and goal are valid for the planning checker and for PyBullet (the
reason when not); RRT-Connect (or another planner) with ``time_limit``; planning time (OMPL's
``solve``), simplification time (the simplification steps alone, without the dense re-check and the
interpolation), the whole ``planners.plan`` call's wall-clock time (input checks, planning,
simplification, the dense re-check: what a user waits for), path length (joint-space Euclidean, rad)
before and after simplification, the checker's checks while planning, and whether an independent
PyBullet ``World`` accepts every segment of the returned path at ``RECHECK_RESOLUTION`` (0.2 degrees
per joint). Per family and overall: solved / valid / total and the statistics (min, 25%, median,
mean, 75%, 95%, max) of planning time and of the whole call; the medians and means of the rest; the
kernel's own time per configuration, from batches of random configurations in the problems' scenes
(fastest of three runs), against the planning time per check (the rest is OMPL and Python).
"""

from __future__ import annotations

import math
import time

import numpy as np

from envs.collision.factory import make_checker
from envs.collision.protocol import CollisionChecker
from planners.mbm_problems import MbmProblem

#: Per-joint step (rad) of the independent PyBullet re-check of every returned path.
RECHECK_RESOLUTION = math.radians(0.2)

#: Simplification steps (``Plan.step_times`` keys) that are not part of simplifying.
NOT_SIMPLIFYING = ("verify", "interpolate")

QUANTILES = (("min", 0.0), ("p25", 25.0), ("median", 50.0), ("p75", 75.0), ("p95", 95.0), ("max", 100.0))


def path_accepted(world: CollisionChecker, path: np.ndarray, resolution: float = RECHECK_RESOLUTION) -> bool:
    """Whether ``world`` (a PyBullet ``World``) accepts every segment of ``path`` ((m, n) rad) at
    ``resolution`` per joint."""
    return len(path) > 0 and all(world.motion_valid(a, b, resolution) for a, b in zip(path[:-1], path[1:]))


def run_problem(problem: MbmProblem, checker, world: CollisionChecker, planner: str, time_limit: float, seed: int,
                params: dict | None = None, min_states: int = 2) -> dict:
    """Plan one problem with ``checker`` (already in ``problem.scene``; ``params``: the planner's OMPL
    parameters; ``min_states``: as ``planners.plan``, default 2: the waypoints the dense check verified,
    as VAMP returns them, not interpolated) and re-check with ``world`` (likewise): the record
    ``summarise`` reads."""
    import planners

    record = {"family": problem.family, "index": problem.index, "request": problem.request}
    reasons = []
    for which, q in (("start", problem.start), ("goal", problem.goal)):
        for name, backend in (("checker", checker), ("bullet", world)):
            why = backend.why_invalid(q)
            if why is not None:
                reasons.append(f"{which} invalid for {name}: {why}")
    record["valid"] = checker.is_valid(problem.start) and checker.is_valid(problem.goal)
    record["valid_both"] = not reasons
    record["reasons"] = reasons
    if not record["valid"]:
        record["solved"] = False
        return record
    t0 = time.perf_counter()
    plan = planners.plan(checker, problem.start, problem.goal, planner=planner, time_limit=time_limit, seed=seed,
                         min_states=min_states, **(params or {}))
    call_time = time.perf_counter() - t0
    record.update(
        solved=bool(plan.solved), planning_time=plan.planning_time, call_time=call_time,
        simplify_time=float(sum(v for k, v in plan.step_times.items() if k not in NOT_SIMPLIFYING)),
        postprocess_time=plan.simplify_time, length_before=plan.length_before_simplify, length_after=plan.length,
        checks=int(plan.checks_by_step.get("planning", 0)), notes=list(plan.notes),
    )
    record["bullet_accepts"] = bool(plan.solved and path_accepted(world, plan.path))
    return record


def kernel_time_per_check(checker, scene_list, configs: int, rng: np.random.Generator, repeats: int = 3) -> float:
    """Seconds per configuration of ``checker.is_valid_batch`` over ``configs`` uniform configurations
    spread over ``scene_list``, the fastest of ``repeats`` runs per scene (on a shared machine the
    fastest is the closest to the code's own cost)."""
    robot = checker.robot
    per = max(1, configs // max(1, len(scene_list)))
    total, count = 0.0, 0
    for scene in scene_list:
        checker.set_scene(scene)
        Q = rng.uniform(robot.lower, robot.upper, size=(per, robot.dof))
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            checker.is_valid_batch(Q)
            best = min(best, time.perf_counter() - t0)
        total += best
        count += per
    return total / count


def run(problems: list[MbmProblem], robot, backend: str, planner: str = "RRTConnect", time_limit: float = 1.0,
        seed: int = 0, progress=None, params: dict | None = None, min_states: int = 2,
        margin: float = 0.0) -> list[dict]:
    """``run_problem`` for every problem (one checker and one re-checking World for all; ``params``:
    the planner's OMPL parameters; ``min_states`` as there; ``margin``: the clearance, m, the planning
    checker keeps); ``progress`` is called with each record."""
    records = []
    checker = make_checker(robot, problems[0].scene, backend=backend, margin=margin)
    with make_checker(robot, problems[0].scene, backend="bullet") as world:
        for k, problem in enumerate(problems):
            checker.set_scene(problem.scene)
            world.set_scene(problem.scene)
            record = run_problem(problem, checker, world, planner, time_limit, seed + k, params, min_states)
            records.append(record)
            if progress is not None:
                progress(record)
    checker.close()
    return records


def _stats(values: list[float]) -> dict:
    if not values:
        return {name: math.nan for name, _ in QUANTILES} | {"mean": math.nan}
    arr = np.asarray(values, dtype=float)
    out = {name: float(np.percentile(arr, q)) for name, q in QUANTILES}
    out["mean"] = float(arr.mean())
    return out


def summarise(records: list[dict]) -> dict:
    """Per family (in first-seen order) and overall: counts and statistics of ``run``'s records."""
    families = list(dict.fromkeys(r["family"] for r in records))
    out = {}
    for family, rows in [(f, [r for r in records if r["family"] == f]) for f in families] + [("all", records)]:
        solved = [r for r in rows if r["solved"]]
        out[family] = {
            "total": len(rows), "valid": sum(r["valid"] for r in rows), "valid_both": sum(r["valid_both"] for r in rows),
            "solved": len(solved), "bullet_accepts": sum(r.get("bullet_accepts", False) for r in solved),
            "planning_time": _stats([r["planning_time"] for r in solved]),
            "call_time": _stats([r["call_time"] for r in solved]),
            "simplify_time": _stats([r["simplify_time"] for r in solved]),
            "length_before": _stats([r["length_before"] for r in solved]),
            "length_after": _stats([r["length_after"] for r in solved]),
            "checks": _stats([r["checks"] for r in solved]),
            "time_per_check": _stats([r["planning_time"] / r["checks"] for r in solved if r["checks"]]),
        }
    return out


#: VAMP's published figures (RRT-Connect, one core of a Ryzen 9 7950X, seven families, 700 problems; VAMP's
#: README and scripts/README): median seconds of planning, of simplification, and of the two together.
VAMP_PUBLISHED = {"planning": 35e-6, "simplification": 57e-6, "planning_and_simplification": 99e-6}


def table(summary: dict) -> str:
    """The summary as a text table (times in ms, lengths in rad): planning time's statistics, the
    simplification's median, the whole ``plan()`` call's median and 95th percentile, then VAMP's
    published figures for comparison."""
    head = (f"{'family':<18}{'solved/valid/total':>19}{'bullet ok':>10}{'min':>8}{'p25':>8}{'median':>8}{'mean':>8}"
            f"{'p75':>8}{'p95':>8}{'max':>9}{'simplify':>9}{'call':>8}{'call':>8}{'len before':>11}{'len after':>10}"
            f"{'checks':>8}{'us/check':>9}")
    lines = [head, " " * 56 + "planning time (ms)" + " " * 21 + "median ms  median   p95   mean (rad)   mean (rad)"
             "  median   median"]
    for family, s in summary.items():
        t, c = s["planning_time"], s["call_time"]
        lines.append(
            f"{family:<18}{s['solved']:>7}/{s['valid']}/{s['total']:<7}{s['bullet_accepts']:>8}  "
            + "".join(f"{1e3 * t[k]:>8.2f}" for k in ("min", "p25", "median", "mean", "p75", "p95"))
            + f"{1e3 * t['max']:>9.1f}{1e3 * s['simplify_time']['median']:>9.2f}{1e3 * c['median']:>8.2f}"
            f"{1e3 * c['p95']:>8.2f}{s['length_before']['mean']:>11.2f}"
            f"{s['length_after']['mean']:>10.2f}{s['checks']['median']:>8.0f}{1e6 * s['time_per_check']['median']:>9.1f}"
        )
    v = VAMP_PUBLISHED
    lines.append(f"VAMP (published, 7 families, Ryzen 9 7950X): planning median {1e3 * v['planning']:.3f} ms, "
                 f"simplification median {1e3 * v['simplification']:.3f} ms, planning + simplification median "
                 f"{1e3 * v['planning_and_simplification']:.3f} ms")
    return "\n".join(lines)
