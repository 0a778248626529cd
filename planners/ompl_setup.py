"""The OMPL side of planning: which geometric planners the 2.0.1 bindings expose, their parameters,
a ``SimpleSetup`` over any ``envs.CollisionChecker`` (n-D ``RealVectorStateSpace`` bounded by the joint
limits, the checker's ``is_valid``, an explicit motion-check resolution, a path-length objective),
and ``solve`` with the workarounds the 2.0.1 bindings need (the parameters below, AORRTC's
"Zero-length path").

Parameters. OMPL planners declare parameters in a ``ParamSet`` (``planner.params()``), but in the
2.0.1 bindings ``params()`` (and ``getSpecs()``) cannot be called from Python ("Unable to convert
function return value"). So ``planner_params`` reads the declared names from ``printSettings()`` and
sets a value through the planner's bound setter (``range`` -> ``setRange`` ...). A declared name
without a bound setter (BFMT's ``balanced``, ``optimality``) is reported as not settable; AORRTC
declares nothing but has ``setRange``, so ``range`` is accepted there too.

Objective. Every setup gets a ``PathLengthOptimizationObjective`` (joint-space path length, rad).
With ``optimize=False`` its cost threshold is +inf, so every planner, the optimizing ones included
(RRTstar, InformedRRTstar, SORRTstar, BITstar, AORRTC, PRMstar, FMT, BFMT), returns its first exact
solution; with ``optimize=True`` the threshold is 0, which no path reaches, so optimizing planners
refine their path until the time limit (non-optimizing ones still stop at their first solution).
"""

from __future__ import annotations

import contextlib
import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from planners.errors import PlannerParamError, UnknownPlanner
from planners.interrupt import stop_on_interrupt
from planners.motion_validator import LAST_VALID_PLANNERS, EdgeValidator
from planners.resolutions import PLANNING_RESOLUTION

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker

#: The geometric planners of the OMPL 2.0.1 bindings, by name (``ompl.geometric.<name>``).
PLANNERS: tuple[str, ...] = (
    "RRT", "RRTConnect", "KPIECE1", "LBKPIECE1", "BKPIECE1", "PRM", "PRMstar", "RRTstar",
    "InformedRRTstar", "SORRTstar", "BITstar", "FMT", "BFMT", "AORRTC",
)

#: Planners that optimise path cost (they honour ``optimize=True``).
OPTIMIZING: frozenset[str] = frozenset(
    {"PRMstar", "RRTstar", "InformedRRTstar", "SORRTstar", "BITstar", "FMT", "BFMT", "AORRTC"}
)

#: Planners of the thesis (Tables 3.1, 4.1) that the 2.0.1 bindings do not expose (ompl#1419).
MISSING_IN_BINDINGS: tuple[str, ...] = ("LazyRRT", "EST", "SBL", "LazyPRM")

#: The name ``PLANNING_RESOLUTION`` (``planners.resolutions``) had until now, kept for callers.
DEFAULT_RESOLUTION = PLANNING_RESOLUTION

