"""The reach envs: ``ArmReachEnv`` (goal-conditioned ``Dict`` observations, for HER) and
``ArmReachFlatEnv`` (one ``Box``, for plain PPO/SAC), registered as ``cellplan/IRB140Reach-v0`` /
``-v1`` and the other ids of ``envs.gym.registration`` when ``envs`` is imported. ``IRB140ReachEnv`` and
``IRB140ReachFlatEnv`` are the same classes under the names the v0 ids were first registered with.
"""

from __future__ import annotations

import numpy as np

from envs.gym.arm_env import ArmEnv


class ArmReachEnv(ArmEnv):
    """Bring a 6-DOF arm (ABB IRB140 by default) from a start to a goal without collision, in a work
    cell that is fixed or drawn anew at every reset.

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
    vectorised envs need one env per worker. The pictures of ``rgb_array`` come from a PyBullet world the
    renderer (``envs.gym.render.EnvRenderer``) builds for them on first use.

    ## Version history
    - v1 (``cellplan/IRB140Reach-v1`` and the curriculum ids ``IRB140ReachObstacles-v1``,
      ``IRB140ReachBlocked-v1``, ``IRB140ReachShelf-v1``; ``IRB140ReachFlat-v1``): the defaults of the
      field's reach tasks, chosen by measurement (README, "Training a policy"): an empty cell, fixed
      start at home, flange-position goals 10-15 cm away, 5 cm tolerance, the Cartesian action of up to
      5 cm per step, limits clipped, sparse reward, 50-step episodes (100 for the obstacle presets).
    - v0 (``cellplan/IRB140Reach-v0``, ``IRB140ReachFlat-v0``): the first env, kept as it was for
      reproducibility: random starts and goals anywhere, joint steps, a step past a limit refused,
      200-step episodes; random scenes keep out of ``scenes.KEEP_OUT``.

    ## Composition
    The env composes a collision checker (``envs.CollisionChecker``), a task (``envs.gym.tasks.ReachTask``:
    problem drawing, success and the one reward function) and an observation encoder
    (``envs.gym.observation.ObservationEncoder``); ``env.task`` and ``env.encoder`` are those objects.
    """

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray | float:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, for one step
        (goals of shape (g,), ``info`` a dict; returns a float) or a batch (goals (B, g); ``info`` a
        list or array of B dicts, or a dict of arrays; returns (B,) float64). The dense reward needs
        ``info["previous_achieved_goal"]`` and ``info["refused"]`` (as ``step`` returns them)."""
        return self.task.compute_reward(achieved_goal, desired_goal, info)


class ArmReachFlatEnv(ArmEnv):
    """``ArmReachEnv`` with one ``Box`` observation: ``observation``, ``achieved_goal`` and
    ``desired_goal`` concatenated (float32, length 12 + 6 * n_obstacles [+ 6 dynamic] + 2 * 6, or + 2 * 3
    with position goals). For algorithms without HER, e.g. plain PPO. Same arguments, reward, start
    state and episode end as ``ArmReachEnv``; no ``compute_reward``."""

    flat = True


#: The names the v0 ids were registered with.
IRB140ReachEnv = ArmReachEnv
IRB140ReachFlatEnv = ArmReachFlatEnv
