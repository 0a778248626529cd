"""The robot and its world, in four rooms (imports run gym, show -> collision -> robot):

* ``envs.robot``: the robot model (``Robot``: DH, limits, inertials; analytic IK; dynamics), no simulator;
* ``envs.collision``: the checker protocol (``CollisionChecker``), the backend factory
  (``make_checker``), PyBullet's ``World`` (``bullet/``) and the compiled backend (``fast/``);
* ``envs.gym``: the Gymnasium envs (``ArmEnv`` composes a checker, a task, an observation encoder);
* ``envs.show``: the motion type, pictures, the GUI, playback and the browser viewer.

Importing ``envs`` registers the env ids (``cellplan/IRB140Reach-v0`` and the others of
``envs.gym.registration``) with Gymnasium's registry (when gymnasium is imported: ``import envs``
itself loads no gymnasium) and loads the robot model; PyBullet and the env
classes are imported on first use of ``World``, ``Contact`` or the env classes.
"""

from envs.collision import (
    BACKENDS, DEFAULT_RESOLUTION, MOTION_RESOLUTION, Abilities, CollisionChecker, make_checker, make_verifier,
)
from envs.gym.registration import ENV_IDS, register_envs, register_when_gymnasium_loads
from envs.robot import IKError, Robot, RobotFileError

register_when_gymnasium_loads()

#: Names served lazily (module, attribute): they import PyBullet or the env classes.
_LAZY = {
    "World": ("envs.collision.bullet.world", "World"),
    "Contact": ("envs.collision.bullet.world", "Contact"),
    "ArmEnv": ("envs.gym.arm_env", "ArmEnv"),
    "ArmReachEnv": ("envs.gym.reach_env", "ArmReachEnv"),
    "ArmReachFlatEnv": ("envs.gym.reach_env", "ArmReachFlatEnv"),
    "IRB140ReachEnv": ("envs.gym.reach_env", "IRB140ReachEnv"),
    "IRB140ReachFlatEnv": ("envs.gym.reach_env", "IRB140ReachFlatEnv"),
}

__all__ = [
    "Abilities", "ArmEnv", "ArmReachEnv", "ArmReachFlatEnv", "BACKENDS", "CollisionChecker", "Contact", "DEFAULT_RESOLUTION", "ENV_IDS", "IKError", "IRB140ReachEnv",
    "IRB140ReachFlatEnv", "MOTION_RESOLUTION", "Robot", "RobotFileError", "World", "make_checker", "make_verifier",
    "register_envs",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'envs' has no attribute {name!r}")
