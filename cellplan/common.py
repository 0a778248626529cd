"""The one home of the helpers that every ``cellplan`` command shares: one-sentence failures
(``UserError``, ``fail``), an argparse that exits 1 on a usage mistake, output paths checked before
the work, JSON without bare NaN, and a progress line on stderr.

Exit statuses, the same in every command: 0 done, 1 a user mistake (one sentence on stderr, no
traceback, nothing written), 130 interrupted by Ctrl-C, 143 stopped by SIGTERM (one line each; see
``cellplan.cli``).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import threading
import time
from typing import NoReturn

import cellio


class UserError(Exception):
    """A mistake in the command line or its files: printed as one line, exit 1."""


class Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr and exit status 1 (as every other user
    mistake), not argparse's 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(1, f"{self.prog}: error: {message} (see --help)\n")


def prog() -> str:
    """The name the running command goes by in its messages: ``plan.py`` when started as
    ``scripts/plan.py``, ``cellplan plan`` when started as ``cellplan plan`` (``cellplan.cli`` sets it)."""
    return os.path.basename(sys.argv[0]) or "cellplan"


def one_line(exc: BaseException | str) -> str:
    """The message of ``exc`` on one line (whitespace runs, newlines included, become one space)."""
    text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def fail(message: str) -> NoReturn:
    """Print one sentence to stderr and exit 1 (a user mistake, not a bug: no traceback)."""
    print(f"error: {one_line(message)}", file=sys.stderr)
    sys.exit(1)


# ------------------------------------------------------------------------------- output paths
def check_out_file(path: str, option: str, example: str = "validPath.csv") -> None:
    """``UserError`` unless ``path`` can become an output file: not an existing folder, in a folder
    that exists and that this user may write in. Checked before any work, so that a mistake costs
    nothing and writes nothing."""
    if os.path.isdir(path):
        raise UserError(f"{option} {path} is a folder; name a file in it, e.g. {os.path.join(path, example)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UserError(f"{option} {path}: the folder {folder} does not exist")
    _check_writable(folder, option, path)


def _check_writable(folder: str, option: str, path: str) -> None:
    """``UserError`` unless a file can be made in ``folder`` (tried: a hidden probe file is created and
    removed at once, so read-only mounts, permissions and full quotas all count)."""
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(prefix=".cellplan-probe-", dir=folder)
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot write in the folder {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def check_out_dir(path: str, option: str) -> None:
    """``UserError`` unless ``path`` can be an output folder: an existing writable folder, or a missing
    one whose nearest existing parent is a writable folder (the command creates it); nothing is left."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise UserError(f"{option} {path} is a file, not a folder")
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise UserError(f"{option} {path}: {probe} is a file, not a folder")
    _check_writable(probe, option, path)


def check_out_json(path: str, option: str) -> None:
    """``UserError`` unless ``path`` can become a JSON output: not a folder, in a folder that exists and
    can be written in, or that can be made (``write_json`` creates it)."""
    if os.path.isdir(path):
        raise UserError(f"{option} {path} is a folder; name a file in it, e.g. {os.path.join(path, 'out.json')}")
    check_out_dir(os.path.dirname(os.path.abspath(path)), option)


def out_json_or_fail(path: str, option: str) -> None:
    """``check_out_json`` for the commands that report with ``fail``."""
    try:
        check_out_json(path, option)
    except UserError as exc:
        fail(str(exc))


def out_file_or_fail(path: str, option: str, example: str) -> None:
    """``check_out_file`` for the commands that report with ``fail``."""
    try:
        check_out_file(path, option, example)
    except UserError as exc:
        fail(str(exc))


def out_dir_or_fail(path: str, option: str) -> None:
    """``check_out_dir`` for the commands that report with ``fail``."""
    try:
        check_out_dir(path, option)
    except UserError as exc:
        fail(str(exc))


