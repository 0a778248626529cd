"""Many queries at once: ``plan_many(checker, starts, goals, ...)`` plans query i (``starts[i] ->
goals[i]``) with ``plan(..., seed=seed + i)`` and returns the ``Plan`` objects in query order, spread
over worker processes (``PlanPool``) or over a Ray cluster's workers (``ray=``, a connected ``ray``
module, as ``learning.dataset.ray_session`` gives).

Every query's seed is its own (``seed + i``), so the results do not depend on how many processes
planned them, nor in which order they finished. Each worker builds its own checker once: one of the
same backend, robot, scene and margin through the factory (``envs.make_checker``) when the checker
declares a factory backend (``abilities.backend``), else a copy of the checker. Workers are forked
where the system can fork (Linux: no re-import, no main-module guard needed; a factory-built fast
checker has one numba thread, so no worker enters an OpenMP parallel region, which is not fork-safe),
else spawned. ``PlanPool`` keeps them for many batches, ``plan_many`` starts and stops one for a
single batch.
"""

from __future__ import annotations

import multiprocessing
import os
import uuid
from concurrent.futures import ProcessPoolExecutor
from typing import TYPE_CHECKING

import numpy as np

from planners.errors import InvalidQuery

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker
    from planners.result import Plan

#: Queries per task sent to a worker (fewer tasks, less pickling; small enough to balance the load).
CHUNK = 16


def checker_spec(checker: "CollisionChecker") -> tuple:
    """What a worker needs to build its own copy of ``checker``: ("factory", robot, scene, backend,
    margin) for a checker of a factory backend, else ("object", checker) (pickled)."""
    from envs.collision.factory import BACKENDS

    backend = checker.abilities.backend
    if backend in BACKENDS:
        return ("factory", checker.robot, checker.scene, backend, getattr(checker, "margin", 0.0))
    return ("object", checker)


def build_checker(spec: tuple) -> "CollisionChecker":
    """The checker ``checker_spec`` described."""
    if spec[0] == "factory":
        from envs.collision.factory import make_checker

        _, robot, scene, backend, margin = spec
        return make_checker(robot, scene, backend=backend, margin=margin)
    return spec[1]


_WORKER: dict = {}


def _init_worker(spec: tuple) -> None:
    """Build this worker's checker, and load what its first query would load (OMPL, the kernels)."""
    import planners.planning  # noqa: F401 (OMPL and the planners, imported once per worker)

    checker = build_checker(spec)
    checker.is_valid_batch(np.tile(checker.robot.home, (2, 1)))
    _WORKER["checker"] = checker


def _ready(_) -> bool:
    """Whether this worker has built its checker (``PlanPool.warm_up``)."""
    return "checker" in _WORKER


def _plan_chunk(task: tuple) -> list:
    """``_plan_rows`` with this worker's checker."""
    return _plan_rows(_WORKER["checker"], *task)


def _plan_rows(checker, rows, seed: int | None, kwargs: dict) -> list:
    """Plan the queries ``rows`` ((index, start, goal)) with ``checker``, query i with seed ``seed + i``;
    a query's bad input comes back as ("error", which or None, sentence)."""
    from planners.planning import plan

    out: list = []
    for i, start, goal in rows:
        try:
            out.append(plan(checker, start, goal, seed=None if seed is None else seed + i, **kwargs))
        except InvalidQuery as exc:
            out.append(("error", exc.which, str(exc)))
        except ValueError as exc:
            out.append(("error", None, str(exc)))
    return out


def _queries(checker, starts, goals) -> list[tuple[int, np.ndarray, np.ndarray]]:
    S, G = np.asarray(starts, dtype=float), np.asarray(goals, dtype=float)
    n = checker.robot.dof
    if S.ndim != 2 or S.shape[1] != n or G.shape != S.shape:
        raise ValueError(f"starts and goals must both be (m, {n}) arrays of joint values (rad), got shapes "
                         f"{S.shape} and {G.shape}")
    return [(i, S[i], G[i]) for i in range(len(S))]


def _collect(results: list, count: int) -> list["Plan"]:
    """``results`` in order, or the first query's error raised with its index."""
    if len(results) != count:
        raise RuntimeError(f"internal error: {len(results)} results for {count} queries")
    for i, r in enumerate(results):
        if isinstance(r, tuple):
            _, which, sentence = r
            raise InvalidQuery(which, f"query {i}: {sentence}") if which else ValueError(f"query {i}: {sentence}")
    return results