# declared OMPL parameter name -> bound setter(s), the first present on the planner is used
_SETTERS: dict[str, tuple[str, ...]] = {
    "range": ("setRange",),
    "goal_bias": ("setGoalBias",),
    "intermediate_states": ("setIntermediateStates",),
    "border_fraction": ("setBorderFraction",),
    "failed_expansion_score_factor": ("setFailedExpansionCellScoreFactor",),
    "min_valid_path_fraction": ("setMinValidPathFraction",),
    "max_nearest_neighbors": ("setMaxNearestNeighbors",),
    "cache_cc": ("setCacheCC",),
    "extended_fmt": ("setExtendedFMT",),
    "heuristics": ("setHeuristics",),
    "num_samples": ("setNumSamples",),
    "radius_multiplier": ("setRadiusMultiplier",),
    "nearest_k": ("setNearestK",),
    "use_k_nearest": ("setKNearest", "setUseKNearest", "setNearestK"),
    "delay_rewiring_to_first_solution": ("setDelayRewiringUntilInitialSolution",),
    "drop_unconnected_samples_on_prune": ("setDropSamplesOnPrune",),
    "find_approximate_solutions": ("setConsiderApproximateSolutions",),
    "prune_threshold_as_fractional_cost_change": ("setPruneThresholdFraction",),
    "rewire_factor": ("setRewireFactor",),
    "samples_per_batch": ("setSamplesPerBatch",),
    "stop_on_each_solution_improvement": ("setStopOnSolnImprovement",),
    "use_graph_pruning": ("setPruning",),
    "use_just_in_time_sampling": ("setJustInTimeSampling",),
    "use_strict_queue_ordering": ("setStrictQueueOrdering",),
    "delay_collision_checking": ("setDelayCC",),
    "focus_search": ("setFocusSearch",),
    "informed_sampling": ("setInformedSampling",),
    "new_state_rejection": ("setNewStateRejection",),
    "number_sampling_attempts": ("setNumSamplingAttempts",),
    "ordered_sampling": ("setOrderedSampling",),
    "ordering_batch_size": ("setBatchSize",),
    "prune_threshold": ("setPruneThreshold",),
    "pruned_measure": ("setPrunedMeasure",),
    "sample_rejection": ("setSampleRejection",),
    "tree_pruning": ("setTreePruning",),
    "use_admissible_heuristic": ("setAdmissibleCostToCome",),
}
_BOOL = {
    "intermediate_states", "cache_cc", "extended_fmt", "heuristics", "nearest_k", "use_k_nearest",
    "delay_rewiring_to_first_solution", "drop_unconnected_samples_on_prune", "find_approximate_solutions",
    "stop_on_each_solution_improvement", "use_graph_pruning", "use_just_in_time_sampling",
    "use_strict_queue_ordering", "delay_collision_checking", "focus_search", "informed_sampling",
    "new_state_rejection", "ordered_sampling", "pruned_measure", "sample_rejection", "tree_pruning",
    "use_admissible_heuristic", "balanced", "optimality",
}
_INT = {"max_nearest_neighbors", "num_samples", "samples_per_batch", "number_sampling_attempts", "ordering_batch_size"}


@contextlib.contextmanager
def ompl_log_level(level=ou.LOG_WARN):
    """Run a block with OMPL's console log at ``level`` (restored afterwards)."""
    old = ou.getLogLevel()
    ou.setLogLevel(level)
    try:
        yield
    finally:
        ou.setLogLevel(old)


def check_planner_name(name: str) -> str:
    """``name`` if the bindings expose a geometric planner of that name, else ``UnknownPlanner``."""
    if isinstance(name, str) and name in PLANNERS:
        return name
    hint = ""
    if isinstance(name, str):
        folded = {p.lower(): p for p in PLANNERS}
        if name.lower() in folded:
            hint = f" (did you mean {folded[name.lower()]!r}?)"
        elif name in MISSING_IN_BINDINGS:
            hint = " (it is not exposed by the OMPL 2.0.1 Python bindings, ompl#1419)"
    raise UnknownPlanner(f"unknown planner {name!r}{hint}; valid planners: {', '.join(PLANNERS)}")


def declared_params(planner) -> dict[str, str]:
    """The parameters a planner declares, with their current values as OMPL prints them."""
    with ompl_log_level(ou.LOG_ERROR):  # BITstar's getters warn that two options are obsolete
        text = planner.printSettings()
    out = {}
    for line in text.splitlines()[1:]:
        m = re.match(r"\s*([A-Za-z0-9_.]+)\s*=\s*(.*)$", line)
        if m:
            out[m.group(1)] = m.group(2).strip()
    return out


def settable_params(planner) -> list[str]:
    """Parameter names ``set_params`` accepts for this planner instance."""
    names = set(declared_params(planner))
    names |= {n for n, setters in _SETTERS.items() if any(hasattr(planner, s) for s in setters)}
    return sorted(n for n in names if _setter(planner, n) is not None)


