"""The real-time loop in its own thread (issue 10, "a loop no client can stall"): it ticks while
the caller's event loop is blocked, observers run in the loop's thread, commands, configurations
and subscriptions cross threads, the fail-safes hold; the thread-safe mailbox; the simulation
controls composed by the factory; the numba kernels compiled before the clock starts."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from app.runtime.api import NotSimulated, sim_of
from app.runtime.clock import LockstepClock, RealTimeClock
from app.runtime.factory import build_sim_runtime
from app.runtime.mailbox import Latest, Mailbox
from app.runtime.runtime import Runtime
from app.runtime.sim import SimControls
from controller.commands import Mode, SetMode
from controller.signals import FeederCommand, RovSetpoint
from tests.runtime.runtime_fakes import FakeController, FakeRig, LineTrajectory

ROOT = Path(__file__).resolve().parents[2]
LOOP_THREAD = "tetherctl-loop"


def real_time_runtime(
    controller: FakeController | None = None, clock: RealTimeClock | None = None
) -> tuple[Runtime, FakeRig, FakeController]:
    rig = FakeRig()
    ctl = controller if controller is not None else FakeController()
    rt = Runtime(rig, ctl, 50.0, clock or RealTimeClock(), trajectories={"line": LineTrajectory()})
    return rt, rig, ctl


def test_the_loop_ticks_while_the_callers_event_loop_is_blocked() -> None:
    """What a 50 MB request body or a stalled audit fsync does to the web side's event loop
    must not stop the ticks (before: the loop was a task on that event loop, so none ran)."""

    async def main() -> int:
        rt, _rig, _ctl = real_time_runtime()
        await rt.start()
        seq0 = rt.latest().seq
        deadline = time.monotonic() + 20.0
        while rt.latest().seq < seq0 + 5 and time.monotonic() < deadline:
            time.sleep(0.001)  # blocking on purpose: this event loop runs nothing meanwhile
        ticked = rt.latest().seq - seq0
        await rt.stop()
        return ticked

    assert asyncio.run(main()) >= 5


def test_observers_run_in_the_loop_thread_and_the_edges_cross_threads() -> None:
    async def main() -> None:
        rt, rig, ctl = real_time_runtime()
        threads: set[str] = set()
        rt.add_observer(lambda _s: threads.add(threading.current_thread().name))
        await rt.start()
        assert rt.running and rt.threaded
        result = await rt.submit(SetMode(Mode.HOLD), timeout_s=10.0)
        assert result.accepted
        assert any(inp.commands == (SetMode(Mode.HOLD),) for inp in list(ctl.inputs))
        refused = await rt.submit(SetMode(Mode.LENGTH), timeout_s=10.0)
        assert not refused.accepted and "target" in refused.reason
        sub = rt.subscribe()
        first = await asyncio.wait_for(sub.next(), 10.0)
        second = await asyncio.wait_for(sub.next(), 10.0)  # woken from the loop thread
        assert second.seq > first.seq
        ok = await rt.update_config("config-v2", timeout_s=10.0)  # type: ignore[arg-type]
        assert ok.accepted and rt.config() == "config-v2"
        await rt.sim.drive_rov(RovSetpoint(0.2, 1.0, 0.0))
        deadline = time.monotonic() + 10.0
        while not rig.driven and time.monotonic() < deadline:
            await asyncio.sleep(0.005)
        assert [c for _t, c in rig.driven] == [RovSetpoint(0.2, 1.0, 0.0)]
        await rt.stop()
        assert not rt.running
        assert threads == {LOOP_THREAD}
        assert LOOP_THREAD not in {t.name for t in threading.enumerate()}
        assert rig.feeder.writes[-1] == FeederCommand.hold()
        assert rig.opened == 1 and rig.closed == 1
        n = len(rig.feeder.writes)
        assert (await rt.submit(SetMode(Mode.GAP))).reason == "runtime is not running"
        assert len(rig.feeder.writes) == n  # nothing ticks after stop

    asyncio.run(main())


def test_a_command_a_tick_took_as_its_caller_timed_out_gets_that_ticks_answer() -> None:
    """Never applied late without saying so: the tick drained the command, then the caller's
    timeout fired while the tick was still computing; the caller gets the tick's answer."""

    async def main() -> None:
        entered, gate = threading.Event(), threading.Event()
        ctl = FakeController()

        def on_tick(k: int) -> None:
            if ctl.inputs[k].commands:
                entered.set()
                gate.wait(20.0)

        ctl.on_tick = on_tick
        rt, _rig, _ = real_time_runtime(ctl)
        await rt.start()
        task = asyncio.create_task(rt.submit(SetMode(Mode.HOLD), timeout_s=0.05))
        deadline = time.monotonic() + 20.0
        while not entered.is_set() and time.monotonic() < deadline:
            await asyncio.sleep(0.005)
        assert entered.is_set(), "no tick took the command"
        # the submit's 50 ms timer is due before this 100 ms one on the same event loop, so
        # the caller has timed out when the tick is let go
        await asyncio.sleep(0.1)
        assert not task.done()
        gate.set()
        result = await asyncio.wait_for(task, 10.0)
        assert result.accepted and result.command == SetMode(Mode.HOLD)
        await rt.stop()

    asyncio.run(main())


