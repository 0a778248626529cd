"""Learned against classical planning on held-out problems, as learned-sampler papers evaluate (Ichter
et al. 2018, MPNet): the same problems for every method, in scenes whose seeds come from the
evaluation range, never seen in training.

Per method: success rate within the time limit, time to a solution median and p95 (wall clock up to the
first exact solution: sampler set-up, network inference and policy rollout included) and of the whole
query (simplification and the dense re-check included), validity checks
to the first solution (machine-independent), path length before and after simplification, and how many
configurations the learned sampler served (``sampler_calls``).

With a policy: ``policy alone`` (its rollout toward the goal, then a straight joint segment onto the goal
configuration; solved only when every step and that segment pass the dense re-check at 0.2 deg), and
``policy+RRTConnect`` / ``policy+PRM`` (the rollout when it is a path, else the planner seeded by its
states). Their checks include the rollout's (its steps and the re-checks, in the env's own checker).
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from cellio import atomic_path
from envs import CollisionChecker, Robot, make_checker
from learning.cvae import LearnedSampler, MixedSampler
from learning.policy import Policy, Rollout, RolloutSampler
from learning.problems import Problem, make_problem, scene_seed
from planners import Plan, plan
from planners.errors import InvalidQuery
from planners.postprocess import length as path_length

CLASSICAL = ("PRM", "BKPIECE1", "RRTConnect", "BITstar")
#: Share of CVAE samples in the PRM's sampler (Ichter et al. used 0.5 too).
LAMBDA = 0.5


@dataclass
class Outcome:
    """One method on one problem."""

    method: str
    problem: int
    solved: bool
    seconds: float
    seconds_to_solution: float
    checks: int
    length_before: float
    length_after: float
    sampler_calls: int
    note: str = ""


@dataclass
class Row:
    """A method's aggregate over the problems (times in s, lengths in rad; NaN where nothing solved)."""

    method: str
    problems: int
    success_rate: float
    time_median: float
    time_p95: float
    solution_time_median: float
    solution_time_p95: float
    checks_median: float
    length_before_median: float
    length_after_median: float
    sampler_calls_mean: float
    outcomes: list[Outcome] = field(default_factory=list, repr=False)


def held_out_problems(family: str, count: int, seed: int, world: CollisionChecker, max_scenes: int | None = None,
                      kind: str = "blocked", progress: bool = False) -> list[Problem]:
    """``count`` problems of ``kind`` in evaluation-range scenes of ``family`` (scenes without such a
    query are skipped; at most ``max_scenes`` scenes are tried, default 4 x count). ``progress``: a bar
    on stderr of the problems found and the scenes tried."""
    from tqdm import tqdm

    problems: list[Problem] = []
    with tqdm(total=count, desc="held-out problems", unit="problem", disable=not progress, file=sys.stderr) as bar:
        for i in range(max_scenes or 4 * count):
            if len(problems) == count:
                break
            problem = make_problem(family, scene_seed(seed, "eval", i), world, kind=kind)
            if problem is not None:
                problems.append(problem)
                bar.update(1)
            bar.set_postfix_str(f"{i + 1} scenes tried", refresh=True)
    return problems


Method = Callable[[CollisionChecker, Problem, int, float], "tuple[object, str]"]


def classical_method(name: str) -> Method:
    def run(world, problem, seed, time_limit):
        return plan(world, problem.start, problem.goal, planner=name, time_limit=time_limit, seed=seed), ""

    return run


def cvae_method(learned: LearnedSampler, planner: str, lam: float) -> Method:
    """``planner`` seeded by the CVAE, a share ``lam`` of its samples from the model (the rest uniform)."""
    def run(world, problem, seed, time_limit):
        sampler = MixedSampler(learned, problem.start, problem.goal, world.scene, lam=lam, seed=seed)
        return plan(world, problem.start, problem.goal, planner=planner, time_limit=time_limit, seed=seed,
                    sampler=sampler), ""

    return run


