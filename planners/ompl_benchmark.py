"""The OMPL side of ``planners.benchmark``: ``ompl.tools.Benchmark`` over the same SimpleSetup as
``planners.plan`` (``ompl_setup.make_setup``), its ``.log`` read back into numbers, and the Planner
Arena SQLite database made from the logs as ``ompl_benchmark_statistics.py`` makes it.

``Benchmark(simple_setup, name)``, ``addPlanner``, ``Request(maxTime, maxMem, runCount,
timeBetweenUpdates, displayProgress, saveConsoleOutput, simplify)``, ``benchmark``,
``saveResultsToFile``: the bound Benchmark cannot count collision checks (a post-run event receives a
copy of the run's properties) and simplifies with ``simplifySolution()``.
"""

from __future__ import annotations

import contextlib
import io
import os

from planners.motion_validator import LAST_VALID_PLANNERS
from planners.ompl_setup import make_planner, make_setup, ompl_log_level, seed_ompl

_NUMBER_KEYS = {
    "time REAL": "time", "solution length REAL": "length", "simplified solution length REAL": "simplified_length",
    "simplification time REAL": "simplification_time", "memory REAL": "memory_mb",
    "graph states INTEGER": "graph_states",
}


def _ompl_run(props: dict) -> dict:
    run = {"solved": props.get("solved BOOLEAN") == "1", "status": int(props.get("status ENUM", "0"))}
    for key, short in _NUMBER_KEYS.items():
        if key in props:
            run[short] = float(props[key])
    for key, short in (("solution segments INTEGER", "states"), ("simplified solution segments INTEGER",
                                                                  "simplified_states")):
        if key in props:
            run[short] = int(props[key]) + 1
    run["approximate"] = props.get("approximate solution BOOLEAN") == "1"
    return run


def ompl_benchmark(checker, start, goal, names, runs, runs_for, time_limit, seed, resolution, name, out_dir,
                    result, bar) -> list[str]:
    """Run ompl.tools.Benchmark, one experiment per distinct run count (and, with a compiled checker,
    one for the planners that keep the per-state motion validator); returns the log paths."""
    import ompl.tools as ot
    import ompl.util as ou

    # One experiment per (run count, motion validator): with a checker that checks whole edges, the
    # planners that need the three-argument checkMotion keep OMPL's per-state validator
    # (planners.motion_validator), and a SimpleSetup has one validator for all its planners.
    edges = checker.abilities.edge_checks
    groups: dict[tuple[int, bool], list[str]] = {}
    for n in names:
        groups.setdefault((runs_for.get(n, runs), edges and n not in LAST_VALID_PLANNERS), []).append(n)
    counts = {count for count, _ in groups}
    logs = []
    for (count, edge), group in groups.items():
        suffix = "" if len(counts) == 1 else f"_{count}runs"
        if edges and not edge and any(e for _, e in groups):
            suffix += "_perstate"
        log = os.path.join(out_dir, f"{name}{suffix}.log")
        with ompl_log_level(ou.LOG_ERROR):
            data = _one_ompl_benchmark(checker, start, goal, group, count, time_limit, seed, resolution,
                                       f"{name}{suffix}", log, bar, ot, edge)
        for planner_name, runs_ in data.items():
            result.ompl[planner_name] = runs_
        logs.append(log)
    return logs


def _one_ompl_benchmark(checker, start, goal, group, count, time_limit, seed, resolution, exp_name, log, bar, ot,
                        edge_checks: bool = False):
    if seed is not None:
        seed_ompl(seed)
    setup = make_setup(checker, resolution, edge_checks=edge_checks)
    try:
        setup.ss.setStartAndGoalStates(setup.state(start), setup.state(goal))
        bench = ot.Benchmark(setup.ss, exp_name)
        for n in group:
            bench.addPlanner(make_planner(setup, n))
        current = {"name": ""}

        def pre_run(planner):
            current["name"] = planner.getName()
            bar.set_postfix_str(f"{current['name']} (ompl.tools.Benchmark)")

        def post_run(planner, run):
            bar.update(1)

        bench.setPreRunEvent(pre_run)
        bench.setPostRunEvent(post_run)
        request = ot.Request(float(time_limit), 4096.0, int(count), 0.05, False, False, True)
        bench.benchmark(request)
        tmp = log + ".tmp"
        if not bench.saveResultsToFile(tmp):
            raise OSError(f"{log}: ompl.tools.Benchmark could not write its log")
        os.replace(tmp, log)
        experiment = bench.getRecordedExperimentData()
        data = {}
        for planner_exp, n in zip(experiment.planners, group):
            data[n] = [_ompl_run(r.to_dict()) for r in planner_exp.runs]
        del experiment
        bench.clearPlanners()
        del bench
        return data
    finally:
        setup.release()


def to_database(logs: list[str], db: str) -> str:
    """The Planner Arena SQLite database of ``logs``, as ``ompl_benchmark_statistics.py`` makes it."""
    from ompl.tools import computeViews, readBenchmarkLog

    tmp = db + ".tmp"
    if os.path.exists(tmp):
        os.unlink(tmp)
    with contextlib.redirect_stdout(io.StringIO()):  # it prints "Processing <log>" per file
        readBenchmarkLog(tmp, logs, False)
        computeViews(tmp, False)
    os.replace(tmp, db)
    return db


__all__ = ["ompl_benchmark", "to_database"]
