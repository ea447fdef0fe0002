"""Serial feeder driver against the board emulator over a real pseudo-terminal (pyserial)."""

from __future__ import annotations

import itertools
import math
import time

from controller.signals import FeederCommand, FeederFault
from hardware.emulators.feeder_board import FeederBoardEmulator, PtyPort
from hardware.feeder_board import SerialFeederBoard
from hardware.interfaces import FeederDriver, LinkState
from tests.hardware.conftest import wait_until


def test_driver_is_a_feeder_driver(driver: SerialFeederBoard) -> None:
    assert isinstance(driver, FeederDriver)


def test_samples_arrive_converted_to_si(
    driver: SerialFeederBoard, board: FeederBoardEmulator
) -> None:
    stamps: list[float] = []
    driver.clock = lambda: stamps.append(1000.0 + len(stamps)) or stamps[-1]  # type: ignore[func-returns-value]
    wait_until(lambda: driver.read() is not None, what="first sample")
    driver.write(FeederCommand(pwm=0.4))
    wait_until(lambda: (fb := driver.read()) is not None and fb.pwm_applied == 0.4, what="pwm 0.4")
    # compare one received sample field by field with the frame the board sent
    wait_until(lambda: board.last_frame_sent is not None)
    before = driver.read()
    assert before is not None
    wait_until(lambda: driver.read() is not before and driver.read().wheel_speed_rad_s > 1.0)  # type: ignore[union-attr]
    fb = driver.read()
    frame = board.last_frame_sent
    assert fb is not None and frame is not None
    if fb.encoder_ticks == frame.encoder_ticks:  # same sample (the board may have sent another)
        assert fb.wheel_speed_rad_s == frame.wheel_speed_mrad_s / 1000.0
        assert fb.motor_current_a == frame.motor_current_ma / 1000.0
    assert fb.supply_voltage_v == 12.0
    assert fb.pwm_applied == 0.4
    assert not fb.brake_engaged
    assert fb.faults == FeederFault.NONE
    assert fb.t_s in stamps  # stamped with the injected clock on reception
    assert driver.status().state == LinkState.OPEN
    assert driver.firmware == "tc-emu-1.1"
    assert driver.config_ack is not None and driver.config_ack.ticks_per_rev == 2048


def test_power_up_reports_watchdog_until_first_command(
    driver: SerialFeederBoard, board: FeederBoardEmulator
) -> None:
    wait_until(lambda: driver.read() is not None)
    fb = driver.read()
    assert fb is not None
    assert FeederFault.WATCHDOG in fb.faults and fb.brake_engaged and fb.pwm_applied == 0.0
    driver.write(FeederCommand(pwm=-0.25))
    wait_until(lambda: board.applied == FeederCommand(pwm=-0.25), what="command applied")
    wait_until(lambda: driver.read().faults == FeederFault.NONE)  # type: ignore[union-attr]


def test_sequence_numbers_increase(driver: SerialFeederBoard) -> None:
    wait_until(lambda: driver.read() is not None)
    seqs = []
    while len(seqs) < 10:
        fb = driver.read()
        assert fb is not None
        if not seqs or fb.seq != seqs[-1]:
            seqs.append(fb.seq)
        time.sleep(0.002)
    assert all(b > a for a, b in itertools.pairwise(seqs))


def test_nan_or_out_of_range_command_is_sent_as_hold(
    driver: SerialFeederBoard, board: FeederBoardEmulator
) -> None:
    wait_until(lambda: driver.read() is not None)  # port open (commands are not queued before)
    driver.write(FeederCommand(pwm=0.6))
    wait_until(lambda: board.applied.pwm == 0.6)
    driver.write(FeederCommand(pwm=math.nan))
    wait_until(lambda: board.applied == FeederCommand.hold(), what="hold")
    driver.write(FeederCommand(pwm=0.6))
    wait_until(lambda: board.applied.pwm == 0.6)
    driver.write(FeederCommand(pwm=3.0))
    wait_until(lambda: board.applied == FeederCommand.hold(), what="hold")


def test_watchdog_stops_the_motor_when_commands_stop(
    driver: SerialFeederBoard, board: FeederBoardEmulator
) -> None:
    wait_until(lambda: driver.read() is not None)
    for _ in range(20):  # 25 Hz commands for 0.8 s
        driver.write(FeederCommand(pwm=0.5))
        time.sleep(0.04)
    wait_until(lambda: driver.read().wheel_speed_rad_s > 10.0, what="motor running")  # type: ignore[union-attr]
    assert board.watchdog_trips == []
    last_write = time.monotonic()
    wait_until(lambda: board.watchdog_trips, timeout_s=2.0, what="watchdog trip")
    trip = board.watchdog_trips[0]
    reaction_ms = (trip.t_s - trip.last_command_t_s) * 1000.0
    print(f"watchdog reaction {reaction_ms:.1f} ms (configured 250 ms)")
    assert reaction_ms >= 250.0  # never early
    assert trip.last_command_t_s >= last_write - 0.5
    assert board.applied == FeederCommand.hold()
    wait_until(lambda: FeederFault.WATCHDOG in driver.read().faults)  # type: ignore[union-attr]
    wait_until(lambda: abs(driver.read().wheel_speed_rad_s) < 0.05, what="wheel stopped")  # type: ignore[union-attr]
    fb = driver.read()
    assert fb is not None and fb.brake_engaged and fb.pwm_applied == 0.0


