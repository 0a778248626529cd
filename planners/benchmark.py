"""Benchmark planners on one query, as the thesis' Section 4.2 (Table 4.1) and Table 3.3.

Two sources of numbers, both over the same SimpleSetup configuration (``ompl_setup.make_setup``:
same bounds, checker, resolution and objective):

* **OMPL** -- ``ompl.tools.Benchmark``, run by ``planners.ompl_benchmark`` (``Benchmark(simple_setup, name)``, ``addPlanner``,
  ``Request(maxTime, maxMem, runCount, timeBetweenUpdates, displayProgress, saveConsoleOutput,
  simplify)``, ``benchmark``, ``saveResultsToFile``). It writes OMPL's ``.log``, which
  ``ompl_benchmark_statistics.py`` (shipped in the ompl wheel) turns into the SQLite database that
  Planner Arena reads; ``run_benchmark`` writes that ``.db`` too. Table 4.1's times, failures and
  path lengths come from here ("time REAL" covers failed runs too, which stop at the time limit).
  The bound Benchmark cannot count collision checks (a post-run event receives a copy of the run's
  properties, so it cannot add any) and simplifies with ``simplifySolution()``, not the thesis'
  three steps.
* **own** -- a loop over ``planners.plan``'s steps (``planners.planning.run`` on one request, built
  and checked once per planner; seed ``seed + run``): validity checks while planning, states before
  and after the thesis' simplification and its time (Table 3.3), the final dense-verified path
  length, and the whole call's time beside planning alone. With ``recheck`` (a backend name), every
  returned path is re-checked afterwards, in a separate pass, by a checker of that backend at 0.2
  degrees per joint (``recheck_accepted``).

Two planners are measured by the own loop only: AORRTC (segfaults inside ``ompl.tools.Benchmark``
in 2.0.1) and BITstar (its ``getPlannerData``, which Benchmark calls after every run, leaks the
SpaceInformation in 2.0.1: a nanobind leak warning at exit). Planners of the thesis that the
bindings lack (LazyRRT) get a row saying so.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cellio import write_json
from planners.io import atomic_path
from planners.ompl_benchmark import ompl_benchmark, to_database
from envs.collision.factory import make_verifier
from planners.ompl_setup import MISSING_IN_BINDINGS, PLANNERS, check_planner_name
from planners.planning import run
from planners.postprocess import SIMPLIFY_STEPS
from planners.request import PlanRequest, checker_name, make_request, verifier_for
from planners.resolutions import PLANNING_RESOLUTION, VERIFY_RESOLUTION

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker

#: The planners of the thesis' Table 4.1, in its order.
THESIS_PLANNERS = ("RRT", "LazyRRT", "RRTConnect", "KPIECE1", "LBKPIECE1")

#: Thesis Table 4.1 (2012, 100 runs, 5 s): average, slowest, fastest time (s), solutions not found.
THESIS_TABLE_4_1 = {
    "RRT": (2.48276, 4.99842, 0.744722, 73),
    "LazyRRT": (1.401135, 4.76461, 0.209158, 26),
    "RRTConnect": (1.355275, 4.70642, 0.142457, 14),
    "KPIECE1": (2.24983, 4.99569, 0.187119, 30),
    "LBKPIECE1": (3.17213, 4.86868, 0.571448, 69),
}

#: Thesis Table 3.3 (RRT, five runs): states before and after simplifySolution, time (s).
THESIS_TABLE_3_3 = {
    "before": (9, 10, 7, 7, 12),
    "after": (53, 45, 81, 45, 45),
    "time": (1.1798, 1.508807, 1.15022, 0.991133, 1.068794),
}

#: Planners left out of ompl.tools.Benchmark (the own loop still measures them), and why.
OMPL_BENCHMARK_EXCLUDED = {
    "AORRTC": "segfaults inside ompl.tools.Benchmark in OMPL 2.0.1",
    "BITstar": "BITstar::getPlannerData (called by Benchmark after each run) leaks the SpaceInformation in 2.0.1",
}


@dataclass
class BenchmarkResult:
    """Everything ``run_benchmark`` measured; ``to_json()`` is what it writes."""

    config: dict
    ompl: dict[str, list[dict]] = field(default_factory=dict)  # planner -> runs (numbers)
    own: dict[str, list[dict]] = field(default_factory=dict)  # planner -> runs
    unavailable: dict[str, str] = field(default_factory=dict)  # planner -> why no numbers
    files: dict[str, str] = field(default_factory=dict)

    def summary(self) -> dict[str, dict]:
        """Per planner: the statistics the tables print (None where a source has no runs)."""
        out = {}
        for name in self.config["planners"]:
            if name in self.unavailable and name not in self.own:
                out[name] = {"unavailable": self.unavailable[name]}
                continue
            row: dict = {}
            runs = self.ompl.get(name)
            if runs:
                t = np.array([r["time"] for r in runs])
                ok = np.array([r["solved"] for r in runs], dtype=bool)
                row["ompl"] = {
                    "runs": len(runs), "not_found": int((~ok).sum()),
                    "time_mean": float(t.mean()), "time_max": float(t.max()), "time_min": float(t.min()),
                    "time_median": float(np.median(t)), "time_p95": float(np.percentile(t, 95)),
                    "length_mean": _mean([r.get("length") for r in runs if r["solved"]]),
                    "simplified_length_mean": _mean([r.get("simplified_length") for r in runs if r["solved"]]),
                    "states_mean": _mean([r.get("states") for r in runs if r["solved"]]),
                    "simplified_states_mean": _mean([r.get("simplified_states") for r in runs if r["solved"]]),
                    "simplification_time_mean": _mean([r.get("simplification_time") for r in runs if r["solved"]]),
                }
            runs = self.own.get(name)
            if runs:
                t = np.array([r["planning_time"] for r in runs])
                call = np.array([r["call_time"] for r in runs])
                call_cpu = np.array([r["call_cpu_time"] for r in runs])
                ok = np.array([r["solved"] for r in runs], dtype=bool)
                solved = [r for r in runs if r["solved"]]
                rechecked = [r["recheck_accepted"] for r in solved if r.get("recheck_accepted") is not None]
                row["own"] = {
                    "runs": len(runs), "not_found": int((~ok).sum()),
                    "time_mean": float(t.mean()), "time_max": float(t.max()), "time_min": float(t.min()),
                    "time_median": float(np.median(t)), "time_p95": float(np.percentile(t, 95)),
                    "call_median": float(np.median(call)), "call_p95": float(np.percentile(call, 95)),
                    "call_mean": float(call.mean()), "call_cpu_median": float(np.median(call_cpu)),
                    "call_cpu_p95": float(np.percentile(call_cpu, 95)),
                    "rechecked": len(rechecked), "recheck_accepted": int(sum(rechecked)),
                    "checks_mean": float(np.mean([r["checks_planning"] for r in runs])),
                    "length_mean": _mean([r["length"] for r in solved]),
                    "states_before_mean": _mean([r["states_before"] for r in solved]),
                    "states_before_min": min((r["states_before"] for r in solved), default=None),
                    "states_before_max": max((r["states_before"] for r in solved), default=None),
                    "states_after_mean": _mean([r["states_after"] for r in solved]),
                    "states_after_min": min((r["states_after"] for r in solved), default=None),
                    "states_after_max": max((r["states_after"] for r in solved), default=None),
                    "simplify_time_mean": _mean([r["simplify_steps_time"] for r in solved]),
                    "verify_time_mean": _mean([r["verify_time"] for r in solved]),
                    "fallbacks": sum(1 for r in solved if r["notes"]),
                }
            if name in self.unavailable:
                row["note"] = self.unavailable[name]
            out[name] = row
        return out

    def to_json(self) -> dict:
        return {
            "config": self.config, "files": self.files, "unavailable": self.unavailable,
            "thesis": {"table_4_1": THESIS_TABLE_4_1, "table_3_3": THESIS_TABLE_3_3},
            "summary": self.summary(), "runs": {"ompl": self.ompl, "own": self.own},
        }

    def tables(self) -> str:
        """Table 4.1 and Table 3.3 as text, with where each number comes from."""
        s = self.summary()
        cfg = self.config
        lines = [
            f"Benchmark {cfg['name']}: scene {cfg['scene']}, robot {cfg['robot']}, checker {cfg.get('checker', 'bullet')}, "
            f"{cfg['time_limit']:g} s per run, "
            f"motion-check resolution {cfg['resolution']:.4g} rad, seed {cfg['seed']}; {cfg['machine']}",
            "",
            "Table 4.1 -- planning time (s) over all runs (failed runs stop at the time limit); source: "
            "ompl.tools.Benchmark (own loop where marked *); checks and length: own loop (planners.plan)",
            f"{'Planner':<16}{'runs':>5}{'average':>9}{'slowest':>9}{'fastest':>9}{'median':>9}{'p95':>9}"
            f"{'not found':>10}{'checks':>9}{'length':>8}",
        ]
        for name in cfg["planners"]:
            row = s[name]
            if "unavailable" in row:
                lines.append(f"{name:<16}  -- {row['unavailable']}")
                continue
            src, star = (row["ompl"], "") if "ompl" in row else (row["own"], "*")
            own = row.get("own", {})
            lines.append(
                f"{name + star:<16}{src['runs']:>5}{src['time_mean']:>9.4f}{src['time_max']:>9.4f}"
                f"{src['time_min']:>9.4f}{src['time_median']:>9.4f}{src['time_p95']:>9.4f}{src['not_found']:>10}"
                f"{_fmt(own.get('checks_mean'), '.0f'):>9}{_fmt(own.get('length_mean'), '.2f'):>8}"
            )
        lines += ["", "Thesis Table 4.1 (2012, OMPL 0.x + PQP, 100 runs, 5 s):"]
        for name, (avg, worst, best, nf) in THESIS_TABLE_4_1.items():
            lines.append(f"{name:<16}{100:>5}{avg:>9.4f}{worst:>9.4f}{best:>9.4f}{'':>9}{'':>9}{nf:>10}")
        lines += [
            "",
            "Table 3.3 -- states before and after simplification, mean [min-max] over solved runs; source: own loop "
            "(thesis steps reduceVertices + collapseCloseVertices + smoothBSpline, before interpolation); "
            "last two columns: ompl.tools.Benchmark's simplifySolution()",
            f"{'Planner':<16}{'before':>16}{'after':>18}{'time (s)':>10}{'verify (s)':>11}{'OMPL after':>11}{'OMPL (s)':>9}",
        ]
        for name in cfg["planners"]:
            row = s[name]
            own = row.get("own")
            if not own or own["states_before_mean"] is None:
                continue
            om = row.get("ompl", {})
            lines.append(
                f"{name:<16}{_range(own, 'states_before'):>16}{_range(own, 'states_after'):>18}"
                f"{own['simplify_time_mean']:>10.4f}{own['verify_time_mean']:>11.4f}"
                f"{_fmt(om.get('simplified_states_mean'), '.1f'):>11}{_fmt(om.get('simplification_time_mean'), '.4f'):>9}"
            )
        t = THESIS_TABLE_3_3
        lines.append(
            f"{'thesis (RRT)':<16}{_range_of(t['before']):>16}{_range_of(t['after']):>18}{np.mean(t['time']):>10.4f}"
        )
        lines += ["", f"The whole call -- planning alone (solve) and the whole call after the input checks "
                      f"(planners.planning.run: solve, simplification, dense re-check by {cfg.get('verifier', '-')}, "
                      f"interpolation), ms of wall clock, and the call's CPU time (this thread); source: own loop"
                      + (f"; accepted: paths re-checked by {cfg['recheck']} at 0.2 deg in a separate pass"
                         if cfg.get("recheck") else ""),
                  f"{'Planner':<16}{'runs':>5}{'solve med':>10}{'solve p95':>10}{'call med':>10}{'call p95':>10}"
                  f"{'CPU med':>9}{'CPU p95':>9}{'solved':>8}{'accepted':>10}"]
        for name in cfg["planners"]:
            own = s[name].get("own")
            if not own:
                continue
            accepted = f"{own['recheck_accepted']}/{own['rechecked']}" if cfg.get("recheck") else "-"
            ms = [1e3 * own[k] for k in ("time_median", "time_p95", "call_median", "call_p95", "call_cpu_median",
                                         "call_cpu_p95")]
            lines.append(f"{name:<16}{own['runs']:>5}{ms[0]:>10.3f}{ms[1]:>10.3f}{ms[2]:>10.3f}{ms[3]:>10.3f}"
                         f"{ms[4]:>9.3f}{ms[5]:>9.3f}{own['runs'] - own['not_found']:>8}{accepted:>10}")
        notes = [f"{k}: {v}" for k, v in self.unavailable.items()]
        if notes:
            lines += ["", "Notes:"] + [f"  {n}" for n in notes]
        return "\n".join(lines)


def _mean(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _range(own: dict, key: str) -> str:
    return f"{own[key + '_mean']:.1f} [{own[key + '_min']}-{own[key + '_max']}]"


def _range_of(values) -> str:
    return f"{np.mean(values):.1f} [{min(values)}-{max(values)}]"


def machine_note() -> str:
    """CPU count and model, as a reminder that timings depend on the machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} CPU(s), {cpu}, Python {platform.python_version()}"


