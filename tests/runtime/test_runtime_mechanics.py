"""Runtime mechanics against a scripted rig and controller: the tick order, absolute deadlines
and overrun counting on a manual clock, the mailbox, conflation, failures and stop."""

from __future__ import annotations

import asyncio
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.runtime.api import NotSimulated, SubscriptionClosed, sim_of
from app.runtime.clock import DeadlineSchedule, LockstepClock, RealTimeClock
from app.runtime.runtime import Runtime
from controller.commands import Mode, SetMode
from controller.signals import FeederCommand, RovSetpoint
from tests.runtime.runtime_fakes import FakeController, FakeRig, LineTrajectory, ManualTime


def lockstep_runtime(
    controller: FakeController | None = None, loop_hz: float = 25.0
) -> tuple[Runtime, FakeRig, FakeController]:
    rig = FakeRig()
    ctl = controller if controller is not None else FakeController()
    ctl.rig = rig
    rt = Runtime(rig, ctl, loop_hz, LockstepClock(), trajectories={"line": LineTrajectory()})
    return rt, rig, ctl


def test_tick_order_and_nominal_time() -> None:
    async def main() -> None:
        rt, rig, ctl = lockstep_runtime()
        await rt.run_ticks(3)
        assert rig.advanced == pytest.approx([0.0, 0.04, 0.08])
        assert [i.t_s for i in ctl.inputs] == pytest.approx([0.0, 0.04, 0.08])
        one_tick = [
            "advance",
            "read feeder",
            "read flex",
            "read vehicle",
            "tick",
            "write feeder",
            "publish vehicle",
        ]
        assert rig.events == one_tick * 3
        # the controller's command and tether status reach the drivers unchanged
        assert [w.pwm for w in rig.feeder.writes] == pytest.approx([0.0, 0.01, 0.02])
        assert len(rig.vehicle.published) == 3
        snap = rt.latest()
        assert (snap.seq, snap.t_s, snap.loop.ticks, snap.loop.overruns) == (2, 0.08, 3, 0)
        assert snap.feeder is not None and snap.feeder.seq == 3
        assert snap.links["flex"].state == "open"
        await rt.stop()

    asyncio.run(main())


def test_schedule_hand_cases() -> None:
    s = DeadlineSchedule(10.0, 0.125)
    assert s.advance(10.1) == 0 and s.k == 1  # tick 0 done before deadline 1
    assert s.advance(10.25) == 0 and s.k == 2  # exactly on deadline 2: not late
    assert s.advance(10.6) == 2 and s.k == 5  # deadlines 3 (10.375), 4 (10.5) missed
    assert s.deadline() == 10.625 and s.overruns == 2
    with pytest.raises(ValueError):
        DeadlineSchedule(0.0, 0.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-3, 1.0), st.lists(st.floats(0.0, 3.0), min_size=1, max_size=30))
def test_schedule_never_runs_a_passed_deadline(period_s: float, computes: list[float]) -> None:
    s = DeadlineSchedule(0.0, period_s)
    now = 0.0
    total_skipped = 0
    for c in computes:
        now = max(now, s.deadline()) + c * period_s
        before = s.k
        skipped = s.advance(now)
        total_skipped += skipped
        assert s.k == before + 1 + skipped
        assert s.deadline() >= now - 1e-9 * period_s  # the next deadline is not in the past
        if skipped:
            assert s.deadline(s.k - 1) < now  # ... and the one before it had passed
    assert s.overruns == total_skipped


def test_realtime_absolute_deadlines_and_overruns_on_a_manual_clock() -> None:
    """8 Hz loop on a manual monotonic clock that wakes 1 ms late; tick 3 computes 0.3 s."""

    async def main() -> None:
        clock_time = ManualTime(start_s=100.0, wake_delay_s=0.001)
        starts: list[float] = []

        def spend(k: int) -> None:
            starts.append(clock_time.now_s)
            clock_time.now_s += 0.3 if k == 3 else 0.01

        rig = FakeRig()
        ctl = FakeController(on_tick=spend)
        clock = RealTimeClock(monotonic=clock_time.monotonic, sleep=clock_time.sleep)
        rt = Runtime(rig, ctl, 8.0, clock)
        await rt.run_ticks(6)
        # tick k starts at its absolute deadline 100 + k/8 plus the 1 ms wake-up delay (tick 0
        # too); after tick 3 ends at 100.675 the deadlines 100.5 and 100.625 are gone
        expected = [100.001, 100.126, 100.251, 100.376, 100.751, 100.876]
        assert starts == pytest.approx(expected, abs=1e-9)
        # each sleep is to the deadline, not a fixed period (no drift)
        assert clock_time.sleeps[1] == pytest.approx(0.125 - 0.011, abs=1e-9)
        # simulated time follows the tick index, skipped periods included
        assert rig.advanced == pytest.approx([0.0, 0.125, 0.25, 0.375, 0.75, 0.875])
        assert rt.latest().loop.overruns == 2
        stats = rt.loop_stats()
        assert stats.overruns == 2 and stats.ticks == 6
        assert stats.period_jitter_max_ms == pytest.approx(1.0, abs=1e-6)
        assert stats.period_jitter_p50_ms == pytest.approx(1.0, abs=1e-6)
        await rt.stop()

    asyncio.run(main())


