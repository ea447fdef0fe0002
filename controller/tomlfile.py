"""TOML documents from untrusted bytes: one clear sentence for any bad file, never a traceback.

Pure (the callers read the file): ``parse_toml(data, source)`` decodes UTF-8, parses with
:mod:`tomllib` and bounds the size and the nesting depth, so a rig file, a scenario, a
calibration or a settings file that is not UTF-8, not TOML, huge, nested thousands deep or
holding an integer of thousands of digits raises :class:`TomlFileError` whose message is one
line naming the file and the problem.
"""

from __future__ import annotations

import re
import sys
import tomllib
from typing import Any

MAX_TOML_BYTES = 1 << 20  # 1 MiB: every file tetherctl reads is a few kB
MAX_TOML_DEPTH = 16  # tables and arrays within each other


class TomlFileError(ValueError):
    """A TOML file that cannot be used; ``str(exc)`` is one line naming the file."""


def _depth(value: Any) -> int:
    """Nesting depth of tables/arrays (iterative: safe on any input)."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, dict):
            children: list[Any] = list(item.values())
        elif isinstance(item, list):
            children = item
        else:
            continue
        deepest = max(deepest, level + 1)
        stack.extend((child, level + 1) for child in children)
    return deepest


def _too_long(text: str) -> str:
    """The first integer longer than Python converts, and its line ("" if none is)."""
    limit = sys.get_int_max_str_digits()
    match = re.search(f"[0-9][0-9_]{{{limit},}}", text)
    if match is None:
        return ""
    line = text.count("\n", 0, match.start()) + 1
    digits = len(match.group().replace("_", ""))
    return f"an integer of {digits} digits on line {line} (at most {limit})"


def parse_toml(
    data: bytes,
    source: str,
    *,
    max_bytes: int = MAX_TOML_BYTES,
    max_depth: int = MAX_TOML_DEPTH,
) -> dict[str, Any]:
    """The document in ``data`` (the bytes of the file named ``source``) as a dict."""
    if len(data) > max_bytes:
        raise TomlFileError(f"{source}: {len(data)} bytes, more than the {max_bytes} allowed")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TomlFileError(
            f"{source}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = " ".join(str(exc).split())
        raise TomlFileError(f"{source}: not valid TOML: {message}") from None
    except RecursionError:
        raise TomlFileError(f"{source}: nested too deeply (limit {max_depth})") from None
    except ValueError as exc:  # not tomllib's own: Python's limit on an integer's digits
        problem = _too_long(text) or " ".join(str(exc).split())
        raise TomlFileError(f"{source}: not valid TOML: {problem}") from None
    depth = _depth(doc)
    if depth > max_depth:
        raise TomlFileError(f"{source}: nested {depth} deep (limit {max_depth})")
    return doc
