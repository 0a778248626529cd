"""Tasks of the arm envs: what an episode asks (drawing a problem, success, reward), apart from the
world that checks collisions (``envs.CollisionChecker``) and the observation encoder
(``envs.gym.observation``). ``envs.gym.arm_env`` composes the three.

Adding a task: a module here with a class offering what ``ReachTask`` offers (``goal_dim``,
``goal_bound``, ``set_scene``, ``draw``, ``achieved_goal``, ``desired_goal``, ``distance``,
``reward``, ``compute_reward``), an env class in ``envs.gym.arm_env`` (or a subclass) that builds it,
and one line in ``envs.gym.registration.ENV_IDS``.
"""

from envs.gym.tasks.reach import GOALS, REWARDS, Problem, ReachTask

__all__ = ["GOALS", "Problem", "REWARDS", "ReachTask"]
