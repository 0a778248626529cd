"""Errors for user mistakes in the robot room: each carries one sentence naming the file, key or value
at fault (scripts print it and exit non-zero, without a traceback)."""


class RobotFileError(ValueError):
    """A robot description file is malformed (the message names the file and the key)."""


class IKError(ValueError):
    """The robot's kinematic structure is not one the analytic IK solves, or the pose is malformed."""
