"""The shipped firmware (hardware/firmware/feeder_board/feeder_board.ino, built for the Uno with
avr-gcc and Debian's Arduino core) on simavr's ATmega328P at 16 MHz, against the real host
driver and runtime (issue 13). Times marked "MCU" are the emulated MCU's clock (cycles / 16 MHz),
read from the harness: the firmware's own millis(), Timer0, UART and interrupts, not a shim's."""

from __future__ import annotations

import asyncio
import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import serial

from app.runtime.api import RuntimeSnapshot
from app.runtime.clock import RealTimeClock
from app.runtime.factory import build_hardware_parts
from app.runtime.runtime import Runtime
from controller.commands import AlarmCode, Mode, Release, SetMode
from controller.signals import FeederCommand, FeederFault
from hardware.feeder_board import SerialFeederBoard
from hardware.firmware.hil.board import HilBoard, PinState, PlantCoupling
from hardware.framing import crc16_ccitt
from tests.firmware_hil.conftest import PlantRig
from tests.hardware.conftest import wait_until
from tests.hardware.test_e2e_links import rig_config

pytestmark = pytest.mark.slow

TICKS_PER_REV = 2048  # the tank plant's encoder (tank_scenario)
Hil = tuple[HilBoard, PlantCoupling]


@pytest.fixture
def driver(hil: Hil) -> Iterator[SerialFeederBoard]:
    drv = SerialFeederBoard(hil[0].path, ticks_per_rev=TICKS_PER_REV, watchdog_ms=250)
    drv.open()
    try:
        yield drv
    finally:
        drv.close()


def drive_until(drv: SerialFeederBoard, pwm: float, ok: Callable[[], bool], what: str) -> None:
    """Command ``pwm`` at the control loop's 25 Hz until ``ok()``."""
    deadline = time.monotonic() + 15.0
    while not ok():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        drv.write(FeederCommand(pwm=pwm))
        time.sleep(0.04)


def faults(drv: SerialFeederBoard) -> FeederFault:
    fb = drv.read()
    assert fb is not None
    return FeederFault(int(fb.faults))


# --------------------------------------------------------------------------------------------
# watchdog
# --------------------------------------------------------------------------------------------


def measure_trip(board: HilBoard, drv: SerialFeederBoard) -> tuple[float, float]:
    """Drive, stop commanding, return (trip, recovery) in MCU ms: last CMD byte -> BRAKE pin
    high, then next CMD byte -> BRAKE pin low."""
    drive_until(
        drv,
        0.3,
        lambda: (st := board.state) is not None and st.brake == 0 and st.duty == 76,
        "the firmware driving at 30 %",
    )  # 300 permille * 255 / 1000 = 76 on OCR1A
    for _ in range(10):  # steady commands at 25 Hz
        drv.write(FeederCommand(pwm=0.3))
        time.sleep(0.04)
    fb = drv.read()
    assert fb is not None and fb.faults == FeederFault.NONE and fb.pwm_applied == 0.3
    rises = len(board.brake_rises)
    st = board.wait_state(lambda s: len(board.brake_rises) > rises, 5.0, "watchdog brake")
    trip_ms = (st.brake_rise_us - st.last_cmd_us) / 1000.0
    assert st.duty == 0 and st.brake == 1
    wait_until(lambda: FeederFault.WATCHDOG in faults(drv), 2.0, "WATCHDOG bit at the host")
    fb = drv.read()
    assert fb is not None and fb.brake_engaged and fb.pwm_applied == 0.0
    # recovery: the next valid command releases the brake at once
    frames = st.cmd_frames
    drv.write(FeederCommand(pwm=0.3))
    st = board.wait_state(
        lambda s: s.cmd_frames > frames and s.brake == 0 and s.brake_fall_us > s.last_cmd_us - 1,
        5.0,
        "brake released",
    )
    recovery_ms = (st.brake_fall_us - st.last_cmd_us) / 1000.0
    drive_until(drv, 0.3, lambda: faults(drv) == FeederFault.NONE, "WATCHDOG bit clear")
    return trip_ms, recovery_ms


