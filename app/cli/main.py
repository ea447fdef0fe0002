"""The ``tetherctl`` command: one argparse tree, one sub-command per module of :mod:`app.cli`.

Each command module contributes ``add_parser(subparsers)`` (its parser, its sub-commands if it
has any, and the function that runs it) and ``run(args) -> int``. The modules import only the
standard library at their top and what they run inside ``run``, so building the tree (and
``tetherctl --help``) stays fast.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from app.cli import (
    bench,
    calibrate,
    demo,
    design,
    emulate,
    evaluate,
    mission,
    runs,
    serve,
    simulate,
    users,
)
from app.cli.common import CliParser, UsageError

__all__ = ["UsageError", "build_parser", "main"]

# in the order an operator meets them
COMMANDS = (
    design,
    calibrate,
    demo,
    serve,
    users,
    emulate,
    evaluate,
    runs,
    mission,
    simulate,
    bench,
)


def installed_version() -> str:
    """The installed distribution's version (pyproject.toml), "unknown" when not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tetherctl")
    except PackageNotFoundError:
        return "unknown"


class _Version(argparse.Action):
    """``--version``, looking the version up only when asked (importlib.metadata is slow)."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:
        print(f"tetherctl {installed_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = CliParser(
        prog="tetherctl",
        description="Automatic ROV tether payout with a buoy-ballast V-system.",
    )
    parser.add_argument("--version", action=_Version, help="show the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    except SystemExit as exc:  # --help, or a usage error argparse has printed
        return 0 if exc.code is None else exc.code if isinstance(exc.code, int) else 2
    try:
        return int(args.handler(args))
    except UsageError as exc:
        print(f"tetherctl {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
