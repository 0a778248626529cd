"""Errors raised by ``planners``: all are ``ValueError`` subclasses carrying one sentence that names
the offending input (start/goal, planner name, parameter, file and line)."""

from __future__ import annotations

from envs.robot.errors import IKError  # re-exported: planners raise it for pose goals


class PlannersError(ValueError):
    """Base class of the errors raised by ``planners`` for bad input."""


class InvalidQuery(PlannersError):
    """The start or goal of a query is unusable (wrong length, NaN, outside the joint limits, in
    collision, an unreachable pose). ``which`` is ``"start"`` or ``"goal"``."""

    def __init__(self, which: str, message: str):
        self.which = which
        super().__init__(message)


class UnknownPlanner(PlannersError):
    """A planner name that the OMPL bindings do not expose; the message lists the valid names."""


class PlannerParamError(PlannersError):
    """An unknown planner parameter name or a value it cannot take; the message lists valid names."""


class FileFormatError(PlannersError):
    """A start/goal or path file that cannot be read; the message names the file (and line)."""