def test_watchdog_trips_on_the_mcu_clock_and_recovers(hil: Hil) -> None:
    board, _ = hil
    drv = SerialFeederBoard(board.path, ticks_per_rev=TICKS_PER_REV, watchdog_ms=250)
    drv.open()
    try:
        wait_until(lambda: drv.read() is not None, 20.0, "feedback from the firmware")
        assert drv.firmware == "tc-fb-1.1"
        fb = drv.read()
        assert fb is not None and FeederFault.WATCHDOG in fb.faults and fb.brake_engaged
        st = board.state
        assert st is not None and st.brake == 1 and st.duty == 0  # power-up: held
        trip_ms, recovery_ms = measure_trip(board, drv)
    finally:
        drv.close()
    # another watchdog through CFG: the firmware applies it
    drv = SerialFeederBoard(board.path, ticks_per_rev=TICKS_PER_REV, watchdog_ms=100)
    drv.open()
    try:
        wait_until(lambda: drv.config_ack is not None, 20.0, "CFA")
        assert drv.config_ack is not None and drv.config_ack.watchdog_ms == 100
        trip100_ms, _ = measure_trip(board, drv)
    finally:
        drv.close()
    print(
        f"\nfirmware watchdog (MCU clock): 250 ms -> trips {trip_ms:.2f} ms after the last "
        f"command, 100 ms -> {trip100_ms:.2f} ms; next command releases the brake after "
        f"{recovery_ms:.3f} ms; sim lag max {board.max_lag_us / 1000:.1f} ms"
    )
    # docs/feeder-protocol.md: never early, at most 10 ms late
    assert 250.0 < trip_ms <= 260.0
    assert 100.0 < trip100_ms <= 110.0
    assert 0.0 <= recovery_ms < 2.0


def test_payout_and_haul_in_through_the_pins_and_the_plant(
    hil: Hil, driver: SerialFeederBoard
) -> None:
    """DIR HIGH and rising ticks both mean payout (the firmware README's wiring rule): the
    pins drive the plant's wheel, its encoder edges come back through INT0/INT1."""
    board, _ = hil
    drv = driver
    wait_until(lambda: drv.config_ack is not None and drv.read() is not None, 20.0, "configured")
    drive_until(drv, 0.4, lambda: (f := drv.read()) is not None and f.wheel_speed_rad_s > 5.0,
                "paying out")  # fmt: skip
    st = board.state
    assert st is not None and st.direction == 1 and st.duty == 102 and st.enable == 1
    fb = drv.read()
    assert fb is not None and 11.0 < fb.supply_voltage_v <= 12.1  # 12 V less the sag
    before = fb.encoder_ticks
    drive_until(drv, -0.5, lambda: (f := drv.read()) is not None and f.encoder_ticks < before - 500,
                "hauling in")  # fmt: skip
    st = board.state
    assert st is not None and st.direction == 0 and st.duty == 127
    fb = drv.read()
    assert fb is not None and fb.wheel_speed_rad_s < -1.0 and fb.pwm_applied == -0.5
    # enable=0: the driver off (free-wheel), brake off
    deadline = time.monotonic() + 10.0
    while not ((b := board.state) is not None and b.enable == 0 and b.brake == 0 and b.duty == 0):
        assert time.monotonic() < deadline, f"no free-wheel at the pins: {b}"
        drv.write(FeederCommand(pwm=0.0, enable=False))
        time.sleep(0.04)


# --------------------------------------------------------------------------------------------
# NAK
# --------------------------------------------------------------------------------------------

NAK_RE = re.compile(rb"\$TCNAK,1,(\d+),(\d+)\*[0-9A-F]{4}")
# firmware 1.1 (issue 20): seq, boot counter, reset cause, firmware
PONG_RE = re.compile(rb"\$TCPONG,1,(\d+),(?:\d+,\d+,)?([A-Za-z0-9_.-]+)\*[0-9A-F]{4}")


def frame(body: bytes) -> bytes:
    return b"$" + body + b"*%04X\r\n" % crc16_ccitt(body)


