"""Feeder-protocol codec: round trips, hand-computed CRC, and hypothesis fuzzing of the decoder."""

from __future__ import annotations

import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hardware.framing import (
    MAX_FRAME_BYTES,
    CommandFrame,
    ConfigAckFrame,
    ConfigFrame,
    EncodeError,
    FeedbackFrame,
    FlexFrame,
    FrameDecoder,
    NakFrame,
    PingFrame,
    PongFrame,
    crc16_ccitt,
    encode,
    nak_for,
    seq_delta,
)

# examples per fuzz property; raise it for a long campaign: TETHERCTL_FUZZ_EXAMPLES=20000
FUZZ_EXAMPLES = int(os.environ.get("TETHERCTL_FUZZ_EXAMPLES", "800"))
FUZZ = settings(
    max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

u16 = st.integers(0, 65535)
feedback = st.builds(
    FeedbackFrame,
    seq=u16,
    board_ms=st.integers(0, 2**32 - 1),
    encoder_ticks=st.integers(-(2**31), 2**31 - 1),
    wheel_speed_mrad_s=st.integers(-1_000_000, 1_000_000),
    pwm_permille=st.integers(-1000, 1000),
    motor_current_ma=st.integers(-100_000, 100_000),
    supply_mv=st.integers(0, 100_000),
    faults=st.integers(0, 63),
    brake=st.integers(0, 1),
    enabled=st.integers(0, 1),
)
frames = st.one_of(
    feedback,
    st.builds(CommandFrame, u16, st.integers(-1000, 1000), st.integers(0, 1), st.integers(0, 1)),
    st.builds(ConfigFrame, u16, st.integers(1, 10**6), st.integers(50, 5000), st.integers(1, 200)),
    st.builds(
        ConfigAckFrame, u16, st.integers(1, 10**6), st.integers(50, 5000), st.integers(1, 200)
    ),
    st.builds(PingFrame, u16),
    st.builds(PongFrame, u16, st.from_regex(r"[A-Za-z0-9_.\-]{1,24}", fullmatch=True)),
    st.builds(NakFrame, u16, st.integers(0, 255)),
    st.builds(FlexFrame, u16, st.integers(0, 2**24 - 1), st.integers(255, 2**24 - 1)),
)


def test_crc_check_value() -> None:
    # CRC-16/CCITT-FALSE catalogue check value of "123456789"
    assert crc16_ccitt(b"123456789") == 0x29B1


def _crc16_bitwise(data: bytes) -> int:
    """The textbook shift-register CRC-16/CCITT-FALSE, as the firmware computes it."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc


@FUZZ
@given(st.binary(max_size=120))
def test_crc_matches_the_bitwise_register(data: bytes) -> None:
    assert crc16_ccitt(data) == _crc16_bitwise(data)


def test_hand_built_frame_decodes() -> None:
    body = b"TCCMD,1,7,-250,1,0"
    line = b"$" + body + b"*%04X\r\n" % crc16_ccitt(body)
    assert encode(CommandFrame(seq=7, pwm_permille=-250, enable=1, brake=0)) == line
    assert FrameDecoder().feed(line) == [CommandFrame(7, -250, 1, 0)]


def test_longest_frame_fits() -> None:
    big = FeedbackFrame(65535, 2**32 - 1, -(2**31), -1_000_000, -1000, -100_000, 100_000, 63, 1, 1)
    assert len(encode(big)) <= MAX_FRAME_BYTES
    assert FrameDecoder().feed(encode(big)) == [big]


def test_encode_rejects_out_of_range() -> None:
    with pytest.raises(EncodeError, match="pwm_permille"):
        encode(CommandFrame(seq=0, pwm_permille=1001, enable=1, brake=0))
    with pytest.raises(EncodeError, match="watchdog_ms"):
        encode(ConfigFrame(seq=0, ticks_per_rev=2048, watchdog_ms=0, rate_hz=25))


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        (b"TCCMD,1,7,nan,1,0", "not_integer"),
        (b"TCCMD,1,7,inf,1,0", "not_integer"),
        (b"TCCMD,1,7,-inf,1,0", "not_integer"),
        (b"TCCMD,1,7,1e3,1,0", "not_integer"),
        (b"TCCMD,1,7,2.5,1,0", "not_integer"),
        (b"TCCMD,1,7,99999999999,1,0", "range"),
        (b"TCCMD,1,7,1001,1,0", "range"),
        (b"TCCMD,1,70000,0,1,0", "range"),
        (b"TCCMD,1,7,0,1", "field_count"),
        (b"TCCMD,1,7,0,1,0,0", "field_count"),
        (b"TCCMD,2,7,0,1,0", "version"),
        (b"TCXYZ,1,7", "unknown_type"),
        (b"NMEA,1,7", "bad_type"),
    ],
)
def test_bad_fields_are_counted_by_reason(body: bytes, reason: str) -> None:
    line = b"$" + body + b"*%04X\r\n" % crc16_ccitt(body)
    dec = FrameDecoder()
    good = encode(PingFrame(3))
    assert dec.feed(line + good) == [PingFrame(3)]
    assert dec.stats.frames_bad == 1
    assert dec.stats.reasons == {reason: 1}


def test_single_bit_flip_is_detected() -> None:
    line = encode(CommandFrame(seq=9, pwm_permille=400, enable=1, brake=0))
    for i in range(1, len(line) - 2):
        for bit in range(7):  # keep ASCII
            corrupt = bytearray(line)
            corrupt[i] ^= 1 << bit
            if corrupt[i] in b"$\r\n":
                continue
            dec = FrameDecoder()
            assert dec.feed(bytes(corrupt)) == [], (i, bit)
            assert dec.stats.frames_bad == 1


@FUZZ
@given(st.lists(frames, min_size=1, max_size=8), st.data())
def test_round_trip_any_chunking(items: list, data: st.DataObject) -> None:
    wire = b"".join(encode(f) for f in items)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(wire)), max_size=12)))
    chunks = [wire[a:b] for a, b in zip([0, *cuts], [*cuts, len(wire)], strict=True)]
    dec = FrameDecoder()
    assert dec.feed_all(chunks) == items
    assert dec.stats.frames_bad == 0
    assert dec.stats.bytes_dropped == 0
    assert dec.buffered == 0


@FUZZ
@given(st.binary(max_size=600))
def test_random_bytes_never_raise_and_stay_bounded(noise: bytes) -> None:
    dec = FrameDecoder()
    for i in range(0, len(noise), 37):
        dec.feed(noise[i : i + 37])
        assert dec.buffered <= MAX_FRAME_BYTES
    # after any noise, a line end plus a good frame is decoded
    assert dec.feed(b"\n" + encode(PingFrame(42))) == [PingFrame(42)]


@FUZZ
@given(st.lists(st.tuples(frames, st.binary(max_size=40), st.booleans()), min_size=1, max_size=6))
def test_resync_after_garbage_truncation_and_merging(
    items: list[tuple[object, bytes, bool]],
) -> None:
    """Each good frame survives whatever precedes it, provided the junk ends before its '$'."""
    wire = b""
    expected = []
    for frame, junk, truncate_previous in items:
        if truncate_previous and wire.endswith(b"\r\n"):
            wire = wire[:-5]  # cut the previous frame's CRC and line end: merged frames
            expected.pop()
        wire += junk + encode(frame)  # type: ignore[arg-type]
        expected.append(frame)
    dec = FrameDecoder()
    got = dec.feed(wire)
    # junk may itself contain a '$' followed by bytes that swallow nothing of the next frame,
    # since '$' always restarts: every expected frame is recovered, in order.
    assert got == expected


@FUZZ
@given(frames, st.integers(0, 200), st.integers(0, 255))
def test_corrupted_byte_never_yields_a_different_frame(frame: object, pos: int, value: int) -> None:
    line = bytearray(encode(frame))  # type: ignore[arg-type]
    pos %= len(line)
    if line[pos] == value:
        return
    line[pos] = value
    got = FrameDecoder().feed(bytes(line) + b"\n")
    assert got in ([], [frame])  # only a byte in the line end can leave the frame intact
    if got:
        assert pos >= len(line) - 2


@FUZZ
@given(
    st.sampled_from([b"CMD", b"FB", b"CFG", b"PING", b"NAK"]),
    st.lists(
        st.one_of(
            st.integers(-(10**30), 10**30).map(lambda i: str(i).encode()),
            st.floats(allow_nan=True, allow_infinity=True).map(lambda x: repr(x).encode()),
            st.sampled_from([b"nan", b"NaN", b"inf", b"-inf", b"", b"+1", b" 1", b"0x1F"]),
        ),
        max_size=14,
    ),
)
def test_valid_crc_with_wrong_fields_is_dropped_or_in_range(
    tag: bytes, fields: list[bytes]
) -> None:
    body = b",".join([b"TC" + tag, b"1", *fields])
    line = b"$" + body + b"*%04X\r\n" % crc16_ccitt(body)
    dec = FrameDecoder()
    got = dec.feed(line)
    assert dec.stats.frames_ok + dec.stats.frames_bad == 1
    for frame in got:  # anything accepted re-encodes to exactly the same line
        assert encode(frame) == line
        for value in vars_of(frame):
            assert not (isinstance(value, float) and not math.isfinite(value))


def vars_of(frame: object) -> list[object]:
    return [getattr(frame, name) for name in frame.__slots__]  # type: ignore[attr-defined]


def test_seq_delta_wraps() -> None:
    assert seq_delta(0, 65535) == 1
    assert seq_delta(5, 3) == 2


def test_refused_content_is_reported_for_a_nak() -> None:
    refused: list[tuple[str, bytes]] = []
    dec = FrameDecoder(on_reject=lambda reason, line: refused.append((reason, line)))
    bad_version = b"TCCMD,2,41,0,1,0"
    bad_value = b"TCCFG,1,42,2048,10,50"
    wire = b"".join(b"$" + b + b"*%04X\r\n" % crc16_ccitt(b) for b in (bad_version, bad_value))
    wire += b"$TCCMD,1,43,0,1,0*0000\r\n"  # wrong CRC: dropped silently, no NAK
    assert dec.feed(wire) == []
    assert [r for r, _ in refused] == ["version", "range"]
    assert nak_for(*refused[0]) == NakFrame(seq=41, code=1)
    assert nak_for(*refused[1]) == NakFrame(seq=42, code=2)