def test_lockstep_has_no_jitter_and_no_overruns() -> None:
    async def main() -> None:
        rt, _rig, _ctl = lockstep_runtime(loop_hz=100.0)
        snap = await rt.run_ticks(150)
        assert snap.loop.overruns == 0 and snap.loop.period_jitter_max_ms == 0.0
        assert snap.t_s == pytest.approx(1.49)
        await rt.stop()

    asyncio.run(main())


def test_submit_is_applied_at_the_next_tick_and_answered() -> None:
    async def main() -> None:
        rt, _rig, ctl = lockstep_runtime()
        await rt.start()
        seq_before = rt.latest().seq
        result = await rt.submit(SetMode(Mode.HOLD))
        assert result.accepted
        carried = [i for i, inp in enumerate(ctl.inputs) if inp.commands]
        assert len(carried) == 1  # applied once, by the tick right after submission
        assert carried[0] == seq_before + 1
        assert ctl.inputs[carried[0]].commands == (SetMode(Mode.HOLD),)
        refused = await rt.submit(SetMode(Mode.LENGTH))
        assert not refused.accepted and "target" in refused.reason
        await rt.stop()

    asyncio.run(main())


def test_submit_timeout_withdraws_the_command() -> None:
    async def main() -> None:
        rt, _rig, ctl = lockstep_runtime()
        await rt.run_ticks(1)  # no background loop: nobody drains the mailbox
        with pytest.raises(TimeoutError):
            await rt.submit(SetMode(Mode.HOLD), timeout_s=0.01)
        await rt.run_ticks(2)
        assert all(not inp.commands for inp in ctl.inputs)  # never applied late
        with pytest.raises(ValueError):
            await rt.submit(SetMode(Mode.HOLD), timeout_s=math.nan)
        await rt.stop()

    asyncio.run(main())


def test_slow_subscriber_gets_fewer_newest_frames_and_never_slows_the_loop() -> None:
    async def main() -> None:
        rt, _rig, _ctl = lockstep_runtime()
        await rt.run_ticks(1)
        fast, slow, stalled = rt.subscribe(), rt.subscribe(), rt.subscribe()
        got_fast: list[int] = []
        got_slow: list[tuple[int, int]] = []  # (seq received, newest seq at that moment)

        async def read_fast() -> None:
            async for snap in fast:
                got_fast.append(snap.seq)

        async def read_slow() -> None:
            async for snap in slow:
                got_slow.append((snap.seq, rt.latest().seq))
                for _ in range(7):  # busy elsewhere for several ticks
                    await asyncio.sleep(0)

        tasks = [asyncio.create_task(read_fast()), asyncio.create_task(read_slow())]
        await rt.run_ticks(200)
        for _ in range(10):  # let the readers take the last frame
            await asyncio.sleep(0)
        await rt.stop()  # ends the async-for loops
        await asyncio.gather(*tasks)
        assert rt.latest().loop.ticks == 201  # the stalled subscriber held nothing up
        assert got_fast == list(range(201))  # the current frame first, then every one
        assert 5 < len(got_slow) < len(got_fast) / 3
        seqs = [s for s, _ in got_slow]
        assert seqs == sorted(set(seqs))  # strictly newer each time
        assert all(s == newest for s, newest in got_slow)  # always the newest frame
        with pytest.raises(SubscriptionClosed):
            await stalled.next()

    asyncio.run(main())


def test_exception_in_a_tick_holds_the_feeder_and_is_counted() -> None:
    async def main() -> None:
        rt, rig, _ctl = lockstep_runtime(FakeController(fail_at={3}))
        await rt.run_ticks(3)
        future = rt.post(SetMode(Mode.HOLD))
        await rt.run_ticks(3)
        assert rig.feeder.writes[3] == FeederCommand.hold()
        assert [w.pwm for w in rig.feeder.writes[4:]] == pytest.approx([0.04, 0.05])
        result = future.result()
        assert not result.accepted and "tick failed" in result.reason
        snap = rt.latest()
        assert snap.loop.tick_errors == 1 and rt.tick_errors == 1
        assert snap.seq == 5  # the failed tick still published (status marked failsafe)
        await rt.stop()

    asyncio.run(main())


