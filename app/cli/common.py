"""What every ``tetherctl`` command shares: the usage error, the parser class whose errors are
one line, the helper that adds a command's parser to the tree, and ``--json`` printing."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any, NoReturn

Handler = Callable[[argparse.Namespace], int]


class UsageError(Exception):
    """A bad command-line value: printed as one line, exit code 2."""


class CliParser(argparse.ArgumentParser):
    """argparse's own errors (unknown option, missing value, ``--cs -1e-3`` read as an option)
    as one line on stderr, exit code 2, like :class:`UsageError`."""

    def error(self, message: str) -> NoReturn:
        hint = ""
        if "expected one argument" in message:
            hint = " (write a negative or scientific value as --flag=-1e-3)"
        sys.stderr.write(f"{self.prog}: error: {message}{hint}\n")
        raise SystemExit(2)


def add_command(
    subparsers: Any, name: str, help_text: str, handler: Handler | None = None
) -> argparse.ArgumentParser:
    """Add the parser of command ``name`` (its help is also its description); ``handler`` runs
    it (a parser without one has sub-commands that set theirs)."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        name, help=help_text, description=help_text
    )
    if handler is not None:
        parser.set_defaults(handler=handler)
    return parser


def print_json(value: Any, indent: int | None = 2) -> None:
    """``--json``: one JSON document on stdout (NaN and inf as null)."""
    from app.jsonable import to_jsonable

    print(json.dumps(to_jsonable(value), indent=indent, allow_nan=False))