def retrieval_method(library, k: int = 4) -> Method:
    """Experience retrieval (``learning.retrieval``): the ``k`` nearest experiences' re-targeted paths
    seed the lazy roadmap (then uniform rounds, then RRTConnect); the retrieval is timed with the query.
    A library with a gate (of other families) is tried more cheaply (``gated_retrieval``)."""
    from learning.retrieval import RetrievalSampler

    def run(world, problem, seed, time_limit):
        sampler = RetrievalSampler(library, world.robot, problem.start, problem.goal, world.scene, k=k, seed=seed)
        if np.isfinite(library.gate):
            return gated_retrieval(world, problem, seed, time_limit, sampler)
        return plan(world, problem.start, problem.goal, planner="RRTConnect", time_limit=time_limit, seed=seed,
                    sampler=sampler), ("straight segment free, nothing retrieved" if sampler.retrieved is None
                                       else f"retrieved experiences {sampler.retrieved.tolist()}")

    return run


#: The screen of ``gated_retrieval``: segments checked at this many times the planning resolution.
COARSE = 4


def gated_retrieval(world, problem, seed, time_limit, sampler) -> tuple[Plan, str]:
    """Retrieval from a library of other families, where a miss is likely and must cost little: the
    retrieval (over start and goal only), and when the nearest experience lies within the gate and
    the straight segment is blocked, its re-targeted chains in turn, each screened by its nodes and its segments at
    ``COARSE`` times the planning resolution; the first that passes is planned as the lazy roadmap's
    only seed chain (checked there at the planning resolution; RRTConnect if it fails there), and
    when none passes plain RRTConnect plans at once, without the roadmap's set-up. Every check counts."""
    from learning.retrieval import FixedChains, chain_valid
    from planners.lazy_chain import segment_valid
    from planners.resolutions import PLANNING_RESOLUTION

    coarse = COARSE * PLANNING_RESOLUTION

    start, goal = problem.start, problem.goal
    checks0 = world.checks
    chosen, chains = None, sampler.chains  # start and goal only: microseconds, so retrieved first
    if sampler.gated:
        note = "no experience within the gate: plain RRTConnect"
    elif segment_valid(world, np.asarray(start, float), np.asarray(goal, float), PLANNING_RESOLUTION):
        note = "straight segment free: plain RRTConnect"
    else:
        chosen = next((c for c in chains if chain_valid(world, start, c, goal, coarse)), None)
        note = (f"retrieved experiences {sampler.retrieved.tolist()}: "
                + ("a chain passed the screen" if chosen is not None else "no chain passed the screen, plain RRTConnect"))
    before = world.checks - checks0
    result = plan(world, start, goal, planner="RRTConnect", time_limit=time_limit, seed=seed,
                  sampler=None if chosen is None else FixedChains([chosen], world.robot.dof))
    result.checks_by_step = {**result.checks_by_step,
                             "planning": result.checks_by_step.get("planning", result.checks) + before}
    return result, note


def rollout_plan(rollout: Rollout, seconds: float) -> Plan:
    """A ``Plan`` whose path is ``rollout``'s (states then the goal; solved only when ``rollout.is_path``,
    i.e. every step and the joining segment passed the dense re-check), ``seconds`` the rollout's time."""
    path = rollout.path if rollout.is_path else np.zeros((0, rollout.states.shape[1]))
    return Plan(path=path, solved=rollout.is_path, exact=rollout.is_path, status="policy rollout",
                planner="policy", planning_time=seconds, checks=rollout.checks,
                checks_by_step={"planning": rollout.checks}, length=path_length(path) if len(path) else float("nan"),
                length_before_simplify=path_length(path) if len(path) else float("nan"),
                start=rollout.states[0].copy(), goal=rollout.goal.copy())


def _rollout_note(rollout: Rollout) -> str:
    valid = "not re-checked" if rollout.valid is None else rollout.valid
    return (f"rollout ({rollout.goal_kind} goal, {rollout.steps} steps): reached {rollout.reached}, "
            f"joined {rollout.joined}, steps valid {valid}")


