"""The emulated feeder board around the real firmware (issue 13): the simavr harness
(``feeder_hil.c``, built by ``scripts/firmware.sh build``) runs ``feeder_board.elf`` on an
ATmega328P at 16 MHz; this module starts it, reads its pins, drives its inputs, and couples its
motor outputs to the simulated plant's feeder (:class:`hardware.sim.feeder.FeederModel`, the one
DC-motor + wheel model of the project): the H-bridge pins become the plant's
:class:`FeederCommand`, the plant's encoder count walks the quadrature pins 2/3, its motor
current and supply voltage feed A0/A1 through the board's scaling.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controller.signals import FeederCommand

ROOT = Path(__file__).resolve().parents[3]
BUILD_DIR = ROOT / "build" / "firmware"
ELF = BUILD_DIR / "feeder_board.elf"
HARNESS = BUILD_DIR / "feeder_hil"
F_CPU_HZ = 16_000_000
# the sketch's electrical constants (feeder_board.ino) and the Uno's 10-bit ADC on 5 V AVCC
CURRENT_MA_PER_COUNT = 34.0
SUPPLY_MV_PER_COUNT = 14.66
ADC_VREF_MV = 5000
ADC_MAX = 1023


class FirmwareUnavailableError(RuntimeError):
    """The AVR toolchain, simavr or the build is missing (scripts/system-deps.sh + build)."""


def build(root: Path = ROOT, timeout_s: float = 300.0) -> str:
    """Run ``scripts/firmware.sh build``; returns its output. Raises with the reason if the
    tools are missing: the HIL tests must fail loudly, never skip (CI installs the tools)."""
    proc = subprocess.run(
        ["bash", str(root / "scripts" / "firmware.sh"), "build"],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    if proc.returncode != 0:
        out = f"{proc.stdout}{proc.stderr}"
        raise FirmwareUnavailableError(f"scripts/firmware.sh build failed:\n{out}")
    return proc.stdout


def symbol_address(elf: Path, name: str) -> int:
    """Data-space address (without the 0x800000 offset) of a symbol of the firmware."""
    nm = shutil.which("avr-nm")
    if nm is None:
        raise FirmwareUnavailableError("avr-nm not found (Debian package binutils-avr via gcc-avr)")
    out = subprocess.run([nm, str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & 0xFFFF
    raise FirmwareUnavailableError(f"{elf}: no symbol {name!r}")


def adc_mv_for_counts(counts: int) -> int:
    """The pin voltage (mV) for which simavr's ADC reads ``counts`` (it reads mV * 1023 / 5000)."""
    c = max(0, min(ADC_MAX, int(counts)))
    return min(ADC_VREF_MV, math.ceil(c * ADC_VREF_MV / ADC_MAX))


def current_mv(current_a: float) -> int:
    """A0 for a motor current (the VNH5019's CS output is the magnitude)."""
    if not math.isfinite(current_a):
        return ADC_VREF_MV
    return adc_mv_for_counts(round(abs(current_a) * 1000.0 / CURRENT_MA_PER_COUNT))


def supply_mv(supply_v: float) -> int:
    """A1 for a supply voltage through the board's 15 k / 4.7 k divider."""
    if not math.isfinite(supply_v):
        return 0
    return adc_mv_for_counts(round(max(0.0, supply_v) * 1000.0 / SUPPLY_MV_PER_COUNT))


def _raise_priority() -> None:
    """A real MCU has its CPU to itself: on a shared machine the harness asks for a little more
    than its share (nice -5) so that its time keeps up with the wall clock. Without the right to
    do so it runs at the normal priority; its lag is measured and reported either way."""
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, 0, min(-5, os.getpriority(os.PRIO_PROCESS, 0)))