def test_firmware_naks_bad_version_and_values_and_ignores_them(hil: Hil) -> None:
    board, _ = hil
    refused = [
        (b"TCCFG,1,9,2048,10,50", 9, 2),  # watchdog_ms below 50
        (b"TCCMD,2,10,0,1,0", 10, 1),  # version 2
        (b"TCCMD,1,11,1001,1,0", 11, 2),  # pwm beyond 1000 permille
        (b"TCCMD,1,12,nan,1,0", 12, 2),
        (b"TCCMD,1,13,+500,1,0", 13, 2),
        (b"TCCMD,1,14,500,1", 14, 2),  # field missing
        (b"TCCMD,1,15,500,2,0", 15, 2),  # enable not 0/1
        (b"TCXYZ,1,16", 16, 3),  # unknown type
    ]
    with serial.Serial(board.path, 115200, timeout=0.05) as port:
        buf = b""
        for body, _, _ in refused:
            port.write(frame(body))
            time.sleep(0.03)  # one frame per control tick or so
        port.write(b"$TCPING,1,17*0000\r\n")  # wrong CRC: dropped silently
        port.write(frame(b"TCPING,1,18"))
        deadline = time.monotonic() + 10.0
        while len(NAK_RE.findall(buf)) < len(refused) or not PONG_RE.search(buf):
            assert time.monotonic() < deadline, f"answers missing: {buf[-400:]!r}"
            buf += port.read(4096)
        naks = [(int(s), int(c)) for s, c in NAK_RE.findall(buf)]
        assert naks == [(seq, code) for _, seq, code in refused]
        assert [int(s) for s, _ in PONG_RE.findall(buf)] == [18]  # 17 had a bad CRC
        # none of the refused commands fed the watchdog or moved the motor
        st = board.state
        assert st is not None and st.brake == 1 and st.duty == 0
        fbs = re.findall(rb"\$TCFB,1,\d+,\d+,-?\d+,-?\d+,-?\d+,-?\d+,\d+,(\d+),", buf)
        assert fbs and all(int(f) & int(FeederFault.WATCHDOG) for f in fbs)
        # a valid command does (the same test can fail the other way)
        port.write(frame(b"TCCMD,1,19,500,1,0"))
        board.wait_state(lambda s: s.brake == 0 and s.duty == 127, 5.0, "motor at 50 %")


FB_MS_RE = re.compile(rb"\$TCFB,1,\d+,(\d+),")


@pytest.mark.parametrize("rate_hz", [50, 150, 30])
def test_feedback_comes_at_the_configured_rate_on_the_mcu_clock(hil: Hil, rate_hz: int) -> None:
    """CFA acknowledges rate_hz; the FB frames must then come at that rate (their own board_ms
    stamps, the firmware's millis()), also when 1000 / rate_hz is not a whole number of ms."""
    board, _ = hil
    board.set_adc(1, 4000)
    with serial.Serial(board.path, 115200, timeout=0.05) as port:
        board.wait_state(lambda s: s.t_us > 100_000, 10.0, "firmware booted")
        port.write(frame(b"TCCFG,1,1,2048,250,%d" % rate_hz))
        buf, deadline = b"", time.monotonic() + 30.0
        while b"TCCFA" not in buf:
            assert time.monotonic() < deadline, buf[-300:]
            buf += port.read(4096)
        buf = buf[buf.index(b"TCCFA") :]
        t0_us = board.wait_state(lambda s: True).t_us
        board.wait_state(lambda s: s.t_us > t0_us + 2_000_000, 30.0, "2 s of MCU time")
        buf += port.read(100_000)
    stamps = [int(ms) for ms in FB_MS_RE.findall(buf)][1:]  # from the first full period on
    rate = (len(stamps) - 1) * 1000.0 / (stamps[-1] - stamps[0])
    print(f"\nrate_hz {rate_hz}: {len(stamps)} FB frames at {rate:.2f} Hz (MCU clock)")
    assert rate == pytest.approx(rate_hz, rel=0.005)


# --------------------------------------------------------------------------------------------
# command rate vs the 64-byte RX ring
# --------------------------------------------------------------------------------------------


