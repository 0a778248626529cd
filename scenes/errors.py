"""Errors for malformed scene input."""


class SceneFileError(ValueError):
    """A scene or mesh file is malformed or missing; the message names the file and the line or key."""
