"""`tetherctl users add|list|remove|rotate`: the named operators and viewers of a console.

Run on the machine that holds the data directory (on BlueOS: ``docker exec -it tetherctl
tetherctl users add alice``). The secret is printed once, with the login URL; the console
picks changes up at the next request (no restart).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command, print_json

HELP = "named operators and viewers (secrets kept hashed in the data directory)"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "users", HELP)
    sub = parser.add_subparsers(dest="users_command", required=True, metavar="COMMAND")
    for name, text, fn in (
        ("add", "add a person with a role; prints their secret once", _add),
        ("list", "the people and their roles (never a secret)", _list),
        ("remove", "remove a person: their secret stops working at once", _remove),
        ("rotate", "a new secret for a person: the old one stops working at once", _rotate),
    ):
        p = add_command(sub, name, text, fn)
        p.add_argument(
            "--data-dir",
            type=Path,
            default=Path(os.environ.get("TETHER_DATA_DIR", "data")),
            help="the console's data directory (default $TETHER_DATA_DIR, else data/)",
        )
        if name != "list":
            p.add_argument("name", help="the person's name (1-40 letters, digits or ._@-)")
        if name == "add":
            p.add_argument("--role", choices=("operator", "viewer"), default="operator")
        if name == "list":
            p.add_argument("--json", action="store_true", help="print JSON")


def _store(args: argparse.Namespace) -> Any:
    from app.api.users import USERS_FILE, UserStore

    return UserStore(args.data_dir / USERS_FILE)


def _secret(name: str, token: str) -> None:
    port = os.environ.get("TETHER_PORT", "8000")
    print(f"secret of {name} (shown once; keep it like a password):")
    print(f"  {token}")
    print(f"  login: http://HOST:{port}/?token={token}")


def _run(fn: Any) -> int:
    from app.api.users import UserError

    try:
        fn()
    except UserError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"--data-dir: {exc.strerror}: {exc.filename}") from None
    return 0


def _add(args: argparse.Namespace) -> int:
    return _run(lambda: _secret(args.name, _store(args).add(args.name, args.role)))


def _rotate(args: argparse.Namespace) -> int:
    return _run(lambda: _secret(args.name, _store(args).rotate(args.name)))


def _remove(args: argparse.Namespace) -> int:
    def go() -> None:
        _store(args).remove(args.name)
        print(f"removed {args.name}")

    return _run(go)


def _list(args: argparse.Namespace) -> int:
    from app.api.users import listing

    def go() -> None:
        rows = listing(_store(args))
        if args.json:
            print_json(rows)
            return
        for row in rows:
            print(f"{row['name']:<40} {row['role']}")

    return _run(go)