class PlanPool:
    """Worker processes that plan with copies of ``checker`` (see the module docstring); ``processes``
    defaults to the machine's cores. Use as a context manager or call ``close()``. ``plan_many(starts,
    goals, seed=0, **plan_kwargs)`` returns the plans in query order."""

    def __init__(self, checker: "CollisionChecker", processes: int | None = None):
        processes = (os.cpu_count() or 1) if processes is None else processes
        if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
            raise ValueError(f"processes must be a positive integer, got {processes!r}")
        self.checker, self.processes = checker, processes
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self._pool = ProcessPoolExecutor(max_workers=processes, mp_context=multiprocessing.get_context(method),
                                         initializer=_init_worker, initargs=(checker_spec(checker),))

    def warm_up(self) -> None:
        """Start every worker and build its checker now (so a timed batch does not pay for it)."""
        if not all(self._pool.map(_ready, range(self.processes * 2))):
            raise RuntimeError("internal error: a worker has no checker")

    def plan_many(self, starts, goals, seed: int | None = 0, **plan_kwargs) -> list["Plan"]:
        rows = _queries(self.checker, starts, goals)
        tasks = [(rows[k: k + CHUNK], seed, plan_kwargs) for k in range(0, len(rows), CHUNK)]
        return _collect([r for chunk in self._pool.map(_plan_chunk, tasks) for r in chunk], len(rows))

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> "PlanPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def plan_many(checker: "CollisionChecker", starts, goals, *, processes: int | None = None, seed: int | None = 0,
              ray=None, **plan_kwargs) -> list["Plan"]:
    """Plan query i, ``starts[i] -> goals[i]`` ((m, n) rad each), as ``plan(checker, starts[i], goals[i],
    seed=seed + i, **plan_kwargs)`` would, for every i; returns the m ``Plan`` objects in query order.
    ``processes``: worker processes (default: the machine's cores; 1 plans here, with ``checker``
    itself); ``ray``: a connected ``ray`` module instead (one task per ``CHUNK`` queries on the
    cluster). A query's bad start or goal raises its ``InvalidQuery`` prefixed "query i: "."""
    rows = _queries(checker, starts, goals)
    if ray is not None:
        task = ray.remote(_ray_chunk)
        spec = ray.put((uuid.uuid4().hex, checker_spec(checker)))
        refs = [task.remote(spec, (rows[k: k + CHUNK], seed, plan_kwargs)) for k in range(0, len(rows), CHUNK)]
        return _collect([r for chunk in ray.get(refs) for r in chunk], len(rows))
    if processes == 1:
        return _collect(_plan_rows(checker, rows, seed, plan_kwargs), len(rows))
    with PlanPool(checker, processes) as pool:
        return pool.plan_many(starts, goals, seed=seed, **plan_kwargs)


def random_queries(checker: "CollisionChecker", count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` start/goal pairs ((count, n) rad each) drawn uniformly in the joint limits among the
    configurations ``checker`` calls valid (numpy Generator ``seed``)."""
    rng = np.random.default_rng(seed)
    robot, found = checker.robot, []
    while sum(len(f) for f in found) < 2 * count:
        Q = rng.uniform(robot.lower, robot.upper, size=(4 * count, robot.dof))
        found.append(Q[checker.is_valid_batch(Q)])
    Q = np.concatenate(found)[: 2 * count]
    return Q[:count], Q[count:]


def throughput(checker: "CollisionChecker", starts, goals, processes: int, seed: int = 0, **plan_kwargs) -> dict:
    """Queries per second of ``plan_many`` over ``processes`` warm workers (started and checker built
    before the clock starts; 1: in this process), with the solved count and the wall time."""
    import time

    if processes == 1:
        plan_many(checker, starts[:1], goals[:1], processes=1, seed=seed, **plan_kwargs)  # load everything
        t0 = time.perf_counter()
        plans = plan_many(checker, starts, goals, processes=1, seed=seed, **plan_kwargs)
        wall = time.perf_counter() - t0
    else:
        with PlanPool(checker, processes) as pool:
            pool.warm_up()
            pool.plan_many(starts[: 2 * processes], goals[: 2 * processes], seed=seed, **plan_kwargs)
            t0 = time.perf_counter()
            plans = pool.plan_many(starts, goals, seed=seed, **plan_kwargs)
            wall = time.perf_counter() - t0
    return {"processes": processes, "queries": len(plans), "solved": sum(p.solved for p in plans),
            "wall_s": wall, "per_s": len(plans) / wall, "per_s_per_process": len(plans) / wall / processes}


def _ray_chunk(spec: tuple, task: tuple) -> list:
    """One Ray task: build this ``plan_many`` call's checker once per worker (``spec``: (call token,
    checker spec)), then plan the chunk."""
    token, checker = spec
    if _WORKER.get("token") != token:
        _init_worker(checker)
        _WORKER["token"] = token
    return _plan_chunk(task)


__all__ = ["CHUNK", "PlanPool", "build_checker", "checker_spec", "plan_many", "random_queries", "throughput"]
