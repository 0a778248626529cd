"""Post-processing of an exact OMPL solution, as the thesis did (3.4.4-3.4.5), then verified:

1. Simplify: ``simplify=True``/"thesis": ``PathSimplifier.reduceVertices``, ``collapseCloseVertices``
   (OMPL's), then ``smoothBSpline`` (OMPL's algorithm in numpy, each pass's edge checks as one batch:
   ``planners.smoothing``; the same states as OMPL's), each timed; "ompl": OMPL 2.0.1's own
   ``simplifySolution()``, which adds shortcutting and path repair to those three; False: none.
2. Dense re-check: every segment by the request's ``dense_checker`` (the ``verifier`` when given, else
   the planning checker) at ``verify_resolution`` (default 0.2 deg per joint), the whole path as one
   compiled batch where the checker declares batches (``planners.batch_checks.segments_valid``), else
   one ``motion_valid`` per segment. OMPL checked motions only every ``resolution`` rad, so a smoothed path can graze an obstacle
   between its checks (about 1.5% of runs on the benchmark query): then the path before smoothing is
   used (after reduceVertices + collapseCloseVertices), then OMPL's raw solution; if that fails too,
   each failing segment is re-planned (RRTConnect at a quarter of the resolution) and spliced in. A
   path that still fails is never returned (``solved=False``).
3. Interpolation to at least ``min_states`` states (``planners.smoothing.interpolate``: OMPL's
   ``PathGeometric.interpolate`` in numpy; collinear points, so the geometry the dense check verified
   is unchanged); the first row is exactly the start, the last exactly the goal reached (``pin_ends``).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import ompl.geometric as og

from planners.batch_checks import segments_valid
from planners.request import PlanRequest
from planners.result import Plan
from planners.smoothing import interpolate, smooth_bspline

#: The thesis' simplification steps, in order.
SIMPLIFY_STEPS = ("reduceVertices", "collapseCloseVertices", "smoothBSpline")

#: Plans one sub-query (``planners.planning.solve``): what ``repair`` re-plans a failing segment with.
Replan = Callable[[PlanRequest], Plan]


class StepLog:
    """Times (s) and checks of named post-processing steps, added into ``result.step_times`` and
    ``result.checks_by_step``."""

    def __init__(self, request: PlanRequest, result: Plan):
        self.request, self.result = request, result

    def run(self, step: str, fn):
        c0, t0 = self.request.checks(), time.perf_counter()
        out = fn()
        times, checks = self.result.step_times, self.result.checks_by_step
        times[step] = times.get(step, 0.0) + time.perf_counter() - t0
        checks[step] = checks.get(step, 0) + self.request.checks() - c0
        return out


def states(path, dim: int) -> np.ndarray:
    """The states of an OMPL PathGeometric as a (N, dim) array (rad)."""
    count = path.getStateCount()
    return np.array([path.getState(i)[0:dim] for i in range(count)], dtype=float).reshape(count, dim)


def length(P: np.ndarray) -> float:
    """Joint-space length (rad) of a (N, n) path: the sum of the Euclidean segment lengths."""
    return float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))


def bad_segments(checker, P: np.ndarray, step: float) -> list[int]:
    """Indices i of the segments P[i] -> P[i + 1] that ``checker`` rejects at ``step`` rad per joint
    (``motion_valid``'s states; one batch where the checker declares compiled batches)."""
    return np.flatnonzero(~segments_valid(checker, P, step)).tolist()


def finish(request: PlanRequest, setup, path, result: Plan, checks0: int, replan: Replan) -> Plan:
    """Simplify the exact OMPL solution ``path``, re-check it densely (falling back to less simplified
    paths, then repairing segments with ``replan``), interpolate it to ``min_states`` and fill
    ``result`` (``checks0``: ``request.checks()`` when the query began). Returns ``result``."""
    dim = request.checker.robot.dof
    log = StepLog(request, result)
    result.states_before_simplify = path.getStateCount()
    result.length_before_simplify = length(states(path, dim))
    candidates = _simplified(request, setup, path, result, log)
    P, bad = _first_verified(request, candidates, result, log, dim)
    del candidates
    if bad:
        P = log.run("repair", lambda: repair(request, P, bad, result, replan))
        if P is None:
            result.checks = request.checks() - checks0
            result.status += " (failed the dense re-check)"
            return result
    if len(P) < request.min_states:
        P = log.run("interpolate", lambda: interpolate(P, request.min_states))
    P = pin_ends(P, request.start, request.goals)
    result.goal = P[-1].copy()
    result.path = P
    result.length = length(P)
    result.simplify_time = float(sum(result.step_times.values()))
    result.solved = True
    result.checks = request.checks() - checks0
    return result


def _simplified(request: PlanRequest, setup, path, result: Plan, log: StepLog) -> list[tuple[np.ndarray, str | None]]:
    """The simplified path ((N, n) array) first, then the fallbacks (label = what ``result.simplified``
    says when that path is used): the thesis' path before smoothing, then OMPL's raw solution."""
    ss = setup.ss
    dim = request.checker.robot.dof
    raw = states(path, dim)
    simplify = request.simplify
    if simplify in (True, "thesis"):
        simplifier = og.PathSimplifier(setup.si)
        log.run("reduceVertices", lambda: simplifier.reduceVertices(path))
        log.run("collapseCloseVertices", lambda: simplifier.collapseCloseVertices(path))
        del simplifier
        reduced = states(path, dim)
        smoothed = log.run("smoothBSpline", lambda: smooth_bspline(request.checker, reduced, request.resolution))
        result.simplified = "thesis: " + " + ".join(SIMPLIFY_STEPS)
        candidates = [(smoothed, None), (reduced, "thesis: reduceVertices + collapseCloseVertices (smoothing rejected)")]
    elif simplify == "ompl" and ss.haveExactSolutionPath():
        log.run("simplifySolution", lambda: ss.simplifySolution())
        result.simplified = "OMPL simplifySolution"
        candidates = [(states(ss.getSolutionPath(), dim), None)]
    else:
        candidates = [(raw, None)]
    result.states_after_simplify = len(candidates[0][0])
    if simplify:
        candidates.append((raw, "none (simplification rejected)"))
    return candidates


def _first_verified(request: PlanRequest, candidates, result: Plan, log: StepLog, dim: int):
    """The first candidate path whose segments all pass the dense re-check, as (P, []); else the last
    candidate and its failing segment indices. Fills ``result.simplified`` and ``states_after_simplify``
    for the path used, and a note for each rejected one."""
    checker = request.dense_checker
    for k, (P, label) in enumerate(candidates):
        bad = log.run("verify", lambda: bad_segments(checker, P, request.verify_resolution))
        if k:
            result.states_after_simplify = len(P)
            result.simplified = label
        if not bad:
            return P, bad
        if k + 1 < len(candidates):
            result.notes.append(
                f"the path ({result.simplified}) failed the dense re-check on {len(bad)} segment(s); "
                f"using the path before that step"
            )
    return P, bad


def repair(request: PlanRequest, P: np.ndarray, bad: list[int], result: Plan, replan: Replan) -> np.ndarray | None:
    """``P`` with each failing segment (indices ``bad``) replaced by a sub-path that ``replan`` plans
    with RRTConnect at a quarter of the request's resolution, verified like any path; None (and a note
    in ``result``) when a segment cannot be re-planned or the repair nesting is two deep already."""
    if request.depth >= 2:
        return None
    resolution = request.resolution / 4
    pieces = [P[: bad[0] + 1]]
    for k, i in enumerate(bad):
        sub = replan(request.segment(
            P[i], P[i + 1], time_limit=request.time_limit, seed=None, resolution=resolution,
            verify_resolution=request.verify_resolution, verifier=request.verifier, depth=request.depth + 1,
        ))
        if not sub.solved:
            result.notes.append(f"segment {i} failed the dense re-check and could not be re-planned")
            return None
        pieces.append(sub.path[1:])
        end = bad[k + 1] + 1 if k + 1 < len(bad) else len(P)
        pieces.append(P[i + 2: end])
    result.notes.append(f"{len(bad)} segment(s) failed the dense re-check and were re-planned at "
                        f"resolution {resolution:.4g} rad")
    return np.concatenate([p for p in pieces if len(p)], axis=0)


def pin_ends(P: np.ndarray, start: np.ndarray, goals) -> np.ndarray:
    """``P`` with its first and last rows bit-identical to ``start`` and the goal reached (OMPL copies
    the doubles, so this only guards against round-off); ``RuntimeError`` if the path does not end there."""
    if np.max(np.abs(P[0] - start)) > 1e-9:
        raise RuntimeError(f"internal error: the path starts at {P[0]} instead of the start {start}")
    dist = [float(np.max(np.abs(P[-1] - g))) for g in goals]
    k = int(np.argmin(dist))
    if dist[k] > 1e-9:
        raise RuntimeError(f"internal error: the path ends at {P[-1]}, which is no goal state")
    P = P.copy()
    P[0] = start
    P[-1] = goals[k]
    return P


__all__ = ["SIMPLIFY_STEPS", "bad_segments", "finish", "length", "pin_ends", "repair", "states"]
