"""Pure frame codec of the feeder-board wire protocol (docs/feeder-protocol.md): no I/O.

Frames are NMEA-style ASCII lines ``$TC<TYPE>,<field>,...*<CRC>\\r\\n`` where ``<CRC>`` is the
CRC-16/CCITT-FALSE of every byte between ``$`` and ``*`` written as 4 upper-case hex digits.
Every field is a decimal integer (fixed-point units: per-mille duty, mrad/s, mA, mV), so the
Arduino side never formats or parses floating point text.

:class:`FrameDecoder` is an incremental decoder: it is fed arbitrary byte chunks, returns the
good frames, counts and drops the bad ones, resynchronises at the next ``$`` and keeps a bounded
buffer. It never raises on any input.
"""

from __future__ import annotations

import binascii
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from controller.params import RATE_HZ_RANGE as RATE_HZ_RANGE  # re-exported: the protocol's
from controller.params import TICKS_PER_REV_RANGE as TICKS_PER_REV_RANGE

PROTOCOL_VERSION = 1
MAX_FRAME_BYTES = 96  # longest legal line, '$' .. '\n' inclusive
SEQ_MODULO = 65536  # sequence numbers are uint16 and wrap

DEFAULT_WATCHDOG_MS = 250
WATCHDOG_MS_RANGE = (50, 5000)
PWM_FULL_SCALE = 1000  # duty 1.0 == 1000 per-mille

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
UINT32_MAX = 2**32 - 1
FAULT_BITS_MAX = 63  # controller.signals.FeederFault bits 0..5

_INT_RE = re.compile(rb"-?[0-9]{1,11}\Z")
_TYPE_RE = re.compile(rb"[A-Z]{2,5}\Z")
_FIRMWARE_RE = re.compile(rb"[A-Za-z0-9_.\-]{1,24}\Z")


def crc16_ccitt(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor): the
    standard library's ``binascii.crc_hqx`` started at 0xFFFF."""
    return binascii.crc_hqx(data, crc)


# --- frame types ------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class FeedbackFrame:
    """Board -> host, at the board's report rate (TCFB)."""

    seq: int
    board_ms: int  # board uptime in ms (uint32, wraps)
    encoder_ticks: int  # int32, payout positive
    wheel_speed_mrad_s: int
    pwm_permille: int  # applied duty, -1000..1000
    motor_current_ma: int
    supply_mv: int
    faults: int  # FeederFault bits
    brake: int  # 0/1
    enabled: int  # 0/1


@dataclass(frozen=True, slots=True)
class CommandFrame:
    """Host -> board: duty/enable/brake (TCCMD). Only this frame feeds the board's watchdog."""

    seq: int
    pwm_permille: int
    enable: int
    brake: int


@dataclass(frozen=True, slots=True)
class ConfigFrame:
    """Host -> board: configuration (TCCFG); the board answers with a ConfigAckFrame."""

    seq: int
    ticks_per_rev: int
    watchdog_ms: int
    rate_hz: int


@dataclass(frozen=True, slots=True)
class ConfigAckFrame:
    """Board -> host: the configuration now in force (TCCFA), echoing the request's seq."""

    seq: int
    ticks_per_rev: int
    watchdog_ms: int
    rate_hz: int


@dataclass(frozen=True, slots=True)
class PingFrame:
    """Host -> board: ping (TCPING); answered by a PongFrame with the same seq."""

    seq: int


@dataclass(frozen=True, slots=True)
class PongFrame:
    """Board -> host: ping answer with the firmware identity (TCPONG); firmware 1.1 and later
    also say their boot counter and reset cause (None: a board that does not)."""

    seq: int
    firmware: str
    boot_count: int | None = None
    reset_cause: int | None = None


@dataclass(frozen=True, slots=True)
class BootFrame:
    """Board -> host, once when the board starts (TCBOOT, firmware 1.1 and later): its boot
    counter (kept in EEPROM, one more at every boot, wrapping), why it started (the AVR's
    MCUSR bits, ``controller.signals.ResetCause``) and its firmware identity."""

    seq: int
    boot_count: int
    reset_cause: int
    firmware: str


@dataclass(frozen=True, slots=True)
class NakFrame:
    """Board -> host: a well-formed frame was refused (TCNAK); ``code`` says why."""

    seq: int
    code: int


@dataclass(frozen=True, slots=True)
class FlexFrame:
    """Bench flex-sensor board -> host: one ADC sample of the voltage divider (TCFX)."""

    seq: int
    counts: int
    adc_max: int


NAK_BAD_VERSION = 1
NAK_BAD_VALUE = 2
NAK_UNKNOWN_TYPE = 3

Frame = (
    FeedbackFrame
    | CommandFrame
    | ConfigFrame
    | ConfigAckFrame
    | PingFrame
    | PongFrame
    | BootFrame
    | NakFrame
    | FlexFrame
)