def test_watchdog_time_is_configured_by_the_driver(pty_port: PtyPort) -> None:
    board = FeederBoardEmulator(pty_port).start()
    drv = SerialFeederBoard(pty_port.path, watchdog_ms=100, rate_hz=40)
    try:
        drv.open()
        wait_until(lambda: drv.config_ack is not None, what="config ack")
        assert drv.config_ack is not None and drv.config_ack.watchdog_ms == 100
        assert board.watchdog_ms == 100 and board.rate_hz == 40
        drv.write(FeederCommand(pwm=0.2))
        wait_until(lambda: board.watchdog_trips, what="watchdog trip")
        trip = board.watchdog_trips[0]
        assert (trip.t_s - trip.last_command_t_s) * 1000.0 >= 100.0
    finally:
        drv.close()
        board.stop()


def test_port_vanishes_and_reappears(
    driver: SerialFeederBoard, board: FeederBoardEmulator, pty_port: PtyPort
) -> None:
    wait_until(lambda: driver.read() is not None)
    first = driver.read()
    assert first is not None
    pty_port.vanish()
    wait_until(lambda: driver.status().state == LinkState.LOST, what="LOST")
    lost_sample = driver.read()
    assert lost_sample is not None  # the last sample stays; its stamp ages (core judges)
    driver.write(FeederCommand(pwm=0.3))  # returns at once while the port is gone
    pty_port.reappear()
    wait_until(lambda: driver.status().state == LinkState.OPEN, what="reopened")
    assert driver.status().reconnects == 1
    wait_until(lambda: driver.read().seq > lost_sample.seq, what="fresh sample")  # type: ignore[union-attr]
    fresh = driver.read()
    assert fresh is not None and fresh.t_s > lost_sample.t_s
    driver.write(FeederCommand(pwm=0.3))
    wait_until(lambda: board.applied.pwm == 0.3, what="command after reconnect")


def test_garbage_at_ten_percent_counts_and_samples_keep_flowing(
    driver: SerialFeederBoard, board: FeederBoardEmulator
) -> None:
    wait_until(lambda: driver.read() is not None)
    board.garbage_fraction = 0.10
    ok0, bad0 = driver.status().frames_ok, driver.status().frames_bad
    dropped0, missed0 = driver.decoder.stats.bytes_dropped, driver.frames_missed
    sent0, corrupted0 = board.frames_sent, board.frames_corrupted
    wait_until(lambda: board.frames_sent - sent0 >= 100, timeout_s=6.0, what="100 frames")
    board.garbage_fraction = 0.0
    settled = board.frames_sent + 2
    wait_until(lambda: board.frames_sent >= settled)  # no corrupted frame still in flight
    sent, corrupted = board.frames_sent - sent0, board.frames_corrupted - corrupted0
    wait_until(lambda: driver.status().frames_ok - ok0 >= sent - corrupted)
    wait_until(lambda: driver.frames_missed - missed0 >= corrupted, what="holes counted")
    st = driver.status()
    assert corrupted >= 3  # 10 % of >= 100 frames, binomial: P(< 3) is 2e-3 for the seeded rng
    # a corrupted line is counted as a bad frame, a line of pure noise as dropped bytes
    assert st.frames_bad - bad0 >= 1
    assert driver.decoder.stats.bytes_dropped - dropped0 > 0
    assert st.frames_ok - ok0 >= sent - corrupted  # every clean frame delivered
    # and no corrupted frame was accepted: the board's seq shows exactly one hole per frame
    assert driver.frames_missed - missed0 == corrupted
    assert st.state == LinkState.OPEN


def test_board_naks_a_refused_frame(driver: SerialFeederBoard, board: FeederBoardEmulator) -> None:
    from hardware.framing import crc16_ccitt

    wait_until(lambda: driver.read() is not None)
    body = b"TCCFG,1,7,2048,10,50"  # watchdog 10 ms is out of range: refused
    board_fd_writer = driver._serial  # the driver's own open port, as a host would write
    board_fd_writer.write(b"$" + body + b"*%04X\r\n" % crc16_ccitt(body))
    wait_until(lambda: driver.naks >= 1, what="NAK")
    assert board.watchdog_ms == 250  # configuration unchanged
