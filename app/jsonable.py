"""One conversion to JSON-safe values for everything the edges write (API frames, audit log,
recordings, reports): dataclasses, enums, tuples, paths and numpy values; a non-finite float
becomes ``None`` (JSON has no NaN, and a NaN must never pass for a number)."""

from __future__ import annotations

import dataclasses
import enum
import math
from pathlib import Path
from typing import Any


def to_jsonable(value: Any, tag: str | None = None) -> Any:
    """``value`` as plain JSON types. A dataclass becomes a dict of its fields; with ``tag``
    the dict also names its class under that key (unless a field already has that name)."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, enum.Enum):
        return to_jsonable(value.value, tag)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {f.name: to_jsonable(getattr(value, f.name), tag) for f in dataclasses.fields(value)}
        if tag is not None:
            out.setdefault(tag, type(value).__name__)
        return out
    if isinstance(value, dict):
        return {str(k): to_jsonable(v, tag) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [to_jsonable(v, tag) for v in value]
    if isinstance(value, Path):
        return str(value)
    tolist = getattr(value, "tolist", None)
    if callable(tolist):  # numpy scalars and arrays
        return to_jsonable(tolist(), tag)
    return repr(value)