# ------------------------------------------------------------------------------------- JSON
def write_json(path: str, data: object) -> None:
    """Write ``data`` as strict JSON (non-finite numbers as ``null``, ``cellio.write_json``) atomically,
    creating the folder if missing."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    cellio.write_json(path, data)


# ---------------------------------------------------------------------------------- sizes
#: The largest counts a command accepts (grid points, path states, samples per scene): far above any
#: use in this project, far below what would exhaust a machine's memory.
MAX_COUNT = 100_000


def check_range(value: float, option: str, low: float, high: float, unit: str = "") -> None:
    """``UserError`` unless ``low <= value <= high`` (finite): bounds what a user can ask for (grid
    points, states, steps, scales) before anything is allocated, so that a typo is one sentence, not an
    exhausted machine."""
    if not (math.isfinite(value) and low <= value <= high):
        raise UserError(f"{option} must be between {low:g} and {high:g}{unit}, got {value:g}")


# ------------------------------------------------------------------------------- progress
@contextlib.contextmanager
def progress_line(label: str, seconds: float | None, enabled: bool = True, every: float = 0.5):
    """While the block runs, a progress line on stderr: a bar of the ``seconds`` a planner may use, or,
    with ``seconds=None``, the seconds spent so far (a thread updates it every ``every`` s; OMPL's solve
    and the retiming let Python threads run)."""
    if not enabled:
        yield
        return
    from tqdm import tqdm

    done, started = threading.Event(), time.monotonic()
    if seconds is None:
        bar = tqdm(total=None, desc=label, unit="s", file=sys.stderr, bar_format="{desc} ... {n:.1f} s")
    else:
        bar = tqdm(total=round(seconds, 1), desc=label, unit="s", file=sys.stderr,
                   bar_format="{desc}: {bar} {n:.1f}/{total:.1f} s")

    def elapsed() -> float:
        spent = time.monotonic() - started
        return round(spent if seconds is None else min(spent, seconds), 1)

    def tick():
        while not done.wait(every):
            bar.n = elapsed()
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    try:
        thread.start()
        yield
    finally:
        done.set()
        if thread.is_alive():
            thread.join()
        bar.n = elapsed()
        bar.close()


# ------------------------------------------------------------------------ labelling of problem sets
def add_labelling_arguments(parser) -> None:
    """--label-planner, --label-time, --label-seeds: how blocked training problems are labelled
    (``learning.problem_set_learning.Labelling``)."""
    parser.add_argument("--label-planner", default="RRTConnect", metavar="PLANNER",
                        help="planner that labels the blocked training problems (RRTConnect, BITstar, ...; default RRTConnect)")
    parser.add_argument("--label-time", type=float, default=2.0, metavar="S", help="seconds per labelling run (default 2)")
    parser.add_argument("--label-seeds", type=int, default=1, metavar="K",
                        help="labelling runs per problem, seeds 0..K-1, until one solves it (default 1)")


def labelling_or_fail(args):
    """The ``Labelling`` of --label-planner/--label-time/--label-seeds, or one sentence and exit 1."""
    from learning.problems import Labelling
    from planners import PLANNERS

    if args.label_planner not in PLANNERS:
        fail(f"--label-planner {args.label_planner!r} is not a planner; choose one of {', '.join(PLANNERS)}")
    try:
        return Labelling(args.label_planner, args.label_time, args.label_seeds)
    except ValueError as exc:
        fail(f"--label-time/--label-seeds: {exc}")


# ------------------------------------------------------------------------------- timed comparisons
def one_blas_thread() -> int:
    """Limit the OpenBLAS libraries of numpy and scipy to one thread in this process (returns how many
    were set). For the commands that time methods one after another on a shared machine: OpenBLAS's
    idle threads keep spinning after a call, taking the core from whatever runs next, so a method
    timed after a numpy-heavy one (a CVAE's scene code, say) was slowed by the one before it (on a
    2-core machine: 2-4x for the lazy roadmap after CVAE-PRM). numpy is loaded before any command
    runs, so the environment variable would come too late; this calls OpenBLAS's own setter."""
    import ctypes
    import glob

    import numpy

    site = os.path.dirname(os.path.dirname(numpy.__file__))
    done = 0
    for path in glob.glob(os.path.join(site, "numpy.libs", "*openblas*")) + glob.glob(os.path.join(site, "scipy.libs", "*openblas*")):
        library = ctypes.CDLL(path)
        for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads"):
            setter = getattr(library, name, None)
            if setter is not None:
                setter(1)
                done += 1
                break
    return done
