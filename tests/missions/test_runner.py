"""Mission runner over a lock-step REAL runtime and the real feeder core (tiny wheel rig):
steps reach the end, cancel holds the feeder, a timeout stops the mission with its reason, a
manual command pauses it, one mission at a time."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from app.missions.model import parse_mission
from app.missions.runner import MissionBusy, MissionRefused, MissionRunner, MissionState
from app.recording.recorder import Recorder
from app.recording.store import RunStore
from app.recording.wiring import RecordedRuntime
from app.runtime.runtime import Runtime
from controller.commands import Mode, SetMode
from tests.missions.wheel_rig import LOOP_HZ, build

PERIOD = 1.0 / LOOP_HZ


async def until(rt: Runtime, pred: Callable[[], bool], max_t_s: float) -> None:
    """Let the lock-step loop run until ``pred()`` or sim time passes ``max_t_s``."""
    while not pred():
        assert rt.latest().t_s <= max_t_s, f"not reached by t = {max_t_s} s"
        await asyncio.sleep(0)


def mission(*steps: dict[str, Any], **top: Any) -> Any:
    return parse_mission({"name": "test", "steps": list(steps), **top})


def run(coro: Any) -> Any:
    return asyncio.run(asyncio.wait_for(coro, 60.0))


def test_mission_reaches_its_end() -> None:
    async def main() -> None:
        rt, world = build(mode=Mode.HOLD)
        await rt.start()
        runner = MissionRunner(rt)
        m = mission(
            {"action": "wait", "duration_s": 1.0},
            {"action": "release", "length_m": 1.0, "speed_m_s": 0.5},
            {"action": "wait", "until": {"signal": "length_m", "above": 10.95}, "timeout_s": 2},
            {"action": "drive_rov", "thrust": {"surge": 0.25, "depth_m": 1.5}},
            {"action": "set_current", "current_m_s": [0.1, 0.0, 0.0]},
            {"action": "start_trajectory", "name": "linear"},
            {"action": "set_mode", "mode": "length", "target_length_m": 11.0},
            {"action": "wait", "duration_s": 0.5},
        )
        ticks: list[tuple[float, Mode, float]] = []
        rt.add_observer(
            lambda snap: ticks.append((snap.t_s, snap.status.mode, snap.status.length_m))
        )
        st = runner.start(m)
        assert st.state is MissionState.RUNNING
        end = await runner.wait(st.id)
        snap = rt.latest()
        await rt.stop()
        assert end.state is MissionState.COMPLETED, end.reason
        assert end.progress == 1.0 and end.reason == ""
        # release of 1.0 m from 10.0 m in HOLD: the length grew by 1.0 m (to the encoder tick),
        # then LENGTH mode at 11.0 m kept it there
        assert snap.status.length_m == pytest.approx(11.0, abs=0.01)
        assert snap.status.mode is Mode.HOLD  # hold_at_end
        assert world.currents == [(0.1, 0.0, 0.0)]
        assert world.rov_commands[0].surge == 0.25  # type: ignore[union-attr]
        starts = [e["t_s"] for e in end.log if e["kind"] == "mission.step"]
        assert len(starts) == 8
        assert starts[1] - starts[0] == pytest.approx(1.0, abs=2 * PERIOD)  # wait 1 s
        # the release step ends when the core leaves RELEASE, with 1.0 m paid out
        t_released = next(
            t for t, mode, _ in ticks if t > starts[1] + PERIOD and mode != Mode.RELEASE
        )
        assert starts[2] - t_released <= 3 * PERIOD
        length_then = next(x for t, _, x in ticks if t >= t_released)
        assert length_then == pytest.approx(11.0, abs=0.01)
        assert starts[6] - starts[5] == pytest.approx(2.0, abs=3 * PERIOD)  # the 2 s trajectory
        assert end.ended_t_s is not None
        assert end.ended_t_s - starts[7] == pytest.approx(0.5, abs=5 * PERIOD)  # + the hold
        kinds = [e["kind"] for e in end.log]
        assert kinds[0] == "mission.started" and kinds[-1] == "mission.completed"

    run(main())


def test_cancel_puts_the_feeder_in_hold() -> None:
    async def main() -> None:
        rt, _ = build(mode=Mode.HOLD)
        await rt.start()
        runner = MissionRunner(rt)
        st = runner.start(
            mission({"action": "set_mode", "mode": "gap"}, {"action": "wait", "duration_s": 100})
        )
        await until(rt, lambda: runner.status(st.id).step_index == 1, 5.0)
        await until(rt, lambda: rt.latest().status.mode is Mode.GAP, 5.0)
        t_cancel = rt.latest().t_s
        end = await runner.cancel(st.id)
        snap = rt.latest()
        writes = rt.rig.feeder.writes  # type: ignore[attr-defined]
        await rt.stop()
        assert end.state is MissionState.CANCELLED and end.reason == "cancelled"
        assert snap.status.mode is Mode.HOLD
        assert snap.t_s - t_cancel <= 6 * PERIOD
        assert writes[-1].brake  # the feeder board was told to brake
        assert end.progress < 0.6

    run(main())


def test_condition_timeout_stops_in_hold_with_the_reason() -> None:
    async def main() -> None:
        rt, world = build(mode=Mode.HOLD)
        world.gap_m = 0.8
        await rt.start()
        runner = MissionRunner(rt)
        st = runner.start(
            mission(
                {"action": "set_mode", "mode": "length", "target_length_m": 10.0},
                {"action": "wait", "until": {"signal": "gap_m", "above": 1.5}, "timeout_s": 2.0},
                {"action": "release", "length_m": 1.0},
            )
        )
        started = rt.latest().t_s
        end = await runner.wait(st.id)
        snap = rt.latest()
        await rt.stop()
        assert end.state is MissionState.FAILED
        assert end.reason == (
            "steps[1] (wait): timeout after 2 s: gap_m >= 1.5 not reached (last gap_m = 0.800)"
        )
        assert end.step_index == 1
        assert snap.status.mode is Mode.HOLD
        assert end.ended_t_s is not None and 2.0 <= end.ended_t_s - started <= 2.5
        assert snap.status.length_m == pytest.approx(10.0, abs=0.01)  # no release ran

    run(main())


def test_condition_must_hold_for_hold_s() -> None:
    async def main() -> None:
        rt, world = build(mode=Mode.HOLD)
        world.gap_m = 0.3

        def gap_rises(snap: Any) -> None:  # at t = 3 s the gap jumps to 0.9 m
            if snap.t_s >= 3.0:
                world.gap_m = 0.9

        rt.add_observer(gap_rises)
        await rt.start()
        runner = MissionRunner(rt)
        cond = {"signal": "gap_m", "above": 0.7, "below": 1.0, "hold_s": 1.0}
        st = runner.start(mission({"action": "wait", "until": cond, "timeout_s": 10}))
        end = await runner.wait(st.id)
        await rt.stop()
        assert end.state is MissionState.COMPLETED
        assert end.ended_t_s is not None
        assert 4.0 <= end.ended_t_s <= 4.0 + 4 * PERIOD  # 3 s + held 1 s

    run(main())


def test_manual_command_pauses_then_resume(tmp_path: Path) -> None:
    async def main() -> None:
        inner, _ = build(mode=Mode.HOLD)
        rec = Recorder(tmp_path, plant_kind="sim", loop_hz=LOOP_HZ)
        rec.start()
        rt = RecordedRuntime(inner, rec)
        events: list[tuple[str, dict[str, Any], float | None]] = []

        def sink(kind: str, payload: dict[str, Any], t_s: float | None) -> None:
            events.append((kind, payload, t_s))
            rec.record_event(kind, payload, source="mission", t_s=t_s)

        runner = MissionRunner(rt, on_event=sink)  # type: ignore[arg-type]
        rt.command_listeners.append(runner.notify_manual_command)
        await rt.start()
        st = runner.start(
            mission({"action": "wait", "duration_s": 2.0}, {"action": "set_mode", "mode": "gap"})
        )
        await until(inner, lambda: inner.latest().t_s >= 1.0, 5.0)
        result = await rt.submit(SetMode(Mode.LENGTH, target_length_m=10.5, source="alice"))
        assert result.accepted
        paused = runner.status(st.id)
        assert paused.state is MissionState.PAUSED
        assert paused.reason == "paused by a manual SetMode from alice"
        t_pause = inner.latest().t_s
        await until(inner, lambda: inner.latest().t_s >= t_pause + 5.0, t_pause + 6.0)
        during = runner.status(st.id)
        assert during.state is MissionState.PAUSED and during.step_index == 0
        assert inner.latest().status.mode is Mode.LENGTH  # the mission did not fight it
        runner.resume(st.id)
        t_resume = inner.latest().t_s
        end = await runner.wait(st.id)
        await rt.stop()  # closes the recorder too
        assert end.state is MissionState.COMPLETED
        # 2 s of waiting in total: about 1 s before the pause, the rest after the resume
        assert end.ended_t_s is not None
        assert 0.8 <= end.ended_t_s - t_resume <= 1.4
        kinds = [k for k, _, _ in events]
        assert "mission.paused" in kinds and "mission.resumed" in kinds
        run_id = rec.run_id
        assert run_id is not None
        rec_events = RunStore(tmp_path).events(run_id)
        commands = [e for e in rec_events if e["kind"] == "command"]
        sources = [e["source"] for e in commands]
        assert "alice" in sources and "mission" in sources
        alice = next(e for e in commands if e["source"] == "alice")
        assert alice["payload"]["command"]["mode"] == "length"
        assert any(e["kind"] == "mission.completed" for e in rec_events)
        assert RunStore(tmp_path).get_run(run_id).ticks > 5 * LOOP_HZ

    run(main())


def test_one_mission_at_a_time() -> None:
    async def main() -> None:
        rt, _ = build(mode=Mode.HOLD)
        await rt.start()
        runner = MissionRunner(rt)
        first = runner.start(mission({"action": "wait", "duration_s": 50}))
        with pytest.raises(MissionBusy, match=first.id):
            runner.start(mission({"action": "hold"}))
        await runner.cancel(first.id)
        second = runner.start(mission({"action": "hold"}))
        end = await runner.wait(second.id)
        await rt.stop()
        assert end.state is MissionState.COMPLETED
        assert [s.id for s in runner.list()] == [first.id, second.id]

    run(main())


def test_simulation_steps_refused_on_hardware() -> None:
    class Hardware:
        plant_kind = "hardware"
        sim = None

    async def main() -> None:
        runner = MissionRunner(Hardware())  # type: ignore[arg-type]
        with pytest.raises(MissionRefused, match=r"steps\[1\] \(start_trajectory\)"):
            runner.start(
                mission({"action": "hold"}, {"action": "start_trajectory", "name": "linear"})
            )

    run(main())


def test_runtime_stopping_fails_the_mission() -> None:
    async def main() -> None:
        rt, _ = build(mode=Mode.HOLD)
        await rt.start()
        runner = MissionRunner(rt)
        st = runner.start(mission({"action": "wait", "duration_s": 50}))
        await until(rt, lambda: rt.latest().t_s > 0.5, 5.0)
        await rt.stop()
        end = await runner.wait(st.id)
        assert end.state is MissionState.FAILED
        assert end.reason.startswith("steps[0] (wait): runtime stopped")

    run(main())
