"""`tetherctl demo`: the simulated plant, the control loop and the operator console in one command.

Generates an operator token and a viewer token, starts ONE uvicorn worker serving the console
(and the viser 3D view, proxied under /viewer/) and prints the login URLs once the console
answers, as Jupyter does. A token set by the environment (``TETHER_OPERATOR_TOKEN`` /
``TETHER_VIEWER_TOKEN``) or a settings file is never printed: its URL comes without it, with
where the token comes from (issue 10). Ctrl-C stops everything and leaves the feeder in hold.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import socket
import sys
from pathlib import Path
from typing import Any
from urllib.parse import urljoin

from app.cli.common import UsageError, add_command

HELP = "simulated plant, control loop and operator console in one command"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "demo", HELP, run)
    parser.add_argument("--host", default="127.0.0.1", help="interface (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8000, help="console port (default 8000)")
    parser.add_argument(
        "--viewer-port", type=int, default=0, help="internal loopback port of the 3D view (0: free)"
    )
    parser.add_argument("--no-viewer", action="store_true", help="do not start the 3D view")
    parser.add_argument(
        "--data-dir", type=Path, default=Path("data"), help="audit log and config (default data/)"
    )
    parser.add_argument("--loop-hz", type=float, default=25.0, help="control loop rate (25 Hz)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated plant")
    parser.add_argument(
        "--usv", action="store_true", help="the feeder rides a simulated USV (usv_follow)"
    )
    add_logging_options(parser)


def add_logging_options(parser: argparse.ArgumentParser) -> None:
    """--log-level / --log-json (default: $TETHER_LOG_LEVEL, else info)."""
    from app.logsetup import LEVELS

    parser.add_argument(
        "--log-level",
        choices=LEVELS,
        default=os.environ.get("TETHER_LOG_LEVEL", "info").lower(),
        help="log level (default info, or $TETHER_LOG_LEVEL)",
    )
    parser.add_argument(
        "--log-json", action="store_true", help="log JSON lines instead of text lines"
    )


def check_port(host: str, port: int, flag: str) -> None:
    """UsageError when ``port`` cannot be bound (taken or invalid)."""
    if not 1 <= port <= 65535:
        raise UsageError(f"{flag}: {port} is not a TCP port (1-65535)")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise UsageError(f"{flag}: port {port} on {host} is already in use") from None
            raise UsageError(f"{flag}: cannot bind {host}:{port}: {exc.strerror}") from None


TOKEN_FIELDS = ("operator_token", "viewer_token")
TokenSources = dict[str, str | None]


def build_settings(args: argparse.Namespace, **extra: Any) -> tuple[Any, TokenSources]:
    """The demo's settings with both tokens set, and where each token came from."""
    from pydantic import ValidationError

    from app.api.settings import Settings

    try:
        settings = Settings(
            host=args.host,
            port=args.port,
            viewer_port=args.viewer_port,
            viewer_enabled=not args.no_viewer,
            data_dir=args.data_dir,
            loop_hz=args.loop_hz,
            sim_seed=args.seed,
            sim_usv=args.usv,
            **extra,
        )
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err["loc"][0]).replace("_", "-") if err["loc"] else "settings"
        raise UsageError(f"--{field}: {err['msg']}") from None
    return settings.with_tokens(), token_sources(settings, None)


def token_sources(settings: Any, settings_file: Path | None) -> TokenSources:
    """Where each role's token comes from, for settings *before* ``with_tokens()``: the
    environment variable, the settings file, or None when unset (this process generates it:
    the only token the banner may print)."""
    env = {name.upper() for name in os.environ}  # pydantic-settings ignores the case
    out: TokenSources = {}
    for field in TOKEN_FIELDS:
        variable = f"TETHER_{field.upper()}"
        if getattr(settings, field) is None:
            out[field] = None
        elif variable in env:
            out[field] = f"${variable}"
        elif settings_file is not None:
            out[field] = f"the settings file {settings_file}"
        else:
            out[field] = "the settings"
    return out


def _login(settings: Any, field: str, sources: TokenSources) -> str:
    source = sources.get(field)
    if source is None:  # generated by this process: print it, once
        return str(settings.console_url(getattr(settings, field).get_secret_value()))
    return f"{settings.console_url()}  (token from {source}, not shown)"


def banner(settings: Any, title: str, sources: TokenSources | None = None) -> str:
    """The start-up lines; ``sources`` from :func:`token_sources` (None: both generated)."""
    src = sources if sources is not None else dict.fromkeys(TOKEN_FIELDS)
    lines = [
        f"tetherctl {title}",
        f"  Console (operator): {_login(settings, 'operator_token', src)}",
        f"  Console (viewer):   {_login(settings, 'viewer_token', src)}",
    ]
    if settings.viewer_enabled:  # proxied by the console, opened from its page (same tokens)
        view = urljoin(settings.console_url(), settings.resolved_viewer_url())
        lines.append(f"  3D view:            {view} (in the console page)")
    lines += [
        f"  API docs:           {settings.console_url()}docs",
        f"  Audit log:          {settings.data_dir / 'audit.jsonl'}",
        "Open the operator URL in a browser. Ctrl-C stops (feeder to hold).",
    ]
    return "\n".join(lines)


def serve_app(
    settings: Any,
    title: str,
    runtime_factory: Any = None,
    sources: TokenSources | None = None,
    log_level: str = "info",
    log_json: bool = False,
) -> int:
    """Run the console with one uvicorn worker; print the URLs once it is up (``sources``:
    where the tokens come from, see :func:`banner`). Logging: :mod:`app.logsetup`."""
    import asyncio

    if settings.loop_isolation == "process" and runtime_factory is None:
        from app.runtime import forkserver

        forkserver.start()  # its imports overlap the web side's below (app/runtime/forkserver.py)

    import uvicorn

    from app.api.main import create_app
    from app.logsetup import configure_logging

    configure_logging(log_level, log_json)
    app = create_app(settings, runtime_factory)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        workers=1,
        log_config=None,  # app.logsetup's configuration, uvicorn's loggers included
        log_level=log_level,
        access_log=True,  # through the handler that redacts ?token= and ?ticket=
        lifespan="on",
        ws_ping_interval=None,
        ws_per_message_deflate=False,
    )
    server = uvicorn.Server(config)

    async def main() -> None:
        task = asyncio.create_task(server.serve())
        while not server.started and not task.done():
            await asyncio.sleep(0.02)
        if server.started:
            print(banner(settings, title, sources), flush=True)
        await task

    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(main())
    return 0 if server.started else 1


def run(args: argparse.Namespace) -> int:
    check_port(args.host, args.port, "--port")
    if not args.no_viewer and args.viewer_port != 0:
        if args.viewer_port == args.port:
            raise UsageError("--viewer-port: must differ from --port")
        check_port("127.0.0.1", args.viewer_port, "--viewer-port")  # viser binds loopback only
    if not (args.loop_hz == args.loop_hz and 1.0 <= args.loop_hz <= 200.0):
        raise UsageError("--loop-hz: must be within 1 .. 200")
    settings, sources = build_settings(args, plant="sim")
    print("starting the simulated plant, the control loop and the console ...", file=sys.stderr)
    return serve_app(
        settings,
        "demo: simulated plant, control loop and console",
        sources=sources,
        log_level=args.log_level,
        log_json=args.log_json,
    )
