"""``plan``: one point-to-point query solved by an OMPL geometric planner over any
``envs.CollisionChecker``, then post-processed as in the thesis (3.4.4-3.4.5) and re-verified densely.

The steps:

1. Input checks before any planning (``planners.request.make_request``): planner name, parameters,
   start and goal (length, NaN, joint limits, collisions; ``InvalidQuery`` names which end and why,
   from ``checker.why_invalid``). A pose goal (``goal`` as a 4x4 matrix or ``goal_pose``) is turned into
   joint goals by ``envs.robot.numerical_ik.pose_solutions`` (the analytic IK, or the numerical one); its collision-free solutions all become OMPL goal states
   (``ob.GoalStates``), so the planner reaches whichever it finds first. The result is one frozen
   ``PlanRequest`` that every later step reads.
2. ``solve``: ``SimpleSetup.solve`` with a ``time_limit`` termination condition
   (``planners.ompl_setup.solve``, with the bindings' workarounds). Only an exact solution counts: an approximate one gives ``solved=False`` with
   ``status="Approximate solution"``.
3. ``planners.postprocess.finish``: simplification, the dense re-check at ``verify_resolution`` (with
   the request's ``verifier`` when given) with its fallbacks and segment repair, interpolation to
   ``min_states``, exact ends.

With a ``sampler`` (``planners.seeding``), PRM, PRMstar and BKPIECE1 draw from it inside ``solve``;
every other planner goes through ``solve_by_lazy_chain``.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import ompl.geometric as og
import ompl.util as ou

from planners.ompl_setup import (
    OPTIMIZING, make_planner, make_setup, ompl_log_level, replay_space_setup_seeds, seed_ompl, set_query,
)
from planners.ompl_setup import solve as solve_setup
from planners.postprocess import finish
from planners.request import PlanRequest, check_configuration, make_request, verifier_for
from planners.resolutions import PLANNING_RESOLUTION, VERIFY_RESOLUTION
from planners.result import Plan
from planners.lazy_chain import ChainStats, lazy_chain
from planners.seeding import SAMPLER_PLANNERS, Sampler, SamplerStats, install
from planners.setup_cache import borrowed_setup

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker


def plan(
    checker: CollisionChecker,
    start,
    goal=None,
    planner: str = "RRTConnect",
    time_limit: float = 5.0,
    seed: int | None = None,
    simplify: bool | str = True,
    min_states: int = 20,
    resolution: float = PLANNING_RESOLUTION,
    *,
    goal_pose=None,
    optimize: bool = False,
    verify_resolution: float = VERIFY_RESOLUTION,
    verbose: bool = False,
    sampler: Sampler | None = None,
    verifier: CollisionChecker | str | None = None,
    **planner_params,
) -> Plan:
    """Plan a collision-free joint-space path for ``checker.robot`` from ``start`` to a goal.

    ``checker``: any ``envs.CollisionChecker`` (``envs.World``, ``envs.make_checker(...)``); OMPL plans
    with its ``is_valid`` and the dense re-check uses its ``motion_valid``.

    ``start``, ``goal``: (6,) rad; ``goal`` may instead be a 4x4 flange pose (m), as may ``goal_pose``
    (give one of the two). ``planner``: a name of ``planners.PLANNERS``; ``planner_params``: its OMPL
    parameters by OMPL's names (``range=1.5`` in rad, ``goal_bias=0.1``, ...; ``planners.planner_params``
    lists them). ``time_limit``: seconds given to ``solve``. ``seed``: integer for a reproducible run
    (``ompl.util.RNG.setSeed``; PRM/PRMstar grow their roadmap in a helper thread and runs with
    ``optimize=True`` stop on the clock, so those are not bit-reproducible). ``simplify``: True (the
    thesis' three steps), "ompl" (OMPL's ``simplifySolution``) or False. ``min_states``: the path is
    interpolated to at least this many states. ``resolution``: OMPL's motion-check step in rad of
    joint-space (Euclidean) distance, given to OMPL as a fraction of the space's extent.
    ``optimize``: optimizing planners refine until ``time_limit`` instead of returning their first
    solution. ``verify_resolution``: per-joint step (rad) of the final dense re-check. ``verbose``:
    show OMPL's info messages (otherwise only its errors). ``sampler``: an object with ``draw(n) ->
    (n, 6)`` configurations (a learned sampler, a policy's rollout, ...) that seeds the planner: PRM,
    PRMstar and BKPIECE1 draw their samples from it; every other planner first searches a lazy
    roadmap over configurations drawn from it, then plans plainly if that finds no chain (see
    ``planners.seeding``); ``Plan.sampler_calls`` counts what was drawn.
    ``verifier``: who re-checks the returned path densely instead of ``checker``: another
    ``CollisionChecker`` of the same robot and cell (yours: not closed here), or a backend name
    ("bullet": a PyBullet ``World`` of the same cell, built by ``envs.make_verifier`` for this call and
    closed after it), or None: the backend the checker's ``abilities.verify_with`` names, else the
    checker itself. The verifier's checks are counted in ``Plan.checks`` and ``checks_by_step``, and
    ``Plan.verifier`` names it. A path is returned only once the verifier accepts every segment at
    ``verify_resolution``; a segment it rejects is repaired (re-planned, re-verified) or the plan is
    not solved, with a note either way. With a checker that declares whole-edge checks
    (``abilities.edge_checks``: the fast backend) OMPL checks each edge in one call
    (``planners.motion_validator``).

    Raises ``InvalidQuery`` (start/goal), ``UnknownPlanner``, ``PlannerParamError``, ``ValueError``
    (other arguments) before planning. Returns a ``Plan``; no exact solution gives ``solved=False``.
    """
    with verifier_for(checker, verifier) as dense:
        checks0 = checker.checks
        request = make_request(
            checker, start, goal, planner=planner, time_limit=time_limit, seed=seed, simplify=simplify,
            min_states=min_states, resolution=resolution, goal_pose=goal_pose, optimize=optimize,
            verify_resolution=verify_resolution, verifier=dense, sampler=sampler, params=planner_params,
        )
        asked = checker.checks - checks0  # the start and goal checks
        result = run(request, verbose=verbose)
        if asked:
            result.checks += asked
            result.checks_by_step["request"] = asked
        return result


def run(request: PlanRequest, verbose: bool = False) -> Plan:
    """Solve a checked ``request`` (``planners.request.make_request``) as ``plan`` does: the request is
    not checked again, so a benchmark builds it once and runs it many times (``request.replace(seed=...)``)."""
    with ompl_log_level(ou.LOG_INFO if verbose else ou.LOG_ERROR):
        if request.sampler is not None and request.planner not in SAMPLER_PLANNERS:
            return solve_by_lazy_chain(request)
        return solve(request)


def _empty_result(request: PlanRequest, setup, **fields) -> Plan:
    """A ``Plan`` for ``request`` with no path yet."""
    goals = request.goals
    return Plan(
        path=np.zeros((0, request.checker.robot.dof)), solved=False, exact=False, status="",
        planner=request.planner, planning_time=0.0, resolution=request.resolution,
        resolution_fraction=setup.fraction, verify_resolution=request.verify_resolution, seed=request.seed,
        time_limit=request.time_limit, start=request.start.copy(), goal=goals[0].copy() if len(goals) == 1 else None,
        verifier=request.verifier_name, **fields,
    )


def solve(request: PlanRequest) -> Plan:
    """Solve ``request`` with its planner (seeded from its sampler when it has one, for the planners
    of ``SAMPLER_PLANNERS``) and post-process an exact solution (``planners.postprocess.finish``)."""
    if request.sampler is not None:  # the sampler is installed into the set-up: a fresh one
        if request.seed is not None:
            seed_ompl(request.seed)  # before any OMPL object exists, so every RNG instance is seeded from it
        setup = make_setup(request.checker, request.resolution, optimize=request.optimize, planner=request.planner)
        try:
            return _solve_on(request, setup)
        finally:
            setup.release()
    with borrowed_setup(request.checker, request.resolution, request.optimize, request.planner) as setup:
        # A kept set-up holds no random generator that planning uses (the planner, its samplers and the
        # simplifier, built below, draw their seeds now), so seeding here reproduces a fresh set-up's run
        # (with the seeds its SpaceInformation.setup() took replayed: _solve_on).
        if request.seed is not None:
            seed_ompl(request.seed)
        return _solve_on(request, setup)


def _solve_on(request: PlanRequest, setup) -> Plan:
    """``solve`` on ``setup`` (which the caller releases or gives back)."""
    checker = request.checker
    checks0 = request.checks()
    stats, alive = SamplerStats(), []
    if request.sampler is not None:
        alive = install(setup, checker, request.sampler, stats, seed=request.seed or 0)
    result = _empty_result(request, setup)
    try:
        set_query(setup, request.start, request.goals)
        planner = make_planner(setup, request.planner, dict(request.params))
        setup.ss.setPlanner(planner)
        if setup.si.isSetup():  # a kept set-up: take the seeds a first SpaceInformation.setup() takes
            replay_space_setup_seeds()
        setup.ss.setup()
        result.params = setup.planner_settings(planner, request.planner, request.params)
        del planner

        t0 = time.perf_counter()
        solution = solve_setup(setup, request.planner, request.time_limit, request.start, request.goals)
        result.planning_time = time.perf_counter() - t0
        result.status = solution.status
        if solution.note:
            result.notes.append(solution.note)
        result.checks_by_step["planning"] = request.checks() - checks0
        result.exact = solution.path is not None
        if request.sampler is not None:
            result.sampler_calls = stats.drawn
            result.seeding = (f"{request.planner} drew {stats.served} valid samples from the sampler "
                              f"({stats.requests} requests)")
        if not result.exact:
            result.checks = request.checks() - checks0
            return result
        return finish(request, setup, solution.path, result, checks0, solve)
    finally:
        alive.clear()


def solve_by_lazy_chain(request: PlanRequest) -> Plan:
    """Seeding for planners that take no sampler: a lazy roadmap over the request's sampler's
    configurations (``planners.lazy_chain``: the straight segment first, then the sampler's seed chains
    when it has ``chains``, then the shortest chain of
    straight segments through drawn configurations, checked only along candidate chains); the chain is
    post-processed like any solution. Without a chain, plain ``request.planner`` with the time that is
    left (the chain's checks and time count)."""
    t0, checks0 = time.perf_counter(), request.checks()
    start, goal = request.start, request.goals[0]
    stats = ChainStats()
    chain = lazy_chain(request.checker, request.sampler, start, goal, request.resolution, stats=stats)
    elapsed, planning_checks = time.perf_counter() - t0, request.checks() - checks0
    tried = f"{stats.chains} chains tried over {stats.drawn} sampled configurations"
    if chain is None:
        result = solve(request.replace(time_limit=max(request.time_limit - elapsed, 1e-3), sampler=None))
        result.planning_time += elapsed
        result.checks = request.checks() - checks0
        result.checks_by_step["planning"] = result.checks_by_step.get("planning", 0) + planning_checks
        result.sampler_calls = stats.drawn
        result.seeding = f"no lazy chain ({tried}); fell back to plain {request.planner}"
        return result
    setup = make_setup(request.checker, request.resolution, optimize=False)
    setup.si.setup()  # no planner runs here: the simplifier needs a set-up SpaceInformation
    try:
        path = og.PathGeometric(setup.si, [setup.state(q) for q in chain])
        result = _empty_result(request, setup, sampler_calls=stats.drawn,
                               seeding=f"lazy chain through {len(chain) - 2} sampled configurations ({tried})")
        result.exact, result.status, result.planning_time, result.goal = True, "Exact solution", elapsed, goal.copy()
        result.checks_by_step["planning"] = planning_checks
        return finish(request.replace(goals=(goal,)), setup, path, result, checks0, solve)
    finally:
        setup.release()


__all__ = ["OPTIMIZING", "Plan", "PlanRequest", "VERIFY_RESOLUTION", "check_configuration", "plan", "run", "solve",
           "solve_by_lazy_chain"]