# type tag -> (class, [(field, lo, hi)]) ; the version is the first field of every frame.
_U16 = (0, SEQ_MODULO - 1)
_SPECS: dict[bytes, tuple[type, list[tuple[str, int, int]]]] = {
    b"FB": (
        FeedbackFrame,
        [
            ("seq", *_U16),
            ("board_ms", 0, UINT32_MAX),
            ("encoder_ticks", INT32_MIN, INT32_MAX),
            ("wheel_speed_mrad_s", -1_000_000, 1_000_000),
            ("pwm_permille", -PWM_FULL_SCALE, PWM_FULL_SCALE),
            ("motor_current_ma", -100_000, 100_000),
            ("supply_mv", 0, 100_000),
            ("faults", 0, FAULT_BITS_MAX),
            ("brake", 0, 1),
            ("enabled", 0, 1),
        ],
    ),
    b"CMD": (
        CommandFrame,
        [
            ("seq", *_U16),
            ("pwm_permille", -PWM_FULL_SCALE, PWM_FULL_SCALE),
            ("enable", 0, 1),
            ("brake", 0, 1),
        ],
    ),
    b"CFG": (
        ConfigFrame,
        [
            ("seq", *_U16),
            ("ticks_per_rev", *TICKS_PER_REV_RANGE),
            ("watchdog_ms", *WATCHDOG_MS_RANGE),
            ("rate_hz", *RATE_HZ_RANGE),
        ],
    ),
    b"CFA": (
        ConfigAckFrame,
        [
            ("seq", *_U16),
            ("ticks_per_rev", *TICKS_PER_REV_RANGE),
            ("watchdog_ms", *WATCHDOG_MS_RANGE),
            ("rate_hz", *RATE_HZ_RANGE),
        ],
    ),
    b"PING": (PingFrame, [("seq", *_U16)]),
    # PONG and BOOT end with the firmware text field, handled below; PONG's boot fields are
    # optional (firmware 1.0 sends only seq and the text)
    b"PONG": (PongFrame, [("seq", *_U16), ("boot_count", *_U16), ("reset_cause", 0, 15)]),
    b"BOOT": (BootFrame, [("seq", *_U16), ("boot_count", *_U16), ("reset_cause", 0, 15)]),
    b"NAK": (NakFrame, [("seq", *_U16), ("code", 0, 255)]),
    b"FX": (FlexFrame, [("seq", *_U16), ("counts", 0, 2**24 - 1), ("adc_max", 255, 2**24 - 1)]),
}
_TAG_OF: dict[type, bytes] = {cls: tag for tag, (cls, _) in _SPECS.items()}


class EncodeError(ValueError):
    """A frame value outside its documented range (a programming error on the sending side)."""


def encode(frame: Frame) -> bytes:
    """Serialise one frame to its wire line (validated: out-of-range values raise EncodeError)."""
    tag = _TAG_OF[type(frame)]
    _, spec = _SPECS[tag]
    parts = [b"TC" + tag, str(PROTOCOL_VERSION).encode()]
    if isinstance(frame, PongFrame) and frame.boot_count is None:
        spec = spec[:1]  # the firmware 1.0 form
    for name, lo, hi in spec:
        value = getattr(frame, name)
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise EncodeError(f"{tag.decode()}.{name}={value!r} outside [{lo}, {hi}]")
        parts.append(str(value).encode())
    if isinstance(frame, PongFrame | BootFrame):
        fw = frame.firmware.encode("ascii", "replace")
        if not _FIRMWARE_RE.match(fw):
            raise EncodeError(
                f"{tag.decode()}.firmware={frame.firmware!r} must match [A-Za-z0-9_.-]{{1,24}}"
            )
        parts.append(fw)
    body = b",".join(parts)
    return b"$" + body + b"*" + b"%04X" % crc16_ccitt(body) + b"\r\n"


# --- decoding ---------------------------------------------------------------------------------


@dataclass(slots=True)
class DecoderStats:
    """Counters of one decoder (monotonic)."""

    frames_ok: int = 0
    frames_bad: int = 0  # every dropped line or overlong fragment
    bytes_dropped: int = 0  # bytes discarded outside any good frame
    reasons: dict[str, int] = field(default_factory=dict)

    def count_bad(self, reason: str) -> None:
        self.frames_bad += 1
        self.reasons[reason] = self.reasons.get(reason, 0) + 1


# rejection reasons that mean "the CRC was right but the content is refused"
CONTENT_REASONS = frozenset(
    {"bad_type", "unknown_type", "field_count", "version", "not_integer", "range", "bad_text"}
)


def nak_for(reason: str, line: bytes) -> NakFrame:
    """The board's answer to a refused line: its seq (3rd field, 0 if unreadable) and a code."""
    fields = line[1:].split(b"*")[0].split(b",")
    seq = 0
    if len(fields) > 2 and _INT_RE.match(fields[2]) and 0 <= int(fields[2]) < SEQ_MODULO:
        seq = int(fields[2])
    code = {"version": NAK_BAD_VERSION, "unknown_type": NAK_UNKNOWN_TYPE}.get(reason, NAK_BAD_VALUE)
    return NakFrame(seq=seq, code=code)


class FrameError(Exception):
    """Why one line was rejected (internal to the decoder; never escapes feed())."""


