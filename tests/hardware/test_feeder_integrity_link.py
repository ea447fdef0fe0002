"""Issue 20 over a real link: the feeder board emulator on a pty (the protocol, valid CRCs) and
pyserial, the hardware runtime and the core, in length mode, as the issue's runs were made.
Each scenario reports the real cable paid out (the emulated motor's own length, the truth)
and how soon the latched alarm came.

Before the change, on main (the same runs): the board reset after 8 s took the estimate from
14 m back to the rig's 10 m with no alarm and length mode to 14 m paid out 3.9 m of cable
again; the reversed encoder paid out 9.6 m in 8 s with no alarm; the 1e9-tick jump was
re-based after one tick and control resumed; a cleared board fault resumed by itself.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from app.runtime.api import RuntimeSnapshot
from app.runtime.clock import RealTimeClock
from app.runtime.factory import build_hardware_runtime
from app.runtime.runtime import Runtime
from controller.commands import AlarmCode, Mode, ReferenceLength, SetMode, Severity, Stop
from controller.params import FeederParams
from controller.signals import FeederFault
from hardware.emulators.feeder_board import FeederBoardEmulator, PtyPort, SimpleFeederMotor
from tests.hardware.conftest import free_udp_port

FEEDER = FeederParams(wheel_radius_m=0.04, ticks_per_rev=2048, max_line_speed_m_s=1.2)
START_M = 10.0  # the rig file's initial_length_m: the deployed length when the test starts


@dataclass
class Link:
    board: FeederBoardEmulator
    motor: SimpleFeederMotor
    rig_file: Path
    data_dir: Path

    def runtime(self) -> Runtime:
        return build_hardware_runtime(self.rig_file, clock=RealTimeClock(), data_dir=self.data_dir)

    @property
    def true_m(self) -> float:
        """The deployed length as the motor knows it (the truth the core cannot see)."""
        return START_M + self.motor._length_m


@pytest.fixture
def link(tmp_path: Path) -> Iterator[Link]:
    pty = PtyPort()
    motor = SimpleFeederMotor(FEEDER)
    board = FeederBoardEmulator(pty, motor).start()
    rig = tmp_path / "rig.toml"
    rig.write_text(
        f'[feeder]\nport = "{pty.path}"\nwheel_radius_m = 0.04\nticks_per_rev = 2048\n'
        f"max_line_speed_m_s = 1.2\n"
        f'[vehicle]\nmavlink = "udpin:127.0.0.1:{free_udp_port()}"\n'
        f"[controller]\ninitial_length_m = {START_M}\nmax_length_m = 25.0\n",
        encoding="utf-8",
    )
    try:
        yield Link(board, motor, rig, tmp_path / "data")
    finally:
        board.stop()
        pty.close()


async def until(
    rt: Runtime, ok: Callable[[RuntimeSnapshot], bool], timeout_s: float, what: str
) -> RuntimeSnapshot:
    deadline = time.monotonic() + timeout_s
    while not ok(s := rt.latest()):
        if time.monotonic() > deadline:
            codes = [a.code.value for a in s.status.alarms]
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}: {codes}")
        await asyncio.sleep(0.01)
    return s


def codes(s: RuntimeSnapshot) -> set[AlarmCode]:
    return {a.code for a in s.status.alarms}


def message(s: RuntimeSnapshot, code: AlarmCode) -> str:
    return next(a.message for a in s.status.alarms if a.code == code)


def commanded(s: RuntimeSnapshot) -> bool:
    return s.feeder is not None and FeederFault.WATCHDOG not in FeederFault(int(s.feeder.faults))


async def ready(rt: Runtime) -> None:
    """Started, the board configured and sampled; the length confirmed as an operator would at
    the start of a dive (a console with a data directory starts with it unproven)."""
    await rt.start()
    await until(rt, lambda s: s.feeder is not None, 10, "feedback")
    await until(rt, commanded, 5, "the board commanded (its power-up WATCHDOG bit gone)")
    if not rt.latest().status.length_certain:
        answer = await rt.submit(ReferenceLength(START_M))
        assert answer.accepted, answer.reason


async def length_to(rt: Runtime, target_m: float, timeout_s: float = 15.0) -> RuntimeSnapshot:
    answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=target_m))
    assert answer.accepted, answer.reason
    return await until(
        rt,
        lambda s: abs(s.status.length_m - target_m) < 0.01 and abs(s.status.line_speed_m_s) < 0.02,
        timeout_s,
        f"{target_m} m",
    )


def test_a_board_reset_after_an_outage_does_not_pay_out_again(link: Link) -> None:
    """Finding 1: length mode to 14 m, hold, the board gone for 8 s, back with its count at 0."""
    rt = link.runtime()
    figures: dict[str, float] = {}

    async def main() -> None:
        await ready(rt)
        try:
            await length_to(rt, 14.0)
            await rt.submit(Stop())
            before = rt.latest().status.length_m
            # the board loses power for 8 s and boots again (count 0, defaults, TCBOOT)
            outage = threading.Thread(target=link.board.reboot, kwargs={"offline_s": 8.0})
            outage.start()
            await until(rt, lambda s: AlarmCode.FEEDER_STALE in codes(s), 2.0, "the board gone")
            await asyncio.to_thread(outage.join)
            t_back = time.monotonic()
            s = await until(rt, lambda s: not s.status.length_certain, 5.0, "the length doubted")
            figures["seen after the board is back (s)"] = time.monotonic() - t_back
            assert abs(s.status.length_m - before) < 0.05, (s.status.length_m, before)
            doubt = message(s, AlarmCode.LENGTH_UNCERTAIN)
            assert "restarted (boot 7 -> 8)" in doubt and "BROWN_OUT" in doubt, doubt
            assert "carried over" in doubt and "8." in doubt  # how long it was away
            assert AlarmCode.BOARD_RESTARTED in codes(s)
            truth = link.true_m
            refused = await rt.submit(SetMode(Mode.LENGTH, target_length_m=14.0))
            assert not refused.accepted and "not proven" in refused.reason
            await asyncio.sleep(3.0)
            figures["cable paid out again (m)"] = link.true_m - truth
            assert abs(link.true_m - truth) <= 0.3
            # the operator reads 14.0 m at a mark: length mode works again, from the truth
            assert (await rt.submit(ReferenceLength(round(link.true_m, 2)))).accepted
            s = await length_to(rt, 14.5)
            assert abs(link.true_m - 14.5) < 0.05
        finally:
            await rt.stop()

    asyncio.run(main())
    print(f"\nboard reset after 8 s: {figures}")


@pytest.mark.parametrize("wiring", ["reverse_encoder", "motor_backwards"])
def test_a_reversed_encoder_or_motor_latches_within_three_seconds(link: Link, wiring: str) -> None:
    """Finding 2: length mode to +3 m with the encoder counting the wrong way (or the motor
    wired backwards): a critical alarm within 3 s and at most 1 m of real cable paid out."""
    setattr(link.board, wiring, True)
    rt = link.runtime()
    figures: dict[str, float] = {}

    async def main() -> None:
        await ready(rt)
        try:
            start = link.true_m
            t0 = time.monotonic()
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=START_M + 3.0))
            assert answer.accepted, answer.reason
            s = await until(rt, lambda s: AlarmCode.MOTION_MISMATCH in codes(s), 3.0, "mismatch")
            figures["alarm after (s)"] = time.monotonic() - t0
            [sev] = [a.severity for a in s.status.alarms if a.code == AlarmCode.MOTION_MISMATCH]
            assert sev == Severity.CRITICAL
            assert s.status.mode == Mode.HOLD and s.status.rearm_required
            await asyncio.sleep(2.0)  # latched: nothing moves any more
            figures["real cable moved (m)"] = link.true_m - start
            assert abs(link.true_m - start) <= 1.0
            assert rt.latest().status.mode == Mode.HOLD
        finally:
            await rt.stop()

    asyncio.run(main())
    print(f"\n{wiring}: {figures}")


def test_an_encoder_jump_latches_the_length_uncertain(link: Link) -> None:
    """Finding 3: a jump of 1e9 ticks was implausible for one tick, then re-based, and control
    resumed with no lasting alarm."""
    rt = link.runtime()

    async def main() -> None:
        await ready(rt)
        try:
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=13.0))
            assert answer.accepted
            await until(rt, lambda s: s.status.line_speed_m_s > 0.3, 5.0, "paying out")
            link.board.inject_absurd("encoder_jump")  # and the count stays jumped
            s = await until(rt, lambda s: not s.status.length_certain, 3.0, "the length doubted")
            assert "jumped by" in message(s, AlarmCode.LENGTH_UNCERTAIN)
            await asyncio.sleep(2.0)
            s = rt.latest()
            assert s.status.mode == Mode.HOLD and s.status.rearm_required
            assert not s.status.length_certain and abs(s.status.line_speed_m_s) < 0.02
        finally:
            await rt.stop()

    asyncio.run(main())


def test_a_cleared_board_fault_does_not_resume_by_itself(link: Link) -> None:
    """Finding 4: after the board's fault clears, the core resumed the powered mode by itself
    (0.7 s after a board restart). Now it holds until a person re-selects a mode."""
    rt = link.runtime()

    async def main() -> None:
        await ready(rt)
        try:
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=20.0))
            assert answer.accepted
            await until(rt, lambda s: s.status.line_speed_m_s > 0.3, 5.0, "paying out")
            link.board.extra_faults = FeederFault.OVERCURRENT
            await until(rt, lambda s: AlarmCode.FEEDER_FAULT in codes(s), 2.0, "FEEDER_FAULT")
            link.board.extra_faults = FeederFault.NONE
            truth = link.true_m
            await asyncio.sleep(3.0)
            s = rt.latest()
            assert s.status.mode == Mode.HOLD and s.status.rearm_required
            assert "re-select a mode" in message(s, AlarmCode.FEEDER_FAULT)
            assert abs(link.true_m - truth) < 0.05  # nothing restarted the motor
            answer = await rt.submit(SetMode(Mode.LENGTH, target_length_m=20.0))  # re-armed
            assert answer.accepted, answer.reason
            await until(rt, lambda s: s.status.line_speed_m_s > 0.3, 5.0, "paying out again")
        finally:
            await rt.stop()

    asyncio.run(main())


def test_a_host_restart_carries_the_length_over_and_flags_it(link: Link) -> None:
    """Finding 5: a host restart started from the rig's initial_length_m, whatever was really
    deployed. Now the length is persisted and carried over, doubted until confirmed."""

    async def first_run() -> float:
        rt = link.runtime()
        await ready(rt)
        try:
            await length_to(rt, 13.5)
            return rt.latest().status.length_m
        finally:
            await rt.stop()  # the length is saved at every stop

    async def second_run(expected: float) -> None:
        rt = link.runtime()
        await rt.start()
        try:
            s = await until(rt, lambda s: s.feeder is not None, 10, "feedback")
            assert abs(s.status.length_m - expected) < 0.01, (s.status.length_m, expected)
            assert not s.status.length_certain
            doubt = message(s, AlarmCode.LENGTH_UNCERTAIN)
            assert "the host restarted" in doubt and f"{expected:.2f} m carried over" in doubt
            refused = await rt.submit(SetMode(Mode.LENGTH, target_length_m=14.0))
            assert not refused.accepted and "not proven" in refused.reason
            assert (await rt.submit(ReferenceLength())).accepted  # confirmed as shown
            await length_to(rt, 14.0)
            assert abs(link.true_m - 14.0) < 0.05
        finally:
            await rt.stop()

    saved = asyncio.run(first_run())
    assert (link.data_dir / "deployed-length.json").exists()
    asyncio.run(second_run(saved))
