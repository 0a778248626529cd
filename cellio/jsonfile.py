"""Strict JSON out: every non-finite number (NaN, +-inf) is written as ``null``, so that every
parser reads the file (Python's ``json`` would write a bare ``NaN``, which JavaScript's
``JSON.parse`` and strict parsers refuse)."""

from __future__ import annotations

import json
import math

from cellio.atomic import PathLike, atomic_write_text


def json_safe(value: object) -> object:
    """``value`` with every non-finite float replaced by None. Dicts, lists and tuples are walked; numpy
    scalars and arrays (anything with ``tolist``) become Python numbers and lists."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: PathLike, data: object, indent: int = 2) -> str:
    """Write ``data`` as strict JSON (``json_safe``) atomically; returns the path written."""
    return atomic_write_text(path, json.dumps(json_safe(data), indent=indent, allow_nan=False) + "\n")
