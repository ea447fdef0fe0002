"""The feeder driver's configuration handshake and its edge for absurd feedback, over a real
pseudo-terminal (pyserial) against the board emulator (issue 10 items 7 and 8).

* The board's TCCFA must equal the TCCFG sent, field by field; until it does the driver
  publishes no feedback (the core's staleness check holds the feeder) and sends only holds;
  on a mismatch the link is FAULT with the field and both values.
* CRC-valid feedback inside the protocol's ranges is delivered as it is (the core judges its
  plausibility); a field outside its declared range is a bad frame, counted, never a number.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from controller.signals import FeederCommand
from hardware.emulators.feeder_board import FeederBoardEmulator, PtyPort
from hardware.feeder_board import SerialFeederBoard
from hardware.interfaces import LinkState
from tests.hardware.conftest import wait_until

SENT = {"ticks_per_rev": 2048, "watchdog_ms": 250, "rate_hz": 50}


@pytest.fixture
def quiet_board(pty_port: PtyPort) -> Iterator[FeederBoardEmulator]:
    """A board emulator not started yet: the test sets its cues first."""
    emu = FeederBoardEmulator(pty_port)
    yield emu
    emu.stop()


def _driver(port: PtyPort) -> SerialFeederBoard:
    drv = SerialFeederBoard(port.path, reconnect_min_s=0.02, reconnect_max_s=0.2, **SENT)
    drv.open()
    return drv


@pytest.mark.parametrize(
    ("field", "answered"), [("watchdog_ms", 500), ("ticks_per_rev", 1024), ("rate_hz", 25)]
)
def test_config_ack_mismatch_refuses_to_run(
    pty_port: PtyPort, quiet_board: FeederBoardEmulator, field: str, answered: int
) -> None:
    board = quiet_board
    board.config_ack_override = {field: answered}
    board.start()
    drv = _driver(pty_port)
    try:
        wait_until(lambda: drv.status().state == LinkState.FAULT, what="FAULT")
        detail = drv.status().detail
        assert field in detail and str(SENT[field]) in detail and str(answered) in detail
        # the board keeps reporting, but nothing reaches the core: its staleness holds
        sent0 = board.frames_sent
        wait_until(lambda: board.frames_sent >= sent0 + 10, what="10 more frames")
        assert drv.read() is None
        # and the motor is never driven: every command goes out as a hold
        drv.write(FeederCommand(pwm=0.5))
        wait_until(lambda: board.commands_received >= 1, what="a command at the board")
        assert board.applied == FeederCommand.hold()
        assert all(cmd == FeederCommand.hold() for _, cmd in board.command_log)
        assert drv.status().state == LinkState.FAULT  # latched
    finally:
        drv.close()


def test_config_nak_refuses_to_run(pty_port: PtyPort, quiet_board: FeederBoardEmulator) -> None:
    board = quiet_board
    board.nak_config = True
    board.start()
    drv = _driver(pty_port)
    try:
        wait_until(lambda: drv.status().state == LinkState.FAULT, what="FAULT")
        assert "refused the configuration" in drv.status().detail
        sent0 = board.frames_sent
        wait_until(lambda: board.frames_sent >= sent0 + 5)
        assert drv.read() is None
    finally:
        drv.close()


def test_no_config_ack_no_feedback_and_the_request_is_repeated(
    pty_port: PtyPort, quiet_board: FeederBoardEmulator
) -> None:
    board = quiet_board
    board.answer_config = False  # e.g. firmware that ignores TCCFG
    board.start()
    drv = _driver(pty_port)
    try:
        wait_until(lambda: board.configs_received >= 2, what="TCCFG repeated")
        assert drv.status().state == LinkState.CONNECTING
        assert "TCCFA" in drv.status().detail
        assert board.frames_sent >= 5 and drv.read() is None
        board.answer_config = True
        wait_until(lambda: drv.status().state == LinkState.OPEN, what="OPEN once acknowledged")
        wait_until(lambda: drv.read() is not None, what="feedback after the ack")
        drv.write(FeederCommand(pwm=0.3))
        wait_until(lambda: board.applied.pwm == 0.3, what="commands pass once configured")
    finally:
        drv.close()


def test_matching_ack_after_a_reconnect_is_judged_again(
    pty_port: PtyPort, quiet_board: FeederBoardEmulator
) -> None:
    """A board replaced (or reflashed) while unplugged is checked again when it comes back."""
    board = quiet_board
    board.start()
    drv = _driver(pty_port)
    try:
        wait_until(lambda: drv.status().state == LinkState.OPEN and drv.read() is not None)
        assert drv.config_ack is not None and drv.config_ack.watchdog_ms == 250
        pty_port.vanish()
        wait_until(lambda: drv.status().state == LinkState.LOST, what="LOST")
        before = drv.read()
        board.config_ack_override = {"watchdog_ms": 1000}
        pty_port.reappear()
        wait_until(lambda: drv.status().state == LinkState.FAULT, what="FAULT after reconnect")
        assert "watchdog_ms" in drv.status().detail
        sent0 = board.frames_sent
        wait_until(lambda: board.frames_sent >= sent0 + 10)
        assert drv.read() is before  # the pre-unplug sample only ages: stale for the core
    finally:
        drv.close()


# --- absurd but CRC-valid feedback -----------------------------------------------------------


def test_absurd_feedback_is_delivered_as_is_and_out_of_range_is_a_bad_frame(
    driver: SerialFeederBoard, board: FeederBoardEmulator
) -> None:
    wait_until(lambda: driver.read() is not None, what="first sample")
    r = 0.04  # the emulator motor's (and the driver's default) wheel radius

    def newest_after(seq: int) -> object:
        wait_until(lambda: driver.read().seq > seq + 1, what="fresh samples")  # type: ignore[union-attr]
        return driver.read()

    seq = driver.read().seq  # type: ignore[union-attr]
    ticks0 = driver.read().encoder_ticks  # type: ignore[union-attr]
    for kind in FeederBoardEmulator.ABSURD_KINDS:
        board.inject_absurd(kind, wheel_radius_m=r)
    fb = newest_after(seq)
    assert fb.wheel_speed_rad_s * r == pytest.approx(40.0)  # type: ignore[attr-defined]
    assert fb.motor_current_a == 100.0  # type: ignore[attr-defined]
    assert fb.supply_voltage_v == 0.0  # type: ignore[attr-defined]
    assert fb.encoder_ticks - ticks0 >= 1_000_000_000  # type: ignore[attr-defined]
    # delivered as it came: the plausibility verdict is the core's (controller/)
    assert driver.status().state == LinkState.OPEN

    # beyond the protocol's declared ranges: refused by the decoder, counted, not delivered
    stats = driver.decoder.stats
    range0, bad0 = stats.reasons.get("range", 0), driver.status().frames_bad
    for field, value in (
        ("motor_current_ma", 100_001),  # 100.001 A: the wire format stops at +-100 A
        ("supply_mv", -1),
        ("wheel_speed_mrad_s", 1_000_001),
        ("pwm_permille", 1001),
        ("faults", 64),
    ):
        board.clear_absurd()
        board.feedback_override = {field: value}
        sent0 = board.frames_sent
        wait_until(lambda n=sent0: board.frames_sent >= n + 3, what=f"{field} frames")
        wait_until(lambda n=range0: stats.reasons.get("range", 0) >= n + 3, what=f"{field} refused")
        range0 = stats.reasons["range"]
        latest = driver.read()
        assert latest is not None
        assert latest.motor_current_a <= 100.0 and latest.supply_voltage_v >= 0.0
        assert abs(latest.wheel_speed_rad_s) <= 1000.0 and abs(latest.pwm_applied) <= 1.0
        assert int(latest.faults) <= 63
    assert driver.status().frames_bad - bad0 >= 15
    board.clear_absurd()
    seq = driver.read().seq  # type: ignore[union-attr]
    fb = newest_after(seq)
    assert fb.supply_voltage_v == 12.0  # type: ignore[attr-defined]
