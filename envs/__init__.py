"""The robot and its world: robot model (DH, limits, inertials, URDF), the PyBullet world, and the
Gymnasium environment (``cellplan/IRB140Reach-v0``, registered on import)."""

from envs.errors import RobotFileError
from envs.reach import IRB140ReachEnv, IRB140ReachFlatEnv
from envs.registration import ENV_IDS, register_envs
from envs.robot import Robot
from envs.world import DEFAULT_RESOLUTION, Contact, World

register_envs()

__all__ = [
    "DEFAULT_RESOLUTION", "ENV_IDS", "Contact", "IRB140ReachEnv", "IRB140ReachFlatEnv", "Robot", "RobotFileError", "World",
    "register_envs",
]
