"""Recording wired around a runtime: `RecordedRuntime` and `recording_runtime_factory`.

`RecordedRuntime(runtime, recorder)` is a :class:`~app.runtime.api.RuntimeAPI` that delegates
everything to ``runtime`` and in addition

* registers ``recorder.record`` as a per-tick observer (``RuntimeAPI.add_observer``: every
  tick, not the conflated subscription; called in the loop's thread, where ``record`` only
  appends to the recorder's bounded queue),
* records every command passing through ``submit`` (with the core's answer) and every
  simulation control (its ``sim``, :class:`RecordedSim`) as events,
* tells its ``command_listeners`` about every command whose ``source`` is not ``"mission"``
  (the mission runner pauses on a manual command),
* closes the recorder after ``stop()`` (the run's end is stamped).

`recording_runtime_factory(factory)` wraps the console's runtime factory so that
``create_app(settings, runtime_factory=recording_runtime_factory(default_runtime_factory))``
records every session into ``settings.data_dir``.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any, Literal

from app.recording.recorder import Recorder, recorder_for
from app.runtime.api import RuntimeAPI, RuntimeSnapshot, SimControlsAPI, Subscription
from controller.commands import CommandResult, OperatorCommand
from controller.signals import RovCommand

log = logging.getLogger(__name__)

MISSION_SOURCE = "mission"
CommandListener = Callable[[OperatorCommand], None]


class RecordedRuntime:
    """See the module docstring. Unknown attributes are looked up on the wrapped runtime."""

    def __init__(self, runtime: RuntimeAPI, recorder: Recorder) -> None:
        self.inner: Any = runtime  # Any: unknown attributes are passed through (__getattr__)
        self.recorder = recorder
        self.plant_kind: Literal["sim", "hardware"] = runtime.plant_kind
        self.command_listeners: list[CommandListener] = []
        runtime.add_observer(recorder.record)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    @property
    def sim(self) -> RecordedSim | None:
        """The wrapped runtime's simulation controls, each one recorded (None without)."""
        inner: SimControlsAPI | None = self.inner.sim
        return None if inner is None else RecordedSim(inner, self.recorder)

    async def start(self) -> None:
        await self.inner.start()

    async def stop(self) -> None:
        try:
            await self.inner.stop()
        finally:  # the final commit off the event loop
            await asyncio.to_thread(self.recorder.close)

    def latest(self) -> RuntimeSnapshot:
        snap: RuntimeSnapshot = self.inner.latest()
        return snap

    def subscribe(self) -> Subscription:
        sub: Subscription = self.inner.subscribe()
        return sub

    def config(self) -> Any:
        return self.inner.config()

    async def update_config(self, config: Any) -> CommandResult:
        result: CommandResult = await self.inner.update_config(config)
        self.recorder.record_event(
            "config",
            {"config": config, "accepted": result.accepted, "reason": result.reason},
            t_s=result.t_s,
        )
        return result

    def _notify(self, command: OperatorCommand) -> None:
        if getattr(command, "source", "") == MISSION_SOURCE:
            return
        for listener in list(self.command_listeners):
            try:
                listener(command)
            except Exception:
                log.exception("command listener failed")

    async def submit(self, command: OperatorCommand, timeout_s: float = 1.0) -> CommandResult:
        self._notify(command)
        try:
            result: CommandResult = await self.inner.submit(command, timeout_s)
        except TimeoutError:
            self.recorder.record_event(
                "command",
                {"command": command, "accepted": False, "reason": "no tick answered in time"},
                source=getattr(command, "source", ""),
            )
            raise
        self.recorder.record_command(result)
        return result


class RecordedSim:
    """The simulation's controls of a recorded runtime: each one passed on, then recorded as an
    event (``source="sim"``; kinds ``drive_rov``, ``start_trajectory``, ``set_current``,
    ``reset_sim``, ``inject_fault``)."""

    def __init__(self, sim: SimControlsAPI, recorder: Recorder) -> None:
        self.inner = sim
        self.recorder = recorder

    def _event(self, kind: str, payload: dict[str, object]) -> None:
        self.recorder.record_event(kind, payload, source="sim")

    async def drive_rov(self, command: RovCommand) -> None:
        await self.inner.drive_rov(command)
        self._event("drive_rov", {"command": command})

    async def start_trajectory(self, name: str) -> None:
        await self.inner.start_trajectory(name)
        self._event("start_trajectory", {"name": name})

    async def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        await self.inner.set_current(current_m_s)
        self._event("set_current", {"current_m_s": current_m_s})

    async def reset(self) -> None:
        await self.inner.reset()
        self._event("reset_sim", {})

    async def inject_fault(self, name: str, duration_s: float) -> None:
        await self.inner.inject_fault(name, duration_s)
        self._event("inject_fault", {"input": name, "duration_s": duration_s})


def recording_runtime_factory(
    factory: Callable[[Any], RuntimeAPI], *, label: str = ""
) -> Callable[[Any], RuntimeAPI]:
    """Wrap a console runtime factory ``factory(settings)``: the runtime it builds is recorded
    into ``settings.data_dir`` (one run per console session)."""

    def build(settings: Any) -> RuntimeAPI:
        runtime = factory(settings)
        recorder = recorder_for(runtime, settings.data_dir, label=label)
        return RecordedRuntime(runtime, recorder)

    return build


def recorder_of(runtime: Any) -> Recorder | None:
    """The recorder of a (possibly wrapped) runtime, if any."""
    rec = getattr(runtime, "recorder", None)
    return rec if isinstance(rec, Recorder) else None