def test_host_command_rate_never_overflows_the_rx_ring(hil: Hil, driver: SerialFeederBoard) -> None:
    """The driver at 4x the control loop's rate (100 Hz), every command a new duty, while the
    wheel turns (encoder interrupts) and the firmware reports at 50 Hz: every command reaches
    the firmware and is acted on (a new OCR1A value, in order), none lost in the ring."""
    board, _ = hil
    drv = driver
    wait_until(lambda: drv.config_ack is not None and drv.read() is not None, 20.0, "configured")
    drive_until(drv, 0.2, lambda: faults(drv) == FeederFault.NONE, "running")
    sent0, frames0 = drv.commands_sent, board.state.cmd_frames  # type: ignore[union-attr]
    board.pwm_events.clear()
    duties = [100 + (k % 60) for k in range(300)]  # OCR1A 100..159: distinct neighbours
    for duty in duties:
        permille = -(-duty * 1000 // 255)  # smallest permille with permille * 255 // 1000 = duty
        drv.write(FeederCommand(pwm=permille / 1000.0))
        time.sleep(0.01)
    time.sleep(0.2)  # the driver's writer thread done (its one-slot mailbox may skip writes)
    sent = drv.commands_sent - sent0
    st = board.wait_state(lambda s: s.cmd_frames - frames0 >= sent, 5.0, "all delivered")
    t_us = st.t_us
    st = board.wait_state(lambda s: s.t_us > t_us + 20_000, 5.0, "20 ms of MCU time")
    sent = drv.commands_sent - sent0
    delivered = st.cmd_frames - frames0
    acted = [v for _, v in board.pwm_events]
    print(
        f"\n{len(duties)} commands written at 100 Hz, {sent} CMD frames sent, {delivered} "
        f"delivered to the UART, {len(acted)} acted on (new OCR1A); RX ring peak "
        f"{st.rx_peak}/64 bytes, {st.rx_drop} dropped; sim lag max {board.max_lag_us / 1000:.1f} ms"
    )
    # (the driver does not count a write that pyserial timed out on a loaded machine, though
    # its bytes went out: delivered may exceed sent; it can never be less)
    assert sent >= 0.8 * len(duties) and sent <= delivered <= len(duties)
    assert st.rx_drop == 0 and st.rx_peak < 63
    # each acted on in order with its own duty; two frames parsed in one pass of loop() (they
    # can arrive that close when the emulator catches up with the wall clock) apply the newest
    it = iter(duties)
    assert all(any(v == d for d in it) for v in acted) and acted[-1] == duties[-1]
    assert len(acted) >= 0.8 * delivered  # (95-100 % here; less when the emulator caught up)
    drv.write(FeederCommand.hold())


def test_back_to_back_commands_fit_the_ring_but_a_ping_flood_does_not(hil: Hil) -> None:
    """The firmware's limit at line rate (117 647 baud, no gap between frames): 64 CMD frames
    back to back (1.6 kB) all reach the parser, the newest applied, the ring never near full;
    a flood of PINGs, whose PONGs are longer than the PINGs and block the loop in Serial.write,
    overflows the ring and loses frames, and the monitor sees it (so the rate test above can
    fail)."""
    board, _ = hil
    board.set_adc(1, 4000)
    with serial.Serial(board.path, 115200, timeout=0.05) as port:
        board.wait_state(lambda s: s.t_us > 300_000, 10.0, "firmware booted")
        st0 = board.state
        assert st0 is not None
        board.pwm_events.clear()
        duties = [100 + k % 50 for k in range(64)]
        port.write(b"".join(frame(b"TCCMD,1,%d,%d,1,0" % (k, -(-d * 1000 // 255)))
                            for k, d in enumerate(duties)))  # fmt: skip
        st = board.wait_state(lambda s: s.cmd_frames - st0.cmd_frames >= 64, 10.0, "64 CMD")
        t_us = st.t_us
        st = board.wait_state(lambda s: s.t_us > t_us + 20_000, 5.0, "20 ms of MCU time")
        assert st.rx_drop == st0.rx_drop and st.rx_peak < 48
        acted = [v for _, v in board.pwm_events]
        # several frames parsed in one pass of loop(): the newest one is applied (newest wins)
        it = iter(duties)
        assert acted[-1] == duties[-1] and all(any(v == d for d in it) for v in acted)
        cmd_peak = st.rx_peak
        port.read(100000)
        pings = b"".join(frame(b"TCPING,1,%d" % k) for k in range(32))
        port.write(pings)
        buf, deadline = b"", time.monotonic() + 3.0
        while time.monotonic() < deadline:
            buf += port.read(100000)
        st = board.state  # type: ignore[assignment]
    pongs = len(PONG_RE.findall(buf))
    print(
        f"\n64 CMD back to back: none lost, ring peak {cmd_peak}/64; 32 PINGs back to back: "
        f"{pongs} PONGs, {st.rx_drop - st0.rx_drop} bytes dropped, ring peak {st.rx_peak}/64"
    )
    assert st.rx_drop > st0.rx_drop and pongs < 32


def test_overcurrent_latches_instead_of_pulsing_a_jammed_motor(
    hil: Hil, driver: SerialFeederBoard
) -> None:
    """A jammed wheel: 9 A whenever the bridge drives, none when it is braked. The firmware
    must stop driving at the trip and stay stopped, with OVERCURRENT in every FB, until the
    host commands a hold; not release the brake again as soon as the current has fallen."""
    board, coupling = hil
    drv = driver
    plain = coupling.step

    def jammed(b: HilBoard, st: PinState) -> None:
        driving = st.duty > 0 and st.brake == 0 and st.enable == 1
        coupling.current_override_a = 9.0 if driving else 0.0
        plain(b, st)

    coupling.step = jammed  # type: ignore[method-assign]
    wait_until(lambda: drv.config_ack is not None and drv.read() is not None, 20.0, "configured")
    rises = len(board.brake_rises)
    drive_until(drv, 0.5, lambda: len(board.brake_rises) > rises, "the overcurrent trip")
    tripped = board.state
    assert tripped is not None
    seen: list[FeederFault] = []
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:  # the host keeps commanding 50 %
        drv.write(FeederCommand(pwm=0.5))
        time.sleep(0.04)
        seen.append(faults(drv))
    st = board.state
    assert st is not None
    print(
        f"\njammed motor, host commanding 50 % for 1 s after the trip: brake released "
        f"{len(board.brake_rises) - rises - 1} more times; FB faults {sorted(set(map(int, seen)))}"
    )
    assert st.brake_fall_us == tripped.brake_fall_us  # never released again
    assert all(FeederFault.OVERCURRENT in f for f in seen[3:])
    # the host's hold acknowledges it; the next drive command trips again, once
    drv.write(FeederCommand.hold())
    wait_until(lambda: FeederFault.OVERCURRENT not in faults(drv), 3.0, "OVERCURRENT cleared")
    rises = len(board.brake_rises)
    drive_until(drv, 0.5, lambda: len(board.brake_rises) > rises, "tripping again")


def test_releasing_the_estop_does_not_restart_the_motor(
    hil: Hil, driver: SerialFeederBoard
) -> None:
    """Resetting an emergency stop must not restart the machine by itself (IEC 60204-1 9.2.5.4):
    after the e-stop loop closes again the motor stays braked, ESTOP still reported, whatever
    the host last commanded, until the host commands a hold."""
    board, _ = hil
    drv = driver
    wait_until(lambda: drv.config_ack is not None and drv.read() is not None, 20.0, "configured")
    drive_until(drv, 0.4, lambda: (b := board.state) is not None and b.brake == 0, "driving")
    board.set_estop(True)
    drive_until(drv, 0.4, lambda: FeederFault.ESTOP in faults(drv), "ESTOP")
    assert board.wait_state(lambda s: True).brake == 1
    board.set_estop(False)
    st = board.wait_state(lambda s: True)
    t_end = time.monotonic() + 0.6
    seen: list[FeederFault] = []
    while time.monotonic() < t_end:  # the host has not reacted: still commanding 40 %
        drv.write(FeederCommand(pwm=0.4))
        time.sleep(0.04)
        seen.append(faults(drv))
    now = board.state
    assert now is not None and now.brake == 1 and now.brake_fall_us == st.brake_fall_us
    assert all(FeederFault.ESTOP in f for f in seen[3:])
    drv.write(FeederCommand.hold())  # the host acknowledges: then it may drive again
    wait_until(lambda: FeederFault.ESTOP not in faults(drv), 3.0, "ESTOP cleared")
    drive_until(drv, 0.4, lambda: (b := board.state) is not None and b.brake == 0, "driving again")


# --------------------------------------------------------------------------------------------
# fault bits through the runtime (the host's reaction) and the length limit
# --------------------------------------------------------------------------------------------


async def until(
    rt: Runtime, predicate: Callable[[RuntimeSnapshot], bool], timeout_s: float, what: str
) -> RuntimeSnapshot:
    deadline = time.monotonic() + timeout_s
    while True:
        snap = rt.latest()
        if predicate(snap):
            return snap
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}: {snap}")
        await asyncio.sleep(0.01)


def alarms(s: RuntimeSnapshot) -> set[AlarmCode]:
    return {a.code for a in s.status.alarms}


def board_faults(s: RuntimeSnapshot) -> FeederFault:
    return FeederFault(int(s.feeder.faults)) if s.feeder is not None else FeederFault.NONE


def build_runtime(tmp: Path, board: HilBoard, rig: PlantRig) -> tuple[Runtime, float]:
    world = rig.emus.world
    assert world is not None
    sc = world.plant.scenario
    with world.lock:
        length0 = float(sc.deployed_length_m) + world.plant.feeder.ticks * sc.feeder.metres_per_tick
    plant = {
        "deployed_length_m": round(length0, 3),
        "wheel_radius_m": sc.feeder.wheel_radius_m,
        "ticks_per_rev": sc.feeder.ticks_per_rev,
        "max_line_speed_m_s": sc.feeder.max_line_speed_m_s,
    }
    max_length_m = round(length0 + 1.5, 3)
    cfg = rig_config(tmp, board.path, rig.udp_port, plant, max_length_m=max_length_m)
    rig_parts, core, _ = build_hardware_parts(cfg)
    return Runtime(rig_parts, core, 25.0, RealTimeClock()), max_length_m


def test_fault_bits_from_the_firmware_and_the_hosts_reaction(
    hil: Hil, plant_rig: PlantRig, tmp_path: Path
) -> None:
    board, coupling = hil
    rt, max_length_m = build_runtime(tmp_path, board, plant_rig)
    reactions: dict[str, float] = {}

    async def held_for(fault: FeederFault, what: str) -> RuntimeSnapshot:
        s = await until(rt, lambda s: fault in board_faults(s), 3.0, f"{what} bit")
        s = await until(rt, lambda s: AlarmCode.FEEDER_FAULT in alarms(s), 2.0, "FEEDER_FAULT")
        assert s.status.failsafe and s.status.pwm_command == 0.0
        return s

    async def calm(what: str, latched: bool = True) -> None:
        """The bit clears at the board, the fault stays latched at the host (issue 20) until
        a person re-selects a mode: then the feeder runs again. (The power-up WATCHDOG bit, in
        hold, latches nothing: nothing was running.)"""
        s = await until(rt, lambda s: board_faults(s) == FeederFault.NONE, 5.0, f"{what} bit")
        await asyncio.sleep(0.3)
        s = rt.latest()
        assert s.status.rearm_required == latched and s.status.mode == Mode.HOLD, alarms(s)
        again = SetMode(Mode.LENGTH, target_length_m=s.status.length_m, source="test")
        answer = await rt.submit(again)
        assert answer.accepted, answer.reason
        await until(
            rt,
            lambda s: (
                not s.status.failsafe
                and not s.status.rearm_required
                and AlarmCode.FEEDER_FAULT not in alarms(s)
            ),
            5.0,
            f"{what} re-armed",
        )

    async def main() -> None:
        await rt.start()
        try:
            await until(rt, lambda s: s.feeder is not None and s.vehicle is not None, 20, "inputs")
            await calm("power-up WATCHDOG", latched=False)
            length = rt.latest().status.length_m
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=length + 0.3))
            assert answer.accepted, answer.reason

            # overcurrent: the firmware holds the motor itself (BRAKE pin), the host holds too
            coupling.current_override_a = 9.0
            s = await held_for(FeederFault.OVERCURRENT, "OVERCURRENT")
            st = board.state
            assert st is not None and st.brake == 1 and st.duty == 0
            assert s.feeder is not None and s.feeder.motor_current_a > 8.0
            coupling.current_override_a = None
            await calm("OVERCURRENT")

            # undervoltage: flagged by the firmware (it does not brake for it); the host holds
            coupling.supply_override_v = 9.5
            s = await held_for(FeederFault.UNDERVOLTAGE, "UNDERVOLTAGE")
            assert s.feeder is not None and s.feeder.supply_voltage_v < 10.5
            await until(
                rt, lambda s: (b := board.state) is not None and b.duty == 0, 2.0, "duty 0 pins"
            )
            coupling.supply_override_v = None
            await calm("UNDERVOLTAGE")

            # e-stop loop opened: the firmware brakes, the host holds
            board.set_estop(True)
            await held_for(FeederFault.ESTOP, "ESTOP")
            st = board.state
            assert st is not None and st.brake == 1
            board.set_estop(False)
            await calm("ESTOP")

            # a lost encoder edge (illegal quadrature transition): ENCODER, latched until the
            # next CFG, i.e. until the port is reopened
            board.glitch_encoder()
            await held_for(FeederFault.ENCODER, "ENCODER")
            await asyncio.sleep(0.5)
            assert FeederFault.ENCODER in board_faults(rt.latest())  # latched
            rt_rig = rt.rig
            drv = rt_rig.feeder  # type: ignore[attr-defined]
            drv._serial.close()  # the port drops: the driver reopens it and sends CFG
            await calm("ENCODER (after the reconnect's CFG)")

            # a stalled encoder (no edges while driving): the host's stall detector stops it
            length = rt.latest().status.length_m
            target = min(length + 0.9, max_length_m - 0.1)
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=target))
            assert answer.accepted, answer.reason
            await until(rt, lambda s: abs(s.status.pwm_command) >= 0.3, 6.0, "driving")
            coupling.encoder_frozen = True
            t_cut = time.monotonic()
            s = await until(rt, lambda s: AlarmCode.ENCODER_STALL in alarms(s), 3.0, "stall")
            assert s.status.pwm_command == 0.0
            b = board.wait_state(lambda b: b.duty == 0, 2.0, "motor off at the pins")
            reactions["encoder stall -> duty 0 at the pins (s)"] = time.monotonic() - t_cut
            del b
            coupling.encoder_frozen = False
            answer = await rt.submit(SetMode(Mode.HOLD, source="test"))
            assert answer.accepted, answer.reason
            await until(rt, lambda s: AlarmCode.ENCODER_STALL not in alarms(s), 3.0, "clear")

            # length limit with the firmware's own encoder count
            refused = await rt.submit(Release(length_m=3.0, speed_m_s=0.3, source="test"))
            assert not refused.accepted and "above the maximum" in refused.reason
            peak = [0.0]
            rt.add_observer(lambda s: peak.__setitem__(0, max(peak[0], s.status.length_m)))
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=max_length_m))
            assert answer.accepted, answer.reason
            await until(rt, lambda s: AlarmCode.LENGTH_MAX in alarms(s), 15.0, "LENGTH_MAX")
            s = await until(
                rt,
                lambda s: (
                    abs(s.status.line_speed_m_s) < 0.02
                    and abs(s.status.length_m - max_length_m) <= 0.02
                ),
                5.0,
                "the line stopped at the maximum",
            )
            reactions["length limit overshoot (m)"] = peak[0] - max_length_m
            reactions["sim lag max (ms)"] = board.max_lag_us / 1000.0
            assert peak[0] - max_length_m < 0.1
            # that length is the firmware's own count of the edges the wheel made
            st = board.state
            assert st is not None and s.feeder is not None
            assert abs(s.feeder.encoder_ticks - st.encoder) <= 50
        finally:
            await rt.stop()

    asyncio.run(main())
    assert rt.tick_errors == 0
    st = board.state
    assert st is not None and st.rx_drop == 0
    print(f"\n{reactions}; RX ring peak {st.rx_peak}/64, {st.cmd_frames} CMD frames delivered")


