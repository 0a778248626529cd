"""Problem sets at scale: the problems of one spec drawn over worker processes, each with its own
collision checker (``make-problems --processes``).

Problem ``index`` of seed ``seed`` depends on nothing else (``Generator.problem`` seeds its generator
with ``[seed, index]`` and sets its own scene), so the problems, their files and the set's hash are the
same for any number of processes; results come back in index order. Workers are forked where the
platform allows (spawned elsewhere); they ignore Ctrl-C (the command's process stops them) and end at
once on SIGTERM.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from typing import Iterable, Iterator

from planners.problem_sets import Generator, Problem, ProblemSpec

#: Problems per task sent to a worker: large enough that sending them costs little beside drawing
#: them (a problem takes milliseconds: IK and checks), small enough to keep both cores busy to the end.
CHUNK = 16

#: Fewest problems per process worth a worker (fewer are drawn in this process: starting a worker
#: and loading its kernels costs about a second).
PER_PROCESS = 50

_WORKER: dict = {}


def processes_for(count: int, processes: int | None) -> int:
    """How many processes draw ``count`` problems when ``processes`` (default: the machine's cores)
    are offered: at most one per ``PER_PROCESS`` problems, at least one."""
    offered = (os.cpu_count() or 1) if processes is None else processes
    if isinstance(offered, bool) or not isinstance(offered, int) or offered < 1:
        raise ValueError(f"processes must be a positive integer, got {processes!r}")
    return max(1, min(offered, count // PER_PROCESS))


def draw(spec: ProblemSpec, robot, backend: str, seed: int, indices: Iterable[int],
         processes: int = 1) -> Iterator[tuple[int, Problem | str]]:
    """(index, problem or the reason it was skipped) for each of ``indices``, in their order, drawn
    by ``processes`` processes each with its own ``backend`` checker for ``robot``."""
    indices = list(indices)
    if processes <= 1:
        from envs.collision.factory import make_checker

        with make_checker(robot, backend=backend) as checker:
            generator = Generator(spec, robot, checker)
            for index in indices:
                yield index, generator.problem(seed, index)
        return
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    # The workers are forked here: a Ctrl-C that landed during a fork was lost (measured: the run went
    # on to the end), so it waits until they are started, then interrupts as usual.
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if hasattr(signal, "pthread_sigmask") else None
    try:
        pool = multiprocessing.get_context(method).Pool(processes, initializer=_start_worker,
                                                        initargs=(spec, robot, backend))
    finally:
        if blocked is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    chunks = [(seed, indices[k: k + CHUNK]) for k in range(0, len(indices), CHUNK)]
    try:
        for results in pool.imap(_draw_chunk, chunks):
            yield from results
    except BaseException:  # Ctrl-C, SIGTERM (an interrupt in the command) or an error: end the workers now
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()


def _start_worker(spec: ProblemSpec, robot, backend: str) -> None:
    """In each worker: its checker and generator; Ctrl-C ignored (the parent stops the pool), SIGTERM
    ends the worker at once."""
    from envs.collision.factory import make_checker

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda signum, frame: os._exit(128 + signum))
    _WORKER["generator"] = Generator(spec, robot, make_checker(robot, backend=backend))


def _draw_chunk(task: tuple[int, list[int]]) -> list[tuple[int, Problem | str]]:
    seed, indices = task
    generator = _WORKER["generator"]
    return [(index, generator.problem(seed, index)) for index in indices]