def run_benchmark(
    checker: CollisionChecker,
    start,
    goal,
    planner_names=THESIS_PLANNERS,
    runs: int = 100,
    time_limit: float = 5.0,
    out_dir: str = ".",
    *,
    seed: int | None = 1,
    resolution: float = PLANNING_RESOLUTION,
    name: str = "cellplan",
    runs_for: dict[str, int] | None = None,
    use_ompl: bool = True,
    use_own: bool = True,
    progress: bool = True,
    scene_name: str | None = None,
    recheck: str | None = None,
) -> BenchmarkResult:
    """Benchmark ``planner_names`` on ``start -> goal`` (rad) with ``checker`` (any
    ``envs.CollisionChecker``), ``runs`` runs each (or ``runs_for[planner]``), ``time_limit`` s per run;
    writes ``<name>.log`` (OMPL's format), ``<name>.db`` (Planner Arena), ``<name>.json`` and
    ``<name>_times.png`` into ``out_dir`` (created if missing; a file of that name is refused before any
    run). Names the bindings lack (LazyRRT) are kept as rows without numbers; other unknown names raise
    ``UnknownPlanner``. The query is checked once (one ``PlanRequest``); each run only changes its
    planner and seed. The paths are verified as ``plan`` verifies them (the checker's own dense
    re-check, or the backend its ``abilities.verify_with`` names, built once for the benchmark);
    ``recheck`` (a backend name, e.g. "bullet") re-checks every returned path in a separate pass after
    the runs. Returns the ``BenchmarkResult``; ``.tables()`` formats Tables 4.1 and 3.3 and the whole
    call's times."""
    runs_for = dict(runs_for or {})
    names = list(planner_names)
    _check_arguments(names, runs, runs_for, time_limit)
    check_out_dir(out_dir)
    available = [n for n in names if n in PLANNERS]
    with verifier_for(checker, None) as dense:
        request = make_request(checker, start, goal, planner=available[0] if available else "RRTConnect",
                               time_limit=time_limit, seed=seed, resolution=resolution, verifier=dense)
        return _run_benchmark(request, names, available, runs, runs_for, out_dir, name, use_ompl, use_own,
                              progress, scene_name, recheck)


