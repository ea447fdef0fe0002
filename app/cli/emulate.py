"""`tetherctl emulate`: device emulators on real links (a pty feeder board, a fake ArduSub, a
fake ArduRover boat).

    tetherctl emulate feeder --pty [--link /tmp/ttyFEEDER]
    tetherctl emulate rov --mavlink udpout:127.0.0.1:14550 [--trajectory linear]
    tetherctl emulate rig --pty --link /tmp/ttyFEEDER --mavlink udpout:127.0.0.1:14550
    tetherctl emulate usv --mavlink udpout:127.0.0.1:14551 [--usv-system-id 2]

``feeder`` and ``rov`` alone run their own small models (motor + encoder; kinematic ROV);
``rig`` runs both on one simulated plant when hardware.sim is available, so the flex sensor
sees the cable the feeder pays out. ``usv`` runs the fake boat (hardware.emulators.fake_ardurover)
on its own link. Runs until Ctrl-C (or ``--duration``).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command

HELP = "device emulators on real links: pty board, fake ArduSub, fake ArduRover boat"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "emulate", HELP, run)
    parser.add_argument("device", choices=("feeder", "rov", "rig", "usv"), help="what to emulate")
    parser.add_argument("--pty", action="store_true", help="feeder board on a pseudo-terminal")
    parser.add_argument("--link", type=Path, help="stable symlink to the pty (like udev by-id)")
    parser.add_argument("--mavlink", help="fake vehicle's MAVLink URL (udpout:HOST:PORT, ...)")
    parser.add_argument("--trajectory", default=None, help="ROV schedule (linear, s_curve, ...)")
    parser.add_argument("--watchdog-ms", type=int, default=250, help="board watchdog (ms)")
    parser.add_argument("--rate-hz", type=int, default=50, help="board report rate (Hz)")
    parser.add_argument("--seed", type=int, default=0, help="plant seed (rig)")
    parser.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    parser.add_argument(
        "--start-on-signal",
        action="store_true",
        help="start --trajectory at SIGUSR1 instead of at once (tests, demos)",
    )
    parser.add_argument("--truth-csv", type=Path, help="log the plant's true gap (rig only)")
    parser.add_argument("--vehicle-rate-hz", type=float, default=25.0, help="MAVLink stream rate")
    parser.add_argument("--usv-system-id", type=int, default=2, help="the fake boat's system id")
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="FAULT",
        help="feeder board fault (issue 20, repeatable): reverse-encoder, motor-backwards, "
        "reset:S (at S s the board is off 8 s, then boots with its count at 0), "
        "jump:S (at S s the count jumps by 1e9 ticks and stays)",
    )


def _check(args: argparse.Namespace) -> None:
    from hardware import framing

    lo, hi = framing.WATCHDOG_MS_RANGE
    if not lo <= args.watchdog_ms <= hi:
        raise UsageError(f"--watchdog-ms: must be in {lo}..{hi}, got {args.watchdog_ms}")
    lo, hi = framing.RATE_HZ_RANGE
    if not lo <= args.rate_hz <= hi:
        raise UsageError(f"--rate-hz: must be in {lo}..{hi}, got {args.rate_hz}")
    if args.device in ("feeder", "rig") and not args.pty:
        raise UsageError("--pty: the feeder board emulator needs --pty")
    if args.device in ("rov", "rig", "usv"):
        if not args.mavlink:
            raise UsageError("--mavlink: a URL is required, e.g. udpout:127.0.0.1:14550")
        from hardware.ardusub import validate_url

        try:
            validate_url(args.mavlink)
        except ValueError as exc:
            raise UsageError(f"--mavlink: {exc}") from None
    if not 1.0 <= args.vehicle_rate_hz <= 100.0:
        raise UsageError(f"--vehicle-rate-hz: must be in 1..100, got {args.vehicle_rate_hz}")
    if args.start_on_signal and args.trajectory is None:
        raise UsageError("--start-on-signal: needs --trajectory")
    if args.truth_csv is not None and args.device != "rig":
        raise UsageError("--truth-csv: only with `emulate rig` (the simulated plant)")
    if args.device == "usv" and not 1 <= args.usv_system_id <= 254:
        raise UsageError(f"--usv-system-id: must be in 1..254, got {args.usv_system_id}")
    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration: must be > 0, got {args.duration}")
    if args.fault and args.device not in ("feeder", "rig"):
        raise UsageError("--fault: only for the feeder board (emulate feeder or rig)")
    for fault in args.fault:
        _fault(fault)
    if args.trajectory is not None:
        from controller.trajectories import TRAJECTORIES

        if args.trajectory not in TRAJECTORIES:
            names = ", ".join(sorted(TRAJECTORIES))
            raise UsageError(f"--trajectory: unknown {args.trajectory!r} (known: {names})")


FAULT_HELP = "reverse-encoder, motor-backwards, reset:SECONDS or jump:SECONDS"


def _fault(text: str) -> tuple[str, float]:
    """``--fault`` parsed: (kind, at seconds) or a UsageError naming it."""
    kind, _, at = text.partition(":")
    if kind in ("reverse-encoder", "motor-backwards") and not at:
        return kind, 0.0
    if kind in ("reset", "jump") and at:
        try:
            seconds = float(at)
        except ValueError:
            seconds = math.nan
        if math.isfinite(seconds) and 0.0 <= seconds <= 86400.0:
            return kind, seconds
    raise UsageError(f"--fault: {text!r} is not one of {FAULT_HELP} (0..86400 s)")


def _arm_faults(board: Any, faults: list[str], stop: threading.Event) -> None:
    """Apply the ``--fault`` options to the emulated board (timed ones on timer threads)."""
    for text in faults:
        kind, at = _fault(text)
        if kind == "reverse-encoder":
            board.reverse_encoder = True
        elif kind == "motor-backwards":
            board.motor_backwards = True
        else:
            act = (
                (lambda: board.reboot(offline_s=8.0))
                if kind == "reset"
                else (lambda: board.inject_absurd("encoder_jump"))
            )
            timer = threading.Timer(at, lambda act=act: None if stop.is_set() else act())
            timer.daemon = True
            timer.start()


def _schedule(name: str | None) -> Any:
    if name is None:
        return None
    from controller.trajectories import TRAJECTORIES

    return TRAJECTORIES[name].command_at


def _wait(stop: threading.Event, duration: float | None) -> None:
    deadline = None if duration is None else time.monotonic() + duration
    while not stop.is_set():
        if deadline is not None and time.monotonic() >= deadline:
            break
        stop.wait(0.2)


def _run_usv(args: argparse.Namespace, stop: threading.Event) -> int:
    from hardware.emulators.fake_ardurover import FakeArduRover

    boat = FakeArduRover(args.mavlink, system_id=args.usv_system_id).start()
    try:
        lat, lon = boat.home
        print(
            f"fake ArduRover boat (system {args.usv_system_id}, GUIDED) on {args.mavlink}",
            flush=True,
        )
        print(f"home {lat:.7f},{lon:.7f}; Ctrl-C to stop", flush=True)
        _wait(stop, args.duration)
    finally:
        boat.stop()
    print("emulators stopped", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    _check(args)
    from hardware.emulators.world import build_emulators

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if args.device == "usv":
        return _run_usv(args, stop)
    schedule = _schedule(args.trajectory)
    emus = build_emulators(
        feeder=args.device in ("feeder", "rig"),
        rov_url=args.mavlink if args.device in ("rov", "rig") else None,
        link=args.link,
        watchdog_ms=args.watchdog_ms,
        rate_hz=args.rate_hz,
        schedule=None if args.start_on_signal else schedule,
        use_plant=args.device == "rig",
        seed=args.seed,
        vehicle_rate_hz=args.vehicle_rate_hz,
        truth_csv=args.truth_csv,
    )
    if args.start_on_signal:

        def start_trajectory(*_: Any) -> None:
            if emus.world is not None:
                emus.world.start_schedule(schedule)
            elif emus.vehicle is not None and hasattr(emus.vehicle.backend, "start_schedule"):
                emus.vehicle.backend.start_schedule(schedule)  # the kinematic ROV

        signal.signal(signal.SIGUSR1, start_trajectory)
    emus.start()
    if emus.board is not None:
        _arm_faults(emus.board, args.fault, stop)
    try:
        if emus.pty is not None:
            print(f"feeder board on {emus.pty.path}", flush=True)
            if emus.pty.link is not None:
                print(f"  (pty device {emus.pty.device})", flush=True)
        if args.mavlink and args.device in ("rov", "rig"):
            print(f"fake ArduSub (system 1) on {args.mavlink}", flush=True)
        print(f"backed by {emus.backing}; Ctrl-C to stop", flush=True)
        if emus.world is not None:
            sc = emus.world.plant.scenario
            print(
                f"plant: deployed_length_m={sc.deployed_length_m} "
                f"wheel_radius_m={sc.feeder.wheel_radius_m} "
                f"ticks_per_rev={sc.feeder.ticks_per_rev} "
                f"max_line_speed_m_s={sc.feeder.max_line_speed_m_s}",
                flush=True,
            )
        _wait(stop, args.duration)
    finally:
        emus.stop()
    print("emulators stopped", file=sys.stderr)
    return 0
