"""The tick, in one place (read -> update -> write), and the loop's timing statistics.

Called every tick; must not block:

    rig.advance(t)                          # sim: physics up to t; hardware: no-op
    inputs = TickInputs(t, feeder.read(), flex.read(), vehicle.read(), commands, usv.read())
    out = controller.tick(inputs)           # the pure core
    rig.feeder.write(out.feeder_command)
    rig.vehicle.publish(out.tether_status)
    usv.command(out.usv.target)             # a feeder on a USV only, when the core steers it
    after_write(t)                          # sim only: the ROV command for the next period

Nothing else in tetherctl touches the drivers while the loop runs.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from app.runtime.api import LoopStats
from controller.commands import OperatorCommand
from controller.signals import FeederFeedback, FlexSample, UsvTelemetry, VehicleTelemetry
from controller.step import TickInputs, TickOutput
from hardware.interfaces import Rig

_log = logging.getLogger("tetherctl.loop")
_last_usv_refusal: list[str] = [""]


def _log_usv_refusal(reason: str) -> None:
    """Log a refused USV target once per distinct reason (the loop would repeat it each tick)."""
    if reason != _last_usv_refusal[0]:
        _last_usv_refusal[0] = reason
        _log.warning("USV target refused by its driver, not sent: %s", reason)


class TickController(Protocol):
    """The pure core as the loop sees it (controller.step.FeederController)."""

    def tick(self, inputs: TickInputs) -> TickOutput: ...


@dataclass(frozen=True, slots=True)
class TickFrame:
    """What one tick read from the drivers and what the core answered."""

    t_s: float
    feeder: FeederFeedback | None
    flex: FlexSample | None
    vehicle: VehicleTelemetry | None
    output: TickOutput
    usv: UsvTelemetry | None = None


def run_tick(
    rig: Rig,
    controller: TickController,
    t_s: float,
    commands: Sequence[OperatorCommand],
    after_write: Callable[[float], None] | None = None,
) -> TickFrame:
    """One read -> update -> write cycle at time ``t_s`` (called every tick; must not block)."""
    rig.advance(t_s)
    feeder = rig.feeder.read()
    flex = rig.flex.read()
    vehicle = rig.vehicle.read()
    usv_driver = rig.usv
    usv = usv_driver.read() if usv_driver is not None else None
    output = controller.tick(
        TickInputs(
            t_s=t_s,
            feeder=feeder,
            flex=flex,
            vehicle=vehicle,
            commands=tuple(commands),
            usv=usv,
        )
    )
    rig.feeder.write(output.feeder_command)
    rig.vehicle.publish(output.tether_status)
    target = output.usv.target
    if usv_driver is not None and target is not None:
        try:
            usv_driver.command(target)
        except ValueError as exc:  # refused by the driver (beyond its reach): not sent
            _log_usv_refusal(str(exc))
    if after_write is not None:
        after_write(t_s)
    return TickFrame(t_s, feeder, flex, vehicle, output, usv)


class LoopTimer:
    """Ring buffer of per-tick timings, summarised as :class:`LoopStats` (milliseconds).

    Period jitter is the lateness of a tick's start after its absolute deadline (always >= 0
    for a real-time clock, exactly 0 in lock-step); tick compute is the time from the start of
    a tick to the end of its writes and publication. ``record`` (the loop's thread) and
    ``stats`` (any thread) may run concurrently: ``stats`` summarises a copy.
    """

    def __init__(self, loop_hz: float, window: int = 2048) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.loop_hz = loop_hz
        self._lateness_ms = np.zeros(window)
        self._compute_ms = np.zeros(window)
        self._n = 0  # samples ever recorded
        self._window = window
        self._lock = threading.Lock()

    def record(self, lateness_s: float, compute_s: float) -> None:
        with self._lock:
            i = self._n % self._window
            self._lateness_ms[i] = max(lateness_s, 0.0) * 1e3
            self._compute_ms[i] = max(compute_s, 0.0) * 1e3
            self._n += 1

    def stats(self, ticks: int, overruns: int, tick_errors: int = 0) -> LoopStats:
        with self._lock:
            n = min(self._n, self._window)
            late = self._lateness_ms[:n].copy()
            comp = self._compute_ms[:n].copy()
        if n == 0:
            return LoopStats(
                self.loop_hz, ticks, overruns, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, tick_errors=tick_errors
            )
        lp50, lp99 = np.percentile(late, (50.0, 99.0))
        cp50, cp99 = np.percentile(comp, (50.0, 99.0))
        return LoopStats(
            loop_hz=self.loop_hz,
            ticks=ticks,
            overruns=overruns,
            period_jitter_p50_ms=float(lp50),
            period_jitter_p99_ms=float(lp99),
            period_jitter_max_ms=float(late.max()),
            tick_compute_p50_ms=float(cp50),
            tick_compute_p99_ms=float(cp99),
            tick_compute_max_ms=float(comp.max()),
            tick_errors=tick_errors,
        )
