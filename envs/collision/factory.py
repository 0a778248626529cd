"""The backend factory: ``make_checker(robot, scene, backend)`` builds a checker of one of
``BACKENDS``; ``make_verifier(checker, backend)`` builds the second checker that re-verifies the paths
planned with ``checker`` (the backend its ``abilities.verify_with`` names, or one asked for). The
protocol (``envs.collision.protocol``) imports no backend; this module imports each backend only when
it is asked for (PyBullet and numba stay unloaded until then)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from envs.collision.protocol import CollisionChecker

if TYPE_CHECKING:
    from envs.robot.model import Robot
    from scenes import Scene

#: The backends ``make_checker`` builds.
BACKENDS = ("bullet", "fast")


def make_checker(robot: "Robot | str" = "irb140", scene: "Scene | str | None" = None,
                 backend: str = "bullet", **options) -> CollisionChecker:
    """A collision checker of ``backend`` ("bullet": ``envs.World`` on PyBullet; "fast": the compiled
    backend) for ``robot`` (a ``Robot`` or a robot name/path) in ``scene`` (a ``Scene``, a name/path,
    or None for an empty cell). ``options`` go to the backend's constructor (e.g. ``margin``)."""
    if backend == "bullet":
        from envs.collision.bullet.world import World

        return World(robot, scene, **options)
    if backend == "fast":
        try:
            from envs.collision.fast import FastChecker
        except ImportError as exc:  # the backend is optional until it is installed
            raise ValueError(f"the fast collision backend is not available here ({exc})") from None
        return FastChecker(robot, scene, **options)
    raise ValueError(f"unknown collision backend {backend!r}; backends: {', '.join(BACKENDS)}")


def make_verifier(checker: CollisionChecker, backend: str | None = None) -> CollisionChecker:
    """A new checker of ``backend`` (default: ``checker.abilities.verify_with``) for ``checker``'s robot
    and current scene, with its ``margin`` when it has one (the factory's backends do; 0 m otherwise),
    to re-verify the paths planned with ``checker``. The caller owns it: close it (or use it as a
    context manager) when done. ``ValueError`` when no backend is given and ``checker`` declares none."""
    backend = checker.abilities.verify_with if backend is None else backend
    if backend is None:
        raise ValueError(f"{type(checker).__name__} declares no verifier backend (abilities.verify_with); "
                         f"name one of {', '.join(BACKENDS)}")
    if backend not in BACKENDS:
        raise ValueError(f"unknown verifier backend {backend!r}; backends: {', '.join(BACKENDS)}")
    margin = getattr(checker, "margin", 0.0)  # not a protocol member: the factory's backends all have one
    return make_checker(checker.robot, checker.scene, backend=backend, margin=margin)
