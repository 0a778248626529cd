"""The reach envs: ``ArmReachEnv`` (goal-conditioned ``Dict`` observations, for HER) and
``ArmReachFlatEnv`` (one ``Box``, for plain PPO/SAC), registered as ``cellplan/IRB140Reach-v0`` /
``-v1`` and the other ids of ``envs.gym.registration`` when ``envs`` is imported. ``IRB140ReachEnv`` and
``IRB140ReachFlatEnv`` are the same classes under the names the v0 ids were first registered with.

They are the keyword factory of the composed env (panda-gym's ``PandaReachEnv(RobotTaskEnv)`` pattern):
``reach_parts(**keywords)`` builds the checker, the ``ReachTask``, the observation encoder, the action
mapping and the scene source from today's keyword arguments, and the classes hand them to
``envs.gym.arm_env.ArmGoalEnv`` / ``ArmEnv``. The task's keywords and their defaults live in
``ReachTask`` alone.
"""

from __future__ import annotations

import inspect

import numpy as np

from envs.collision.factory import make_checker
from envs.gym.actions import ACTIONS, CartesianAction, JointAction
from envs.gym.arguments import choice, integer, number
from envs.gym.arm_env import ArmEnv, ArmGoalEnv, check_rules
from envs.gym.cells import scene_source
from envs.gym.observation import ObservationEncoder
from envs.gym.tasks.reach import ReachTask
from envs.robot import Robot
from scenes import Scene

#: The keywords ``reach_parts`` hands to ``ReachTask`` (its constructor's, less the robot).
TASK_KEYWORDS = tuple(name for name in inspect.signature(ReachTask).parameters if name != "robot")

#: The step rules ``reach_parts`` hands to ``ArmEnv`` (its keyword-only arguments but ``cells``), with
#: ``ArmEnv``'s own defaults: they are written there alone.
RULE_DEFAULTS = {name: p.default for name, p in inspect.signature(ArmEnv.__init__).parameters.items()
                 if p.kind is p.KEYWORD_ONLY and name != "cells"}


def reach_parts(
    flat: bool = False,
    *,
    scene: str | Scene = "benchmark",
    family: str = "conveyor",
    robot: str | Robot = "irb140",
    backend: str = "bullet",
    margin: float = 0.0,
    keep_out=None,
    action: str = "joint",
    cartesian_step: float = 0.05,
    lock_limits: bool = False,
    residual: bool = False,
    max_step: float | None = None,
    n_obstacles: int = 8,
    observe_refused: bool = False,
    **options,
) -> dict:
    """The parts and rules of a reach env from its keyword arguments (documented on ``ArmReachEnv``),
    as the keyword arguments of ``ArmEnv``: ``checker``, ``task``, ``encoder``, ``actions``, ``cells`` and
    the step rules. Of ``options``, the step rules (``RULE_KEYWORDS``: ``dt``, ``limits``, ...) go to
    ``ArmEnv`` with its defaults and the rest to ``ReachTask`` (``TASK_KEYWORDS``); any other name is a
    ``TypeError`` naming it. Everything is checked before the checker is built."""
    rules = {**RULE_DEFAULTS, **{k: v for k, v in options.items() if k in RULE_DEFAULTS}}
    task_options = {k: v for k, v in options.items() if k not in RULE_DEFAULTS}
    unknown = sorted(set(task_options) - set(TASK_KEYWORDS))
    if unknown:
        raise TypeError(f"unknown reach env argument {unknown[0]!r}; the task takes {', '.join(TASK_KEYWORDS)}")
    check_rules(rules["on_collision"], rules["limits"], rules["dt"], rules["step_resolution"],
                rules["render_mode"], rules["render_size"])
    integer("n_obstacles", n_obstacles, 0)
    choice("action", action, ACTIONS)
    robot = robot if isinstance(robot, Robot) else Robot.load(robot)
    task = ReachTask(robot, **task_options)
    if action == "cartesian" and task.goal_mode != "position":
        raise ValueError("action='cartesian' moves the flange: it needs goal='position'")
    if task.reward_mode == "sparse" and rules["on_collision"] == "terminate":
        raise ValueError(
            "reward='sparse' with on_collision='terminate' rewards crashing (an episode cut short collects "
            "fewer -1 rewards); use the dense reward or on_collision='refuse'"
        )
    if lock_limits and action != "cartesian":
        raise ValueError("lock_limits=True shapes the Cartesian action (action='cartesian'); a joint action "
                         "keeps a joint at its limit with limits='clip'")
    if residual and action != "cartesian":
        raise ValueError("residual=True corrects the straight-line flange command: it needs action='cartesian'")
    actions = _actions(robot, action, rules["dt"], max_step, cartesian_step, lock_limits, residual)
    encoder = ObservationEncoder(robot, n_obstacles, rules["dynamic"], flat, task.goal_dim, task.goal_bound,
                                 actions.dim, observe_refused=bool(observe_refused))
    cells = scene_source(scene, family, robot.keep_out_boxes() if keep_out is None else keep_out)
    checker = make_checker(robot, cells.first, backend=backend, margin=margin)
    return {"checker": checker, "task": task, "encoder": encoder, "actions": actions, "cells": cells, **rules}


