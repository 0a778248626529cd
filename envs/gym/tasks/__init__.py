"""Tasks of the arm envs: what an episode asks (drawing a problem, success, reward), apart from the
world that checks collisions (``envs.CollisionChecker``) and the observation encoder
(``envs.gym.observation``). ``envs.gym.arm_env.ArmEnv`` composes the three; ``Task``
(``envs.gym.tasks.protocol``) states the members a task must have.

Adding a task: a module here with a class that satisfies ``Task`` (``CurriculumTask`` if it has a
curriculum knob), a factory in ``envs.gym`` (like ``envs.gym.reach_env``) that builds it with a checker,
an encoder and an action mapping and hands them to ``ArmEnv`` / ``ArmGoalEnv``, and one line in
``envs.gym.registration.ENV_IDS``.
"""

from envs.gym.tasks.protocol import CurriculumTask, Problem, Task
from envs.gym.tasks.reach import GOALS, REWARDS, ReachTask

__all__ = ["CurriculumTask", "GOALS", "Problem", "REWARDS", "ReachTask", "Task"]
