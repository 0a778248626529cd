"""At what cost of one validity check does learning pay? The same blocked test problems planned by
RRTConnect, the uniform lazy roadmap, CVAE+RRTConnect and experience retrieval, with the fast backend
plus an added busy wait per check (``envs.collision.costly.CostlyChecker``: 0, 1, 10, 100, 1000 us ...)
and with PyBullet as a real point.

A method that needs fewer checks gains on one that needs more as checks get dearer: at cost c per check
a query takes about (its fixed overhead) + (its checks) x (c + the checker's own cost), so the
learned methods, whose network inference or retrieval is a fixed overhead, win past the cost where
their saved checks outweigh it. Each point's per-check cost is measured (``measure_cost``: the median
``is_valid`` call over random configurations in the first problem's scene), not assumed.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from envs import make_checker
from envs.collision.costly import CostlyChecker, measure_cost
from learning.compare import LAMBDA, classical_method, cvae_method, retrieval_method, run_methods, save_png
from learning.problem_set_learning import check_held_out, is_blocked, uniform_hybrid

#: The methods of the sweep, in table order.
SWEEP_METHODS = ("RRTConnect", "uniform+RRTConnect", "CVAE+RRTConnect", "retrieval+RRTConnect")


def sweep_methods(learned, library) -> dict:
    """The sweep's methods by name (the learned ones only when their model is given)."""
    table = {"RRTConnect": classical_method("RRTConnect"), "uniform+RRTConnect": uniform_hybrid}
    if learned is not None:
        table["CVAE+RRTConnect"] = cvae_method(learned, "RRTConnect", LAMBDA)
    if library is not None:
        table["retrieval+RRTConnect"] = retrieval_method(library)
    return table


def blocked_problems(problem_set, count: int | None, robot) -> list:
    """The first ``count`` problems of the set whose straight segment is blocked (fast backend)."""
    with make_checker(robot, backend="fast") as checker:
        return [p for p in problem_set.problems[:count] if is_blocked(checker, p)]


def sweep(problem_set, robot, learned=None, library=None, costs=(0, 1, 10, 100, 1000), count: int | None = None,
          time_limit: float = 5.0, bullet: bool = True, progress: bool = True, probe: int = 200,
          blocked: int | None = None) -> list[dict]:
    """One record per (checker, method) over the set's blocked problems among its first ``count`` (the
    first ``blocked`` of them, all by default):
    ``checker`` ("fast +C us" or "bullet"), ``added_us``, ``measured_us`` (wall time of one check),
    the method's ``success_rate``, ``solution_time_median`` (s, over all problems, failures at their
    full time), ``checks_median`` (over solved ones) and the per-problem outcomes."""
    for model, what in ((learned, "sampler"), (library, "experience library")):
        if model is not None:
            check_held_out(model, problem_set, count, what)
    problems = blocked_problems(problem_set, count, robot)[:blocked]
    if not problems:
        raise ValueError(f"{problem_set.folder}: none of its first {count or len(problem_set.problems)} problems "
                         "has a blocked straight segment")
    table = sweep_methods(learned, library)
    rng = np.random.default_rng(0)
    configurations = rng.uniform(robot.lower, robot.upper, size=(probe, robot.dof))
    points = [("fast", c) for c in costs] + ([("bullet", 0.0)] if bullet else [])
    records = []
    for backend, cost in points:
        with make_checker(robot, backend=backend) as inner:
            checker = CostlyChecker(inner, cost) if backend == "fast" else inner
            checker.set_scene(problems[0].scene)
            measured = measure_cost(checker, configurations)
            rows = run_methods(checker, problems, table, time_limit, lambda p: p.scene, progress)
        label = f"fast +{cost:g} us" if backend == "fast" else "bullet"
        for row in rows:
            records.append({"family": problem_set.family, "checker": label, "backend": backend, "added_us": cost,
                            "measured_us": measured, "method": row.method, "problems": row.problems,
                            "success_rate": row.success_rate, "solution_time_median": row.solution_time_median,
                            "checks_median": row.checks_median,
                            "outcomes": [asdict(o) for o in row.outcomes]})
    return records


def speedups(records: list[dict]) -> list[dict]:
    """Per (family, checker): the best learned method's median time against RRTConnect's and the uniform
    roadmap's (ratios > 1: the learned one is faster), and whether its success is at least theirs."""
    out = []
    keys = sorted({(r["family"], r["checker"], r["measured_us"]) for r in records}, key=lambda k: (k[0], k[2]))
    for family, checker, measured in keys:
        rows = {r["method"]: r for r in records if r["family"] == family and r["checker"] == checker}
        learned = [rows[m] for m in ("CVAE+RRTConnect", "retrieval+RRTConnect") if m in rows]
        if not learned or "RRTConnect" not in rows:
            continue
        best = min(learned, key=lambda r: r["solution_time_median"])
        rrt, lazy = rows["RRTConnect"], rows["uniform+RRTConnect"]
        out.append({"family": family, "checker": checker, "measured_us": measured, "best_learned": best["method"],
                    "vs_rrtconnect": rrt["solution_time_median"] / best["solution_time_median"],
                    "vs_lazy_roadmap": lazy["solution_time_median"] / best["solution_time_median"],
                    "success_at_least": best["success_rate"] >= max(rrt["success_rate"], lazy["success_rate"])})
    return out


def text_table(records: list[dict]) -> str:
    """The sweep as fixed-width text: one line per (family, checker), per method median s and checks."""
    methods = [m for m in SWEEP_METHODS if any(r["method"] == m for r in records)]
    head = f"{'family':<18}{'checker':<16}{'us/check':>9}" + "".join(f"{m:>25}" for m in methods)
    lines = [head, f"{'':<43}" + "".join(f"{'success  med s  checks':>25}" for _ in methods)]
    keys = sorted({(r["family"], r["checker"], r["measured_us"]) for r in records}, key=lambda k: (k[0], k[2]))
    for family, checker, measured in keys:
        rows = {r["method"]: r for r in records if r["family"] == family and r["checker"] == checker}
        cells = "".join(f"{rows[m]['success_rate']:>10.0%}{rows[m]['solution_time_median']:>8.3f}"
                        f"{rows[m]['checks_median']:>7.0f}" if m in rows else f"{'-':>25}" for m in methods)
        lines.append(f"{family:<18}{checker:<16}{measured:>9.1f}{cells}")
    return "\n".join(lines)


def plot(records: list[dict], path: str) -> str:
    """Median time to solution against the measured cost of a check, one panel per family (PNG, atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = sorted({r["family"] for r in records})
    fig, axes = plt.subplots(1, len(families), figsize=(4.2 * len(families), 3.6), squeeze=False)
    for ax, family in zip(axes[0], families):
        for method in [m for m in SWEEP_METHODS if any(r["method"] == m for r in records)]:
            rows = sorted((r for r in records if r["family"] == family and r["method"] == method),
                          key=lambda r: r["measured_us"])
            fast = [r for r in rows if r["backend"] == "fast"]
            line, = ax.plot([r["measured_us"] for r in fast], [r["solution_time_median"] for r in fast], "o-",
                            label=method)
            for r in rows:
                if r["backend"] == "bullet":
                    ax.plot(r["measured_us"], r["solution_time_median"], "*", ms=12, color=line.get_color())
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time of one check, us (star: PyBullet)")
        ax.set_title(family, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("median time to solution, s")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


__all__ = ["SWEEP_METHODS", "blocked_problems", "plot", "speedups", "sweep", "sweep_methods", "text_table"]
