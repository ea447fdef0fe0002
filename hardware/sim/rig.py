"""The simulated rig: the plant behind the same driver interfaces as the hardware
(:class:`hardware.interfaces.Rig`), samples stamped with plant time, plus the sim-only
controls (drive the ROV, set the current)."""

from __future__ import annotations

from typing import Literal

import numpy as np

from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    RovCommand,
    TetherStatus,
    VehicleTelemetry,
)
from hardware.interfaces import LinkState, LinkStatus, UsvDriver
from hardware.sim.plant import Plant


class _SimDriver:
    def __init__(self, plant: Plant) -> None:
        self._plant = plant
        self._open = False
        self._frames = 0

    def open(self) -> None:
        self._open = True

    def close(self) -> None:
        self._open = False

    def status(self) -> LinkStatus:
        return LinkStatus(
            state=LinkState.OPEN if self._open else LinkState.CLOSED,
            detail="simulated plant",
            frames_ok=self._frames,
        )


class SimFeederDriver(_SimDriver):
    """The feeder board of the plant: encoder, speed, current and voltage out, PWM in."""

    def read(self) -> FeederFeedback | None:
        if not self._open:
            return None
        fb = self._plant.feeder.feedback()
        if fb is not None:
            self._frames = fb.seq + 1
        return fb

    def write(self, command: FeederCommand) -> None:
        if self._open:
            self._plant.feeder.set_command(command)

    def close(self) -> None:
        if self._open:
            self._plant.feeder.set_command(FeederCommand.hold())
        super().close()


class SimFlexDriver(_SimDriver):
    """The flex sensor of the plant (raw ADC counts at its own rate, with its delay)."""

    def read(self) -> FlexSample | None:
        if not self._open:
            return None
        s = self._plant.flex_sample()
        if s is not None:
            self._frames = s.seq + 1
        return s


class SimVehicleDriver(_SimDriver):
    """The simulated ROV's telemetry (one new sample per plant step) and the tether status
    published back to it (kept for the console: ``last_status``)."""

    def __init__(self, plant: Plant) -> None:
        super().__init__(plant)
        self._last: VehicleTelemetry | None = None
        self.last_status: TetherStatus | None = None

    def read(self) -> VehicleTelemetry | None:
        if not self._open:
            return None
        t = self._plant.t_s
        if self._last is None or self._last.t_s != t:
            self._frames += 1
            self._last = self._plant.vehicle.telemetry(t, self._frames)
        return self._last

    def publish(self, status: TetherStatus) -> None:
        if self._open:
            self.last_status = status


class SimRig:
    """:class:`hardware.interfaces.Rig` over a :class:`Plant`."""

    kind: Literal["sim", "hardware"] = "sim"

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.feeder = SimFeederDriver(plant)
        self.flex = SimFlexDriver(plant)
        self.vehicle = SimVehicleDriver(plant)
        self.usv: UsvDriver | None = None  # the simulated USV (issue 14); None: a fixed feeder

    def advance(self, t_s: float) -> None:
        """Step the physics up to ``t_s`` (plant time; never backwards)."""
        if t_s > self.plant.t_s:
            self.plant.advance_to(t_s)

    def open(self) -> None:
        self.feeder.open()
        self.flex.open()
        self.vehicle.open()

    def close(self) -> None:
        self.feeder.close()  # leaves the feeder braked
        self.flex.close()
        self.vehicle.close()

    # -- sim-only controls ---------------------------------------------------------------------
    def drive(self, cmd: RovCommand) -> None:
        self.plant.command_vehicle(cmd)

    def set_current(self, vec: np.ndarray | tuple[float, float, float]) -> None:
        self.plant.set_current(vec)
