"""Serial driver of the feeder motor board (docs/feeder-protocol.md), implementing FeederDriver.

A reader thread decodes the board's TCFB frames and keeps the newest time-stamped
:class:`~controller.signals.FeederFeedback`; ``write()`` only puts the command into a one-slot
mailbox that a writer thread sends (the tick never waits on the port). A vanished port is
reported as ``LinkState.LOST``, reopened with exponential back-off, and re-configured (TCCFG,
TCPING) when it comes back, without restarting tetherctl.

The writer sends each command exactly once: it never repeats an old command by itself, so
a stalled control loop starves the board's watchdog and the board stops the motor.
pyserial is imported lazily (in :meth:`SerialFeederBoard.open`).
"""

from __future__ import annotations

import collections
import contextlib
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from controller.signals import FeederCommand, FeederFault, FeederFeedback, ResetCause
from hardware import framing
from hardware.framing import (
    BootFrame,
    CommandFrame,
    ConfigAckFrame,
    ConfigFrame,
    FeedbackFrame,
    FrameDecoder,
    NakFrame,
    PingFrame,
    PongFrame,
)
from hardware.interfaces import LinkState, LinkStatus

SerialFactory = Callable[[str, int], Any]


def _default_serial_factory(port: str, baudrate: int) -> Any:
    import serial  # lazy: pyserial only needed on a hardware rig

    return serial.serial_for_url(
        port, baudrate=baudrate, timeout=0.02, write_timeout=0.05, exclusive=True
    )


