"""`tetherctl serve`: the operator console over a hardware rig described by a config (or --sim).

Hardware rigs are built by ``app.runtime.factory.build_hardware_parts`` (serial feeder
board, ArduSub over MAVLink, flex sensor); when that module is not part of this build, only
``--sim`` is available and the command says so. Tokens come
from the settings (``TETHER_OPERATOR_TOKEN`` / ``TETHER_VIEWER_TOKEN`` or the settings TOML)
and are never printed (the banner says where they come from); unset ones are generated and
printed.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command
from app.cli.demo import add_logging_options, check_port, serve_app, token_sources

HELP = "the operator console over a hardware rig (or --sim)"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "serve", HELP, run)
    parser.add_argument(
        "--hardware",
        "--config",
        dest="config",
        type=Path,
        metavar="CONFIG",
        help="hardware rig configuration (TOML): serial feeder board, ArduSub, flex sensor",
    )
    parser.add_argument("--sim", action="store_true", help="serve the simulated plant instead")
    parser.add_argument("--settings", type=Path, help="console settings TOML (TETHER_* also)")
    parser.add_argument("--host", help="interface (default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="console port (default 8000)")
    parser.add_argument("--viewer-port", type=int, help="internal loopback 3D view port (0: free)")
    parser.add_argument("--no-viewer", action="store_true", help="do not start the 3D view")
    parser.add_argument("--data-dir", type=Path, help="audit log and config directory")
    add_logging_options(parser)


BLUEOS_DATA_DIR = "/usr/blueos/extensions/tetherctl"  # the host side of the extension's /data


def check_data_dir(path: Path) -> None:
    """UsageError naming the fix when this user cannot write the data directory (audit log,
    settings, recordings, caches): Docker creates a bind mount's host directory as root, and a
    console that cannot write its audit log refuses every command."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        uid, gid = os.getuid(), os.getgid()
        try:
            owner = f"owned by uid {path.stat().st_uid}"
        except OSError:
            owner = "cannot be created"
        raise UsageError(
            f"data directory {path} is not writable by uid {uid} ({owner}: {exc.strerror}). "
            f"Fix: on the host, `sudo chown -R {uid}:{gid} DIR` where DIR is the directory "
            f"bound to {path} (the BlueOS extension: {BLUEOS_DATA_DIR}), or set "
            "TETHER_DATA_DIR / --data-dir to a directory this user can write"
        ) from None


FIRST_OPERATOR = "operator"


def first_operator(settings: Any) -> None:
    """On the very first start (no named user yet) make the login ``operator`` and print its
    link once: it survives restarts, unlike the generated shared tokens. Lost: ``tetherctl
    users rotate operator`` on the host prints a new one."""
    from app.api.users import USERS_FILE, UserError, UserStore

    store = UserStore(settings.data_dir / USERS_FILE)
    try:
        if store.users():
            return
        token = store.add(FIRST_OPERATOR, "operator")
    except (OSError, ValueError, UserError) as exc:
        print(f"tetherctl serve: no first operator login ({exc})", flush=True)
        return
    print(
        f"first start: made the operator login {FIRST_OPERATOR!r}, shown this once (it survives "
        f"restarts; a new one: tetherctl users rotate {FIRST_OPERATOR}):\n"
        f"  {settings.console_url(token)}",
        flush=True,
    )


def hardware_available() -> bool:
    return importlib.util.find_spec("hardware.hw_rig") is not None


def run(args: argparse.Namespace) -> int:
    from app.api.settings import SettingsError, load_settings

    if args.sim and args.config is not None:
        raise UsageError("--config: not with --sim")
    unconfigured = False  # the container's rig file is missing: "no hardware configured"
    if not args.sim and args.config is None:  # the container's way: TETHER_PLANT, TETHER_RIG_CONFIG
        plant = os.environ.get("TETHER_PLANT", "")
        if plant == "sim":
            args.sim = True
        elif plant == "hardware" and os.environ.get("TETHER_RIG_CONFIG"):
            args.config = Path(os.environ["TETHER_RIG_CONFIG"])
            unconfigured = not args.config.exists()
        elif plant not in ("", "hardware"):
            raise UsageError(f"TETHER_PLANT: must be 'sim' or 'hardware', got {plant!r}")
    if not args.sim and not unconfigured:
        if args.config is None:
            raise UsageError("--config: a rig configuration is required (or use --sim)")
        if not hardware_available():
            raise UsageError(
                "--config: hardware rigs need hardware/hw_rig.py, which this build does not "
                "have; only --sim is supported"
            )
        if not args.config.is_file():
            raise UsageError(f"--config: {args.config} not found")
        from hardware.config import ConfigError, load_config

        try:
            load_config(args.config)
        except ConfigError as exc:
            raise UsageError(f"--config: {exc}") from None
    overrides: dict[str, Any] = {"plant": "sim" if args.sim else "hardware"}
    if args.config is not None:
        overrides["rig_config"] = args.config
    for name in ("host", "port", "viewer_port", "data_dir"):
        value = getattr(args, name)
        if value is not None:
            overrides[name] = value
    if args.no_viewer:
        overrides["viewer_enabled"] = False
    try:
        loaded = load_settings(args.settings, **overrides)
    except (FileNotFoundError, SettingsError) as exc:
        raise UsageError(f"--settings: {exc}") from None
    settings = loaded.with_tokens()
    check_data_dir(settings.data_dir)
    check_port(settings.host, settings.port, "--port")
    if settings.viewer_enabled and settings.viewer_port != 0:
        check_port("127.0.0.1", settings.viewer_port, "--viewer-port")  # viser: loopback only
    first_operator(settings)
    kind = "simulated plant" if args.sim else f"hardware rig {args.config}"
    if unconfigured:
        from hardware.unconfigured import setup_hint

        kind = f"NO HARDWARE CONFIGURED ({setup_hint(args.config)})"
    return serve_app(
        settings,
        f"serve: {kind}",
        sources=token_sources(loaded, args.settings),
        log_level=args.log_level,
        log_json=args.log_json,
    )
