"""PyBullet, imported once with its start-up banner kept off the terminal (scripts print tables and
CSV on standard output)."""

from __future__ import annotations

import ctypes
import os
import sys


def _import_quietly():
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            import pybullet

            ctypes.CDLL(None).fflush(None)  # the banner may sit in C's stdio buffers until flushed
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
    return pybullet


pybullet = _import_quietly()
