"""cellplan's temporary files: one folder per process (``cellplan-<pid>-*`` in the system's temporary
directory) for generated URDFs and unit meshes, removed when the process exits."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

_FOLDER: dict[int, str] = {}


def temp_folder() -> str:
    """The process's temporary folder, created on first use and removed at exit (a forked child gets
    its own)."""
    pid = os.getpid()
    folder = _FOLDER.get(pid)
    if folder is None or not os.path.isdir(folder):
        folder = tempfile.mkdtemp(prefix=f"cellplan-{pid}-")
        _FOLDER[pid] = folder
        atexit.register(_remove, pid, folder)
    return folder


def _remove(pid: int, folder: str) -> None:
    if os.getpid() == pid:
        shutil.rmtree(folder, ignore_errors=True)


def remove_temp_folder() -> None:
    """Remove this process's temporary folder now (for a process that ends without running ``atexit``,
    such as a pool worker stopped by SIGTERM)."""
    folder = _FOLDER.pop(os.getpid(), None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
