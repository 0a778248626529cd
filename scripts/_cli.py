"""Shared bits of the command-line front ends: one-sentence failures and atomic output files."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from typing import NoReturn


def fail(message: str) -> NoReturn:
    """Print one sentence to stderr and exit 1 (a user mistake, not a bug: no traceback)."""
    print(f"error: {message}", file=sys.stderr)
    sys.exit(1)


def write_json(path: str, data: object) -> None:
    """Write JSON atomically (a temporary file in the same folder, then a rename)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=2)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
