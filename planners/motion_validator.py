"""An OMPL motion validator that checks a whole edge in one Python call.

OMPL's default (``DiscreteMotionValidator``) calls the Python state-validity callback once per state
along an edge. ``EdgeValidator`` instead hands the whole edge to the checker: a checker that declares
whole-edge checks (``checker.abilities.edge_checks``: the fast backend's ``edge_valid``) checks the
states in compiled code, raked (a comb over the whole edge, finer each round), so one Python call
decides one edge; any other checker answers through ``motion_valid`` with the same states. The states are OMPL's own: the
edge s1 -> s2 split into ceil(|s2 - s1| / resolution) equal segments (Euclidean joint-space distance,
rad), every state checked, both ends included; a checker with ``state_callbacks`` (the fast backend)
decides the edge in one compiled call and leaves s1 unchecked, as OMPL's ``DiscreteMotionValidator``
does (OMPL's ``checkMotion`` assumes s1 valid: its planners pass a tree state or one just checked).

Planners that call the three-argument ``checkMotion(s1, s2, lastValid)`` (``LAST_VALID_PLANNERS``:
KPIECE1, BKPIECE1, LBKPIECE1) must keep OMPL's default validator: in the OMPL 2.0.1 bindings a
Python validator never writes ``lastValid`` back (ompl#1442), which breaks LBKPIECE1 and silently
changes the KPIECE planners' partial-motion rule. ``planners.ompl_setup.make_setup`` leaves them alone.
"""

from __future__ import annotations

import math
from typing import Callable

import ompl.base as ob

#: Planners that need ``checkMotion(s1, s2, lastValid)`` (KPIECE1.cpp, BKPIECE1.cpp, LBKPIECE1.cpp):
#: they keep OMPL's default per-state validator.
LAST_VALID_PLANNERS: frozenset[str] = frozenset({"KPIECE1", "BKPIECE1", "LBKPIECE1"})


class EdgeValidator(ob.MotionValidator):
    """``checkMotion(s1, s2)`` by one call of ``checker.edge_valid(q1, q2, resolution)`` when the checker
    declares it (``abilities.edge_checks``), else of ``checker.motion_valid`` with a per-joint step
    chosen to give the same number of states (any ``CollisionChecker``). ``resolution`` (rad): the
    longest Euclidean joint-space step. ``motion``: ``checkMotion(s1, s2)`` itself, on OMPL's states,
    when the checker offers one (the fast backend's ``state_callbacks``: ``s1`` assumed valid, as OMPL's
    own validator assumes, and not checked again)."""

    def __init__(self, si: ob.SpaceInformation, checker, resolution: float, dof: int,
                 motion: Callable[[ob.State, ob.State], bool] | None = None):
        super().__init__(si)
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive number of radians, got {resolution!r}")
        self._n = int(dof)
        self._resolution = float(resolution)
        self._edge = checker.edge_valid if checker.abilities.edge_checks else self._by_motion_valid
        self._checker = checker
        self._motion = motion if motion is not None else self._by_edge
        self.calls = 0

    def checkMotion(self, s1, s2) -> bool:  # noqa: N802 (OMPL's name)
        """Whether the straight motion s1 -> s2 is valid (every state at most ``resolution`` apart)."""
        self.calls += 1
        return self._motion(s1, s2)

    def _by_edge(self, s1, s2) -> bool:
        n = self._n
        return self._edge(s1[0:n], s2[0:n], self._resolution)

    def _by_motion_valid(self, a: list[float], b: list[float], resolution: float) -> bool:
        euclid = math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))
        largest = max(abs(x - y) for x, y in zip(a, b))
        if largest == 0.0:
            return self._checker.motion_valid(a, b)
        steps = max(1, math.ceil(euclid / resolution))
        # a per-joint step slightly above largest / steps gives exactly ``steps`` segments
        return self._checker.motion_valid(a, b, largest / steps * (1 + 1e-12))