def _run_benchmark(request: PlanRequest, names, available, runs, runs_for, out_dir, name, use_ompl, use_own,
                   progress, scene_name, recheck) -> BenchmarkResult:
    checker, start, goal = request.checker, request.start, request.goals[0]
    time_limit, seed, resolution = request.time_limit, request.seed, request.resolution
    os.makedirs(out_dir, exist_ok=True)
    result = BenchmarkResult(config={
        "name": name, "scene": scene_name or checker.scene.name, "robot": checker.robot.name,
        "checker": checker_name(checker), "verifier": request.verifier_name, "recheck": recheck,
        "start": start.tolist(), "goal": goal.tolist(), "planners": names,
        "runs": {n: runs_for.get(n, runs) for n in available}, "time_limit": float(time_limit),
        "resolution": float(resolution), "seed": seed, "machine": machine_note(),
        "sources": {
            "ompl": "ompl.tools.Benchmark: time, solved, status, lengths, simplifySolution states and time",
            "own": "planners.plan loop: checks, thesis simplification states and time, verified path length",
        },
    })
    for n in names:
        if n in MISSING_IN_BINDINGS:
            result.unavailable[n] = "not exposed by the OMPL 2.0.1 Python bindings (ompl#1419): no numbers"
    in_ompl = [n for n in available if n not in OMPL_BENCHMARK_EXCLUDED] if use_ompl else []
    if use_ompl:
        for n in available:
            if n in OMPL_BENCHMARK_EXCLUDED:
                result.unavailable[n] = f"own loop only: {OMPL_BENCHMARK_EXCLUDED[n]}"
    total = sum(runs_for.get(n, runs) for n in in_ompl) + (sum(runs_for.get(n, runs) for n in available) if use_own else 0)

    from tqdm import tqdm

    with tqdm(total=total, desc="benchmark", unit="run", disable=not progress, file=sys.stderr) as bar:
        if in_ompl:
            logs = ompl_benchmark(checker, start, goal, in_ompl, runs, runs_for, time_limit, seed, resolution, name,
                                  out_dir, result, bar)
            result.files["log"] = logs[0] if len(logs) == 1 else ",".join(logs)
            result.files["db"] = to_database(logs, os.path.join(out_dir, f"{name}.db"))
        if use_own:
            paths = {}
            for n in available:
                result.own[n], paths[n] = _own_runs(request.replace(planner=n), runs_for.get(n, runs), bar)
            if recheck is not None:
                _recheck(checker, recheck, result.own, paths)
    _write_outputs(result, out_dir, name)
    return result