def policy_method(policy: Policy, planner: str | None, lam: float = 1.0) -> Method:
    """The policy's rollout alone (``planner`` None: solved iff the rollout is a path), or the rollout
    as the path when it is one and else ``planner`` seeded by its states (a share ``lam`` of the
    samples), given what is left of the time limit. The rollout's checks count with the planner's."""
    def run(world, problem, seed, time_limit):
        t0 = time.perf_counter()
        rollout = policy.rollout(world.scene, problem.start, problem.goal)
        seconds = time.perf_counter() - t0
        note = _rollout_note(rollout)
        if planner is None or rollout.is_path:
            return rollout_plan(rollout, seconds), note
        sampler = RolloutSampler(rollout, world.robot, lam=lam, seed=seed)
        result = plan(world, problem.start, problem.goal, planner=planner, time_limit=max(time_limit - seconds, 1e-3),
                      seed=seed, sampler=sampler)
        planning = result.checks_by_step.get("planning", result.checks) + rollout.checks
        result.checks_by_step = {**result.checks_by_step, "planning": planning, "rollout": rollout.checks}
        return result, note

    return run


def methods(learned: LearnedSampler | None, policy: Policy | None, classical=CLASSICAL) -> dict[str, Method]:
    """The compared methods by name."""
    out = {name: classical_method(name) for name in classical}
    if learned is not None:
        out["CVAE-PRM"] = cvae_method(learned, "PRM", LAMBDA)
        out["CVAE+RRTConnect"] = cvae_method(learned, "RRTConnect", 1.0)
    if policy is not None:
        out["policy alone"] = policy_method(policy, None)
        out["policy+RRTConnect"] = policy_method(policy, "RRTConnect")
        out["policy+PRM"] = policy_method(policy, "PRM", LAMBDA)
    return out


def compare(
    family: str,
    problems: int,
    seed: int,
    time_limit: float,
    learned: LearnedSampler | None = None,
    policy: Policy | None = None,
    robot: Robot | None = None,
    classical=CLASSICAL,
    progress: bool = True,
    kind: str = "blocked",
    allow_mismatch: bool = False,
    backend: str = "bullet",
) -> tuple[list[Row], list[Problem]]:
    """Run every method on the same held-out problems, with collision checks by ``backend`` ("bullet"
    or "fast"; every path planned with the fast one is re-verified by PyBullet, outside the time to
    solution); returns the rows and the problems. A sampler
    trained on another family or query kind (``LearnedSampler.mismatch``) is refused with
    ``ValueError`` unless ``allow_mismatch``; one that does not record them is compared anyway."""
    robot = robot or Robot.load()
    if learned is not None:
        reason = learned.mismatch(family, kind)
        if reason is not None and learned.family is not None and not allow_mismatch:
            raise ValueError(f"{reason}; train one on this family and query kind, or allow the mismatch "
                             "(compare.py --on-mismatch warn)")
        lo, hi = learned.train_scene_seeds
        first, last = scene_seed(seed, "eval", 0), scene_seed(seed, "eval", 4 * problems)
        if lo < last and first < hi:
            raise ValueError(f"the sampler was trained on scene seeds [{lo}, {hi}), which overlap the held-out "
                             f"seeds [{first}, {last}); pick another --seed")
    with make_checker(robot, backend=backend) as world:
        chosen = held_out_problems(family, problems, seed, world, kind=kind, progress=progress)
        if not chosen:
            raise ValueError(f"no {kind} problem found in {4 * problems} held-out {family!r} scenes")
        rows = run_methods(world, chosen, methods(learned, policy, classical), time_limit, lambda p: p.scene(), progress)
    return rows, chosen