class BreakingClock(RealTimeClock):
    """A real-time clock whose third sleep raises: the loop itself (not a tick) fails."""

    def __init__(self) -> None:
        super().__init__()
        self.sleeps = 0

    async def sleep_until(self, deadline_s: float) -> None:
        self.sleeps += 1
        if self.sleeps == 3:
            raise RuntimeError("clock broke")
        await super().sleep_until(deadline_s)


def test_a_loop_thread_that_dies_holds_the_feeder() -> None:
    async def main() -> None:
        rt, rig, _ctl = real_time_runtime(clock=BreakingClock())
        await rt.start()
        deadline = time.monotonic() + 20.0
        while rt.running and time.monotonic() < deadline:
            await asyncio.sleep(0.005)
        assert not rt.running
        assert rig.feeder.writes[-1] == FeederCommand.hold()
        n = len(rig.feeder.writes)
        assert n >= 3  # ticks ran, then the hold
        await rt.stop()
        assert rig.feeder.writes[-1] == FeederCommand.hold() and rig.closed == 1

    asyncio.run(main())


def test_a_tick_failure_in_the_loop_thread_holds_and_the_loop_goes_on() -> None:
    async def main() -> None:
        rt, rig, _ctl = real_time_runtime(FakeController(fail_at={3}))
        await rt.start()
        deadline = time.monotonic() + 20.0
        while rt.latest().seq < 6 and time.monotonic() < deadline:
            await asyncio.sleep(0.005)
        await rt.stop()
        assert rig.feeder.writes[3] == FeederCommand.hold()
        assert rt.latest().loop.tick_errors == 1 and rt.tick_errors == 1
        assert abs(rig.feeder.writes[4].pwm - 0.04) < 1e-12  # the next tick ran normally

    asyncio.run(main())


def test_start_raises_what_opening_the_rig_raised() -> None:
    class BrokenRig(FakeRig):
        def open(self) -> None:
            raise OSError("no such serial port")

    async def main() -> None:
        rt = Runtime(BrokenRig(kind="hardware"), FakeController(), 25.0, RealTimeClock())
        with pytest.raises(OSError, match="serial port"):
            await rt.start()
        assert not rt.running
        await rt.stop()

    asyncio.run(main())


def test_the_mailbox_withdraws_only_what_no_tick_took() -> None:
    async def main() -> None:
        box = Mailbox()
        early = box.post(SetMode(Mode.HOLD))
        assert box.withdraw(early) and len(box) == 0
        taken = box.post(SetMode(Mode.GAP))
        (item,) = box.drain()
        assert item.future is taken
        assert not box.withdraw(taken)  # a tick has it: its answer is on the way
        slot: Latest[object] = Latest()
        a, b = object(), object()
        slot.put(a)
        assert slot.swap(b) == (True, a)
        assert not slot.withdraw(a) and slot.withdraw(b)
        assert slot.take() == (False, None)

    asyncio.run(main())


def test_answers_from_another_thread_reach_the_callers_loop() -> None:
    async def main() -> None:
        box = Mailbox()
        future = box.post(SetMode(Mode.HOLD))
        pending = box.drain()
        answer = threading.Thread(target=Mailbox.refuse, args=(pending, "no", 1.0))
        answer.start()
        result = await asyncio.wait_for(future, 10.0)
        answer.join()
        assert not result.accepted and result.reason == "no" and result.t_s == 1.0

    asyncio.run(main())


def test_sim_controls_are_composed_not_discovered() -> None:
    async def main() -> None:
        rt = build_sim_runtime(clock=LockstepClock())
        assert isinstance(rt.sim_controls, SimControls)
        snap = await rt.run_ticks(1)
        assert snap.plant is not None and snap.plant.nodes_m.shape[1] == 3
        assert snap.sim is not None and snap.sim.trajectory is None
        await rt.stop()
        no_view = build_sim_runtime(clock=LockstepClock(), plant_snapshots=False)
        assert (await no_view.run_ticks(1)).plant is None
        await no_view.stop()
        # a sim rig without controls given: none, and the sim-only calls say so
        bare = Runtime(FakeRig(), FakeController(), 25.0, LockstepClock())
        assert bare.sim_controls is None and bare.sim is None
        with pytest.raises(NotSimulated):
            await sim_of(bare).drive_rov(RovSetpoint(0.1, 1.0, 0.0))
        assert (await bare.run_ticks(1)).sim is None
        await bare.stop()
        with pytest.raises(ValueError, match="simulated rig"):
            Runtime(
                FakeRig(kind="hardware"),
                FakeController(),
                25.0,
                RealTimeClock(),
                sim=SimControls(FakeRig()),
            )

    asyncio.run(main())


def test_the_plant_kernels_are_compiled_before_the_clock_starts() -> None:
    """A fresh interpreter: building the real-time sim runtime leaves numba's dispatchers
    compiled (or loaded from its cache) and the plant itself at t = 0."""
    code = (
        "from app.runtime.clock import RealTimeClock\n"
        "from app.runtime.factory import build_sim_runtime\n"
        "from hardware.sim import kernels as K\n"
        "rt = build_sim_runtime(clock=RealTimeClock())\n"
        "print(len(K.advance_tether.signatures), len(K.bend_angle.signatures),"
        " rt.rig.plant.t_s, rt.running)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=600,
    ).stdout.split()
    assert int(out[0]) >= 1 and int(out[1]) >= 1, out
    assert float(out[2]) == 0.0 and out[3] == "False"