def check_out_dir(out_dir) -> None:
    """``ValueError`` (one sentence) when ``out_dir`` names something other than a folder (a file), or a
    folder that cannot be made under an existing file; nothing is created here."""
    path = os.path.abspath(os.fspath(out_dir))
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"output folder {os.fspath(out_dir)} is a file, not a folder; name a folder")
    parent = path
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ValueError(f"output folder {os.fspath(out_dir)} cannot be made: {parent} is a file")


def _check_arguments(names: list[str], runs, runs_for: dict, time_limit) -> None:
    if not names:
        raise ValueError("no planners to benchmark")
    for n in names:
        if n not in MISSING_IN_BINDINGS:
            check_planner_name(n)
    for n, k in runs_for.items():
        if n not in names:
            raise ValueError(f"runs given for planner {n!r}, which is not benchmarked ({', '.join(names)})")
        if not isinstance(k, int) or k < 1:
            raise ValueError(f"runs for {n} must be a positive integer, got {k!r}")
    if not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be a positive integer, got {runs!r}")
    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")


def _own_runs(request: PlanRequest, count: int, bar) -> tuple[list[dict], list[np.ndarray]]:
    """``count`` runs of ``request`` (seed ``request.seed + run``): one record and one path (empty when
    not solved) each. ``call_time``: the whole ``run`` call (s)."""
    records, paths = [], []
    for i in range(count):
        bar.set_postfix_str(f"{request.planner} (planners.plan)")
        seeded = request.replace(seed=None if request.seed is None else request.seed + i)
        t0, c0 = time.perf_counter(), time.thread_time()
        r = run(seeded)
        call, call_cpu = time.perf_counter() - t0, time.thread_time() - c0
        paths.append(r.path)
        records.append({
            "solved": r.solved, "status": r.status, "planning_time": r.planning_time, "call_time": call,
            "call_cpu_time": call_cpu,
            "verifier": r.verifier,
            "checks": r.checks, "checks_planning": r.checks_by_step.get("planning", 0),
            "states_before": r.states_before_simplify, "states_after": r.states_after_simplify,
            "simplify_steps_time": sum(r.step_times.get(k, 0.0) for k in SIMPLIFY_STEPS),
            "verify_time": r.step_times.get("verify", 0.0), "length": r.length if r.solved else None,
            "states_final": len(r.path), "notes": list(r.notes),
        })
        bar.update(1)
    return records, paths