def test_stop_holds_closes_and_is_idempotent() -> None:
    async def main() -> None:
        rt, rig, _ctl = lockstep_runtime()
        await rt.start()
        await rt.start()  # idempotent
        await asyncio.sleep(0)
        await rt.stop()
        await rt.stop()
        assert rig.feeder.writes[-1] == FeederCommand.hold()
        assert rig.closed == 1 and rig.opened == 1
        assert not rt.running
        refused = await rt.submit(SetMode(Mode.GAP))
        assert not refused.accepted and "not running" in refused.reason
        with pytest.raises(RuntimeError):
            await rt.start()

    asyncio.run(main())


def test_config_between_ticks() -> None:
    async def main() -> None:
        rt, _rig, ctl = lockstep_runtime()
        await rt.start()
        assert rt.config() == "config-v1"
        ok = await rt.update_config("config-v2")  # type: ignore[arg-type]
        assert ok.accepted and rt.config() == "config-v2"
        bad = await rt.update_config("bad")  # type: ignore[arg-type]
        assert not bad.accepted and "bad config" in bad.reason and ctl.config == "config-v2"
        await rt.stop()

    asyncio.run(main())


def test_config_timeout_withdraws_the_config() -> None:
    async def main() -> None:
        rt, _rig, ctl = lockstep_runtime()
        await rt.run_ticks(1)  # no background loop
        with pytest.raises(TimeoutError):
            await rt.update_config("late", timeout_s=0.01)  # type: ignore[arg-type]
        await rt.run_ticks(2)
        assert ctl.config == "config-v1"
        await rt.stop()

    asyncio.run(main())


def test_trajectory_drives_the_sim_rig_every_tick() -> None:
    async def main() -> None:
        rt, rig, _ctl = lockstep_runtime()
        await rt.run_ticks(2)  # t = 0, 0.04
        await rt.sim.start_trajectory("line")
        await rt.run_ticks(3)  # starts at t = 0.08
        speeds = [c.surge_speed_m_s for _t, c in rig.driven]  # type: ignore[union-attr]
        assert [t for t, _c in rig.driven] == pytest.approx([0.08, 0.12, 0.16])
        assert speeds == pytest.approx([0.0, 0.004, 0.008])  # 0.1 m/s^2 * (t - 0.08)
        sim = rt.latest().sim
        assert sim is not None and sim.trajectory == "line"
        assert sim.trajectory_t_s == pytest.approx(0.08)
        manual = RovSetpoint(0.2, 1.0, 0.0)
        await rt.sim.drive_rov(manual)  # overrides the trajectory
        await rt.sim.set_current((0.1, 0.0, 0.0))
        await rt.run_ticks(2)
        assert [c for _t, c in rig.driven[3:]] == [manual]  # sent once; the rig holds it
        assert rig.currents == [(0.1, 0.0, 0.0)]
        assert rt.latest().sim.trajectory is None  # type: ignore[union-attr]
        with pytest.raises(ValueError, match="unknown trajectory"):
            await rt.sim.start_trajectory("nope")
        with pytest.raises(ValueError):
            await rt.sim.set_current((math.nan, 0.0, 0.0))
        with pytest.raises(ValueError):
            await rt.sim.drive_rov(RovSetpoint(math.inf, 1.0, 0.0))
        await rt.stop()

    asyncio.run(main())


def test_hardware_rig_refuses_sim_controls_and_lockstep() -> None:
    async def main() -> None:
        rig = FakeRig(kind="hardware")
        clock_time = ManualTime()
        clock = RealTimeClock(monotonic=clock_time.monotonic, sleep=clock_time.sleep)
        rt = Runtime(rig, FakeController(), 25.0, clock)
        assert rt.sim is None
        with pytest.raises(NotSimulated):
            sim_of(rt)
        await rt.run_ticks(2)
        # hardware ticks on the clock's reading (the drivers' time base), not nominal time
        assert rig.advanced == pytest.approx([100.0, 100.04])
        assert rt.latest().sim is None
        await rt.stop()
        with pytest.raises(ValueError, match="lock-step"):
            Runtime(FakeRig(kind="hardware"), FakeController(), 25.0, LockstepClock())
        with pytest.raises(ValueError, match="loop_hz"):
            Runtime(FakeRig(), FakeController(), 0.0, LockstepClock())

    asyncio.run(main())
