"""OMPL around any collision checker (``envs.CollisionChecker``): plan a path (``plan``), simplify and
verify it, benchmark planners, and solve pose goals with analytic inverse kinematics (``ik``).
Importing the package builds no world.

    import envs, planners
    with envs.make_checker("irb140", "benchmark") as checker:
        result = planners.plan(checker, [-3.14159, 0, 0, 0, 0, 0], [3.14159, 0, 0, 0, 0, 0], seed=1)
        print(result.report())
        result.path  # (N, 6) rad, N >= 20

Units: radians, metres, seconds. Modules: ``planning`` (``plan``: the steps), ``request`` (the frozen
``PlanRequest``, the input checks, who verifies), ``postprocess`` (simplify, dense re-check, repair,
exact ends), ``smoothing`` and ``batch_checks`` (OMPL's smoothing and interpolation in numpy, motions
checked as one batch), ``setup_cache`` (OMPL set-ups kept across queries), ``many`` (``plan_many``:
queries over processes), ``profiling`` (where a call's time goes), ``resolutions`` (the two steps),
``result`` (``Plan``), ``ompl_setup`` (what the OMPL 2.0.1 bindings allow: planners, parameters,
objective, workarounds), ``seeding`` (samplers into OMPL), ``benchmark`` and ``ompl_benchmark``
(Table 4.1), ``io`` and ``cli`` (files and command lines).
"""

from planners.errors import (
    FileFormatError, IKError, InvalidQuery, PlannerParamError, PlannersError, UnknownPlanner,
)
from envs.robot.kinematics import check_structure as check_ik_structure
from envs.robot.kinematics import ik, why_unreachable
from envs.robot.transforms import pose_matrix
from planners.ompl_setup import DEFAULT_RESOLUTION, MISSING_IN_BINDINGS, OPTIMIZING, PLANNERS, check_planner_name
from planners.many import PlanPool, plan_many
from planners.planning import plan
from planners.request import PlanRequest, check_configuration
from planners.resolutions import PLANNING_RESOLUTION, VERIFY_RESOLUTION
from planners.result import Plan


def planner_params(name: str) -> dict[str, str]:
    """The parameters ``plan(..., **params)`` accepts for planner ``name``, with OMPL's defaults (as
    text). Raises ``UnknownPlanner`` for a name the bindings lack. Needs no world: the planner is built
    on a 6-D box with a constant validity checker (parameters do not depend on the checker)."""
    import math

    import ompl.geometric as og

    from planners.ompl_setup import bounded_setup, declared_params, release_planner, settable_params

    check_planner_name(name)
    setup = bounded_setup([-math.pi] * 6, [math.pi] * 6, lambda q: True)
    try:
        a, b = setup.state([0.0] * 6), setup.state([0.1] * 6)
        setup.ss.setStartAndGoalStates(a, b)
        planner = getattr(og, name)(setup.si)
        declared = declared_params(planner)
        out = {n: declared.get(n, "") for n in settable_params(planner)}
        release_planner(planner, name)
        del planner
        return out
    finally:
        setup.release()


__all__ = [
    "DEFAULT_RESOLUTION", "FileFormatError", "IKError", "InvalidQuery", "MISSING_IN_BINDINGS", "OPTIMIZING",
    "PLANNERS", "PLANNING_RESOLUTION", "Plan", "PlanPool", "PlanRequest", "PlannerParamError", "PlannersError", "UnknownPlanner", "VERIFY_RESOLUTION",
    "check_configuration", "check_ik_structure", "check_planner_name", "ik", "plan", "plan_many", "planner_params",
    "pose_matrix",
    "why_unreachable",
]
