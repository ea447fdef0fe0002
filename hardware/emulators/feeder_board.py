"""Feeder-board emulator: the docs/feeder-protocol.md firmware (watchdog included) on a pty.

The emulator speaks the same protocol as hardware/firmware/feeder_board/feeder_board.ino over
the master side of a pseudo-terminal (``os.openpty``); the driver opens the slave side with
pyserial exactly as it would open ``/dev/ttyACM0``. Behind the protocol sits a motor backend:
the simulated plant's feeder (:class:`PlantFeederBackend`, the world thread steps the plant) or
a small motor + encoder model of its own (:class:`SimpleFeederMotor`).

Test hooks reproduce the faults of issue 5: silence, garbage / corrupted frames, encoder stall,
fault bits, and the port vanishing (:meth:`PtyPort.vanish` / ``reappear``); those of issue 10:
a configuration ack that differs from the request (``config_ack_override``) or never comes
(``answer_config``), and CRC-valid but absurd feedback (:meth:`~FeederBoardEmulator.inject_absurd`,
``feedback_override``, also outside the protocol's ranges); and those of issue 20: a board
reset after an outage with its count back at 0 (:meth:`~FeederBoardEmulator.reboot`), a
reversed encoder (``reverse_encoder``), a motor wired backwards (``motor_backwards``), an
encoder jump (``inject_absurd("encoder_jump")``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import math
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from controller.params import FeederParams
from controller.signals import FeederCommand, FeederFault, FeederFeedback
from hardware import framing
from hardware.emulators.worker import Worker
from hardware.framing import (
    BootFrame,
    CommandFrame,
    ConfigAckFrame,
    ConfigFrame,
    FeedbackFrame,
    FrameDecoder,
    PingFrame,
    PongFrame,
)

FIRMWARE_ID = "tc-emu-1.1"


class FeederBackend(Protocol):
    """What is behind the board: a motor that takes commands and reports its state."""

    def set_command(self, command: FeederCommand) -> None: ...

    def feedback(self) -> FeederFeedback: ...

    def advance(self, dt_s: float) -> None:
        """Step the motor by ``dt_s`` (no-op when a world thread steps it)."""
        ...


class SimpleFeederMotor:
    """First-order motor + wheel + encoder (time constant ``tau_s``), payout positive.

    Line speed tends to ``pwm * max_line_speed`` when driven, to 0 quickly when braked and
    slowly when disabled (free-wheeling); ticks integrate the wheel angle (eq. of Figure 14:
    length = ticks * 2 pi R / N).
    """

    def __init__(self, params: FeederParams | None = None, tau_s: float = 0.08) -> None:
        self.params = params or FeederParams()
        self.tau_s = tau_s
        self.t_s = 0.0
        self._command = FeederCommand.hold()
        self._speed_m_s = 0.0
        self._length_m = 0.0
        self._seq = 0

    def set_command(self, command: FeederCommand) -> None:
        self._command = command

    def advance(self, dt_s: float) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            return
        cmd = self._command
        if cmd.brake:
            target, tau = 0.0, 0.02
        elif not cmd.enable:
            target, tau = 0.0, 1.0
        else:
            target, tau = cmd.pwm * self.params.max_line_speed_m_s, self.tau_s
        self._speed_m_s += (target - self._speed_m_s) * (1.0 - math.exp(-dt_s / tau))
        self._length_m += self._speed_m_s * dt_s
        self.t_s += dt_s

    def feedback(self) -> FeederFeedback:
        self._seq += 1
        cmd = self._command
        pwm = 0.0 if (cmd.brake or not cmd.enable) else cmd.pwm
        return FeederFeedback(
            t_s=self.t_s,
            seq=self._seq,
            encoder_ticks=round(self._length_m / self.params.metres_per_tick),
            wheel_speed_rad_s=self._speed_m_s / self.params.wheel_radius_m,
            pwm_applied=pwm,
            motor_current_a=0.2 + 2.5 * abs(pwm),
            supply_voltage_v=12.0,
            faults=FeederFault.NONE,
            brake_engaged=cmd.brake,
        )


class PlantFeederBackend:
    """The simulated plant's feeder motor behind the board; the plant is stepped elsewhere
    (the emulated world's thread) under ``lock``."""

    def __init__(self, feeder: object, lock: threading.Lock) -> None:
        self._feeder = feeder
        self._lock = lock

    def set_command(self, command: FeederCommand) -> None:
        with self._lock:
            self._feeder.set_command(command)  # type: ignore[attr-defined]

    def feedback(self) -> FeederFeedback:
        with self._lock:
            fb: FeederFeedback = self._feeder.feedback()  # type: ignore[attr-defined]
        return fb

    def advance(self, dt_s: float) -> None:
        del dt_s


# --- the pseudo-terminal -----------------------------------------------------------------------


class PtyPort:
    """A pseudo-terminal pair; ``path`` is what a serial driver opens.

    With ``link`` the emulator keeps a stable symlink to the current slave (like udev's
    /dev/serial/by-id), so :meth:`vanish` + :meth:`reappear` behaves as a USB unplug/replug.
    """

    def __init__(self, link: str | Path | None = None) -> None:
        self.link = Path(link) if link is not None else None
        self.master_fd: int | None = None
        self._slave_fd: int | None = None
        self.device = ""
        self.reappear()

    @property
    def path(self) -> str:
        return str(self.link) if self.link is not None else self.device

    def reappear(self) -> None:
        if self.master_fd is not None:
            return
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master_fd, self._slave_fd = master, slave
        self.device = os.ttyname(slave)
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + ".tmp")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            tmp.symlink_to(self.device)
            tmp.replace(self.link)

    def vanish(self) -> None:
        """Close both sides: the device node disappears and the driver's reads fail."""
        if self.link is not None:
            with contextlib.suppress(FileNotFoundError):
                self.link.unlink()
        for fd in (self._slave_fd, self.master_fd):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self.master_fd = self._slave_fd = None

    @property
    def present(self) -> bool:
        return self.master_fd is not None

    def close(self) -> None:
        self.vanish()


