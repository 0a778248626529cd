"""A checker that costs more per validity check: another checker plus a busy wait per state checked.

What for: the check-cost sweep (``learning.check_cost``). Whether a learned sampler or a remembered
path pays depends on what one validity check costs (microseconds in VAMP and the fast backend,
hundreds with PyBullet, milliseconds with FCL on big meshes); wrapping the fast backend in
``CostlyChecker(inner, cost_us)`` gives the same answers with ``cost_us`` more per check, so one set of
problems can be planned at any check cost.

Every call is passed to ``inner``; afterwards the wrapper spins (``time.perf_counter_ns``, no sleep,
so the time is really spent on this core) for ``cost_us`` microseconds per state ``inner`` counted
(``inner.checks`` before and after: an ``is_valid`` is one, a batch its rows, an edge the states looked
at until the first collision). It declares ``inner``'s abilities, so planners use it exactly as they
use ``inner``; ``measure_cost`` says what a check then costs in wall time.
"""

from __future__ import annotations

import math
import time

import numpy as np

from envs.collision.protocol import Abilities, CollisionChecker


class CostlyChecker:
    """``inner`` with ``cost_us`` microseconds of busy wait added per state checked (see the module
    docstring). ``checks``, ``robot``, ``scene`` and ``abilities`` are ``inner``'s; closing the
    wrapper closes ``inner``."""

    def __init__(self, inner: CollisionChecker, cost_us: float):
        if isinstance(cost_us, bool) or not isinstance(cost_us, (int, float)) or not (
                math.isfinite(cost_us) and cost_us >= 0):
            raise ValueError(f"the added cost per check must be a non-negative number of microseconds, got {cost_us!r}")
        self.inner = inner
        self.cost_us = float(cost_us)
        self._ns = int(round(cost_us * 1000))
        self.abilities: Abilities = inner.abilities
        if inner.abilities.edge_checks:
            self.edge_valid = self._edge_valid
        if inner.abilities.motion_batches:
            self.motions_valid = self._motions_valid
        if inner.abilities.compiled_smoothing:
            self.smooth_bspline = self._smooth_bspline
        if inner.abilities.state_callbacks:
            self.state_callbacks = self._state_callbacks

    # the protocol's attributes, read through
    @property
    def robot(self):
        return self.inner.robot

    @property
    def scene(self):
        return self.inner.scene

    @property
    def checks(self) -> int:
        return self.inner.checks

    @property
    def margin(self) -> float:
        return getattr(self.inner, "margin", 0.0)

    def _spend(self, before: int) -> None:
        """Spin ``cost_us`` per check ``inner`` made since its count was ``before``."""
        if self._ns:
            end = time.perf_counter_ns() + self._ns * (self.inner.checks - before)
            while time.perf_counter_ns() < end:
                pass

    def set_scene(self, scene) -> None:
        self.inner.set_scene(scene)

    def is_valid(self, q) -> bool:
        before = self.inner.checks
        out = self.inner.is_valid(q)
        self._spend(before)
        return out

    def is_valid_batch(self, Q) -> np.ndarray:
        before = self.inner.checks
        out = self.inner.is_valid_batch(Q)
        self._spend(before)
        return out

    def motion_valid(self, q0, q1, resolution: float | None = None) -> bool:
        before = self.inner.checks
        out = self.inner.motion_valid(q0, q1) if resolution is None else self.inner.motion_valid(q0, q1, resolution)
        self._spend(before)
        return out

    def _edge_valid(self, q0, q1, resolution: float) -> bool:
        before = self.inner.checks
        out = self.inner.edge_valid(q0, q1, resolution)
        self._spend(before)
        return out

    def _motions_valid(self, A, B, steps) -> np.ndarray:
        before = self.inner.checks
        out = self.inner.motions_valid(A, B, steps)
        self._spend(before)
        return out

    def _smooth_bspline(self, P, resolution: float, max_steps: int, min_change: float) -> np.ndarray:
        before = self.inner.checks
        out = self.inner.smooth_bspline(P, resolution, max_steps, min_change)
        self._spend(before)
        return out

    def _state_callbacks(self, read, resolution: float):
        is_valid_state, check_motion = self.inner.state_callbacks(read, resolution)

        def costly_is_valid_state(state) -> bool:
            before = self.inner.checks
            out = is_valid_state(state)
            self._spend(before)
            return out

        def costly_check_motion(s1, s2) -> bool:
            before = self.inner.checks
            out = check_motion(s1, s2)
            self._spend(before)
            return out

        return costly_is_valid_state, costly_check_motion

    def why_invalid(self, q) -> str | None:
        return self.inner.why_invalid(q)

    def clearance(self, q, max_distance: float = 1.0) -> float:
        return self.inner.clearance(q, max_distance)

    def close(self) -> None:
        self.inner.close()

    def __enter__(self) -> "CostlyChecker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def measure_cost(checker: CollisionChecker, configurations: np.ndarray, repeats: int = 3) -> float:
    """Wall time of one ``is_valid`` call (us): the median over ``repeats`` passes over
    ``configurations`` ((m, n) rad, the checker's current scene) of each call's time, so that the
    moments another process held the core (milliseconds on a shared machine) do not count."""
    Q = np.asarray(configurations, dtype=float)
    times = []
    clock = time.perf_counter_ns
    for _ in range(repeats):
        for q in Q:
            t0 = clock()
            checker.is_valid(q)
            times.append(clock() - t0)
    return float(np.median(times) / 1000) if times else float("nan")


__all__ = ["CostlyChecker", "measure_cost"]
