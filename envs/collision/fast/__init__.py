"""The compiled collision-checker backend (numba): ``FastChecker``, the same validity as the PyBullet
``envs.World`` from the same robot and scene files, with batched and whole-motion checks."""

from envs.collision.fast.checker import FastChecker

__all__ = ["FastChecker"]
