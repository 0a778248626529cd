"""The PyBullet backend: ``world.World`` (a DIRECT client per checker), ``bodies`` (the robot and scene
bodies it loads), ``client`` (PyBullet imported once, its banner kept off the terminal). Importing this
package loads no PyBullet; ``World`` is served on first use."""


def __getattr__(name: str):
    if name in ("World", "Contact"):
        from envs.collision.bullet import world

        return getattr(world, name)
    raise AttributeError(f"module 'envs.collision.bullet' has no attribute {name!r}")
