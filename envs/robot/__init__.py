"""The robot room: robot models and what follows from them alone, with no simulator.

``Robot`` (``model``: DH table, limits, inertials, collision shapes, batched FK, Jacobian) is read from
a TOML file (``robot_file``; shipped files in ``data/``) and written as a URDF (``urdf``); ``parts``
holds its plain-data pieces, ``kinematics`` the analytic IK, ``numerical_ik`` the numerical one (for
robots without an analytic solver), ``kernels`` the compiled FK, Jacobian and Cartesian step of a DH
robot, ``chain_kernels`` those of a URDF robot's joint chain, ``flange`` the dispatch between them,
``dynamics`` the compiled inverse
dynamics, ``transforms`` the rotation helpers, ``errors`` the user-mistake errors. Nothing here
imports the collision, gym or show rooms.
"""

from envs.robot.errors import IKError, RobotFileError
from envs.robot.model import Robot
from envs.robot.parts import SHAPE_TYPES, CollisionShape, Link

__all__ = ["CollisionShape", "IKError", "Link", "Robot", "RobotFileError", "SHAPE_TYPES"]
