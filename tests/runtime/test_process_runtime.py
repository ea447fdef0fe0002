"""The control loop in a process of its own (app/runtime/process.py, issue 10): it ticks while
the web side's event loop is blocked, the edges' requests cross the pipe, the fail-safes hold
when either side goes away. The real simulated plant, in a real child process."""

from __future__ import annotations

import asyncio
import os
import signal
import time

import pytest

from app.runtime.api import SubscriptionClosed
from app.runtime.factory import spawn_sim_runtime
from app.runtime.process import ProcessRuntime
from controller.commands import Mode, SetMode, SetTargets
from controller.signals import RovSetpoint


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie. The loop process is the forkserver's child,
    not ours (app/runtime/process.py), so it is watched through /proc, not waitpid."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            state = stat.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


def _wait_gone(pid: int, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
    return not _alive(pid)


def test_the_loop_process_ticks_while_the_callers_event_loop_is_blocked() -> None:
    """1 s of a synchronous call on the caller's event loop (a large body parsed, an fsync that
    does not return): the ticks go on in the other process (25 at 25 Hz; at least half
    asked, a generous margin for a loaded machine)."""

    async def main() -> tuple[int, int, int, bool]:
        rt = spawn_sim_runtime(loop_hz=25.0)
        assert rt.plant_kind == "sim" and rt.loop_hz == 25.0
        pid = rt.pid
        assert pid is not None and pid != os.getpid()
        await rt.start()
        sub = rt.subscribe()
        first = await asyncio.wait_for(sub.next(), 10.0)
        time.sleep(1.0)  # blocking on purpose: this event loop runs nothing meanwhile
        after = await asyncio.wait_for(sub.next(), 10.0)  # the newest: conflated
        ticks_in_child = after.loop.ticks - first.loop.ticks
        ok = await rt.submit(SetMode(Mode.HOLD), timeout_s=5.0)
        assert ok.accepted, ok.reason
        await rt.sim.drive_rov(RovSetpoint(0.2, 1.0, 0.0))
        new = SetTargets(source="test")  # not a config: the child refuses it, says why
        bad = await rt.update_config(new, timeout_s=5.0)  # type: ignore[arg-type]
        assert not bad.accepted
        await rt.stop()
        with pytest.raises(SubscriptionClosed):
            await asyncio.wait_for(sub.next(), 5.0)
        return after.seq - first.seq, ticks_in_child, pid, rt.running

    seqs, ticks, pid, running = asyncio.run(main())
    assert seqs >= 12 and ticks >= 12, (seqs, ticks)
    assert not running
    assert _wait_gone(pid), "the runtime process outlived stop()"


def test_a_dead_loop_process_fails_requests_and_closes_subscriptions() -> None:
    """SIGKILL of the child (the OOM killer, a crash): the web side says so and refuses
    commands instead of waiting; on hardware the board's watchdog holds the feeder."""

    async def main() -> None:
        rt = spawn_sim_runtime(loop_hz=25.0)
        await rt.start()
        sub = rt.subscribe()
        await asyncio.wait_for(sub.next(), 10.0)
        assert rt.pid is not None
        os.kill(rt.pid, signal.SIGKILL)
        with pytest.raises(SubscriptionClosed):
            while True:
                await asyncio.wait_for(sub.next(), 10.0)
        assert not rt.running
        refused = await rt.submit(SetMode(Mode.HOLD), timeout_s=1.0)
        assert not refused.accepted and "not running" in refused.reason
        await rt.stop()  # never raises

    asyncio.run(main())


def test_a_recipe_that_fails_raises_in_the_parent() -> None:
    with pytest.raises(ValueError, match="loop_hz"):
        spawn_sim_runtime(loop_hz=-1.0)


def test_the_child_holds_and_exits_when_the_parent_goes() -> None:
    """The parent's end of the pipe closed (the web process died): the child stops its loop
    (feeder to hold, drivers closed) and exits."""

    async def main() -> int:
        rt = spawn_sim_runtime(loop_hz=25.0)
        await rt.start()
        pid = rt.pid
        assert pid is not None
        rt._conn.close()  # what the kernel does to a dead parent's descriptors
        return pid

    pid = asyncio.run(main())
    assert _wait_gone(pid, 20.0), "the runtime process kept running without its parent"


def test_process_runtime_is_a_runtime_api() -> None:
    from app.runtime.api import RuntimeAPI

    def takes(_rt: RuntimeAPI) -> None: ...

    takes(ProcessRuntime.__new__(ProcessRuntime))  # mypy checks the protocol