@dataclass(frozen=True, slots=True)
class PinState:
    """One state line of the harness (MCU time in µs; -1 = never)."""

    t_us: int
    duty: int  # 0..255 on pin 9 (OCR1A, or the pin level outside PWM)
    direction: int  # pin 8: 1 = payout
    brake: int  # pin 10
    enable: int  # pin 11
    pwm_mode: int  # Timer1 drives pin 9
    encoder: int  # quadrature position the harness has reached
    rx_bytes: int
    rx_peak: int  # highest fill of the firmware's 64-byte Serial RX ring seen
    rx_drop: int  # bytes that arrived with that ring full
    cmd_frames: int  # CRC-valid TCCMD lines delivered to the UART
    last_cmd_us: int
    brake_rise_us: int
    brake_fall_us: int
    lag_us: int  # simulation behind the wall clock

    @staticmethod
    def parse(line: str) -> PinState:
        v = [int(x) for x in line.split()[1:]]
        return PinState(*v)

    def command(self) -> FeederCommand:
        """What the H-bridge does with these pins, as the plant's feeder command."""
        if self.brake:
            return FeederCommand.hold()
        if not self.enable:
            return FeederCommand(pwm=0.0, enable=False, brake=False)
        pwm = self.duty / 255.0
        return FeederCommand(pwm=pwm if self.direction else -pwm)


