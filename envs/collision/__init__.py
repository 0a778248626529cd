"""The collision room: what may be asked of a collision checker and who answers it.

``protocol`` (``CollisionChecker``, the bounds and check order every backend shares), ``factory``
(``make_checker``: the one place that knows the backends), ``configs`` (input checks and the sentences
saying why a configuration is invalid, shared by the backends), ``bullet/`` (PyBullet's ``World``),
``fast/`` (the compiled numba backend), ``agreement`` (the two backends compared) and ``benchmarks``.
Imports: the robot room and ``scenes`` only. Importing this package loads neither PyBullet nor numba.
"""

from envs.collision.factory import BACKENDS, make_checker, make_verifier
from envs.collision.protocol import DEFAULT_RESOLUTION, MOTION_RESOLUTION, Abilities, CollisionChecker

__all__ = ["Abilities", "BACKENDS", "CollisionChecker", "DEFAULT_RESOLUTION", "MOTION_RESOLUTION", "make_checker",
           "make_verifier"]