def decode_line(line: bytes) -> Frame:
    """Decode one complete line (``$`` .. without the line end). Raises FrameError."""
    if len(line) > MAX_FRAME_BYTES - 2:
        raise FrameError("too_long")
    if not line.startswith(b"$"):
        raise FrameError("no_start")
    star = line.rfind(b"*")
    if star < 0 or len(line) - star - 1 != 4:
        raise FrameError("no_checksum")
    body, crc_text = line[1:star], line[star + 1 :]
    try:
        crc_value = int(crc_text.decode("ascii"), 16)
    except (UnicodeDecodeError, ValueError):
        raise FrameError("no_checksum") from None
    if not all(c in b"0123456789ABCDEF" for c in crc_text):
        raise FrameError("no_checksum")
    if crc16_ccitt(body) != crc_value:
        raise FrameError("checksum")
    fields = body.split(b",")
    head = fields[0]
    if not head.startswith(b"TC") or not _TYPE_RE.match(head[2:]):
        raise FrameError("bad_type")
    tag = head[2:]
    if tag not in _SPECS:
        raise FrameError("unknown_type")
    cls, spec = _SPECS[tag]
    text_last = cls is PongFrame or cls is BootFrame
    if cls is PongFrame and len(fields) == 2 + 1 + 1:
        spec = spec[:1]  # the firmware 1.0 form: no boot fields
    if len(fields) != 2 + len(spec) + (1 if text_last else 0):
        raise FrameError("field_count")
    version = _parse_int(fields[1])
    if version != PROTOCOL_VERSION:
        raise FrameError("version")
    values: dict[str, object] = {}
    for (name, lo, hi), text in zip(spec, fields[2 : 2 + len(spec)], strict=True):
        value = _parse_int(text)
        if not lo <= value <= hi:
            raise FrameError("range")
        values[name] = value
    if text_last:
        fw = fields[-1]
        if not _FIRMWARE_RE.match(fw):
            raise FrameError("bad_text")
        values["firmware"] = fw.decode("ascii")
    frame: Frame = cls(**values)
    return frame


def _parse_int(text: bytes) -> int:
    if not _INT_RE.match(text):
        raise FrameError("not_integer")  # also NaN, inf, 1e3, 0x10, empty
    return int(text)


class FrameDecoder:
    """Incremental decoder: ``feed(chunk) -> [frames]``; bad input is counted, never raised.

    The buffer never holds more than :data:`MAX_FRAME_BYTES` bytes: a line that grows past it
    without a line end is dropped (counted once) and the decoder waits for the next ``$``.
    """

    def __init__(self, on_reject: Callable[[str, bytes], None] | None = None) -> None:
        """``on_reject(reason, line)`` is called for a line whose CRC is right but whose
        content is refused (version, type, field count, value): the board answers TCNAK."""
        self.stats = DecoderStats()
        self._on_reject = on_reject
        self._buf = bytearray()
        self._overlong = False  # inside an overlong line: skip to the next '$'

    @property
    def buffered(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        out: list[Frame] = []
        try:
            for byte in bytes(data):
                self._push(byte, out)
        except Exception:  # pragma: no cover - defensive: nothing may escape into the loop
            self._buf.clear()
            self.stats.count_bad("internal")
        return out

    def feed_all(self, chunks: Iterable[bytes]) -> list[Frame]:
        out: list[Frame] = []
        for chunk in chunks:
            out.extend(self.feed(chunk))
        return out

    def _push(self, byte: int, out: list[Frame]) -> None:
        buf = self._buf
        if byte == 0x24:  # '$' always starts a new frame; an unfinished one is dropped
            if self._overlong:
                self._overlong = False
            elif buf:
                self.stats.count_bad("truncated")
                self.stats.bytes_dropped += len(buf)
            buf.clear()
            buf.append(byte)
            return
        if self._overlong or not buf:
            if not self._overlong and byte in (0x0A, 0x0D):
                return  # the line end after a frame (or a blank line): not noise
            self.stats.bytes_dropped += 1
            return
        if byte in (0x0A, 0x0D):  # '\r' or '\n' ends the line
            line = bytes(buf)
            buf.clear()
            try:
                frame = decode_line(line)
            except FrameError as exc:
                reason = str(exc)
                self.stats.count_bad(reason)
                self.stats.bytes_dropped += len(line)
                if self._on_reject is not None and reason in CONTENT_REASONS:
                    try:
                        self._on_reject(reason, line)
                    except Exception:  # a callback must not break decoding
                        self.stats.count_bad("callback")
                return
            self.stats.frames_ok += 1
            out.append(frame)
            return
        buf.append(byte)
        if len(buf) > MAX_FRAME_BYTES - 2:
            self.stats.count_bad("too_long")
            self.stats.bytes_dropped += len(buf)
            buf.clear()
            self._overlong = True


def seq_next(seq: int) -> int:
    return (seq + 1) % SEQ_MODULO


def seq_delta(new: int, old: int) -> int:
    """Forward distance from ``old`` to ``new`` on the uint16 circle (1 = consecutive)."""
    return (new - old) % SEQ_MODULO
