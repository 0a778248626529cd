"""Checks of constructor arguments that fail with one sentence naming the argument and the value."""

from __future__ import annotations

import math

import numpy as np


def choice(name: str, value, allowed: tuple[str, ...]) -> None:
    """``ValueError`` unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(repr(a) for a in allowed)}; got {value!r}")


def number(name: str, value, lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> None:
    """``ValueError`` unless ``value`` is a finite real number within [lo, hi] (or (lo, hi])."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value <= hi
    if not ok:
        bound = ""
        if lo is not None:
            bound += f" {'>' if lo_open else '>='} {lo}"
        if hi is not None:
            bound += f"{' and' if lo is not None else ''} <= {hi}"
        raise ValueError(f"{name} must be a finite number{bound}; got {value!r}")


def integer(name: str, value, lo: int) -> None:
    """``ValueError`` unless ``value`` is an integer (not a bool) of at least ``lo``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        kind = "positive" if lo == 1 else "non-negative" if lo == 0 else f">= {lo}"
        raise ValueError(f"{name} must be a {kind} integer, got {value!r}")
