"""Ctrl-C during an OMPL solve, without raising inside OMPL.

Python's default SIGINT handler raises ``KeyboardInterrupt`` in whatever Python code runs next on the
main thread; during ``SimpleSetup.solve`` that is a validity-check callback called from C++. The
exception then unwinds the planner's C++ frames: harmless for single-threaded planners, fatal for
PRM and PRMstar, whose ``solve`` grows the roadmap on the calling thread while a ``std::thread``
checks for solutions; unwinding past that joinable thread calls ``std::terminate`` (SIGABRT, "terminate
called without an active exception"; hostile report C2). ``stop_on_interrupt(ptc)`` instead makes
SIGINT end the solve through its termination condition (``ptc.terminate()``, which the planner polls)
and raises ``KeyboardInterrupt`` once ``solve`` has returned.
"""

from __future__ import annotations

import contextlib
import signal
import threading


@contextlib.contextmanager
def stop_on_interrupt(ptc):
    """Within the block, SIGINT calls ``ptc.terminate()`` (an OMPL ``PlannerTerminationCondition``)
    instead of raising; after the block, ``KeyboardInterrupt`` is raised if one came. Only on the
    main thread and while SIGINT has Python's default handler (anything else is left as it is)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    interrupted = []

    def stop(signum, frame) -> None:
        interrupted.append(signum)
        ptc.terminate()

    previous = signal.signal(signal.SIGINT, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if interrupted:
        raise KeyboardInterrupt
