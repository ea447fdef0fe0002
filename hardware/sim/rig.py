"""The simulated rig: the plant behind the same driver interfaces as the hardware
(:class:`hardware.interfaces.Rig`), samples stamped with plant time, plus the sim-only
controls (drive the ROV, set the current).

Local frame of the positions (``VehicleTelemetry.north_m/east_m``, ``UsvTelemetry``,
``UsvTarget``): the plant's world frame is NED with its origin at the scenario's origin (the
fixed feeder's default place, on the surface): north = plant x, east = plant y, and the
plant's yaw (positive clockwise from +x) is the heading from north.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    RovCommand,
    TetherStatus,
    UsvTarget,
    UsvTelemetry,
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
    published back to it (kept for the console: ``last_status``). ``north_m``/``east_m``: the
    ROV's centre, plant x and y (module docstring), as a DVL/USBL fix would give them."""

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
            self._last = self._plant.vehicle_telemetry(self._frames)
        return self._last

    def publish(self, status: TetherStatus) -> None:
        if self._open:
            self.last_status = status


class SimUsvDriver(_SimDriver):
    """:class:`hardware.interfaces.UsvDriver` over the plant's USV: its telemetry (one new
    sample per plant step; north = plant x, east = plant y, heading = the USV's yaw) and
    position targets for its autopilot (``hold``: keep the current position). Closed, it
    reads None and ignores targets; closing leaves the USV holding where it is."""

    def __init__(self, plant: Plant) -> None:
        super().__init__(plant)
        if plant.usv is None:
            raise ValueError("SimUsvDriver: the plant has no USV (scenario without [usv])")
        self._last: UsvTelemetry | None = None
        self.last_target: UsvTarget | None = None

    def read(self) -> UsvTelemetry | None:
        if not self._open:
            return None
        t = self._plant.t_s
        if self._last is None or self._last.t_s != t:
            self._frames += 1
            self._last = self._plant.usv_telemetry(self._frames)
        return self._last

    def command(self, target: UsvTarget) -> None:
        """Raises ValueError on a non-finite or out-of-range target (nothing is changed)."""
        if self._open:
            self._plant.command_usv(target)
            self.last_target = target

    def close(self) -> None:
        if self._open:
            self._plant.command_usv(UsvTarget(0.0, 0.0, hold=True))
        super().close()


class SimRig:
    """:class:`hardware.interfaces.Rig` over a :class:`Plant`."""

    kind: Literal["sim", "hardware"] = "sim"

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.feeder = SimFeederDriver(plant)
        self.flex = SimFlexDriver(plant)
        self.vehicle = SimVehicleDriver(plant)
        # the simulated USV (issue 14) when the scenario has a [usv]; None: a fixed feeder
        self.usv: UsvDriver | None = SimUsvDriver(plant) if plant.usv is not None else None

    def advance(self, t_s: float) -> None:
        """Step the physics up to ``t_s`` (plant time; never backwards)."""
        if t_s > self.plant.t_s:
            self.plant.advance_to(t_s)

    def open(self) -> None:
        self.feeder.open()
        self.flex.open()
        self.vehicle.open()
        if self.usv is not None:
            self.usv.open()

    def close(self) -> None:
        self.feeder.close()  # leaves the feeder braked
        self.flex.close()
        self.vehicle.close()
        if self.usv is not None:
            self.usv.close()

    # -- sim-only controls ---------------------------------------------------------------------
    def drive(self, cmd: RovCommand) -> None:
        self.plant.command_vehicle(cmd)

    def set_current(self, vec: np.ndarray | tuple[float, float, float]) -> None:
        self.plant.set_current(vec)