def _recheck(checker, backend: str, own: dict[str, list[dict]], paths: dict[str, list[np.ndarray]]) -> None:
    """Re-check every solved run's path with a new checker of ``backend`` for ``checker``'s cell, at
    ``VERIFY_RESOLUTION`` per joint, every segment: ``recheck_accepted`` in each solved record."""
    with make_verifier(checker, backend) as other:
        for planner, records in own.items():
            for record, P in zip(records, paths[planner]):
                if record["solved"]:
                    record["recheck_accepted"] = all(
                        other.motion_valid(a, b, VERIFY_RESOLUTION) for a, b in zip(P[:-1], P[1:]))


def _write_outputs(result: BenchmarkResult, out_dir: str, name: str) -> None:
    """``<name>.json`` and ``<name>_times.png`` in ``out_dir``, each written atomically."""
    result.files["json"] = os.path.join(out_dir, f"{name}.json")
    write_json(result.files["json"], result.to_json(), indent=1)  # strict JSON: NaN as null
    result.files["png"] = _box_plot(result, os.path.join(out_dir, f"{name}_times.png"))
    write_json(result.files["json"], result.to_json(), indent=1)  # again, with the PNG's name


def _box_plot(result: BenchmarkResult, path: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels, data = [], []
    for n in result.config["planners"]:
        if n in result.ompl:
            labels.append(n)
            data.append([r["time"] for r in result.ompl[n]])
        elif n in result.own:
            labels.append(n + "*")
            data.append([r["planning_time"] for r in result.own[n]])
    fig, ax = plt.subplots(figsize=(1.4 * max(3, len(labels)) + 1, 4))
    if data:
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_yscale("log")
    ax.axhline(result.config["time_limit"], color="grey", linestyle="--", linewidth=0.8, label="time limit")
    ax.set_ylabel("planning time (s)")
    ax.set_title(f"{result.config['name']}: {result.config['scene']}, {result.config['time_limit']:g} s limit "
                 "(* = own loop)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path