def run_methods(world, problems: list, table: dict[str, Method], time_limit: float, scene_of, progress: bool = True
                ) -> list[Row]:
    """Every method of ``table`` on every problem (``scene_of(problem)`` gives its scene, set once per
    problem; run ``k`` gets OMPL seed ``k + 1``); one row per method."""
    from tqdm import tqdm

    outcomes: dict[str, list[Outcome]] = {name: [] for name in table}
    bar = tqdm(total=len(problems) * len(table), desc="compare", unit="run", disable=not progress, file=sys.stderr)
    for k, problem in enumerate(problems):
        world.set_scene(scene_of(problem))
        for name, run in table.items():
            checks0, t0 = world.checks, time.perf_counter()
            try:
                result, note = run(world, problem, k + 1, time_limit)
            except InvalidQuery as exc:  # name the problem, not only its configuration
                where = getattr(problem, "source", "") or f"problem {k}"
                raise InvalidQuery(exc.which, f"{where}: {exc}") from None
            seconds = time.perf_counter() - t0
            outcomes[name].append(Outcome(
                method=name, problem=k, solved=bool(result.solved), seconds=seconds,
                seconds_to_solution=seconds - float(result.simplify_time),
                checks=int(result.checks_by_step.get("planning", world.checks - checks0)),
                length_before=float(result.length_before_simplify), length_after=float(result.length),
                sampler_calls=int(result.sampler_calls), note=note,
            ))
            bar.update(1)
    bar.close()
    return [summarise(name, runs) for name, runs in outcomes.items()]


def summarise(name: str, runs: list[Outcome]) -> Row:
    """A method's row over its outcomes (medians over the solved ones where a column says so)."""
    solved = [r for r in runs if r.solved]

    def median(values):
        return float(np.median(values)) if len(values) else float("nan")

    return Row(
        method=name, problems=len(runs), success_rate=len(solved) / len(runs),
        time_median=median([r.seconds for r in runs]),
        time_p95=float(np.percentile([r.seconds for r in runs], 95)),
        solution_time_median=median([r.seconds_to_solution for r in runs]),
        solution_time_p95=float(np.percentile([r.seconds_to_solution for r in runs], 95)),
        checks_median=median([r.checks for r in solved]),
        length_before_median=median([r.length_before for r in solved]),
        length_after_median=median([r.length_after for r in solved]),
        sampler_calls_mean=float(np.mean([r.sampler_calls for r in runs])),
        outcomes=runs,
    )


def table(rows: list[Row]) -> str:
    """The comparison as a fixed-width text table."""
    lines = [f"{'method':<26}{'success':>8}{'solve med':>10}{'solve p95':>10}{'total med':>10}{'total p95':>10}"
             f"{'checks':>8}{'len raw':>9}{'len simp':>9}{'sampler':>9}"]
    for r in rows:
        lines.append(
            f"{r.method:<26}{r.success_rate:>8.0%}{r.solution_time_median:>10.3f}{r.solution_time_p95:>10.3f}"
            f"{r.time_median:>10.3f}{r.time_p95:>10.3f}{r.checks_median:>8.0f}"
            f"{r.length_before_median:>9.2f}{r.length_after_median:>9.2f}{r.sampler_calls_mean:>9.0f}"
        )
    return "\n".join(lines)


def to_json(rows: list[Row], problems: list[Problem], settings: dict) -> dict:
    """Everything needed to read the comparison later: settings, the problems, rows and outcomes."""
    return {
        "settings": settings,
        "problems": [{"family": p.family, "scene_seed": p.scene_seed, "start": p.start.tolist(), "goal": p.goal.tolist()}
                     for p in problems],
        "rows": [{**{k: v for k, v in asdict(r).items() if k != "outcomes"},
                  "outcomes": [asdict(o) for o in r.outcomes]} for r in rows],
    }


def plot(rows: list[Row], path: str) -> str:
    """Success rate and planning-time box plot per method (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    names = [r.method for r in rows]
    ax1.bar(names, [r.success_rate for r in rows], color="tab:blue")
    ax1.set_ylim(0, 1.05)
    ax1.set_ylabel("success rate")
    ax2.boxplot([[o.seconds_to_solution for o in r.outcomes] for r in rows], tick_labels=names)
    ax2.set_yscale("log")
    ax2.set_ylabel("time to a solution, s (log)")
    for ax in (ax1, ax2):
        ax.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    return save_png(fig, path)


def save_png(fig, path: str, dpi: int = 100) -> str:
    """Write matplotlib figure ``fig`` as a PNG at ``path`` (its folder made if missing; the file
    appears whole or not at all) and close the figure, also when writing fails; returns ``path``."""
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return path