def _setter(planner, name: str):
    for attr in _SETTERS.get(name, ()):
        if hasattr(planner, attr):
            return getattr(planner, attr)
    return None


def _convert(name: str, value, planner_name: str):
    where = f"planner {planner_name} parameter {name!r}"
    if isinstance(value, str):
        text = value.strip().lower()
        if name in _BOOL:
            if text in ("1", "true", "yes", "on"):
                return True
            if text in ("0", "false", "no", "off"):
                return False
            raise PlannerParamError(f"{where} must be a boolean (true/false/1/0), got {value!r}")
        try:
            value = float(text)
        except ValueError:
            raise PlannerParamError(f"{where} must be a number, got {value!r}") from None
    if name in _BOOL:
        if isinstance(value, bool) or value in (0, 1):
            return bool(value)
        raise PlannerParamError(f"{where} must be a boolean, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise PlannerParamError(f"{where} must be a finite number, got {value!r}")
    if name in _INT:
        if float(value) != int(value) or value < 0:
            raise PlannerParamError(f"{where} must be a non-negative integer, got {value!r}")
        return int(value)
    if value < 0:
        raise PlannerParamError(f"{where} must be non-negative, got {value!r}")
    return float(value)


def set_params(planner, planner_name: str, params: dict) -> dict[str, str]:
    """Set ``params`` (name -> value; bool, number or the string OMPL would take) on ``planner``;
    returns the declared parameters afterwards. Unknown names raise ``PlannerParamError`` listing the
    valid ones."""
    if not params:
        return declared_params(planner)
    valid = settable_params(planner)
    declared = declared_params(planner)
    for name, value in params.items():
        setter = _setter(planner, name)
        if setter is None:
            if name in declared:
                raise PlannerParamError(
                    f"planner {planner_name} parameter {name!r} is declared by OMPL but has no setter in the "
                    f"2.0.1 Python bindings; settable: {', '.join(valid) or 'none'}"
                )
            raise PlannerParamError(
                f"planner {planner_name} has no parameter {name!r}; valid parameters: {', '.join(valid) or 'none'}"
            )
        setter(_convert(name, value, planner_name))
    return declared_params(planner)


@dataclass
class Setup:
    """A ready-to-solve OMPL problem over a world (keep it local and call ``release()``)."""

    ss: og.SimpleSetup
    space: ob.RealVectorStateSpace
    si: ob.SpaceInformation
    objective: ob.OptimizationObjective
    resolution: float  # rad
    fraction: float  # of the space's maximum extent, as OMPL takes it
    validator: EdgeValidator | None = None  # the whole-edge validator, when installed
    projection: ob.ProjectionEvaluator | None = None  # reads states for a checker's ``state_callbacks``
    settings: dict = field(default_factory=dict)  # (planner name, parameters) -> declared_params after set-up

    def planner_settings(self, planner, name: str, params) -> dict[str, str]:
        """``declared_params(planner)`` of a planner ``make_planner`` built on this set-up with ``params``
        and set up: read from OMPL once per (name, parameters) of this set-up (printing them costs about
        0.2 ms; they depend only on those and on the space) and copied afterwards."""
        key = (name, tuple(sorted((k, str(v)) for k, v in dict(params).items())))
        if key not in self.settings:
            self.settings[key] = declared_params(planner)
        return dict(self.settings[key])

    def state(self, q) -> ob.State:
        s = self.space.allocState()
        s[0:len(q)] = [float(v) for v in q]
        return s

    def release(self) -> None:
        """Drop the solution, planner data and references, so that no OMPL object outlives the call
        (nanobind reports objects alive at interpreter exit as leaks)."""
        with contextlib.suppress(Exception):
            self.ss.clear()
        self.ss = self.space = self.si = self.objective = self.validator = self.projection = None  # type: ignore[assignment]


def make_setup(checker: CollisionChecker, resolution: float = PLANNING_RESOLUTION, optimize: bool = False,
               planner: str | None = None, edge_checks: bool | None = None) -> Setup:
    """SimpleSetup over ``checker`` (any ``envs.CollisionChecker``): bounds = its robot's joint limits,
    validity = ``checker.is_valid``, motion checks every ``resolution`` rad of joint-space distance,
    path-length objective. A checker declaring ``state_callbacks`` (the fast backend) answers OMPL through
    them: each state read by an identity projection into a float64 buffer, one compiled call per
    callback, and ``checkMotion`` leaving its first state unchecked, as OMPL's own validator does.

    ``edge_checks``: check each edge in one call (``planners.motion_validator.EdgeValidator``) instead
    of OMPL's per-state callbacks; None (default) means: when the checker declares whole-edge checks
    (``checker.abilities.edge_checks``). Never for ``planner`` in ``LAST_VALID_PLANNERS`` (KPIECE1, BKPIECE1, LBKPIECE1),
    which need the three-argument ``checkMotion`` that a Python validator cannot serve (ompl#1442):
    those keep OMPL's default validator."""
    robot = checker.robot
    setup = bounded_setup(robot.lower, robot.upper, checker.is_valid, resolution, optimize)
    if edge_checks is None:
        edge_checks = checker.abilities.edge_checks
    motion = None
    if checker.abilities.state_callbacks:  # lean callbacks: OMPL's states read by an identity projection
        setup.projection = ob.RealVectorIdentityProjectionEvaluator(setup.space)
        is_valid_state, motion = checker.state_callbacks(setup.projection.project, float(resolution))
        setup.ss.setStateValidityChecker(is_valid_state)
    if edge_checks and planner not in LAST_VALID_PLANNERS:
        setup.validator = EdgeValidator(setup.si, checker, float(resolution), robot.dof, motion)
        setup.si.setMotionValidator(setup.validator)
    return setup


def bounded_setup(lower, upper, is_valid: Callable[[np.ndarray], bool], resolution: float = PLANNING_RESOLUTION,
                  optimize: bool = False) -> Setup:
    """SimpleSetup over the box ``lower``..``upper`` ((n,) rad) with ``is_valid((n,) float array) -> bool``
    as the state validity checker (``make_setup`` gives it a collision checker's; ``planner_params`` a
    constant, since reading a planner's parameters needs no world)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    n = len(lower)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    array = np.array
    # Keep the callback lean: one slice call gives the n values, one float64 array takes them (the
    # checkers' fast path for an (n,) float64 array).
    ss.setStateValidityChecker(lambda s: is_valid(array(s[0:n])))
    si = ss.getSpaceInformation()
    extent = space.getMaximumExtent()
    fraction = float(resolution) / extent
    si.setStateValidityCheckingResolution(fraction)
    objective = ob.PathLengthOptimizationObjective(si)
    objective.setCostThreshold(ob.Cost(0.0 if optimize else math.inf))
    ss.setOptimizationObjective(objective)
    return Setup(ss, space, si, objective, float(resolution), fraction)


def make_planner(setup: Setup, name: str, params: dict | None = None):
    """An ``ompl.geometric.<name>`` planner on ``setup`` with ``params`` applied."""
    planner = getattr(og, check_planner_name(name))(setup.si)
    if params:
        set_params(planner, name, dict(params))
    return planner


def release_planner(planner, name: str) -> None:
    """Make an unused planner safe to drop: OMPL 2.0.1's AORRTC segfaults when it is destroyed without
    ever having been set up, so it is set up first (silently). Other planners need nothing."""
    if name == "AORRTC":
        with ompl_log_level(ou.LOG_NONE):
            planner.setup()


def set_query(setup: Setup, start, goals) -> None:
    """Give ``setup`` its start ((n,) rad) and goal: one state, or ``ob.GoalStates`` holding every goal
    (the planner reaches whichever it finds first)."""
    ss = setup.ss
    if len(goals) == 1:
        ss.setStartAndGoalStates(setup.state(start), setup.state(goals[0]))
        return
    gs = ob.GoalStates(setup.si)
    for g in goals:
        gs.addState(setup.state(g))
    ss.setStartState(setup.state(start))
    ss.setGoal(gs)


@dataclass
class Solution:
    """What one ``solve`` call gave: OMPL's status string ("Exact solution", "Timeout", ...), the exact
    solution path (None when there is none) and a note when a binding workaround stepped in."""

    status: str
    path: og.PathGeometric | None
    note: str = ""


#: The note ``solve`` adds when it works around AORRTC's "Zero-length path" failure.
AORRTC_NOTE = ("AORRTC 2.0.1 reports 'Zero-length path' when the straight segment is valid; "
               "the straight segment is returned")


def solve(setup: Setup, name: str, time_limit: float, start, goals) -> Solution:
    """``setup.ss.solve`` with OMPL's own ``timedPlannerTerminationCondition(time_limit)`` (seconds;
    never a Python termination condition, which deadlocks PRM) on a set-up query; only an exact
    solution is returned as a path. Not ``solve(seconds)``: for limits of 1 s and more that polls the
    clock from a helper thread every millisecond and joins it at the end, adding up to 1 ms to every
    query (most of a fast-backend RRTConnect solve).

    Workaround: OMPL 2.0.1's AORRTC fails with "Zero-length path found" (status INVALID_GOAL)
    whenever the straight segment start -> goal is valid; that segment, checked with OMPL's motion
    validator, is then the exact solution (the error message is silenced unless OMPL logs info)."""
    ss = setup.ss
    ptc = ob.timedPlannerTerminationCondition(time_limit)
    with stop_on_interrupt(ptc):  # Ctrl-C ends the solve through ptc, then raises (PRM aborted otherwise)
        if name == "AORRTC" and ou.getLogLevel() != ou.LOG_INFO:
            with ompl_log_level(ou.LOG_NONE):
                status = ss.solve(ptc)
        else:
            status = ss.solve(ptc)
    if status.getStatus() == ob.PlannerStatus.EXACT_SOLUTION and ss.haveExactSolutionPath():
        return Solution(status.asString(), ss.getSolutionPath())
    if name == "AORRTC" and status.getStatus() == ob.PlannerStatus.INVALID_GOAL:
        path = _straight_segment(setup, start, goals)
        if path is not None:
            return Solution(ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION).asString(), path, AORRTC_NOTE)
    return Solution(status.asString(), None)


def _straight_segment(setup: Setup, start, goals):
    """The straight segment to the first goal it reaches validly (OMPL's motion check), or None."""
    a = setup.state(start)
    for g in goals:
        b = setup.state(g)
        if setup.si.checkMotion(a, b):
            return og.PathGeometric(setup.si, a, b)
    return None


#: Random generators that a first ``SpaceInformation.setup()`` creates in OMPL 2.0.1 (each takes the
#: next seed of the global seed generator; measured, and guarded by tests/test_planners.py).
SPACE_SETUP_SEEDS = 2


def replay_space_setup_seeds() -> None:
    """Take the seeds a first ``SpaceInformation.setup()`` takes, where a kept set-up skips it, so a
    seeded run on a kept set-up draws the planner's seeds a fresh set-up's run draws."""
    for _ in range(SPACE_SETUP_SEEDS):
        ou.RNG()


def seed_ompl(seed: int) -> None:
    """Seed OMPL's global seed generator (``ompl.util.RNG.setSeed``). Every RNG created afterwards
    (planner, samplers, simplifier) draws its seed from it, so building the same objects in the same
    order after this call reproduces a run. ``seed`` >= 0; OMPL refuses 0, so ``seed + 1`` is passed."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32 - 1:
        raise ValueError(f"seed must be an integer in [0, 2**32 - 2], got {seed!r}")
    # OMPL logs an error ("random number generation already started") on every call after the first,
    # but still reseeds the generator of per-instance seeds: silence it.
    with ompl_log_level(ou.LOG_NONE):
        ou.RNG.setSeed(seed + 1)
