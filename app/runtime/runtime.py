"""`Runtime`: the fixed-rate loop over a `Rig`, implementing :class:`app.runtime.api.RuntimeAPI`.

It owns timing (absolute deadlines, overrun counting, :class:`~app.runtime.api.LoopStats`),
fail-safes (an exception inside a tick is caught, counted, logged and the feeder held; a loop
that dies holds the feeder; stop always leaves the feeder in hold and closes the drivers), the
mailbox of operator commands and the conflated publication of snapshots.

Where the loop runs (docs/runtime.md, "Isolation"):

* **real time** (``RealTimeClock``): in its own thread, ``tetherctl-loop``, on an event loop of
  its own. Nothing the edges do on their event loop (request parsing, JSON encoding, the audit
  log's fsync, the config file, websockets, the 3D view) delays a tick. The edges talk to it
  through the thread-safe mailbox and the latest snapshot; futures are resolved and
  subscribers woken on the edges' loop (``loop.call_soon_threadsafe``); observers are called
  in the loop's thread.
* **lock-step** (``LockstepClock``) and :meth:`Runtime.run_ticks`: inline, on the caller's
  event loop, so evaluations and tests are deterministic and give the real-time numbers.

The same loop runs over the simulated plant and over hardware drivers: only the
:class:`hardware.interfaces.Rig` protocol is used. Simulation-only controls are a separate
object, :class:`app.runtime.sim.SimControls`, given to simulated runtimes only; the edges reach
them through :attr:`Runtime.sim` (:class:`RuntimeSim`, None on a hardware rig).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import os
import threading
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Literal, Protocol

from app.runtime.api import LoopStats, NotSimulated, RuntimeSnapshot
from app.runtime.clock import Clock, DeadlineSchedule, RealTimeClock
from app.runtime.loop import LoopTimer, TickController, TickFrame, run_tick
from app.runtime.mailbox import Latest, Mailbox, resolve
from app.runtime.publish import Observer, Publisher, Subscription
from app.runtime.ratelog import RateLimitedLog
from app.runtime.sim import ShiftedRig, SimControls, SimulatedWorld, Trajectory
from controller.commands import CommandResult, OperatorCommand, SetTargets
from controller.signals import FeederCommand, RovCommand
from hardware.interfaces import Rig

if TYPE_CHECKING:  # pragma: no cover - typing only
    from controller.config import ControllerConfig

__all__ = ["ConfigurableController", "Observer", "Runtime", "RuntimeSim", "Trajectory"]

log = logging.getLogger(__name__)

MAX_LOOP_HZ = 1000.0
STOP_JOIN_S = 2.0  # how long stop() waits for the loop thread to finish its tick
ANSWER_GRACE_S = 1.0  # a command a tick took just as its caller timed out: wait for its answer
LOG_INTERVAL_S = 10.0  # overruns and link changes: at most one line per kind and interval


class ConfigurableController(TickController, Protocol):
    """controller.step.FeederController as the runtime sees it."""

    @property
    def config(self) -> ControllerConfig: ...

    def apply_config(self, config: ControllerConfig) -> CommandResult: ...


_CONFIG_MARKER = SetTargets(source="config")  # what a configuration answer refers to


def set_thread_rt_priority(priority: int) -> bool:
    """``SCHED_FIFO`` at ``priority`` (1..99) for the calling thread only (Linux; needs root or
    CAP_SYS_NICE). False, with a warning, where the system refuses it."""
    try:
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:
        log.warning(
            "loop thread: SCHED_FIFO %d refused (%s); default scheduler kept", priority, exc
        )
        return False
    return True


def _fail_future(future: asyncio.Future[None], exc: BaseException) -> None:
    def fail() -> None:
        if not future.done():
            future.set_exception(exc)

    with contextlib.suppress(RuntimeError):  # the caller's loop is closed
        future.get_loop().call_soon_threadsafe(fail)


async def _join(thread: threading.Thread, timeout_s: float) -> bool:
    """Wait (without blocking the event loop) until ``thread`` ends; False on a timeout."""
    deadline = time.monotonic() + timeout_s
    while thread.is_alive() and time.monotonic() < deadline:
        await asyncio.sleep(0.002)
    return not thread.is_alive()


# a sim reset's parts, built off the loop's thread: the rebuilt rig (ShiftedRig), its controls,
# and the core's constructor (given the configuration the runtime runs)
SimParts = tuple[ShiftedRig, SimControls, "Callable[[ControllerConfig], ConfigurableController]"]
SimRestart = Callable[[], SimParts]


class Runtime:
    """The fixed-rate loop: ``Runtime(rig, controller, loop_hz, clock, sim=None)``.

    Simulated rigs tick on nominal time ``t_k = k / loop_hz`` (identical in real time and in
    lock-step); hardware rigs tick on the clock's reading (``time.monotonic``), the time base
    of the drivers' sample stamps. ``sim`` are the simulation controls (simulated rigs only);
    ``trajectories=`` is a shorthand for ``sim=SimControls(rig, trajectories)`` on a rig that
    is itself the simulated world (:class:`~app.runtime.sim.SimulatedWorld`). ``rt_priority``
    > 0 runs the real-time loop thread (only it) under ``SCHED_FIFO`` at that priority.
    """

    def __init__(
        self,
        rig: Rig,
        controller: ConfigurableController,
        loop_hz: float = 25.0,
        clock: Clock | None = None,
        *,
        sim: SimControls | None = None,
        trajectories: Mapping[str, Trajectory] | None = None,
        plant_snapshots: bool = True,
        stats_window: int = 2048,
        rt_priority: int = 0,
        sim_restart: SimRestart | None = None,
    ) -> None:
        if not 0 <= rt_priority <= 99:
            raise ValueError(f"rt_priority must be in 0 .. 99, got {rt_priority!r}")
        if not math.isfinite(loop_hz) or not 0.0 < loop_hz <= MAX_LOOP_HZ:
            raise ValueError(f"loop_hz must be in (0, {MAX_LOOP_HZ:g}], got {loop_hz!r}")
        if rig.kind not in ("sim", "hardware"):
            raise ValueError(f"rig.kind must be 'sim' or 'hardware', got {rig.kind!r}")
        self._clock: Clock = clock if clock is not None else RealTimeClock()
        if rig.kind == "hardware" and self._clock.lockstep:
            raise ValueError("a hardware rig runs in real time: lock-step needs a simulated rig")
        if sim is None and trajectories is not None:
            if not isinstance(rig, SimulatedWorld):
                raise TypeError("trajectories= needs a rig with drive() and set_current()")
            sim = SimControls(rig, trajectories)
        if sim is not None and rig.kind != "sim":
            raise ValueError("simulation controls need a simulated rig")
        self.plant_kind: Literal["sim", "hardware"] = rig.kind
        self.rig = rig
        self.controller = controller
        self.loop_hz = float(loop_hz)
        self.period_s = 1.0 / self.loop_hz
        self.sim_controls = sim
        self._sim_api = RuntimeSim(self)
        self._plant_snapshots = plant_snapshots
        self.rt_priority = rt_priority
        self._timer = LoopTimer(self.loop_hz, stats_window)
        self._stats_every = max(1, round(self.loop_hz))
        self._stats: LoopStats = self._timer.stats(0, 0)
        self._mailbox = Mailbox()
        self._config_slot: Latest[tuple[Any, asyncio.Future[CommandResult]]] = Latest()
        self._sim_restart = sim_restart
        self._restart_slot: Latest[tuple[Any, asyncio.Future[None]]] = Latest()
        self._pub = Publisher()
        self._observers = self._pub.observers  # the same list (benchmarks remove from it)
        self._closers: list[Callable[[RuntimeSnapshot | None], None]] = []
        self._schedule: DeadlineSchedule | None = None
        self._task: asyncio.Task[None] | None = None  # lock-step background loop
        self._thread: threading.Thread | None = None  # real-time loop thread
        self._thread_loop: asyncio.AbstractEventLoop | None = None
        self._thread_task: asyncio.Task[None] | None = None
        self._opened = False
        self._stopped = False
        self._ticks = 0
        self._tick_errors = 0
        self.events = RateLimitedLog(log, LOG_INTERVAL_S)  # overruns, link changes
        self._link_states: dict[str, str] = {}

    @property
    def _latest(self) -> RuntimeSnapshot | None:
        return self._pub.latest

    # -- lifecycle --------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        if self._thread is not None and self._thread.is_alive():
            return True
        return self._task is not None and not self._task.done()

    @property
    def threaded(self) -> bool:
        """True when the loop runs (or will run) in its own thread: a real-time clock."""
        return not self._clock.lockstep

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

    def _first_tick(self) -> None:
        schedule = self._open()
        if self._ticks == 0:
            self._tick_once(schedule)
            schedule.advance(self._clock.now())

    async def start(self) -> None:
        """Open the drivers, run the first tick, then tick in the background (real time: in
        the loop's own thread). Returns once the first snapshot is published. Idempotent."""
        if self.running:
            return
        if self._stopped:
            raise RuntimeError("this runtime was stopped; build a new one")
        if not self.threaded:
            self._first_tick()
            self._task = asyncio.create_task(self._run(None), name="tetherctl-loop")
            self._task.add_done_callback(self._on_task_done)
            return
        started: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        thread = threading.Thread(
            target=self._thread_main, args=(started,), name="tetherctl-loop", daemon=True
        )
        self._thread = thread
        thread.start()
        try:
            await started  # what opening the rig or the first tick raised is raised here
        except BaseException:
            await _join(thread, STOP_JOIN_S)  # the thread ends right after it told us
            raise

    def _thread_main(self, started: asyncio.Future[None]) -> None:
        """The loop thread: its own event loop, the first tick, then the fixed-rate loop."""
        if self.rt_priority > 0:
            set_thread_rt_priority(self.rt_priority)
        loop = asyncio.new_event_loop()
        self._thread_loop = loop
        try:
            loop.run_until_complete(self._thread_body(started))
        except BaseException as exc:  # the loop itself failed (not a tick): feeder safe
            log.error("the control loop thread stopped on an error", exc_info=exc)
            _fail_future(started, exc)
            self._hold("loop failure")
        finally:
            self._thread_task = None
            with contextlib.suppress(Exception):
                loop.close()

    async def _thread_body(self, started: asyncio.Future[None]) -> None:
        self._thread_task = asyncio.current_task()
        try:
            self._first_tick()
        except BaseException as exc:
            _fail_future(started, exc)
            if self._opened:
                self._hold("start failure")
            return
        resolve(started, None)
        try:
            await self._run(None)
        except asyncio.CancelledError:
            if not self._stopped:
                raise

    async def run_ticks(self, n: int) -> RuntimeSnapshot:
        """Run ``n`` ticks inline (lock-step evaluations and tests); no background loop."""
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
        thread = self._thread
        if thread is not None:
            loop, task = self._thread_loop, self._thread_task
            if loop is not None and task is not None:  # cut its sleep short
                with contextlib.suppress(RuntimeError):
                    loop.call_soon_threadsafe(task.cancel)
            if not await _join(thread, STOP_JOIN_S):  # stuck in a driver call: hold anyway
                log.error("the loop thread did not stop within %.1f s", STOP_JOIN_S)
        task_, self._task = self._task, None
        if task_ is not None and not task_.done():
            task_.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task_
        if self._opened:
            self._hold("stop")
            try:
                self.rig.close()
            except Exception:
                log.exception("closing the rig failed")
        t_s = self._latest.t_s if self._latest is not None else 0.0
        Mailbox.refuse(self._mailbox.drain(), "runtime stopped", t_s)
        has, item = self._config_slot.take()
        if has and item is not None:
            resolve(item[1], CommandResult(_CONFIG_MARKER, False, "runtime stopped"))
        self._pub.close()
        for closer in self._closers:
            try:
                closer(self._latest)
            except Exception:
                log.exception("a stop hook failed")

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
        self._apply_restart(t_s)
        pending = self._mailbox.drain()
        sim = self.sim_controls
        try:
            frame = run_tick(
                self.rig,
                self.controller,
                t_s,
                [p.command for p in pending],
                sim.apply if sim is not None else None,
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

    def _loop_stats(self, schedule: DeadlineSchedule, lateness_s: float, wall0: float) -> LoopStats:
        if self._ticks % self._stats_every == 0 or self._ticks <= 1:
            self._stats = self._timer.stats(self._ticks, schedule.overruns, self._tick_errors)
        self._stats = dataclasses.replace(
            self._stats,
            ticks=self._ticks,
            overruns=schedule.overruns,
            tick_errors=self._tick_errors,
            tick_lateness_ms=max(lateness_s, 0.0) * 1e3,
            tick_compute_ms=(time.perf_counter() - wall0) * 1e3,
        )
        return self._stats

    def _publish(
        self, frame: TickFrame, schedule: DeadlineSchedule, lateness_s: float, wall0: float
    ) -> None:
        rig = self.rig
        sim = self.sim_controls
        snapshot = RuntimeSnapshot(
            seq=(self._latest.seq + 1) if self._latest is not None else 0,
            t_s=frame.t_s,
            wall_time_s=time.time(),
            plant_kind=self.plant_kind,
            status=frame.output.status,
            loop=self._loop_stats(schedule, lateness_s, wall0),
            links=self._links(rig),
            feeder=frame.feeder,
            vehicle=frame.vehicle,
            plant=sim.plant_view() if sim is not None and self._plant_snapshots else None,
            sim=sim.state(frame.t_s) if sim is not None else None,
            usv=frame.usv,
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
        if rig.usv is not None:  # the USV carrying the feeder (issue 14)
            links["usv"] = rig.usv.status()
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
                loop=self._loop_stats(schedule, lateness_s, wall0),
            )
        )

    def _emit(self, snapshot: RuntimeSnapshot) -> None:
        self._pub.emit(snapshot)

    def _apply_config(self, t_s: float) -> None:
        has, item = self._config_slot.take()
        if not has or item is None:
            return
        config, future = item
        try:
            result = self.controller.apply_config(config)
        except (ValueError, TypeError) as exc:  # the core answers refusals; be defensive
            result = CommandResult(_CONFIG_MARKER, False, f"configuration refused: {exc}", t_s)
        resolve(future, result)

    def _apply_restart(self, t_s: float) -> None:
        """A sim reset between two ticks: the rebuilt plant starts now (its t = 0 is this
        tick's t_s), the core starts afresh in hold with the configuration it runs."""
        has, item = self._restart_slot.take()
        if not has or item is None:
            return
        parts, future = item
        rig, sim, make_controller = parts
        try:
            controller = make_controller(self.controller.config)
            old = self.rig
            with contextlib.suppress(Exception):
                old.close()  # leaves the old feeder braked
            rig.offset_s = t_s
            rig.open()
        except Exception as exc:
            _fail_future(future, exc)
            return
        self.rig, self.sim_controls, self.controller = rig, sim, controller
        self._link_states.clear()
        self.events.log("sim-reset", logging.INFO, "simulation reset at t=%.2f s", t_s)
        future.get_loop().call_soon_threadsafe(
            lambda: None if future.done() else future.set_result(None)
        )

    async def restart_plant(self, timeout_s: float = 10.0) -> None:
        """The simulated plant back to its start: rebuilt from its scenario (off the loop's
        thread), swapped in between two ticks with a fresh core in hold (the configuration it
        runs is kept), the trajectory stopped, no current. The runtime's clock goes on.
        ``sim.reset()`` of the edges."""
        if self._sim_restart is None:
            raise NotSimulated(
                f"reset needs a simulated rig that can be rebuilt; this one is {self.plant_kind}"
            )
        if self._stopped or self._schedule is None:
            raise RuntimeError("runtime is not running")
        parts = await asyncio.to_thread(self._sim_restart)
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        item = (parts, future)
        self._restart_slot.put(item)
        try:
            await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:
            if self._restart_slot.withdraw(item):
                future.cancel()
                raise
            await asyncio.wait_for(future, ANSWER_GRACE_S)

    @property
    def sim(self) -> RuntimeSim | None:
        """The simulation's controls (``SimControlsAPI``); None without simulation controls
        (a hardware rig)."""
        return self._sim_api if self.sim_controls is not None else None

    # -- the edges' view --------------------------------------------------------------------

    def latest(self) -> RuntimeSnapshot:
        """The newest snapshot (available once start() or run_ticks() has run a tick)."""
        snap = self._latest
        if snap is None:
            raise LookupError("no tick has run yet: start the runtime first")
        return snap

    def loop_stats(self) -> LoopStats:
        """Loop timing over the window, computed now (snapshots refresh it once a second)."""
        overruns = self._schedule.overruns if self._schedule is not None else 0
        return self._timer.stats(self._ticks, overruns, self._tick_errors)

    def subscribe(self) -> Subscription:
        """A conflated stream; its first ``next()`` returns the current snapshot at once. It is
        read on the event loop it is created on (or first awaited on)."""
        return self._pub.subscribe()

    def add_closer(self, closer: Callable[[RuntimeSnapshot | None], None]) -> None:
        """Call ``closer(latest snapshot)`` once, at the end of :meth:`stop` (the feeder held,
        the drivers closed): what must be saved at every stop."""
        self._closers.append(closer)

    def add_observer(self, observer: Observer) -> None:
        """Call ``observer(snapshot)`` synchronously after every tick (recorders, evaluation).
        It runs inside the tick, in the loop's thread: it must be fast, must not block, and
        must be safe to call from that thread."""
        self._pub.add_observer(observer)

    def post(self, command: OperatorCommand) -> asyncio.Future[CommandResult]:
        """Queue ``command`` for the next tick without waiting (lock-step drivers of the loop)."""
        return self._mailbox.post(command)

    async def submit(self, command: OperatorCommand, timeout_s: float = 1.0) -> CommandResult:
        """Queue an operator command for the next tick and return the core's answer.

        Raises TimeoutError when no tick took the command within ``timeout_s`` (it is then
        withdrawn, never applied late). A command a tick took just as the time ran out is
        answered with that tick's result."""
        if not math.isfinite(timeout_s) or timeout_s <= 0.0:
            raise ValueError(f"timeout_s must be a finite number > 0, got {timeout_s!r}")
        if self._stopped or self._schedule is None:
            t_s = self._latest.t_s if self._latest is not None else 0.0
            return CommandResult(command, False, "runtime is not running", t_s)
        future = self._mailbox.post(command)
        try:
            return await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:
            if self._mailbox.withdraw(future):
                future.cancel()
                raise
        return await asyncio.wait_for(future, ANSWER_GRACE_S)  # taken: the answer is coming

    def config(self) -> ControllerConfig:
        return self.controller.config

    async def update_config(
        self, config: ControllerConfig, timeout_s: float = 1.0
    ) -> CommandResult:
        """Apply new gains/limits between two ticks (validated by the core)."""
        if self._stopped or self._schedule is None:
            return CommandResult(_CONFIG_MARKER, False, "runtime is not running")
        future: asyncio.Future[CommandResult] = asyncio.get_running_loop().create_future()
        item = (config, future)
        has, old = self._config_slot.swap(item)
        if has and old is not None:
            resolve(
                old[1], CommandResult(_CONFIG_MARKER, False, "superseded by a newer configuration")
            )
        try:
            return await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:
            if self._config_slot.withdraw(item):  # never applied late
                future.cancel()
                raise
        return await asyncio.wait_for(future, ANSWER_GRACE_S)  # taken: the answer is coming


class RuntimeSim:
    """``Runtime.sim``: the :class:`~app.runtime.api.SimControlsAPI` of an in-process runtime.
    The controls fill :class:`~app.runtime.sim.SimControls`' slots (the runtime's current
    ones: a reset swaps them); the tick applies them after its writes."""

    def __init__(self, runtime: Runtime) -> None:
        self._runtime = runtime

    def _controls(self) -> SimControls:
        controls = self._runtime.sim_controls
        if controls is None:  # pragma: no cover - Runtime.sim is None then
            raise NotSimulated("this runtime has no simulation controls")
        return controls

    async def drive_rov(self, command: RovCommand) -> None:
        """Latest-value ROV command from the next tick on (stops a running trajectory)."""
        self._controls().drive_rov(command)

    async def start_trajectory(self, name: str) -> None:
        """Start one of the paper's trajectories (controller.trajectories) at the next tick."""
        self._controls().start_trajectory(name)

    async def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        """Latest-value uniform water current (m/s, plant frame) from the next tick on."""
        self._controls().set_current(current_m_s)

    async def reset(self, timeout_s: float = 10.0) -> None:
        """The plant rebuilt from its scenario (:meth:`Runtime.restart_plant`)."""
        await self._runtime.restart_plant(timeout_s)

    async def inject_fault(self, name: str, duration_s: float) -> None:
        """Fault injection: input ``name`` silent for ``duration_s``."""
        try:
            self._controls().silence_input(name, duration_s)
        except TypeError as exc:
            raise NotSimulated(str(exc)) from None