def _actions(robot: Robot, action: str, dt: float, max_step, cartesian_step: float,
             lock_limits: bool = False, residual: bool = False) -> JointAction | CartesianAction:
    """The action mapping; its per-joint step bound ``max_step`` (rad) defaults to
    ``robot.max_velocity * dt``, a number gives the same bound for every joint."""
    if max_step is None:
        bound = robot.max_velocity * float(dt)
    else:
        number("max_step", max_step, lo=0.0, lo_open=True)
        bound = np.full(robot.dof, float(max_step))
    if action == "cartesian":
        number("cartesian_step", cartesian_step, lo=0.0, lo_open=True)
        return CartesianAction(robot, cartesian_step, bound, lock_limits=bool(lock_limits), residual=bool(residual))
    return JointAction(robot, bound)


def _compose(env: ArmEnv, parent: type, flat: bool, options: dict) -> None:
    """Build the parts from ``options`` and run ``parent.__init__`` with them (closing the checker when
    the parts do not fit)."""
    parts = reach_parts(flat, **options)
    try:
        parent.__init__(env, **parts)
    except BaseException:
        parts["checker"].close()
        raise


class ArmReachEnv(ArmGoalEnv):
    """Bring a 6-DOF arm (ABB IRB140 by default) from a start to a goal without collision, in a work
    cell that is fixed or drawn anew at every reset. ``robot`` takes any ``Robot`` or ``Robot.load``
    name (``robot="panda"``: 7 joints, so the 6s below are 7s; position goals and the Cartesian action
    run on its URDF joint chain, ``envs.robot.flange``).

    ## Action space
    ``Box(-1, 1, (6,), float32)``: a normalised joint step. Action ``a`` moves the joints by
    ``a * max_step`` (rad) in one control period ``dt`` (s). ``max_step`` defaults to
    ``robot.max_velocity * dt`` per joint (0.17-0.39 rad for the IRB140 at ``dt = 0.05``); a number
    gives the same step (rad) for every joint. Actions are clipped to [-1, 1]; NaN raises ValueError.

    *Kinematic* (default): the joints are set to ``q + a * max_step``. The step is checked at its end
    configuration only (one validity check per step, fast), or along the joint-space segment at
    ``step_resolution`` rad when that is given. *Dynamic* (``dynamic=True``): PyBullet's position
    control drives the joints to ``q + a * max_step`` with the robot's ``max_torque`` and
    ``max_velocity`` for ``dt`` (``dt / (1/240 s)`` simulation steps, gravity on). A step that would
    leave the joint limits or end in collision is *refused*: the arm stays where it was (in dynamic
    mode at rest) and the step is penalised, or the episode ends (``on_collision="terminate"``).

    ``lock_limits=True`` (v2, with the Cartesian action): a joint the step would take past its limit is
    locked there and the rest of the displacement solved with the other joints.
    ``limits="clip"`` (v1): a joint whose target lies beyond its limit is set to the limit instead
    (``info["clipped"]`` counts the joints clipped in the step) and the other joints move as asked;
    only a step into collision is refused. ``action="cartesian"`` (v1, needs ``goal="position"``):
    ``Box(-1, 1, (3,))``, a flange displacement of ``a * cartesian_step`` m (default 0.05) in the base
    frame, solved for the joints by damped least squares through the position Jacobian
    (``envs.gym.actions.CartesianAction``), limited to ``max_step`` per joint.

    ## Observation space
    ``Dict`` with (all float32):

    - ``observation``: joint positions normalised to [-1, 1] over the joint limits (6), the previous
      (clipped) action (6), then for the ``n_obstacles`` (default 8) scene objects nearest to the
      shoulder, nearest first, their axis-aligned bounding box as centre (3) and half-extents (3) in
      the base frame divided by 2 m and clipped to [-1, 1]; unused slots are zero (zero half-extents
      mark them). In dynamic mode the joint velocities divided by ``max_velocity`` (6) follow.
      Why boxes of the nearest objects: it has one size for any scene, costs nothing per step (the
      scene is static, so the encoding is computed at reset), keeps the geometry that matters within
      the arm's 0.81 m reach, and a bounding box over-approximates every object type (boxes, cylinders,
      spheres, meshes) with six numbers. It does not say where a rotated or concave object is free
      inside its box: the collision checker stays the judge of validity. The floor is left out.
      With ``observe_refused=True`` (v2) a last element follows: 1 if the previous step was refused,
      else 0.
    - ``achieved_goal`` / ``desired_goal``: the current / goal joint configuration normalised to
      [-1, 1] (6), or in goal-position mode (``goal="position"``) the current / goal flange (tool0)
      position in metres in the base frame (3), in [-2, 2].

    ``ArmReachFlatEnv`` (id ``cellplan/IRB140ReachFlat-v0``, same arguments) returns one ``Box``
    instead: the three parts above concatenated (``observation``, ``achieved_goal``, ``desired_goal``),
    for algorithms without HER (plain PPO). It has no ``compute_reward`` (SB3 would take it for a goal
    env and require a Dict).

    ## Rewards
    ``d`` is the distance to the goal: the Euclidean norm of the joint difference (rad), or of the
    flange position difference (m) in goal-position mode. Success is ``d < goal_tolerance`` (default
    0.1 rad, or 0.02 m).

    - ``reward="dense"`` (default): ``w * (d_prev - d) - collision_penalty * refused +
      success_bonus * success``, with ``w = 1 / rad`` (joint goals) or ``10 / m`` (position goals),
      ``collision_penalty = 0.5`` and ``success_bonus = 1``. The progress term telescopes, so an
      episode's reward sums to the distance covered (scaled) less the penalties.
    - ``reward="sparse"``: ``0`` on success, ``-1`` otherwise.

    ``compute_reward(achieved_goal, desired_goal, info)`` gives the same reward for a single step or a
    batch (HER relabelling); the dense progress term reads ``info["previous_achieved_goal"]`` and the
    penalty ``info["refused"]``, both of which ``step`` returns, so SB3's ``HerReplayBuffer`` needs
    ``copy_info_dict=True`` with the dense reward (it passes empty infos otherwise); the sparse reward
    reads no info. The sparse reward cannot be combined with ``on_collision="terminate"`` (ending the
    episode early would pay).

    ## Starting state
    ``start="home"`` starts every episode at the robot's q = 0 (the field's reach tasks start at a
    fixed pose); ``start="random"`` (default) draws it. ``goal_radius`` (m of flange travel, or rad
    for joint goals; default None: anywhere) keeps goals at most that far from the start, at least
    ``min_goal_distance``; ``set_curriculum(goal_radius=..., blocked_fraction=...)`` changes both
    between episodes (a curriculum's knob).
    In ``scene="random"`` mode a new scene of ``family`` (``scenes.families()``) is drawn at every reset
    from the env's ``np_random``, keeping out of ``keep_out`` (default: ``robot.keep_out_boxes()``, the
    robot's links at home grown by 5 cm; the v0 ids pass ``scenes.KEEP_OUT``, the boxes they always
    used); otherwise ``scene`` (a name, a path, or a ``Scene``) is fixed. Start and
    goal are drawn uniformly within the joint limits, collision-free, at least ``min_goal_distance``
    (default 1 rad, or 0.3 m of flange travel in position mode) apart; with probability
    ``blocked_fraction`` (default 0.5) the straight joint-space segment between them must be blocked,
    otherwise free (``World.motion_valid`` at ``blocked_resolution`` = 0.1 rad), so that the task is not
    solved by going straight. Pairs are drawn and tested (rejection sampling); blocked segments are
    rare in open cells (about 5 % of random pairs in the table and shelf families), so after 8 pairs a
    wanted blocked one is built instead: a uniformly drawn valid start, a random configuration in an
    obstacle (the witness), and the goal on the line from the start through the witness, 0.2 to 1 times as far
    again beyond it (so goals of built problems lie nearer obstacles than uniform ones). At most ``max_tries`` (default 200) configurations are
    drawn; if no pair has the wanted kind of segment, the first valid pair is used and
    ``info["fallback"]`` says so (a warning is also issued once per env); if no valid pair is found at
    all, reset raises RuntimeError.
    ``reset(options={"start": q0, "goal": q1})`` (radians) poses a given problem; ``options={"scene":
    scene}`` sets the scene for that episode.

    ## Episode end
    *Termination*: on success (``terminate_on_success=True``, default), or on a refused step when
    ``on_collision="terminate"``. *Truncation*: by the TimeLimit wrapper of ``gym.make``, after
    ``max_episode_steps`` (200 for the registered ids, i.e. 10 s at ``dt = 0.05``).

    ## Information
    ``clipped`` (joints clipped at a limit in the step), ``episode_refused`` / ``episode_clipped``
    (refused steps / steps with a clipped joint so far in the episode), ``reward_terms`` (the reward's
    terms, summing to it: ``success`` for sparse; ``progress``, ``collision``, ``success`` for dense),
    ``is_success``, ``collision`` (the step was refused for a collision), ``refused`` (for a collision or
    a joint limit), ``distance`` (``d``), ``checks`` (validity checks made by this step or reset),
    ``previous_achieved_goal``; at reset also ``scene``, ``start``, ``goal`` (rad), ``blocked`` (whether
    the straight segment is blocked) and ``fallback`` ("" or why the wanted segment kind was not found).

    ## Rendering
    ``render_mode="rgb_array"``: PyBullet's TinyRenderer (headless) through a fixed camera showing the
    whole cell, ``render_size`` (width, height) default (320, 240). ``render_mode="human"``: a PyBullet
    GUI window (needs a display; one per process) mirroring the world, refreshed at every step.
    ``metadata["render_fps"]`` is ``1 / dt``.

    ``env.unwrapped.world`` is the collision checker of the episode (``envs.make_checker(robot, scene,
    backend)``, default ``backend="bullet"``, an ``envs.World``): planners and the env share it, and the
    env uses nothing of it but the ``CollisionChecker`` protocol (dynamic mode also needs the backend's
    motors: ``World.start_motors`` / ``drive``). Each env owns its own checker (a PyBullet client), so
    vectorised envs need one env per worker, or the batched env (``envs.gym.vector_env``,
    ``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``: N kinematic envs in one
    compiled batch on the fast backend). The pictures of ``rgb_array`` come from a PyBullet world the
    renderer (``envs.gym.render.EnvRenderer``) builds for them on first use.

    ## Version history
    - v2 (``cellplan/IRB140ReachAnywhere-v2`` in the ``benchmark`` cell, ``IRB140ReachAnywhereShelf-v2`` in a
      new random ``shelf`` cell every episode, and their ``Flat`` twins; README, "Reach from anywhere"):
      v1's task from random valid starts to goals anywhere (``start="random"``, ``goal_radius=None``),
      the Cartesian step locking a joint at its limit (``lock_limits=True``) and the observation ending
      with the previous step's refused flag (``observe_refused=True``); 100-step episodes.
      ``residual=True`` makes the Cartesian action a correction of the straight-line command
      (``envs.gym.actions.CartesianAction``; for PPO: HER's relabelled goals would change what a
      stored action meant).
    - v1 (``cellplan/IRB140Reach-v1`` and the curriculum ids ``IRB140ReachObstacles-v1``,
      ``IRB140ReachBlocked-v1``, ``IRB140ReachShelf-v1``; ``IRB140ReachFlat-v1``): the defaults of the
      field's reach tasks, chosen by measurement (README, "Training a policy"): an empty cell, fixed
      start at home, flange-position goals 10-15 cm away, 5 cm tolerance, the Cartesian action of up to
      5 cm per step, limits clipped, sparse reward, 50-step episodes (100 for the obstacle presets).
    - v0 (``cellplan/IRB140Reach-v0``, ``IRB140ReachFlat-v0``): the first env, kept as it was for
      reproducibility: random starts and goals anywhere, joint steps, a step past a limit refused,
      200-step episodes; random scenes keep out of ``scenes.KEEP_OUT``.

    ## Composition
    The keywords build the parts (``reach_parts``) that ``envs.gym.arm_env.ArmGoalEnv`` composes: a
    collision checker (``env.world``, an ``envs.CollisionChecker``), a task (``env.task``, an
    ``envs.gym.tasks.ReachTask``: problem drawing, success, the one reward function, and the task's
    settings such as ``env.task.goal_tolerance``), an observation encoder (``env.encoder``), an action
    mapping (``env.actions``, with ``max_step``) and a scene source (``env.cells``: ``FixedCell`` or
    ``RandomCells`` with ``family`` and ``keep_out``). Any other ``Task`` composes the same way:
    ``ArmGoalEnv(checker, task, encoder, actions)``.
    """

    flat = False

    def __init__(self, **options):
        _compose(self, ArmGoalEnv, False, options)


class ArmReachFlatEnv(ArmEnv):
    """``ArmReachEnv`` with one ``Box`` observation: ``observation``, ``achieved_goal`` and
    ``desired_goal`` concatenated (float32, length 12 + 6 * n_obstacles [+ 6 dynamic] + 2 * 6, or + 2 * 3
    with position goals). For algorithms without HER, e.g. plain PPO. Same arguments, reward, start
    state and episode end as ``ArmReachEnv``; no ``compute_reward``."""

    flat = True

    def __init__(self, **options):
        _compose(self, ArmEnv, True, options)


#: The names the v0 ids were registered with.
IRB140ReachEnv = ArmReachEnv
IRB140ReachFlatEnv = ArmReachFlatEnv
