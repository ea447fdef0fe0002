"""`Runtime`: the fixed-rate loop over a `Rig`, implementing :class:`app.runtime.api.RuntimeAPI`.

It owns timing (absolute deadlines, overrun counting, :class:`~app.runtime.api.LoopStats`),
fail-safes (an exception inside a tick is caught, counted, logged and the feeder held; stop
always leaves the feeder in hold and closes the drivers), the mailbox of operator commands,
the latest-value simulation controls and the conflated publication of snapshots.

The same loop runs over the simulated plant and over hardware drivers: only the
:class:`hardware.interfaces.Rig` protocol is used, plus, on simulated rigs, ``rig.drive()``,
``rig.set_current()`` and ``rig.snapshot()`` when present.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Literal, Protocol

from app.runtime.api import (
    LoopStats,
    NotSimulated,
    RuntimeSnapshot,
    SimState,
    SubscriptionClosed,
)
from app.runtime.clock import Clock, DeadlineSchedule, RealTimeClock
from app.runtime.loop import LoopTimer, TickController, TickFrame, run_tick
from app.runtime.mailbox import Latest, Mailbox
from app.runtime.ratelog import RateLimitedLog
from controller.commands import CommandResult, OperatorCommand, SetTargets
from controller.signals import FeederCommand, RovCommand, RovSetpoint, RovThrust
from hardware.interfaces import Rig

if TYPE_CHECKING:  # pragma: no cover - typing only
    from controller.config import ControllerConfig

log = logging.getLogger(__name__)

MAX_LOOP_HZ = 1000.0
LOG_INTERVAL_S = 10.0  # overruns and link changes: at most one line per kind and interval


class Trajectory(Protocol):
    """A scripted ROV command schedule (controller.trajectories)."""

    @property
    def duration_s(self) -> float: ...

    def command_at(self, t_s: float) -> RovCommand: ...


class ConfigurableController(TickController, Protocol):
    """controller.step.FeederController as the runtime sees it."""

    @property
    def config(self) -> ControllerConfig: ...

    def apply_config(self, config: ControllerConfig) -> CommandResult: ...


_CONFIG_MARKER = SetTargets(source="config")  # what a configuration answer refers to


Observer = Callable[[RuntimeSnapshot], None]


def _default_trajectories() -> Mapping[str, Trajectory]:
    from controller.trajectories import TRAJECTORIES

    return TRAJECTORIES


def _check_rov_command(command: RovCommand) -> None:
    if not isinstance(command, RovSetpoint | RovThrust):
        raise TypeError(f"expected RovSetpoint or RovThrust, got {type(command).__name__}")
    for f in dataclasses.fields(command):
        value = getattr(command, f.name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"ROV command {f.name} must be finite, got {value!r}")
    if isinstance(command, RovThrust):
        for name in ("surge", "yaw", "sway"):
            if abs(getattr(command, name)) > 1.0:
                raise ValueError(f"ROV thrust {name} must be within [-1, 1]")


class _Subscription:
    """Conflated stream: ``next()`` returns the newest snapshot newer than the last returned."""

    def __init__(self, runtime: Runtime) -> None:
        self._runtime = runtime
        self._event = asyncio.Event()
        self._last_seq = -1
        self._closed = False
        self.delivered = 0

    def notify(self) -> None:
        self._event.set()

    async def next(self) -> RuntimeSnapshot:
        while True:
            if self._closed:
                raise SubscriptionClosed("subscription closed")
            snap = self._runtime._latest
            if snap is not None and snap.seq > self._last_seq:
                self._last_seq = snap.seq
                self.delivered += 1
                return snap
            self._event.clear()
            await self._event.wait()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._runtime._subscribers.discard(self)
            self._event.set()

    def __aiter__(self) -> _Subscription:
        return self

    async def __anext__(self) -> RuntimeSnapshot:
        try:
            return await self.next()
        except SubscriptionClosed:
            raise StopAsyncIteration from None


class Runtime:
    """The fixed-rate loop: ``Runtime(rig, controller, loop_hz, clock)``.

    Simulated rigs tick on nominal time ``t_k = k / loop_hz`` (identical in real time and in
    lock-step); hardware rigs tick on the clock's reading (``time.monotonic``), the time base
    of the drivers' sample stamps.
    """

    def __init__(
        self,
        rig: Rig,
        controller: ConfigurableController,
        loop_hz: float = 25.0,
        clock: Clock | None = None,
        *,
        trajectories: Mapping[str, Trajectory] | None = None,
        plant_snapshots: bool = True,
        stats_window: int = 2048,
    ) -> None:
        if not math.isfinite(loop_hz) or not 0.0 < loop_hz <= MAX_LOOP_HZ:
            raise ValueError(f"loop_hz must be in (0, {MAX_LOOP_HZ:g}], got {loop_hz!r}")
        if rig.kind not in ("sim", "hardware"):
            raise ValueError(f"rig.kind must be 'sim' or 'hardware', got {rig.kind!r}")
        self._clock: Clock = clock if clock is not None else RealTimeClock()
        if rig.kind == "hardware" and self._clock.lockstep:
            raise ValueError("a hardware rig runs in real time: lock-step needs a simulated rig")
        self.plant_kind: Literal["sim", "hardware"] = rig.kind
        self.rig = rig
        self.controller = controller
        self.loop_hz = float(loop_hz)
        self.period_s = 1.0 / self.loop_hz
        self._trajectories = trajectories
        self._plant_snapshots = plant_snapshots
        self._timer = LoopTimer(self.loop_hz, stats_window)
        self._stats_every = max(1, round(self.loop_hz))
        self._stats: LoopStats = self._timer.stats(0, 0)
        self._mailbox = Mailbox()
        self._config_slot: Latest[tuple[Any, asyncio.Future[CommandResult]]] = Latest()
        self._rov_slot: Latest[tuple[str, Any]] = Latest()
        self._current_slot: Latest[tuple[float, float, float]] = Latest()
        self._subscribers: set[_Subscription] = set()
        self._observers: list[Observer] = []
        self._schedule: DeadlineSchedule | None = None
        self._task: asyncio.Task[None] | None = None
        self._latest: RuntimeSnapshot | None = None
        self._opened = False
        self._stopped = False
        self._ticks = 0
        self._tick_errors = 0
        self._observer_errors = 0
        self.events = RateLimitedLog(log, LOG_INTERVAL_S)  # overruns, link changes
        self._link_states: dict[str, str] = {}
        # simulation state
        self._trajectory_name: str | None = None
        self._trajectory: Trajectory | None = None
        self._trajectory_start_s = 0.0
        self._rov_command: RovCommand | None = None
        self._current_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)

    # -- lifecycle --------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self._task is not None and not self._task.done()

    @property
    def tick_errors(self) -> int:
        return self._tick_errors

    def _open(self) -> DeadlineSchedule:
        if self._stopped:
            raise RuntimeError("this runtime was stopped; build a new one")
        if self._schedule is None:
            self.rig.open()
            self._opened = True
            self._schedule = DeadlineSchedule(self._clock.now(), self.period_s)
        return self._schedule

    async def start(self) -> None:
        """Open the drivers, run the first tick, then tick in the background. Idempotent."""
        if self.running:
            return
        schedule = self._open()
        if self._ticks == 0:
            self._tick_once(schedule)
            schedule.advance(self._clock.now())
        self._task = asyncio.create_task(self._run(None), name="tetherctl-loop")
        self._task.add_done_callback(self._on_task_done)

    async def run_ticks(self, n: int) -> RuntimeSnapshot:
        """Run ``n`` ticks inline (lock-step evaluations and tests); no background task."""
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        if self.running:
            raise RuntimeError("the loop is already running in the background")
        await self._run(n)
        return self.latest()

    async def stop(self) -> None:
        """Feeder to hold, loop stopped, drivers closed. Idempotent; never raises."""
        if self._stopped:
            return
        self._stopped = True
        task, self._task = self._task, None
        if task is not None and not task.done():
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        if self._opened:
            self._hold("stop")
            try:
                self.rig.close()
            except Exception:
                log.exception("closing the rig failed")
        t_s = self._latest.t_s if self._latest is not None else 0.0
        Mailbox.refuse(self._mailbox.drain(), "runtime stopped", t_s)
        has, item = self._config_slot.take()
        if has and item is not None and not item[1].done():
            item[1].set_result(CommandResult(_CONFIG_MARKER, False, "runtime stopped"))
        for sub in list(self._subscribers):
            sub.close()

    def _on_task_done(self, task: asyncio.Task[None]) -> None:
        if task.cancelled():
            return
        exc = task.exception()
        if exc is not None:  # the loop itself failed (not a tick): leave the feeder safe
            log.error("the control loop stopped on an error", exc_info=exc)
            self._hold("loop failure")

    def _hold(self, why: str) -> None:
        try:
            self.rig.feeder.write(FeederCommand.hold())
        except Exception:
            log.exception("could not put the feeder in hold (%s)", why)

    async def _run(self, max_ticks: int | None) -> None:
        schedule = self._open()
        done = 0
        while (max_ticks is None or done < max_ticks) and not self._stopped:
            await self._clock.sleep_until(schedule.deadline())
            if self._stopped:
                break
            self._tick_once(schedule)
            skipped = schedule.advance(self._clock.now())
            if skipped:
                self.events.log(
                    "overrun",
                    logging.WARNING,
                    "control loop overrun: %d period(s) of %.1f ms skipped (%d in total)",
                    skipped,
                    self.period_s * 1e3,
                    schedule.overruns,
                )
            self.events.flush()
            done += 1

    # -- the tick ---------------------------------------------------------------------------

    def _tick_once(self, schedule: DeadlineSchedule) -> None:
        """Called every tick; must not block."""
        wall0 = time.perf_counter()
        now_s = self._clock.now()
        lateness_s = now_s - schedule.deadline()
        t_s = schedule.k * self.period_s if self.plant_kind == "sim" else now_s
        self._apply_config(t_s)
        pending = self._mailbox.drain()
        sim = self.plant_kind == "sim"
        try:
            frame = run_tick(
                self.rig,
                self.controller,
                t_s,
                [p.command for p in pending],
                self._drive_sim if sim else None,
            )
        except Exception as exc:
            self._tick_errors += 1
            if self._tick_errors <= 10 or self._tick_errors % 1000 == 0:
                log.exception(
                    "tick at t=%.3f s failed (%d so far); feeder held", t_s, self._tick_errors
                )
            self._hold("tick failure")
            Mailbox.refuse(pending, f"tick failed: {type(exc).__name__}: {exc}", t_s)
            self._publish_failed(t_s, schedule, lateness_s, wall0)
            return
        Mailbox.answer(pending, frame.output.results)
        self._ticks += 1
        self._publish(frame, schedule, lateness_s, wall0)

    def _loop_stats(self, schedule: DeadlineSchedule) -> LoopStats:
        if self._ticks % self._stats_every == 0 or self._ticks <= 1:
            self._stats = self._timer.stats(self._ticks, schedule.overruns, self._tick_errors)
        else:
            self._stats = dataclasses.replace(
                self._stats,
                ticks=self._ticks,
                overruns=schedule.overruns,
                tick_errors=self._tick_errors,
            )
        return self._stats

    def _publish(
        self, frame: TickFrame, schedule: DeadlineSchedule, lateness_s: float, wall0: float
    ) -> None:
        rig = self.rig
        plant = None
        if self._plant_snapshots and self.plant_kind == "sim":
            plant = self._plant_snapshot()
        snapshot = RuntimeSnapshot(
            seq=(self._latest.seq + 1) if self._latest is not None else 0,
            t_s=frame.t_s,
            wall_time_s=time.time(),
            plant_kind=self.plant_kind,
            status=frame.output.status,
            loop=self._loop_stats(schedule),
            links=self._links(rig),
            feeder=frame.feeder,
            vehicle=frame.vehicle,
            plant=plant,
            sim=self._sim_state(frame.t_s) if self.plant_kind == "sim" else None,
        )
        self._timer.record(lateness_s, time.perf_counter() - wall0)
        self._emit(snapshot)

    def _links(self, rig: Rig) -> dict[str, Any]:
        """The drivers' link status; a change of state is logged (bounded rate per link)."""
        links = {
            "feeder": rig.feeder.status(),
            "flex": rig.flex.status(),
            "vehicle": rig.vehicle.status(),
        }
        for name, status in links.items():
            state = str(status.state)
            before = self._link_states.get(name)
            if state != before:
                self._link_states[name] = state
                level = logging.INFO if state == "open" else logging.WARNING
                detail = f" ({status.detail})" if status.detail else ""
                self.events.log(
                    f"link:{name}", level, "link %s: %s -> %s%s", name, before, state, detail
                )
        return links

    def _publish_failed(
        self, t_s: float, schedule: DeadlineSchedule, lateness_s: float, wall0: float
    ) -> None:
        self._timer.record(lateness_s, time.perf_counter() - wall0)
        prev = self._latest
        if prev is None:
            return
        status = dataclasses.replace(
            prev.status, t_s=t_s, failsafe=True, pwm_command=0.0, target_line_speed_m_s=0.0
        )
        self._emit(
            dataclasses.replace(
                prev,
                seq=prev.seq + 1,
                t_s=t_s,
                wall_time_s=time.time(),
                status=status,
                loop=self._loop_stats(schedule),
            )
        )

    def _plant_snapshot(self) -> Any:
        """``rig.snapshot()`` or ``rig.plant.snapshot()`` (hardware.sim.rig.SimRig), else None."""
        fn = getattr(self.rig, "snapshot", None)
        if not callable(fn):
            fn = getattr(getattr(self.rig, "plant", None), "snapshot", None)
        return fn() if callable(fn) else None

    def _emit(self, snapshot: RuntimeSnapshot) -> None:
        self._latest = snapshot
        for observer in self._observers:
            try:
                observer(snapshot)
            except Exception:
                self._observer_errors += 1
                if self._observer_errors <= 10 or self._observer_errors % 1000 == 0:
                    log.exception("snapshot observer failed (%d so far)", self._observer_errors)
        for sub in self._subscribers:
            sub.notify()

    def _apply_config(self, t_s: float) -> None:
        has, item = self._config_slot.take()
        if not has or item is None:
            return
        config, future = item
        try:
            result = self.controller.apply_config(config)
        except (ValueError, TypeError) as exc:  # the core answers refusals; be defensive
            result = CommandResult(_CONFIG_MARKER, False, f"configuration refused: {exc}", t_s)
        if not future.done():
            future.set_result(result)

    # -- simulation controls (applied by the tick, after the writes) ------------------------

    def _drive_sim(self, t_s: float) -> None:
        has, item = self._rov_slot.take()
        if has and item is not None:
            kind, value = item
            if kind == "trajectory":
                self._trajectory_name, self._trajectory = value
                self._trajectory_start_s = t_s
            else:
                self._trajectory_name, self._trajectory = None, None
                self._rov_command = value
                self.rig.drive(value)  # type: ignore[attr-defined]
        if self._trajectory is not None:
            command = self._trajectory.command_at(t_s - self._trajectory_start_s)
            self._rov_command = command
            self.rig.drive(command)  # type: ignore[attr-defined]
        has_c, current = self._current_slot.take()
        if has_c and current is not None:
            self._current_m_s = current
            self.rig.set_current(current)  # type: ignore[attr-defined]

    def _sim_state(self, t_s: float) -> SimState:
        traj = self._trajectory
        return SimState(
            trajectory=self._trajectory_name,
            trajectory_t_s=(t_s - self._trajectory_start_s) if traj is not None else None,
            trajectory_duration_s=traj.duration_s if traj is not None else None,
            rov_command=self._rov_command,
            current_m_s=self._current_m_s,
        )

    def _require_sim(self, what: str) -> None:
        if self.plant_kind != "sim":
            raise NotSimulated(f"{what} needs a simulated rig; this one is {self.plant_kind}")

    async def drive_rov(self, command: RovCommand) -> None:
        """Latest-value ROV command from the next tick on (stops a running trajectory)."""
        self._require_sim("drive_rov")
        _check_rov_command(command)
        self._rov_slot.put(("drive", command))

    async def start_trajectory(self, name: str) -> None:
        """Start one of the paper's trajectories (controller.trajectories) at the next tick."""
        self._require_sim("start_trajectory")
        table = self._trajectories if self._trajectories is not None else _default_trajectories()
        if name not in table:
            raise ValueError(f"unknown trajectory {name!r}; known: {', '.join(sorted(table))}")
        self._rov_slot.put(("trajectory", (name, table[name])))

    async def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        """Latest-value uniform water current (m/s, plant frame) from the next tick on."""
        self._require_sim("set_current")
        vec = tuple(float(v) for v in current_m_s)
        if len(vec) != 3 or not all(math.isfinite(v) for v in vec):
            raise ValueError(f"current must be three finite numbers, got {current_m_s!r}")
        self._current_slot.put((vec[0], vec[1], vec[2]))

    # -- the edges' view --------------------------------------------------------------------

    def latest(self) -> RuntimeSnapshot:
        """The newest snapshot (available once start() or run_ticks() has run a tick)."""
        if self._latest is None:
            raise LookupError("no tick has run yet: start the runtime first")
        return self._latest

    def loop_stats(self) -> LoopStats:
        """Loop timing over the window, computed now (snapshots refresh it once a second)."""
        overruns = self._schedule.overruns if self._schedule is not None else 0
        return self._timer.stats(self._ticks, overruns, self._tick_errors)

    def subscribe(self) -> _Subscription:
        """A conflated stream; its first ``next()`` returns the current snapshot at once."""
        sub = _Subscription(self)
        if self._stopped:
            sub.close()
        else:
            self._subscribers.add(sub)
        return sub

    def add_observer(self, observer: Observer) -> None:
        """Call ``observer(snapshot)`` synchronously after every tick (recorders, evaluation).
        It runs inside the tick: it must be fast and must not block."""
        self._observers.append(observer)

    def post(self, command: OperatorCommand) -> asyncio.Future[CommandResult]:
        """Queue ``command`` for the next tick without waiting (lock-step drivers of the loop)."""
        return self._mailbox.post(command)

    async def submit(self, command: OperatorCommand, timeout_s: float = 1.0) -> CommandResult:
        """Queue an operator command for the next tick and return the core's answer.

        Raises TimeoutError when no tick answered within ``timeout_s`` (the command is then
        withdrawn, never applied late)."""
        if not math.isfinite(timeout_s) or timeout_s <= 0.0:
            raise ValueError(f"timeout_s must be a finite number > 0, got {timeout_s!r}")
        if self._stopped or self._schedule is None:
            t_s = self._latest.t_s if self._latest is not None else 0.0
            return CommandResult(command, False, "runtime is not running", t_s)
        future = self._mailbox.post(command)
        try:
            return await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:
            future.cancel()
            raise

    def config(self) -> ControllerConfig:
        return self.controller.config

    async def update_config(
        self, config: ControllerConfig, timeout_s: float = 1.0
    ) -> CommandResult:
        """Apply new gains/limits between two ticks (validated by the core)."""
        if self._stopped or self._schedule is None:
            return CommandResult(_CONFIG_MARKER, False, "runtime is not running")
        future: asyncio.Future[CommandResult] = asyncio.get_running_loop().create_future()
        has, old = self._config_slot.take()
        if has and old is not None and not old[1].done():
            old[1].set_result(
                CommandResult(_CONFIG_MARKER, False, "superseded by a newer configuration")
            )
        item = (config, future)
        self._config_slot.put(item)
        try:
            return await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:  # withdraw it: never applied late
            has, pending = self._config_slot.take()
            if has and pending is not None and pending is not item:
                self._config_slot.put(pending)
            future.cancel()
            raise
