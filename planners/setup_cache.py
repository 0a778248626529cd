"""OMPL set-ups kept for the next query: building one (state space, ``SpaceInformation``,
``SimpleSetup``, objective, motion validator: ``planners.ompl_setup.make_setup``) costs about as much
as RRTConnect's whole search on the thesis query, so ``plan`` borrows a kept one instead.

Lifetime, stated: set-ups are kept for the ``KEEP_CHECKERS`` checker objects planned with most
recently (a checker planned with again moves to the front; the oldest one's set-ups are released when
a new checker needs room, and a kept set-up keeps its checker object alive until then), one per
(resolution, optimize, whole-edge validator or not). A set-up is lent to one query at a time
(``borrowed_setup``; a query that finds it lent gets a fresh one, released after it) and cleared when
given back (``SimpleSetup.clear``: the planner's data and the solutions; the next query sets its own
planner, start and goal). ``release_all()`` drops every kept set-up; it runs at interpreter exit, so
no OMPL object outlives it. A set-up does not depend on the checker's scene: its validity test is the
checker's ``is_valid``, whatever the scene is now.
"""

from __future__ import annotations

import atexit
import contextlib
import threading
from collections import OrderedDict
from typing import TYPE_CHECKING, Iterator

from planners.motion_validator import LAST_VALID_PLANNERS
from planners.ompl_setup import Setup, make_setup

if TYPE_CHECKING:
    from envs.collision.protocol import CollisionChecker

#: How many checkers' set-ups are kept.
KEEP_CHECKERS = 8

_KEPT: "OrderedDict[CollisionChecker, dict[tuple, Setup]]" = OrderedDict()
_LENT: set[int] = set()
_LOCK = threading.Lock()  # lending and giving back, from any thread


@contextlib.contextmanager
def borrowed_setup(checker: "CollisionChecker", resolution: float, optimize: bool, planner: str) -> Iterator[Setup]:
    """A set-up over ``checker`` as ``make_setup(checker, resolution, optimize, planner)`` builds it,
    kept from an earlier query when there is one; cleared (kept) or released (not kept) after the block."""
    edge = checker.abilities.edge_checks and planner not in LAST_VALID_PLANNERS
    key = (float(resolution), bool(optimize), edge)
    with _LOCK:
        try:
            kept = _kept_for(checker)
        except TypeError:  # an unhashable checker: nothing is kept for it
            kept = None
        setup = kept.get(key) if kept is not None else None
        if setup is not None and id(setup) not in _LENT:
            _LENT.add(id(setup))
        else:
            setup = None
    if setup is None:
        setup = make_setup(checker, resolution, optimize=optimize, planner=planner)
        with _LOCK:
            if kept is not None and key not in kept:
                kept[key] = setup
            _LENT.add(id(setup))
    keep = kept is not None and kept.get(key) is setup
    try:
        yield setup
    finally:
        with _LOCK:
            _LENT.discard(id(setup))
        if keep:
            with contextlib.suppress(Exception):
                setup.ss.clear()
        else:
            setup.release()


def _kept_for(checker) -> dict[tuple, Setup]:
    """The kept set-ups of ``checker``, now the most recent; the oldest checker's released if over
    ``KEEP_CHECKERS``."""
    kept = _KEPT.pop(checker, None)
    _KEPT[checker] = kept = {} if kept is None else kept
    while len(_KEPT) > KEEP_CHECKERS:
        _, old = _KEPT.popitem(last=False)
        for setup in old.values():
            if id(setup) not in _LENT:
                setup.release()
    return kept


def release_all() -> None:
    """Release every kept set-up (the next query builds a new one)."""
    with _LOCK:
        _release_all()


def _release_all() -> None:
    for kept in list(_KEPT.values()):
        for setup in kept.values():
            if id(setup) not in _LENT:
                setup.release()
        kept.clear()
    _KEPT.clear()


def kept_count(checker: "CollisionChecker") -> int:
    """How many set-ups are kept for ``checker``."""
    return len(_KEPT.get(checker, {}))


atexit.register(release_all)

__all__ = ["borrowed_setup", "kept_count", "release_all"]
