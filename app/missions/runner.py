"""`MissionRunner`: executes a validated mission against a RuntimeAPI as one asyncio task.

* Commands go through ``runtime.submit`` with ``source="mission"``; a refused command fails
  the mission. Simulation steps use the runtime's simulation controls (``runtime.sim``:
  ``drive_rov`` / ``start_trajectory`` / ``set_current``); a runtime without them (a hardware
  rig) refuses a mission that has any.
* Waiting follows the runtime's snapshots (``subscribe()``), and time is the snapshots' ``t_s``
  (simulation time in the sim): a mission runs the same in real time and in lock-step.
* A failed condition, a timeout, a refused command or an error stops the mission with the
  reason and puts the feeder in HOLD (``Stop``, which the core always accepts); ``cancel``
  does the same. ``hold_at_end`` (default) holds the feeder when the mission completes.
* Only one mission runs at a time (:class:`MissionBusy`).
* A manual command pauses the mission rather than fighting it: whoever sees an operator's
  command calls :meth:`MissionRunner.notify_manual_command` (``RecordedRuntime`` does it for
  every command whose ``source`` is not ``"mission"``, before the command is applied). While
  paused the mission sends nothing and its wait clocks (durations, timeouts, hold times) are
  frozen; :meth:`resume` continues the current step, :meth:`cancel` ends it.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from app.missions.model import (
    SIM_ONLY_ACTIONS,
    DriveRovStep,
    HoldStep,
    Mission,
    ReleaseStep,
    SetCurrentStep,
    SetModeStep,
    SetTargetsStep,
    StartTrajectoryStep,
    WaitStep,
)
from app.runtime.api import RuntimeAPI, RuntimeSnapshot, sim_of
from controller.commands import (
    CommandResult,
    Mode,
    OperatorCommand,
    Release,
    SetMode,
    SetTargets,
    Stop,
)
from controller.signals import RovCommand, RovSetpoint, RovThrust

log = logging.getLogger(__name__)

SOURCE = "mission"
EventSink = Callable[[str, dict[str, Any], float | None], None]


class MissionState(enum.StrEnum):
    RUNNING = "running"
    PAUSED = "paused"
    COMPLETED = "completed"
    FAILED = "failed"
    CANCELLED = "cancelled"


ACTIVE = frozenset({MissionState.RUNNING, MissionState.PAUSED})


class MissionBusy(Exception):  # noqa: N818
    """Another mission is running (the API answers 409)."""


class MissionRefused(Exception):  # noqa: N818
    """The mission cannot run on this runtime (a simulation step on hardware; 409)."""


class MissionNotFound(LookupError):  # noqa: N818
    pass


class _StepError(Exception):
    """A step failed: the mission stops in hold with this reason."""


@dataclass(frozen=True, slots=True)
class MissionStatus:
    """What GET /missions/{id} reports."""

    id: str
    name: str
    state: MissionState
    step_index: int  # the current (or last) step, 0-based
    step_count: int
    step_action: str | None
    step_detail: str
    progress: float  # 0..1: steps done plus the fraction of the current one
    reason: str  # why it failed / was cancelled / is paused
    started_t_s: float | None
    ended_t_s: float | None
    started_wall_s: float
    ended_wall_s: float | None
    log: tuple[dict[str, Any], ...]


@dataclass
class _Run:
    id: str
    mission: Mission
    state: MissionState = MissionState.RUNNING
    step_index: int = 0
    step_detail: str = ""
    fraction: float = 0.0
    reason: str = ""
    started_t_s: float | None = None
    ended_t_s: float | None = None
    started_wall_s: float = field(default_factory=time.time)
    ended_wall_s: float | None = None
    log: list[dict[str, Any]] = field(default_factory=list)
    task: asyncio.Task[None] | None = None
    resume: asyncio.Event = field(default_factory=asyncio.Event)
    done: asyncio.Event = field(default_factory=asyncio.Event)
    cancelling: bool = False

    def view(self) -> MissionStatus:
        n = len(self.mission.steps)
        idx = min(self.step_index, n - 1)
        if self.state is MissionState.COMPLETED:
            progress = 1.0
        else:
            progress = min(1.0, (self.step_index + max(0.0, min(1.0, self.fraction))) / n)
        return MissionStatus(
            id=self.id,
            name=self.mission.name,
            state=self.state,
            step_index=idx,
            step_count=n,
            step_action=self.mission.steps[idx].action,
            step_detail=self.step_detail,
            progress=progress,
            reason=self.reason,
            started_t_s=self.started_t_s,
            ended_t_s=self.ended_t_s,
            started_wall_s=self.started_wall_s,
            ended_wall_s=self.ended_wall_s,
            log=tuple(self.log[-200:]),
        )


def _rov_command(step: DriveRovStep) -> RovCommand:
    if step.setpoint is not None:
        sp = step.setpoint
        return RovSetpoint(
            surge_speed_m_s=sp.surge_speed_m_s,
            depth_m=sp.depth_m,
            yaw_rad=math.radians(sp.yaw_deg),
            sway_speed_m_s=sp.sway_speed_m_s,
        )
    assert step.thrust is not None
    th = step.thrust
    return RovThrust(surge=th.surge, yaw=th.yaw, sway=th.sway, depth_m=th.depth_m)


def _signal(snap: RuntimeSnapshot, name: str) -> float | None:
    value = getattr(snap.status, name)
    return None if value is None else float(value)


class MissionRunner:
    """See the module docstring. One runner per runtime; missions keep ids for ``history``."""

    def __init__(
        self,
        runtime: RuntimeAPI,
        *,
        on_event: EventSink | None = None,
        command_timeout_s: float = 2.0,
        stall_timeout_s: float = 5.0,
        history: int = 20,
    ) -> None:
        self.runtime = runtime
        self.on_event = on_event
        self.command_timeout_s = command_timeout_s
        self.stall_timeout_s = stall_timeout_s
        self.history = history
        self._runs: dict[str, _Run] = {}
        self._ids = itertools.count(1)
        self._current: _Run | None = None

    # -- the API ----------------------------------------------------------------------------

    def start(self, mission: Mission) -> MissionStatus:
        """Start ``mission`` now (in the running event loop); MissionBusy if one is active."""
        cur = self._current
        if cur is not None and cur.state in ACTIVE:
            raise MissionBusy(f"mission {cur.id} ({cur.mission.name}) is {cur.state.value}")
        if mission.sim_only and self.runtime.sim is None:
            bad = [f"steps[{i}] ({s.action})" for i, s in enumerate(mission.steps)
                   if s.action in SIM_ONLY_ACTIONS]  # fmt: skip
            raise MissionRefused(
                f"{', '.join(bad)} need a simulated rig; this one is {self.runtime.plant_kind}"
            )
        run = _Run(id=f"m{next(self._ids)}", mission=mission)
        run.resume.set()
        self._runs[run.id] = run
        while len(self._runs) > self.history:
            oldest = next(iter(self._runs))
            if self._runs[oldest].state in ACTIVE:
                break
            del self._runs[oldest]
        self._current = run
        run.task = asyncio.create_task(self._run(run), name=f"mission-{run.id}")
        return run.view()

    def status(self, mission_id: str) -> MissionStatus:
        run = self._runs.get(mission_id)
        if run is None:
            raise MissionNotFound(f"mission {mission_id} not found")
        return run.view()

    def current(self) -> MissionStatus | None:
        return self._current.view() if self._current is not None else None

    def list(self) -> list[MissionStatus]:
        return [r.view() for r in self._runs.values()]

    async def wait(self, mission_id: str, timeout_s: float | None = None) -> MissionStatus:
        """Until the mission has ended (completed, failed or cancelled)."""
        run = self._runs.get(mission_id)
        if run is None:
            raise MissionNotFound(f"mission {mission_id} not found")
        await asyncio.wait_for(run.done.wait(), timeout_s)
        return run.view()

    async def cancel(self, mission_id: str, reason: str = "cancelled") -> MissionStatus:
        """Stop the mission and put the feeder in HOLD (idempotent for ended missions)."""
        run = self._runs.get(mission_id)
        if run is None:
            raise MissionNotFound(f"mission {mission_id} not found")
        if run.state not in ACTIVE:
            return run.view()
        task = run.task
        run.cancelling = True
        run.resume.set()  # a paused mission wakes up to be cancelled
        if task is not None and not task.done():
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        await self._end(run, MissionState.CANCELLED, reason, hold=True)
        return run.view()

    def notify_manual_command(self, command: OperatorCommand | None = None) -> None:
        """An operator's command (not the mission's own): pause the running mission."""
        if command is not None and getattr(command, "source", "") == SOURCE:
            return
        run = self._current
        if run is None or run.state is not MissionState.RUNNING:
            return
        what = type(command).__name__ if command is not None else "command"
        by = getattr(command, "source", "") if command is not None else ""
        run.state = MissionState.PAUSED
        run.reason = f"paused by a manual {what}" + (f" from {by}" if by else "")
        run.resume.clear()
        self._event(run, "mission.paused", {"reason": run.reason})

    def resume(self, mission_id: str) -> MissionStatus:
        run = self._runs.get(mission_id)
        if run is None:
            raise MissionNotFound(f"mission {mission_id} not found")
        if run.state is MissionState.PAUSED:
            run.state = MissionState.RUNNING
            run.reason = ""
            run.resume.set()
            self._event(run, "mission.resumed", {})
        return run.view()

    async def close(self) -> None:
        """Cancel an active mission (feeder to hold), e.g. when the console shuts down."""
        run = self._current
        if run is not None and run.state in ACTIVE:
            await self.cancel(run.id, "console shutting down")

    # -- internals --------------------------------------------------------------------------------

    def _t(self) -> float | None:
        try:
            return self.runtime.latest().t_s
        except LookupError:
            return None

    def _event(self, run: _Run, kind: str, payload: dict[str, Any]) -> None:
        t_s = self._t()
        entry = {"t_s": t_s, "kind": kind, "step": run.step_index, **payload}
        run.log.append(entry)
        if self.on_event is not None:
            try:
                self.on_event(kind, {"mission_id": run.id, "name": run.mission.name, **entry}, t_s)
            except Exception:
                log.exception("mission event sink failed")

    async def _end(self, run: _Run, state: MissionState, reason: str, *, hold: bool) -> None:
        if run.state not in ACTIVE:
            return
        # the end time is set with the state, before any await, so that a reader never sees
        # a finished mission without its end time
        run.state = state
        run.reason = reason
        run.ended_t_s = self._t()
        run.ended_wall_s = time.time()
        if hold:
            await self._hold(run)
        self._event(run, f"mission.{state.value}", {"reason": reason})
        run.done.set()

    async def _hold(self, run: _Run) -> None:
        try:
            result = await self.runtime.submit(Stop(source=SOURCE), self.command_timeout_s)
            if not result.accepted:  # pragma: no cover - the core always accepts Stop
                run.reason += f" (hold refused: {result.reason})"
        except Exception as exc:
            run.reason += f" (hold failed: {type(exc).__name__}: {exc})"
            log.error("mission %s could not put the feeder in hold: %s", run.id, exc)

    async def _submit(self, run: _Run, command: OperatorCommand) -> CommandResult:
        await self._unpaused(run)
        try:
            result = await self.runtime.submit(command, self.command_timeout_s)
        except TimeoutError:
            raise _StepError(f"{type(command).__name__}: no tick answered in time") from None
        if run.cancelling:
            raise asyncio.CancelledError
        if not result.accepted:
            raise _StepError(f"{type(command).__name__} refused: {result.reason}")
        return result

    async def _unpaused(self, run: _Run) -> None:
        if run.state is MissionState.PAUSED:
            run.step_detail = f"paused: {run.reason}"
            await run.resume.wait()
        if run.cancelling:
            raise asyncio.CancelledError

    async def _run(self, run: _Run) -> None:
        sub = self.runtime.subscribe()
        try:
            run.started_t_s = self._t()
            self._event(run, "mission.started", {"steps": len(run.mission.steps)})
            for index, step in enumerate(run.mission.steps):
                await self._unpaused(run)
                run.step_index, run.fraction, run.step_detail = index, 0.0, ""
                self._event(run, "mission.step", {"action": step.action})
                await self._step(run, step, sub)
            run.step_index, run.fraction = len(run.mission.steps), 0.0
            run.step_detail = "done"
            await self._end(run, MissionState.COMPLETED, "", hold=run.mission.hold_at_end)
        except _StepError as exc:
            step = run.mission.steps[min(run.step_index, len(run.mission.steps) - 1)]
            await self._end(
                run, MissionState.FAILED, f"steps[{run.step_index}] ({step.action}): {exc}",
                hold=True,
            )  # fmt: skip
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            log.exception("mission %s failed", run.id)
            await self._end(
                run, MissionState.FAILED, f"error: {type(exc).__name__}: {exc}", hold=True
            )
        finally:
            sub.close()

    async def _next(self, run: _Run, sub: Any) -> RuntimeSnapshot:
        if run.cancelling:  # a cancellation swallowed by an inner wait_for (Python 3.11)
            raise asyncio.CancelledError
        # asyncio.timeout, not wait_for: Python 3.11's wait_for can swallow a cancellation
        # when the snapshot arrives at the same moment (every tick in lock-step)
        try:
            async with asyncio.timeout(self.stall_timeout_s):
                snap: RuntimeSnapshot = await sub.next()
        except TimeoutError:
            raise _StepError(f"no tick from the runtime for {self.stall_timeout_s:g} s") from None
        except Exception as exc:  # the runtime stopped (SubscriptionClosed)
            raise _StepError(f"runtime stopped ({type(exc).__name__})") from None
        return snap

    async def _step(self, run: _Run, step: Any, sub: Any) -> None:
        if isinstance(step, SetModeStep):
            await self._submit(
                run, SetMode(step.mode, target_length_m=step.target_length_m, source=SOURCE)
            )
        elif isinstance(step, SetTargetsStep):
            await self._submit(
                run,
                SetTargets(
                    gap_override_m=step.gap_override_m,
                    clear_gap_override=step.clear_gap_override,
                    target_length_m=step.target_length_m,
                    max_line_speed_m_s=step.max_line_speed_m_s,
                    source=SOURCE,
                ),
            )
        elif isinstance(step, HoldStep):
            await self._submit(run, Stop(source=SOURCE))
        elif isinstance(step, WaitStep):
            await self._wait(run, step, sub)
        elif isinstance(step, ReleaseStep):
            await self._release(run, step, sub)
        elif isinstance(step, DriveRovStep):
            await self._unpaused(run)
            await sim_of(self.runtime).drive_rov(_rov_command(step))
        elif isinstance(step, StartTrajectoryStep):
            await self._unpaused(run)
            await sim_of(self.runtime).start_trajectory(step.name)
            if step.wait:
                await self._trajectory(run, step, sub)
        elif isinstance(step, SetCurrentStep):
            await self._unpaused(run)
            await sim_of(self.runtime).set_current(step.current_m_s)
        else:  # pragma: no cover - the model is closed
            raise _StepError(f"unknown step {step!r}")

    async def _wait(self, run: _Run, step: WaitStep, sub: Any) -> None:
        """Elapsed time counts snapshot time while RUNNING (frozen while paused)."""
        last_t: float | None = None
        elapsed = 0.0
        held: float | None = None  # how long the condition has held so far
        cond = step.until
        limit = step.duration_s if step.duration_s is not None else step.timeout_s
        assert limit is not None
        while True:
            snap = await self._next(run, sub)
            running = run.state is MissionState.RUNNING
            dt = max(0.0, snap.t_s - last_t) if last_t is not None and running else 0.0
            last_t = snap.t_s
            elapsed += dt
            run.fraction = elapsed / limit
            if cond is None:
                run.step_detail = f"waiting {elapsed:.1f} / {limit:g} s"
                if elapsed >= limit - 1e-9:
                    await self._unpaused(run)
                    return
                continue
            value = _signal(snap, cond.signal)
            if cond.holds(value):
                held = 0.0 if held is None else held + dt
                if running and held >= cond.hold_s - 1e-9:
                    return
            else:
                held = None
            shown = "unknown" if value is None else f"{value:.3f}"
            run.step_detail = (
                f"until {cond.describe()}: {cond.signal} = {shown}, {elapsed:.1f} / {limit:g} s"
            )
            if running and elapsed >= limit - 1e-9:
                raise _StepError(
                    f"timeout after {limit:g} s: {cond.describe()} not reached "
                    f"(last {cond.signal} = {shown})"
                )

    async def _release(self, run: _Run, step: ReleaseStep, sub: Any) -> None:
        result = await self._submit(
            run, Release(length_m=step.length_m, speed_m_s=step.speed_m_s, source=SOURCE)
        )
        if not step.wait:
            return
        limit = step.effective_timeout_s()
        t_start = result.t_s
        seen = False
        while True:
            snap = await self._next(run, sub)
            st = snap.status
            if st.mode is Mode.RELEASE:
                seen = True
                rem = st.release_remaining_m
                if rem is not None:
                    run.fraction = 1.0 - rem / step.length_m
                    run.step_detail = f"releasing: {rem:.2f} m to go"
            elif seen or snap.t_s > t_start + 1e-9:
                run.fraction = 1.0
                return
            if snap.t_s - t_start > limit:
                raise _StepError(f"release not finished after {limit:g} s")

    async def _trajectory(self, run: _Run, step: StartTrajectoryStep, sub: Any) -> None:
        seen = False
        t_first: float | None = None
        while True:
            snap = await self._next(run, sub)
            sim = snap.sim
            if sim is None:
                raise _StepError("no simulation state: not a simulated rig")
            if sim.trajectory == step.name and sim.trajectory_t_s is not None:
                seen = True
                dur = sim.trajectory_duration_s or 0.0
                run.fraction = sim.trajectory_t_s / dur if dur > 0 else 1.0
                run.step_detail = f"trajectory {step.name}: {sim.trajectory_t_s:.1f} / {dur:g} s"
                if sim.trajectory_t_s >= dur - 1e-9:
                    await self._unpaused(run)
                    return
            elif seen:
                raise _StepError(f"trajectory {step.name} was replaced before its end")
            else:
                if t_first is None:
                    t_first = snap.t_s
                elif snap.t_s - t_first > 5.0:
                    raise _StepError(f"trajectory {step.name} did not start")