class SerialFrameLink:
    """A serial port speaking the docs/feeder-protocol.md frames: reader thread, optional
    writer thread, reconnect with back-off, counters. Subclasses decide what frames mean."""

    has_writer = True

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 115200,
        ticks_per_rev: int = 2048,
        watchdog_ms: int = framing.DEFAULT_WATCHDOG_MS,
        rate_hz: int = 50,
        clock: Callable[[], float] = time.monotonic,
        reconnect_min_s: float = 0.05,
        reconnect_max_s: float = 2.0,
        serial_factory: SerialFactory | None = None,
    ) -> None:
        lo, hi = framing.WATCHDOG_MS_RANGE
        if not lo <= watchdog_ms <= hi:
            raise ValueError(f"watchdog_ms={watchdog_ms} outside [{lo}, {hi}]")
        lo, hi = framing.TICKS_PER_REV_RANGE
        if not lo <= ticks_per_rev <= hi:
            raise ValueError(f"ticks_per_rev={ticks_per_rev} outside [{lo}, {hi}]")
        lo, hi = framing.RATE_HZ_RANGE
        if not lo <= rate_hz <= hi:
            raise ValueError(f"rate_hz={rate_hz} outside [{lo}, {hi}]")
        if not (0 < reconnect_min_s <= reconnect_max_s):
            raise ValueError("reconnect back-off must satisfy 0 < min <= max")
        self.port = port
        self.baudrate = baudrate
        self.ticks_per_rev = ticks_per_rev
        self.watchdog_ms = watchdog_ms
        self.rate_hz = rate_hz
        self.clock = clock
        self.reconnect_min_s = reconnect_min_s
        self.reconnect_max_s = reconnect_max_s
        self._factory = serial_factory or _default_serial_factory
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self._writer: threading.Thread | None = None
        self._serial: Any = None
        self._state = LinkState.CLOSED
        self._detail = ""
        self._latest: Any = None
        self._pending: FeederCommand | None = None
        self._tx_seq = 0
        self._seq_base = 0  # unwrapped board sequence: base + uint16 seq
        self._last_board_seq: int | None = None
        self.decoder = FrameDecoder()
        self.frames_missed = 0
        self.reconnects = 0
        self.commands_sent = 0
        self.naks = 0
        self.firmware: str | None = None
        self.config_ack: ConfigAckFrame | None = None
        self.lost_at_s: float | None = None  # clock time the link was last declared LOST
        self._ever_open = False

    # --- Driver lifecycle

    def open(self) -> None:
        if self._reader is not None:
            return
        self._stop.clear()
        with self._lock:
            self._state = LinkState.CONNECTING
        name = type(self).__name__
        self._reader = threading.Thread(target=self._read_loop, name=f"{name}-rx", daemon=True)
        self._reader.start()
        if self.has_writer:
            self._writer = threading.Thread(target=self._write_loop, name=f"{name}-tx", daemon=True)
            self._writer.start()

    def close(self) -> None:
        """Send a final hold command (best effort), stop the threads and release the port."""
        if self._reader is None:
            return
        ser = self._serial
        if ser is not None and self.has_writer:
            with contextlib.suppress(Exception):
                ser.write(self._command_line(FeederCommand.hold()))
        self._stop.set()
        with self._wake:
            self._wake.notify_all()
        for thread in (self._reader, self._writer):
            if thread is not None:
                thread.join(timeout=2.0)
        self._reader = self._writer = None
        self._close_serial()
        with self._lock:
            self._state = LinkState.CLOSED

    def status(self) -> LinkStatus:
        with self._lock:
            stats = self.decoder.stats
            detail = self._detail
            if self.frames_missed:
                detail = f"{detail}; missed {self.frames_missed}".lstrip("; ")
            return LinkStatus(
                state=self._state,
                detail=detail,
                frames_ok=stats.frames_ok,
                frames_bad=stats.frames_bad,
                reconnects=self.reconnects,
            )

    # --- threads

    def _read_loop(self) -> None:
        backoff = self.reconnect_min_s
        while not self._stop.is_set():
            ser = self._serial
            if ser is None:
                if self._try_open():
                    backoff = self.reconnect_min_s
                else:
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2.0, self.reconnect_max_s)
                continue
            try:
                data = ser.read(max(1, ser.in_waiting))
            except Exception as exc:  # SerialException / OSError: port vanished
                self._lost(f"read failed: {exc}")
                continue
            now = self.clock()
            if data:
                for frame in self.decoder.feed(data):
                    self._on_frame(frame, now)
            self._poll(ser, now)

    def _write_loop(self) -> None:
        while not self._stop.is_set():
            with self._wake:
                while self._pending is None and not self._stop.is_set():
                    self._wake.wait(0.5)
                command, self._pending = self._pending, None
            ser = self._serial
            if command is None or ser is None:
                continue  # nothing to send, or the port is down: commands are not queued
            command = self._outgoing(command)
            try:
                ser.write(self._command_line(command))
                self.commands_sent += 1
            except Exception as exc:
                if type(exc).__name__ == "SerialTimeoutException":
                    with self._lock:
                        self._detail = "write timeout"
                else:
                    self._lost(f"write failed: {exc}")

    # --- helpers

    def _command_line(self, command: FeederCommand) -> bytes:
        pwm_pm = round(max(-1.0, min(1.0, command.pwm)) * framing.PWM_FULL_SCALE)
        frame = CommandFrame(
            seq=self._tx_seq,
            pwm_permille=0 if command.brake else pwm_pm,
            enable=int(command.enable),
            brake=int(command.brake),
        )
        self._tx_seq = framing.seq_next(self._tx_seq)
        return framing.encode(frame)

    def _hello(self) -> bytes:
        """What is sent on every (re)open: a ping (the feeder board adds its configuration)."""
        ping = PingFrame(self._tx_seq)
        self._tx_seq = framing.seq_next(self._tx_seq)
        return framing.encode(ping)

    def _opened(self) -> None:
        """The port has just been (re)opened and greeted (called under the lock)."""
        self._state = LinkState.OPEN
        self._detail = f"open {self.port}"

    def _poll(self, ser: Any, now: float) -> None:
        """Called by the reader thread after every read (about every 20 ms)."""
        del ser, now

    def _outgoing(self, command: FeederCommand) -> FeederCommand:
        """The command the writer actually sends for ``command``."""
        return command

    def _try_open(self) -> bool:
        try:
            ser = self._factory(self.port, self.baudrate)
        except Exception as exc:
            with self._lock:
                if self._state != LinkState.LOST:
                    self._state = LinkState.LOST if self._ever_open else LinkState.CONNECTING
                self._detail = f"cannot open {self.port}: {exc}"
            return False
        try:
            ser.reset_input_buffer()
            ser.write(self._hello())
        except Exception as exc:
            with contextlib.suppress(Exception):
                ser.close()
            with self._lock:
                self._detail = f"cannot configure {self.port}: {exc}"
            return False
        with self._lock:
            if self._ever_open:
                self.reconnects += 1
            self._ever_open = True
            self._serial = ser
            self._last_board_seq = None  # the board may have rebooted
            self._opened()
        return True

    def _lost(self, detail: str) -> None:
        self._close_serial()
        with self._lock:
            self._state = LinkState.LOST
            self._detail = detail
            self.lost_at_s = self.clock()

    def _close_serial(self) -> None:
        ser, self._serial = self._serial, None
        if ser is not None:
            with contextlib.suppress(Exception):
                ser.close()

    def _on_frame(self, frame: framing.Frame, now: float) -> None:
        if isinstance(frame, PongFrame):
            self.firmware = frame.firmware
            with self._lock:
                self._detail = f"open {self.port} firmware {frame.firmware}"
        elif isinstance(frame, NakFrame):
            self.naks += 1

    def _unwrap_seq(self, seq: int) -> int | None:
        """Board uint16 seq -> increasing int; None for a duplicate (call under the lock)."""
        if self._last_board_seq is not None:
            gap = framing.seq_delta(seq, self._last_board_seq)
            if gap == 0:
                return None
            self.frames_missed += gap - 1
            self._seq_base += gap
        else:  # first frame after (re)open: jump past every earlier number
            self._seq_base = (self._seq_base // framing.SEQ_MODULO + 1) * framing.SEQ_MODULO + seq
        self._last_board_seq = seq
        return self._seq_base


CONFIG_FIELDS = ("ticks_per_rev", "watchdog_ms", "rate_hz")


class SerialFeederBoard(SerialFrameLink):
    """The feeder board behind a serial port (``/dev/ttyACM0``, a pty, or a pyserial URL);
    implements :class:`hardware.interfaces.FeederDriver`.

    On every (re)open it sends TCCFG and runs only once the board's TCCFA has echoed it field
    by field (repeated every ``config_retry_s`` until answered). Until then (state
    CONNECTING), and for good after a differing ack or a TCNAK of the request (state FAULT,
    the detail naming the field and both values, latched until the port is reopened), no
    feedback is published (the last sample only ages, so the core's staleness check holds the
    feeder, with the reason in this link's status) and every command goes out as a hold.
    """

    def __init__(self, port: str, *, config_retry_s: float = 0.5, **kwargs: Any) -> None:
        super().__init__(port, **kwargs)
        if not (math.isfinite(config_retry_s) and config_retry_s > 0):
            raise ValueError(f"config_retry_s={config_retry_s!r}: must be a positive number")
        self.config_retry_s = config_retry_s
        self.configured = False  # the board's TCCFA matched on this connection
        self.config_fault: str | None = None
        # seqs of the latest TCCFG sent on this connection (an ack may answer a repeat)
        self._config_seqs: collections.deque[int] = collections.deque(maxlen=64)
        self._config_sent_s = -math.inf
        self.configs_sent = 0
        self.feedback_unconfigured = 0  # TCFB frames withheld before a matching TCCFA
        # the board's life (issue 20): its boot counter and reset cause (TCBOOT, TCPONG of
        # firmware 1.1), and its own clock since boot (TCFB board_ms, uint32 ms, unwrapped);
        # passed on in every sample for the core to judge a restart
        self.boot_count: int | None = None
        self.reset_cause = 0
        self.restarts_seen = 0
        self._board_ms_last: int | None = None
        self._board_ms_epochs = 0

    def read(self) -> FeederFeedback | None:
        with self._lock:
            latest: FeederFeedback | None = self._latest
            return latest

    def write(self, command: FeederCommand) -> None:
        """Queue ``command`` (newest wins); returns at once."""
        if not (math.isfinite(command.pwm) and -1.0 <= command.pwm <= 1.0):
            command = FeederCommand.hold()  # never send a nonsense duty
        with self._wake:
            self._pending = command
            self._wake.notify()

    # --- the configuration handshake (reader thread)

    def _config_frame(self) -> bytes:
        cfg = ConfigFrame(self._tx_seq, self.ticks_per_rev, self.watchdog_ms, self.rate_hz)
        self._tx_seq = framing.seq_next(self._tx_seq)
        self._config_seqs.append(cfg.seq)
        self._config_sent_s = self.clock()
        self.configs_sent += 1
        return framing.encode(cfg)

    def _hello(self) -> bytes:
        """The configuration and a ping, on every (re)open."""
        self._config_seqs.clear()
        return self._config_frame() + super()._hello()

    def _opened(self) -> None:
        self.configured = False
        self.config_fault = None
        self._state = LinkState.CONNECTING
        self._detail = f"open {self.port}; waiting for the board's TCCFA (config ack)"

    def _board_restarted(self, why: str) -> None:
        """The board rebooted without the port closing (a brown-out, its watchdog, an
        external reset): its configuration is the firmware's default again, so it is
        configured afresh before its feedback is published (call under the lock)."""
        self.restarts_seen += 1
        self._board_ms_last = None
        self._board_ms_epochs = 0
        if self.config_fault is not None:
            return
        self.configured = False
        self._config_seqs.clear()
        self._config_sent_s = -math.inf  # _poll sends a TCCFG now
        self._state = LinkState.CONNECTING
        self._detail = f"open {self.port}; {why}: configuring it again"

    def _clock_went_back(self, board_ms: int) -> bool:
        """The board's clock is earlier than in its last frame by less than half its range (a
        reboot: further back is the uint32 wrapping after 49.7 days)."""
        last = self._board_ms_last
        return last is not None and 0 < last - board_ms <= (framing.UINT32_MAX + 1) // 2

    def _uptime_s(self, board_ms: int) -> float:
        """The board's clock since its boot (uint32 ms unwrapped; call under the lock)."""
        last = self._board_ms_last
        if last is not None and board_ms < last:
            self._board_ms_epochs += 1  # wrapped (a reboot never gets here)
        self._board_ms_last = board_ms
        return (self._board_ms_epochs * (framing.UINT32_MAX + 1) + board_ms) / 1000.0

    def _poll(self, ser: Any, now: float) -> None:
        if self.configured or self.config_fault is not None:
            return
        if now - self._config_sent_s >= self.config_retry_s:
            try:
                ser.write(self._config_frame())
            except Exception as exc:
                self._lost(f"write failed: {exc}")

    def _outgoing(self, command: FeederCommand) -> FeederCommand:
        return command if self.configured else FeederCommand.hold()

    def _on_config_ack(self, ack: ConfigAckFrame) -> None:
        self.config_ack = ack
        if self.configured or self.config_fault is not None:
            return  # judged once per connection (an answer to a repeated TCCFG, or latched)
        sent = {"ticks_per_rev": self.ticks_per_rev, "watchdog_ms": self.watchdog_ms,
                "rate_hz": self.rate_hz}  # fmt: skip
        diffs = [
            f"{name} sent {sent[name]}, board answered {getattr(ack, name)}"
            for name in CONFIG_FIELDS
            if getattr(ack, name) != sent[name]
        ]
        if ack.seq not in self._config_seqs:
            diffs.append(f"seq {ack.seq} answers no TCCFG sent on this connection")
        with self._lock:
            if diffs:
                self._fault(f"board config ack differs from the request: {'; '.join(diffs)}")
                return
            self.configured = True
            self._state = LinkState.OPEN
            fw = f" firmware {self.firmware}" if self.firmware else ""
            self._detail = f"open {self.port}{fw}; configured {self._config_text()}"

    def _config_text(self) -> str:
        return ", ".join(f"{name} {getattr(self, name)}" for name in CONFIG_FIELDS)

    def _fault(self, why: str) -> None:
        """Refuse to run on this connection (call under the lock)."""
        self.config_fault = why
        self._state = LinkState.FAULT
        self._detail = f"{why}; refusing to run until the port is reopened"

    def _on_frame(self, frame: framing.Frame, now: float) -> None:
        if isinstance(frame, FeedbackFrame):
            with self._lock:
                if not self.configured:
                    self.feedback_unconfigured += 1
                    return
                if self._clock_went_back(frame.board_ms):  # a reboot whose TCBOOT was lost
                    self._board_restarted("the board's clock went back: it restarted")
                    self.feedback_unconfigured += 1
                    return
                seq = self._unwrap_seq(frame.seq)
                if seq is not None:
                    uptime = self._uptime_s(frame.board_ms)
                    self._latest = feedback_from_frame(
                        frame, now, seq, uptime, self.boot_count, self.reset_cause
                    )
        elif isinstance(frame, ConfigAckFrame):
            self._on_config_ack(frame)
        elif isinstance(frame, BootFrame):
            self.firmware = frame.firmware
            with self._lock:
                known = self.boot_count
                self.boot_count, self.reset_cause = frame.boot_count, frame.reset_cause
                if known is not None or self._latest is not None:
                    self._board_restarted(f"the board restarted (boot {frame.boot_count})")
        elif isinstance(frame, PongFrame):
            self.firmware = frame.firmware
            if frame.boot_count is not None:
                with self._lock:
                    self.boot_count = frame.boot_count
                    if frame.reset_cause is not None:
                        self.reset_cause = frame.reset_cause
            if self.configured:
                with self._lock:
                    self._detail = (
                        f"open {self.port} firmware {frame.firmware}; "
                        f"configured {self._config_text()}"
                    )
        elif isinstance(frame, NakFrame):
            self.naks += 1
            if frame.seq in self._config_seqs and not self.configured:
                with self._lock:
                    if self.config_fault is None:
                        self._fault(
                            f"the board refused the configuration (TCNAK code {frame.code}) "
                            f"{self._config_text()}"
                        )
        else:
            super()._on_frame(frame, now)


def feedback_from_frame(
    frame: FeedbackFrame,
    t_s: float,
    seq: int,
    uptime_s: float | None = None,
    boot: int | None = None,
    reset_cause: int = 0,
) -> FeederFeedback:
    """Fixed-point wire units -> SI (the codec has already range-checked every field)."""
    return FeederFeedback(
        t_s=t_s,
        seq=seq,
        encoder_ticks=frame.encoder_ticks,
        wheel_speed_rad_s=frame.wheel_speed_mrad_s / 1000.0,
        pwm_applied=frame.pwm_permille / framing.PWM_FULL_SCALE,
        motor_current_a=frame.motor_current_ma / 1000.0,
        supply_voltage_v=frame.supply_mv / 1000.0,
        faults=FeederFault(frame.faults),
        brake_engaged=bool(frame.brake),
        board_uptime_s=uptime_s,
        board_boot=boot,
        board_reset_cause=ResetCause(reset_cause & 15),
    )
