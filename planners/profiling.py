"""Where the time of a ``plan()`` call goes: in OMPL (C++), in the collision kernels (numba), or in
Python (everything else: the callbacks' glue, the request, numpy, the post-processing's bookkeeping).

``profile_plan`` runs the same query ``runs`` times twice: plainly, for the call's wall-clock and CPU
time and each step's time (``Plan.planning_time`` and ``Plan.step_times``), and under ``cProfile``
(timed by this thread's CPU clock, so waiting for a core on a busy machine counts nowhere), whose own
time per function (``tottime``) is summed by where the function lives: the compiled kernels
(``envs.collision.fast.kernels``, ``gjk``, ``sweep`` and ``paths``: numba dispatchers, which cProfile sees as Python
functions, their argument unboxing included), OMPL (cProfile does not see nanobind's methods, so their
C++ work counts in the own time of the few functions that call the bindings, ``OMPL_CALLERS``, their
few Python lines included; Python callbacks from OMPL count where they run), and the rest. The profiler slows Python down, so its
split is given as shares of the profiled time, beside the plain run's absolute times. Also measured:
the cost of one OMPL ``checkMotion`` call through the validator a planner uses, beside the bare
compiled edge check, on a one-state edge.
"""

from __future__ import annotations

import cProfile
import pstats
import time

import numpy as np

from planners.planning import plan

#: Files whose functions count as the collision kernels.
KERNEL_FILES = ("envs/collision/fast/kernels.py", "envs/collision/fast/gjk.py", "envs/collision/fast/sweep.py",
                "envs/collision/fast/paths.py")

#: (file, function) of the functions whose own time is OMPL's C++ work: they call the bindings
#: (solve, set-up, planner, query, simplifier steps, reading states) and little else.
OMPL_CALLERS = {
    ("planners/ompl_setup.py", "solve"), ("planners/ompl_setup.py", "bounded_setup"),
    ("planners/ompl_setup.py", "make_planner"), ("planners/ompl_setup.py", "set_query"),
    ("planners/ompl_setup.py", "state"), ("planners/ompl_setup.py", "release"),
    ("planners/planning.py", "_solve_on"), ("planners/postprocess.py", "<lambda>"),
    ("planners/postprocess.py", "states"), ("planners/postprocess.py", "<listcomp>"),
    ("planners/setup_cache.py", "borrowed_setup"),
}


def _where(key: tuple) -> str:
    filename, _, name = key
    path = filename.replace("\\", "/")
    if any(path.endswith(f) for f in KERNEL_FILES):
        return "kernels"
    if any(path.endswith(f) and name == n for f, n in OMPL_CALLERS):
        return "OMPL"
    return "Python"


