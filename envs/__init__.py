"""The robot and its world: robot model (DH, limits, inertials, URDF), the PyBullet world."""

from envs.errors import RobotFileError
from envs.robot import Robot
from envs.world import DEFAULT_RESOLUTION, Contact, World

__all__ = ["DEFAULT_RESOLUTION", "Contact", "Robot", "RobotFileError", "World"]
