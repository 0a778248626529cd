"""How often two collision models of one robot disagree on planning problems (behind
``cellplan compare-models``): the Panda's meshes (``panda``: convex hulls of its collision meshes)
against VAMP's 59-sphere decomposition (``panda_spheres``), both on the fast backend.

Per problem: whether each model calls the start and the goal valid; uniform random configurations in
the problem's scene, counted where only one model calls them valid; a path planned with each model
(RRT-Connect, the problem's seed) re-checked densely (``RECHECK_RESOLUTION`` per joint) with the other,
with the share of its checked states the other calls invalid. Per family and overall: the counts.
"""

from __future__ import annotations

import numpy as np

from envs.collision.factory import make_checker
from envs.collision.protocol import CollisionChecker
from planners.mbm_bench import RECHECK_RESOLUTION
from planners.mbm_problems import MbmProblem


def dense_states(path: np.ndarray, resolution: float = RECHECK_RESOLUTION) -> np.ndarray:
    """The states of ``path`` ((m, n) rad) at most ``resolution`` rad apart per joint, ends included:
    ((k, n) rad)."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        steps = max(1, int(np.ceil(np.max(np.abs(b - a)) / resolution)))
        t = np.arange(1, steps + 1)[:, None] / steps
        out.append(a + t * (b - a))
    return np.vstack(out)


def _path_record(plan, other: CollisionChecker) -> dict:
    """Whether ``other`` accepts ``plan``'s path at ``RECHECK_RESOLUTION``, and the share of its dense
    states ``other`` calls invalid."""
    if not plan.solved:
        return {"solved": False}
    states = dense_states(np.asarray(plan.path, dtype=float))
    invalid = int(np.count_nonzero(~np.asarray(other.is_valid_batch(states), dtype=bool)))
    return {"solved": True, "states": len(states), "other_invalid": invalid, "other_accepts": invalid == 0}


def _self_collisions(colliding: CollisionChecker, Q: np.ndarray) -> int:
    """How many of ``Q`` ((k, n) rad, each invalid for ``colliding``) collide with the robot itself
    rather than with the scene alone."""
    return sum(any(kind == "self-collision" for kind, *_ in colliding.contacts(q)) for q in Q)


def run_problem(problem: MbmProblem, first: CollisionChecker, second: CollisionChecker, configs: int,
                rng: np.random.Generator, time_limit: float, seed: int, params: dict | None = None) -> dict:
    """One problem's record; both checkers already in ``problem.scene``; ``params``: the planner's OMPL
    parameters (default ``range=1.0`` rad, as ``cellplan bench-mbm`` is run)."""
    import planners

    record = {"family": problem.family, "index": problem.index}
    for which, q in (("start", problem.start), ("goal", problem.goal)):
        record[f"{which}_valid"] = [bool(first.is_valid(q)), bool(second.is_valid(q))]
    lo, hi = first.robot.lower, first.robot.upper
    uniform = lo + rng.random((configs, len(lo))) * (hi - lo)
    a = np.asarray(first.is_valid_batch(uniform), dtype=bool)
    b = np.asarray(second.is_valid_batch(uniform), dtype=bool)
    record["uniform"] = {"configs": configs, "both_valid": int(np.sum(a & b)), "first_only": int(np.sum(a & ~b)),
                         "second_only": int(np.sum(~a & b)),
                         "first_only_self": _self_collisions(second, uniform[a & ~b]),
                         "second_only_self": _self_collisions(first, uniform[~a & b])}
    both_valid = all(all(v) for k, v in record.items() if k.endswith("_valid"))
    for name, planner_checker, other in (("first_path", first, second), ("second_path", second, first)):
        if not both_valid:
            record[name] = {"solved": False}
            continue
        plan = planners.plan(planner_checker, problem.start, problem.goal, time_limit=time_limit, seed=seed,
                             min_states=2, **({"range": 1.0} if params is None else params))
        record[name] = _path_record(plan, other)
    return record


def run(problems: list[MbmProblem], first_robot, second_robot, configs: int = 100, time_limit: float = 1.0,
        seed: int = 0, progress=None) -> list[dict]:
    """``run_problem`` for every problem, the two models on the fast backend (one checker each for
    all problems); ``progress`` is called with each record."""
    rng = np.random.default_rng(seed)
    records = []
    with make_checker(first_robot, problems[0].scene, backend="fast") as first, \
            make_checker(second_robot, problems[0].scene, backend="fast") as second:
        for k, problem in enumerate(problems):
            first.set_scene(problem.scene)
            second.set_scene(problem.scene)
            records.append(run_problem(problem, first, second, configs, rng, time_limit, seed + k))
            if progress is not None:
                progress(records[-1])
    return records


def summarise(records: list[dict]) -> dict:
    """Counts per family and ``all``: problems; starts/goals one model alone calls valid; uniform
    configurations one model alone calls valid; each model's solved paths and how many the other
    rejects when re-checked densely."""
    families = sorted({r["family"] for r in records})
    out = {}
    for family in [*families, "all"]:
        rows = [r for r in records if family in ("all", r["family"])]
        ends = [r[f"{w}_valid"] for r in rows for w in ("start", "goal")]
        row = {
            "problems": len(rows),
            "ends_first_only": sum(a and not b for a, b in ends),
            "ends_second_only": sum(b and not a for a, b in ends),
            "uniform_configs": sum(r["uniform"]["configs"] for r in rows),
            "uniform_first_only": sum(r["uniform"]["first_only"] for r in rows),
            "uniform_second_only": sum(r["uniform"]["second_only"] for r in rows),
            "uniform_first_only_self": sum(r["uniform"]["first_only_self"] for r in rows),
            "uniform_second_only_self": sum(r["uniform"]["second_only_self"] for r in rows),
        }
        for name in ("first_path", "second_path"):
            solved = [r[name] for r in rows if r[name]["solved"]]
            row[f"{name}s_solved"] = len(solved)
            row[f"{name}s_rejected"] = sum(not p["other_accepts"] for p in solved)
            row[f"{name}_states"] = sum(p["states"] for p in solved)
            row[f"{name}_states_rejected"] = sum(p["other_invalid"] for p in solved)
        out[family] = row
    return out


def table(summary: dict, first: str, second: str) -> str:
    """The summary as a printed table (one row per family, then ``all``): ``A``/``B`` are the two models;
    "A only" counts what A alone calls valid (of it, how many B calls a self-collision)."""
    lines = [f"A = {first}, B = {second}",
             f"{'family':<18}{'problems':>9}{'ends A only':>12}{'ends B only':>12}{'uniform':>9}{'A only (self)':>15}"
             f"{'B only (self)':>15}{'A paths B rejects':>19}{'B paths A rejects':>19}"]
    for family, r in summary.items():
        lines.append(
            f"{family:<18}{r['problems']:>9}{r['ends_first_only']:>12}{r['ends_second_only']:>12}"
            f"{r['uniform_configs']:>9}{_count(r['uniform_first_only'], r['uniform_first_only_self']):>15}"
            f"{_count(r['uniform_second_only'], r['uniform_second_only_self']):>15}"
            f"{_ratio(r['first_paths_rejected'], r['first_paths_solved']):>19}"
            f"{_ratio(r['second_paths_rejected'], r['second_paths_solved']):>19}")
    return "\n".join(lines)


def _count(n: int, of_them: int) -> str:
    return f"{n} ({of_them})"


def _ratio(n: int, of: int) -> str:
    return f"{n}/{of}"