def profile_plan(checker, start, goal, runs: int = 100, planner: str = "RRTConnect", seed: int = 0,
                 **plan_kwargs) -> dict:
    """Profile ``runs`` calls ``plan(checker, start, goal, planner=planner, seed=seed + i, **plan_kwargs)``.
    Returns plain data: ``call`` (wall and CPU ms: median, p95), ``steps`` (median ms per step),
    ``shares`` (OMPL, kernels, Python: fractions of the profiled time), ``solved``, ``verifier``, and
    ``edge_cost_us`` (µs per one-state edge through OMPL's ``checkMotion`` and by the bare ``edge_valid``)."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be a positive integer, got {runs!r}")
    plan(checker, start, goal, planner=planner, seed=seed, **plan_kwargs)  # load everything once
    wall, cpu, plans = [], [], []
    for i in range(runs):
        t0, c0 = time.perf_counter(), time.thread_time()
        plans.append(plan(checker, start, goal, planner=planner, seed=seed + i, **plan_kwargs))
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
    profiler = cProfile.Profile(time.thread_time)
    profiler.enable()
    for i in range(runs):
        plan(checker, start, goal, planner=planner, seed=seed + i, **plan_kwargs)
    profiler.disable()
    totals = {"OMPL": 0.0, "kernels": 0.0, "Python": 0.0}
    for key, (_, _, tottime, _, _) in pstats.Stats(profiler).stats.items():
        totals[_where(key)] += tottime
    whole = sum(totals.values()) or 1.0
    steps: dict[str, list[float]] = {"planning": [p.planning_time for p in plans]}
    for p in plans:
        for k, v in p.step_times.items():
            steps.setdefault(k, []).append(v)
    return {
        "runs": runs, "planner": planner, "checker": checker.abilities.backend or type(checker).__name__,
        "solved": sum(p.solved for p in plans), "verifier": sorted({p.verifier for p in plans}),
        "call": {"wall_median_ms": _ms(np.median(wall)), "wall_p95_ms": _ms(np.percentile(wall, 95)),
                 "cpu_median_ms": _ms(np.median(cpu)), "cpu_p95_ms": _ms(np.percentile(cpu, 95))},
        "steps": {k: _ms(np.median(v + [0.0] * (runs - len(v)))) for k, v in steps.items()},
        "shares": {k: v / whole for k, v in totals.items()},
        "profiled_ms_per_call": _ms(whole / runs),
        "edge_cost_us": edge_cost_us(checker),
    }


def edge_cost_us(checker, calls: int = 2000) -> dict | None:
    """CPU µs of one OMPL ``checkMotion`` on a one-state edge (the home pose to itself), through the
    validator a planner uses (``through_ompl``), and of the checker's bare ``edge_valid`` on the same
    edge (``bare``); None for a checker without whole-edge checks. A checker with ``state_callbacks``
    leaves the edge's first state unchecked (as OMPL's own validator does), so its ``through_ompl``
    may be below ``bare``, which checks both ends."""
    if not checker.abilities.edge_checks:
        return None
    from planners.ompl_setup import make_setup

    setup = make_setup(checker, planner="RRTConnect")
    try:
        q = [float(v) for v in checker.robot.home]
        a, b = setup.state(q), setup.state(q)
        si, edge, res = setup.si, checker.edge_valid, setup.resolution
        t0 = time.thread_time()
        for _ in range(calls):
            si.checkMotion(a, b)
        through_ompl = time.thread_time() - t0
        t0 = time.thread_time()
        for _ in range(calls):
            edge(q, q, res)
        bare = time.thread_time() - t0
        return {"through_ompl": through_ompl / calls * 1e6, "bare": bare / calls * 1e6}
    finally:
        setup.release()


def _ms(seconds) -> float:
    return float(seconds) * 1e3


def table(result: dict) -> str:
    """The profile as text."""
    c, s = result["call"], result["shares"]
    lines = [
        f"plan() with {result['planner']} on the {result['checker']} checker, {result['runs']} runs, "
        f"{result['solved']} solved, verified by {', '.join(result['verifier'])}",
        f"whole call: wall median {c['wall_median_ms']:.3f} ms (p95 {c['wall_p95_ms']:.3f}), "
        f"CPU median {c['cpu_median_ms']:.3f} ms (p95 {c['cpu_p95_ms']:.3f})",
        "steps (median ms): " + ", ".join(f"{k} {v:.3f}" for k, v in result["steps"].items()),
        f"profiled CPU time ({result['profiled_ms_per_call']:.3f} ms per call under cProfile): "
        + ", ".join(f"{k} {v:.0%}" for k, v in s.items()),
    ]
    if result["edge_cost_us"] is not None:
        cost = result["edge_cost_us"]
        lines.append(f"a one-state edge: {cost['through_ompl']:.2f} µs of CPU through OMPL's checkMotion, "
                     f"{cost['bare']:.2f} µs by the bare edge_valid (which checks both ends)")
    return "\n".join(lines)


__all__ = ["KERNEL_FILES", "OMPL_CALLERS", "edge_cost_us", "profile_plan", "table"]