class HilBoard:
    """The harness process: ``path`` is the board's pty (open it with the serial driver)."""

    def __init__(
        self,
        elf: Path = ELF,
        harness: Path = HARNESS,
        *,
        on_state: Callable[[PinState], None] | None = None,
    ) -> None:
        for p in (elf, harness):
            if not p.is_file():
                raise FirmwareUnavailableError(f"{p} missing: run scripts/firmware.sh build")
        serial_addr = symbol_address(elf, "Serial")
        self._proc = subprocess.Popen(
            [str(harness), str(elf), hex(serial_addr)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
            preexec_fn=_raise_priority,
        )
        assert self._proc.stdout is not None and self._proc.stdin is not None
        first = self._proc.stdout.readline().split()
        if len(first) != 2 or first[0] != "pty":
            self._proc.kill()
            raise RuntimeError(f"feeder_hil: unexpected first line {first!r}")
        self.path = first[1]
        self._on_state = on_state
        self._lock = threading.Lock()
        self._state_changed = threading.Condition(self._lock)
        self._state: PinState | None = None
        self.states_seen = 0
        self.max_lag_us = 0
        self.brake_rises: list[int] = []  # every BRAKE rising edge, MCU µs
        self.history: list[PinState] | None = None  # set to [] to record every state line
        self.pwm_events: list[tuple[int, int]] = []  # (MCU µs, new OCR1A) as the firmware wrote
        self._reader = threading.Thread(target=self._read, name="feeder-hil-reader", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            if line.startswith("P "):
                _, t_us, value = line.split()
                with self._lock:
                    self.pwm_events.append((int(t_us), int(value)))
                continue
            if not line.startswith("S "):
                continue
            st = PinState.parse(line)
            with self._lock:
                prev = self._state
                self._state = st
                self.states_seen += 1
                self.max_lag_us = max(self.max_lag_us, st.lag_us)
                rise = st.brake_rise_us
                if rise >= 0 and (prev is None or rise != prev.brake_rise_us):
                    self.brake_rises.append(rise)
                if self.history is not None:
                    self.history.append(st)
                self._state_changed.notify_all()
            if self._on_state is not None:
                self._on_state(st)

    # --- pins
    @property
    def state(self) -> PinState | None:
        with self._lock:
            return self._state

    def wait_state(
        self, predicate: Callable[[PinState], bool], timeout_s: float = 5.0, what: str = ""
    ) -> PinState:
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while True:
                st = self._state
                if st is not None and predicate(st):
                    return st
                left = deadline - time.monotonic()
                if left <= 0 or self._proc.poll() is not None:
                    raise AssertionError(f"feeder_hil: timed out waiting for {what or predicate}")
                self._state_changed.wait(min(left, 0.1))

    def _send(self, text: str) -> None:
        assert self._proc.stdin is not None
        with contextlib.suppress(BrokenPipeError, ValueError):
            self._proc.stdin.write(text + "\n")
            self._proc.stdin.flush()

    def set_adc(self, channel: int, millivolts: int) -> None:
        self._send(f"adc {int(channel)} {int(millivolts)}")

    def set_estop(self, is_open: bool) -> None:
        self._send(f"estop {1 if is_open else 0}")

    def set_encoder(self, ticks: int) -> None:
        self._send(f"enc {int(ticks)}")

    def glitch_encoder(self) -> None:
        self._send("glitch")

    def reset(self, cause: int = 4) -> None:
        """Reset the emulated MCU (simavr's avr_reset) with MCUSR = ``cause`` (default 4,
        brown-out): the real firmware boots again, its EEPROM kept."""
        self._send(f"reset {int(cause)}")

    def close(self) -> None:
        self._send("quit")
        try:
            self._proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=3)
        self._reader.join(timeout=2)

    def __enter__(self) -> HilBoard:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class PlantCoupling:
    """The plant's feeder behind the emulated board, on its own thread (so the harness's state
    stream is never held up by the plant's lock).

    ``world`` is a :class:`hardware.emulators.world.PlantWorld` (its thread steps the plant to
    the wall clock under ``world.lock``). Every ``period_s`` the newest pins become the plant's
    command and the plant's encoder count (from 0 at the board's power-up, as a real board
    counts), motor current and supply go back to the board.
    ``current_override_a`` / ``supply_override_v`` replace the plant's values (fault injection:
    an overcurrent, a sagging supply); ``encoder_frozen`` stops the encoder pins (a stalled or
    disconnected encoder).
    """

    def __init__(self, world: Any, period_s: float = 0.004) -> None:
        self.world = world
        self.period_s = period_s
        self.board: HilBoard | None = None
        self.current_override_a: float | None = None
        self.supply_override_v: float | None = None
        self.encoder_frozen = False
        self._last_cmd: FeederCommand | None = None
        self._last_sent: tuple[int, int, int] | None = None
        self._tick_offset: int | None = None
        self._was_frozen = False
        self._enc_sent = 0  # the count the board's pins are at (power-up: 0)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, board: HilBoard) -> None:
        self.board = board
        self._thread = threading.Thread(target=self._run, name="feeder-hil-plant", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            board = self.board
            st = board.state if board is not None else None
            if board is None or st is None:
                continue
            self.step(board, st)

    def step(self, board: HilBoard, st: PinState) -> None:
        cmd = st.command()
        feeder = self.world.plant.feeder
        with self.world.lock:
            if cmd != self._last_cmd:
                feeder.set_command(cmd)
                self._last_cmd = cmd
            ticks = int(feeder.ticks)
            if self._tick_offset is None:  # the board powers up counting from 0, wherever
                self._tick_offset = ticks  # the wheel is
            if self.encoder_frozen:
                self._was_frozen = True
            elif self._was_frozen:
                # the edges of a stalled/disconnected encoder are lost, not stored: the count
                # resumes from where it stopped
                self._tick_offset = ticks - self._enc_sent
                self._was_frozen = False
            ticks -= self._tick_offset
            current = feeder.motor_current_a()
            m = feeder.motor
            supply = m.supply_voltage_v - m.supply_resistance_ohm * abs(current)
        if self.current_override_a is not None:
            current = self.current_override_a
        if self.supply_override_v is not None:
            supply = self.supply_override_v
        sent = (ticks, current_mv(current), supply_mv(supply))
        last = self._last_sent
        if not self.encoder_frozen and sent[0] != self._enc_sent:
            board.set_encoder(sent[0])
            self._enc_sent = sent[0]
        if last is None or sent[1] != last[1]:
            board.set_adc(0, sent[1])
        if last is None or sent[2] != last[2]:
            board.set_adc(1, sent[2])
        self._last_sent = sent


def start_plant_board(
    world: Any, elf: Path = ELF, harness: Path = HARNESS
) -> tuple[HilBoard, PlantCoupling]:
    """The emulated board with ``world``'s feeder behind it (start the world yourself)."""
    coupling = PlantCoupling(world)
    board = HilBoard(elf, harness)
    coupling.start(board)
    return board, coupling
