"""Where a sampler (learned, policy-based, uniform) enters OMPL 2.0.1 from Python.

A *sampler* is any object with ``draw(n) -> (n, dof)`` joint configurations (rad; they need not be
valid). Two routes, because the 2.0.1 bindings let a Python sampler into some planners only: a
``ValidStateSampler`` allocator set on the SpaceInformation is called by PRM, PRMstar and BKPIECE1
(measured: the other planners sample the state space directly and never call it). Validity is asked
of the collision checker (``is_valid``, ``is_valid_batch``: any ``envs.CollisionChecker``).

* ``SAMPLER_PLANNERS`` (PRM, PRMstar, BKPIECE1) call a ``ValidStateSampler``: ``ValidSampler`` serves
  them the sampler's configurations, drawn in batches (``solve()`` holds the GIL, so one network call
  must serve many requests), keeping the first valid one. ``sampleNear`` (BKPIECE1) takes a drawn
  configuration within the requested distance when one is at hand, else a Gaussian step.
* Every other planner: a lazy roadmap over the drawn configurations (``planners.lazy_chain``: the
  straight segment first, then rounds of 64 and 192 draws; the shortest chain of straight segments,
  checked only along candidate chains). Without a chain the query falls back to plain planning with
  the remaining time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
from ompl import base as ob

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker

#: Planners that call a ValidStateSampler in OMPL 2.0.1 (measured).
SAMPLER_PLANNERS = ("PRM", "PRMstar", "BKPIECE1")


class Sampler(Protocol):
    """Anything that proposes joint configurations. A sampler may also carry ``chains``: a list of
    (m, dof) arrays (rad), interior states of candidate paths (remembered experiences), which the lazy
    roadmap tries as chains start -> states -> goal before it draws (``planners.lazy_chain``)."""

    def draw(self, n: int) -> np.ndarray:  # (n, dof) rad
        ...


@dataclass
class SamplerStats:
    """What the sampler did for one query: configurations drawn from it, valid ones handed to OMPL,
    OMPL's requests (``sample``/``sampleNear`` calls)."""

    drawn: int = 0
    served: int = 0
    requests: int = 0


class ValidSampler(ob.ValidStateSampler):
    """OMPL ValidStateSampler over a Python sampler, keeping what ``checker.is_valid`` accepts; ``stats``
    counts its work."""

    def __init__(self, si, checker: CollisionChecker, sampler: Sampler, stats: SamplerStats, seed: int = 0,
                 batch: int = 64, attempts: int = 4):
        super().__init__(si)
        self._is_valid, self._sampler, self.stats = checker.is_valid, sampler, stats
        self._batch, self._attempts = batch, attempts
        self._n = checker.robot.dof
        self._buffer = np.empty((0, self._n))
        self._rng = np.random.default_rng(seed)

    def _next(self) -> np.ndarray | None:
        """The next drawn configuration, None when a whole batch held no finite one."""
        if len(self._buffer) == 0:
            drawn = np.asarray(self._sampler.draw(self._batch), dtype=float).reshape(-1, self._n)
            self.stats.drawn += len(drawn)
            self._buffer = drawn[np.all(np.isfinite(drawn), axis=1)]  # NaN is never valid
            if len(self._buffer) == 0:
                return None
        q, self._buffer = self._buffer[0], self._buffer[1:]
        return q

    def _put(self, state, q) -> bool:
        state[0:self._n] = [float(v) for v in q]
        self.stats.served += 1
        return True

    def sample(self, state) -> bool:
        self.stats.requests += 1
        for _ in range(self._attempts * self._batch):
            q = self._next()
            if q is not None and self._is_valid(q):
                return self._put(state, q)
        return False

    def sampleNear(self, state, near, distance) -> bool:
        self.stats.requests += 1
        centre = np.array(near[0:self._n], dtype=float)
        if len(self._buffer) == 0:
            self._next()  # refills the buffer (and drops one configuration)
        close = np.flatnonzero(np.linalg.norm(self._buffer - centre, axis=1) <= distance)
        for i in close:
            q = self._buffer[i]
            if self._is_valid(q):
                self._buffer = np.delete(self._buffer, i, axis=0)
                return self._put(state, q)
        step = distance / np.sqrt(self._n)
        for _ in range(self._attempts):
            q = centre + self._rng.normal(0.0, step, self._n)
            if self._is_valid(q):  # outside the limits is invalid
                return self._put(state, q)
        return False


def install(setup, checker: CollisionChecker, sampler: Sampler, stats: SamplerStats, seed: int = 0) -> list:
    """Make ``setup``'s planners sample from ``sampler``. Returns the list that keeps the Python
    samplers alive; clear it (and release the setup) after solving."""
    alive: list = []

    def allocate(si):
        s = ValidSampler(si, checker, sampler, stats, seed=seed + len(alive))
        alive.append(s)
        return s

    setup.si.setValidStateSamplerAllocator(allocate)
    return alive
