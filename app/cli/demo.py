"""`tetherctl demo`: the simulated plant, the control loop and the operator console in one command.

Generates an operator token and a viewer token, starts ONE uvicorn worker serving the console
(and the viser 3D view, proxied under /viewer/) and prints the login URLs once the console
answers, as Jupyter does. Ctrl-C stops everything and leaves the feeder in hold.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import errno
import socket
import sys
from pathlib import Path
from typing import Any
from urllib.parse import urljoin

from app.cli.main import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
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


def build_settings(args: argparse.Namespace, **extra: Any) -> Any:
    from pydantic import ValidationError

    from app.api.settings import Settings

    try:
        return Settings(
            host=args.host,
            port=args.port,
            viewer_port=args.viewer_port,
            viewer_enabled=not args.no_viewer,
            data_dir=args.data_dir,
            loop_hz=args.loop_hz,
            sim_seed=args.seed,
            **extra,
        ).with_tokens()
    except ValidationError as exc:
        err = exc.errors()[0]
        field = str(err["loc"][0]).replace("_", "-") if err["loc"] else "settings"
        raise UsageError(f"--{field}: {err['msg']}") from None


def banner(settings: Any, title: str) -> str:
    op = settings.operator_token.get_secret_value()
    vw = settings.viewer_token.get_secret_value()
    lines = [
        f"tetherctl {title}",
        f"  Console (operator): {settings.console_url(op)}",
        f"  Console (viewer):   {settings.console_url(vw)}",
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


def serve_app(settings: Any, title: str, runtime_factory: Any = None) -> int:
    """Run the console with one uvicorn worker; print the URLs once it is up."""
    import uvicorn

    from app.api.main import create_app

    app = create_app(settings, runtime_factory)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        workers=1,
        log_level="warning",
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
            print(banner(settings, title), flush=True)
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
    settings = build_settings(args, plant="sim")
    print("starting the simulated plant, the control loop and the console ...", file=sys.stderr)
    return serve_app(settings, "demo: simulated plant, control loop and console")