# --- the board ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WatchdogTrip:
    """When the emulated board's watchdog stopped the motor."""

    t_s: float  # emulator clock
    last_command_t_s: float


class FeederBoardEmulator:
    """The board firmware of docs/feeder-protocol.md on the master side of a :class:`PtyPort`.

    Runs on its own thread (:meth:`start`/:meth:`stop`), paced by the real clock.
    """

    def __init__(
        self,
        port: PtyPort,
        backend: FeederBackend | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        rate_hz: int = 50,
        watchdog_ms: int = framing.DEFAULT_WATCHDOG_MS,
        ticks_per_rev: int = 2048,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.port = port
        self.backend: FeederBackend = backend or SimpleFeederMotor()
        self.clock = clock
        self.rate_hz = rate_hz
        self.watchdog_ms = watchdog_ms
        self.ticks_per_rev = ticks_per_rev
        self.rng = rng or np.random.default_rng(0)
        self.decoder = FrameDecoder(on_reject=self._nak)
        self._lock = threading.Lock()
        self._worker = Worker("feeder-board-emulator", self._run)
        self._stop = self._worker.stop_event
        self._seq = 0
        self._last_cmd_t: float | None = None
        self._watchdog_active = True  # power-up: motor held until the first valid command
        self._applied = FeederCommand.hold()
        self.backend.set_command(self._applied)
        # fault injection
        self.silent = False  # stops sending feedback (board -> host silent)
        self.deaf = False  # drops everything received (host -> board silent: watchdog trips)
        self.garbage_fraction = 0.0
        self.encoder_stalled = False
        self.extra_faults = FeederFault.NONE
        self._stall_ticks: int | None = None
        # configuration faults: a board that answers TCCFG with another configuration in force
        # (``config_ack_override = {"watchdog_ms": 500}`` applies and acknowledges 500 ms), or
        # that never answers it (``answer_config = False``, e.g. older firmware)
        self.config_ack_override: dict[str, int] = {}
        self.answer_config = True
        self.nak_config = False  # refuse every TCCFG with TCNAK code 2 (bad value)
        # the board's life and its wiring (issue 20): a boot counter (in the firmware's
        # EEPROM) and the reset cause, said in TCBOOT at every boot and in TCPONG; board_ms
        # counts from the boot. :meth:`reboot` restarts the board (count at 0, defaults, the
        # watchdog tripped); ``reverse_encoder`` counts the wrong way, ``motor_backwards``
        # drives the motor the wrong way (both wirings a real board can have)
        self.boot_count = 7
        self.reset_cause = 1  # ResetCause.POWER_ON
        self.reverse_encoder = False
        self.motor_backwards = False
        self._booted_t = clock()
        self._count_at_boot = 0
        self._boot_pending = True  # TCBOOT goes out at the first chance after a boot
        self.reboots = 0
        # implausible but CRC-valid feedback (issue 10 item 7): wire fields replaced as they
        # are sent (``feedback_override = {"motor_current_ma": 100_000}``; a value outside the
        # protocol's range is sent anyway, with a valid CRC) and an encoder offset added to
        # every count from now on (a jump); see :meth:`inject_absurd`
        self.feedback_override: dict[str, int] = {}
        self.encoder_offset_ticks = 0
        # observations for tests
        self.commands_received = 0
        self.configs_received = 0
        self.frames_sent = 0
        self.frames_corrupted = 0
        self.watchdog_trips: list[WatchdogTrip] = []
        self.command_log: list[tuple[float, FeederCommand]] = []  # (emulator time, command)
        self.last_frame_sent: FeedbackFrame | None = None

    # --- lifecycle

    def start(self) -> FeederBoardEmulator:
        self._worker.start()
        return self

    def stop(self) -> None:
        self._worker.stop()

    # --- state for tests

    @property
    def applied(self) -> FeederCommand:
        with self._lock:
            return self._applied

    @property
    def watchdog_active(self) -> bool:
        with self._lock:
            return self._watchdog_active

    # --- fault injection

    ABSURD_KINDS = ("line_speed", "current", "supply", "encoder_jump")

    def inject_absurd(self, kind: str, *, wheel_radius_m: float | None = None) -> None:
        """Send CRC-valid, in-protocol-range but physically absurd feedback from now on
        (issue 10 item 7): ``line_speed`` 40 m/s (wheel speed 40 / R rad/s), ``current``
        100 A, ``supply`` 0 V, ``encoder_jump`` one jump of 1e9 ticks. Cleared by
        :meth:`clear_absurd`."""
        if kind == "line_speed":
            radius = wheel_radius_m
            if radius is None:
                params = getattr(self.backend, "params", None)
                radius = params.wheel_radius_m if params is not None else 0.04
            mrad_s = round(40.0 / radius * 1000.0)
            self.feedback_override = {**self.feedback_override, "wheel_speed_mrad_s": mrad_s}
        elif kind == "current":
            self.feedback_override = {**self.feedback_override, "motor_current_ma": 100_000}
        elif kind == "supply":
            self.feedback_override = {**self.feedback_override, "supply_mv": 0}
        elif kind == "encoder_jump":
            self.encoder_offset_ticks += 1_000_000_000
        else:
            raise ValueError(f"kind={kind!r}: one of {', '.join(self.ABSURD_KINDS)}")

    def reboot(self, reset_cause: int = 4, *, offline_s: float = 0.0) -> None:
        """The board restarts (reset cause, default 4 brown-out): after ``offline_s`` seconds
        without a word it boots like the real firmware: the count at 0, the configuration at
        the firmware's defaults, the watchdog tripped (held until a command), the boot
        counter one on, TCBOOT sent; the motor meanwhile stopped."""
        self.silent = self.deaf = True
        self.backend.set_command(FeederCommand.hold())
        with self._lock:
            self._applied = FeederCommand.hold()
            self._watchdog_active = True
            self._last_cmd_t = None
        if offline_s > 0.0:
            self._stop.wait(offline_s)
        fb = self.backend.feedback()
        with self._lock:
            self._count_at_boot = fb.encoder_ticks
            self.encoder_offset_ticks = 0
            self._booted_t = self.clock()
            self.boot_count = (self.boot_count + 1) % framing.SEQ_MODULO
            self.reset_cause = reset_cause
            self.rate_hz, self.watchdog_ms = 50, framing.DEFAULT_WATCHDOG_MS
            self.ticks_per_rev = 2048
            self._seq = 0
            self._boot_pending = True
            self.reboots += 1
        self.silent = self.deaf = False

    def clear_absurd(self) -> None:
        """Back to honest feedback (an encoder jump stays in the count, as on a real board)."""
        self.feedback_override = {}

    # --- the firmware loop

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_report = self.clock()
        last_step = self.clock()
        while not self._stop.is_set():
            now = self.clock()
            timeout = max(0.0, min(next_report - now, 0.01))
            fd = self.port.master_fd
            if fd is None:  # unplugged: the board is unpowered from the host's side
                self._stop.wait(0.01)
                next_report = self.clock()
                continue
            try:
                ready, _, _ = select.select([fd], [], [], timeout)
                if ready:
                    data = os.read(fd, 4096)
                    if self.deaf:
                        data = b""
                    for frame in self.decoder.feed(data):
                        self._handle(frame, fd)
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EIO, errno.EBADF):
                    raise
            now = self.clock()
            self._check_watchdog(now)
            if now >= next_report:
                self.backend.advance(now - last_step)
                last_step = now
                self._report(fd)
                next_report += period
                if next_report < now:
                    next_report = now + period

    def _check_watchdog(self, now: float) -> None:
        with self._lock:
            if self._watchdog_active or self._last_cmd_t is None:
                return
            if (now - self._last_cmd_t) * 1000.0 > self.watchdog_ms:
                self._watchdog_active = True
                self._applied = FeederCommand.hold()
                self.watchdog_trips.append(WatchdogTrip(now, self._last_cmd_t))
        if self._watchdog_active:
            self.backend.set_command(FeederCommand.hold())

    def _handle(self, frame: framing.Frame, fd: int) -> None:
        if isinstance(frame, CommandFrame):
            pwm = frame.pwm_permille / framing.PWM_FULL_SCALE
            cmd = FeederCommand(pwm=pwm, enable=bool(frame.enable), brake=bool(frame.brake))
            with self._lock:
                self._last_cmd_t = self.clock()
                self._watchdog_active = False
                self._applied = cmd
                self.commands_received += 1
                self.command_log.append((self._last_cmd_t, cmd))
                if len(self.command_log) > 20000:
                    del self.command_log[:5000]
            # a motor wired backwards turns the other way for the same duty
            motor = dataclasses.replace(cmd, pwm=-pwm) if self.motor_backwards else cmd
            self.backend.set_command(motor)
        elif isinstance(frame, ConfigFrame):
            self.configs_received += 1
            if not self.answer_config:
                return
            if self.nak_config:
                self._send(fd, framing.encode(framing.NakFrame(frame.seq, framing.NAK_BAD_VALUE)))
                return
            ack = ConfigAckFrame(frame.seq, frame.ticks_per_rev, frame.watchdog_ms, frame.rate_hz)
            if self.config_ack_override:
                ack = dataclasses.replace(ack, **self.config_ack_override)
            self.ticks_per_rev = ack.ticks_per_rev
            self.watchdog_ms = ack.watchdog_ms
            self.rate_hz = ack.rate_hz
            self._send(fd, framing.encode(ack))
        elif isinstance(frame, PingFrame):
            pong = PongFrame(frame.seq, FIRMWARE_ID, self.boot_count, self.reset_cause)
            self._send(fd, framing.encode(pong))
        # frames only a board sends are ignored (the real firmware does the same)

    def _nak(self, reason: str, line: bytes) -> None:
        fd = self.port.master_fd
        if fd is not None:
            self._send(fd, framing.encode(framing.nak_for(reason, line)))

    def _report(self, fd: int) -> None:
        if self._boot_pending and not self.silent:
            self._boot_pending = False
            boot = BootFrame(self._seq, self.boot_count, self.reset_cause, FIRMWARE_ID)
            self._seq = framing.seq_next(self._seq)
            self._send(fd, framing.encode(boot))
        fb = self.backend.feedback()
        with self._lock:
            applied = self._applied
            faults = int(fb.faults) | int(self.extra_faults)
            if self._watchdog_active:
                faults |= int(FeederFault.WATCHDOG)
        ticks = fb.encoder_ticks - self._count_at_boot  # the count starts at 0 at every boot
        speed = fb.wheel_speed_rad_s
        if self.reverse_encoder:
            ticks, speed = -ticks, -speed
        if self.encoder_stalled:
            if self._stall_ticks is None:
                self._stall_ticks = ticks
            ticks, speed = self._stall_ticks, 0.0
        else:
            self._stall_ticks = None
        ticks += self.encoder_offset_ticks
        pwm = 0.0 if (applied.brake or not applied.enable) else applied.pwm
        frame = FeedbackFrame(
            seq=self._seq,
            board_ms=int((self.clock() - self._booted_t) * 1000.0) % (framing.UINT32_MAX + 1),
            encoder_ticks=_clamp(ticks, framing.INT32_MIN, framing.INT32_MAX),
            wheel_speed_mrad_s=_clamp(round(speed * 1000.0), -1_000_000, 1_000_000),
            pwm_permille=_clamp(round(pwm * 1000.0), -1000, 1000),
            motor_current_ma=_clamp(round(fb.motor_current_a * 1000.0), -100_000, 100_000),
            supply_mv=_clamp(round(fb.supply_voltage_v * 1000.0), 0, 100_000),
            faults=faults & framing.FAULT_BITS_MAX,
            brake=int(applied.brake),
            enabled=int(applied.enable),
        )
        self._seq = framing.seq_next(self._seq)
        if self.silent:
            return
        override = dict(self.feedback_override)
        if override:
            frame = FeedbackFrame(**{**_fields(frame), **override})
        line = encode_unchecked(frame) if override else framing.encode(frame)
        if self.garbage_fraction > 0 and self.rng.random() < self.garbage_fraction:
            line = self._corrupt(line)
            self.frames_corrupted += 1
        else:
            self.last_frame_sent = frame
        self.frames_sent += 1
        self._send(fd, line)

    def _corrupt(self, line: bytes) -> bytes:
        kind = int(self.rng.integers(0, 3))
        buf = bytearray(line)
        if kind == 0:  # one flipped bit in the body
            i = int(self.rng.integers(1, len(buf) - 7))
            buf[i] ^= 1 << int(self.rng.integers(0, 7))
            if buf[i] in b"$\r\n":
                buf[i] = ord("#")
            return bytes(buf)
        if kind == 1:  # truncated, followed by noise
            cut = int(self.rng.integers(2, len(buf) - 2))
            noise = bytes(int(b) for b in self.rng.integers(0x21, 0x7F, 8) if b != 0x24)
            return bytes(buf[:cut]) + noise
        return bytes(int(b) for b in self.rng.integers(0, 256, len(buf)) if b != 0x24) + b"\n"

    def _send(self, fd: int, data: bytes) -> None:
        try:
            os.write(fd, data)
        except OSError as exc:  # nobody reading (buffer full) or port gone
            if exc.errno not in (errno.EAGAIN, errno.EIO, errno.EBADF):
                raise


def _fields(frame: FeedbackFrame) -> dict[str, int]:
    return {f.name: getattr(frame, f.name) for f in dataclasses.fields(frame)}


def encode_unchecked(frame: FeedbackFrame) -> bytes:
    """A TCFB line with a valid CRC whatever its values (a misbehaving board): unlike
    :func:`hardware.framing.encode`, fields outside the protocol's ranges are written as they
    are, so tests can show what the host does with them."""
    values = [str(v).encode() for v in _fields(frame).values()]
    body = b",".join([b"TCFB", str(framing.PROTOCOL_VERSION).encode(), *values])
    return b"$" + body + b"*" + b"%04X" % framing.crc16_ccitt(body) + b"\r\n"


def _clamp(value: int, lo: int, hi: int) -> int:
    return max(lo, min(hi, int(value)))
