"""Errors of the collision room."""


class WorldClosedError(RuntimeError):
    """A ``World`` was used after ``close()`` (or after the ``with`` block that closed it)."""