def test_pin_state_is_the_h_bridge_command() -> None:
    base = PinState(0, 76, 1, 0, 1, 1, 0, 0, 0, 0, 0, -1, -1, -1, 0)
    assert base.command() == FeederCommand(pwm=76 / 255)
    assert PinState(*(0, 76, 0, 0, 1, 1, *[0] * 9)).command() == FeederCommand(pwm=-76 / 255)
    assert PinState(*(0, 76, 1, 1, 1, 1, *[0] * 9)).command() == FeederCommand.hold()
    off = PinState(*(0, 76, 1, 0, 0, 1, *[0] * 9)).command()
    assert off == FeederCommand(pwm=0.0, enable=False, brake=False)


def test_an_mcu_reset_in_length_mode_holds_and_doubts_the_length(
    hil: Hil, plant_rig: PlantRig, tmp_path: Path
) -> None:
    """Issue 20 through the real firmware: the emulated ATmega resets (simavr's avr_reset,
    MCUSR brown-out) while length mode pays out. The firmware boots again: its boot counter
    one on in EEPROM, TCBOOT, the count from 0, its clock from 0. The host holds the feeder,
    latched, keeps the length and doubts it; length mode is refused until it is proven, so no
    cable is paid out again."""
    board, _ = hil
    rt, max_length_m = build_runtime(tmp_path, board, plant_rig)
    world = plant_rig.emus.world
    assert world is not None
    mpt = world.plant.scenario.feeder.metres_per_tick

    def true_ticks() -> int:
        with world.lock:
            return int(world.plant.feeder.ticks)

    async def main() -> dict[str, float]:
        await rt.start()
        try:
            await until(rt, lambda s: s.feeder is not None and s.vehicle is not None, 20, "inputs")
            drv = rt.rig.feeder  # type: ignore[attr-defined]
            await until(rt, lambda s: drv.boot_count is not None, 5.0, "the boot counter")
            boot = drv.boot_count
            length = rt.latest().status.length_m
            target = min(length + 1.2, max_length_m - 0.1)
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=target))
            assert answer.accepted, answer.reason
            await until(rt, lambda s: s.status.line_speed_m_s > 0.2, 6.0, "paying out")
            before_m = rt.latest().status.length_m
            t_reset = time.monotonic()
            board.reset(4)
            s = await until(
                rt, lambda s: AlarmCode.BOARD_RESTARTED in alarms(s), 10.0, "BOARD_RESTARTED"
            )
            reaction_s = time.monotonic() - t_reset
            assert s.status.mode == Mode.HOLD and s.status.rearm_required
            assert not s.status.length_certain
            [doubt] = [a.message for a in s.status.alarms if a.code == AlarmCode.LENGTH_UNCERTAIN]
            assert f"boot {boot} -> {boot + 1}" in doubt and "BROWN_OUT" in doubt, doubt
            assert abs(s.status.length_m - before_m) < 0.5  # carried over, not the count's 0
            assert drv.boot_count == boot + 1
            ticks_held = true_ticks()
            refused = await rt.submit(SetMode(Mode.LENGTH, target_length_m=target))
            assert not refused.accepted and "not proven" in refused.reason
            await asyncio.sleep(3.0)
            paid_again_m = (true_ticks() - ticks_held) * mpt
            assert abs(paid_again_m) <= 0.3
            return {"reaction_s": reaction_s, "paid_again_m": paid_again_m}
        finally:
            await rt.stop()

    figures = asyncio.run(main())
    assert rt.tick_errors == 0
    print(f"\nMCU reset in length mode: {figures}")
