"""Driver interfaces: the one small protocol that the simulated plant and real hardware share.

Lifecycle (after ros2_control): ``open()`` configures the link and starts reading (inactive:
samples flow, nothing is commanded); the runtime then writes commands (active); ``close()``
releases everything and leaves outputs safe. ``read()`` never blocks: it returns the newest
time-stamped sample or ``None`` when none has ever arrived. Staleness is judged by the core
(``controller``) from the sample time stamps, never by the driver. ``write()`` never blocks
the control tick.

Drivers exchange only the data types of :mod:`controller.signals`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    TetherStatus,
    UsvTarget,
    UsvTelemetry,
    VehicleTelemetry,
)


class LinkState(enum.StrEnum):
    CLOSED = "closed"
    CONNECTING = "connecting"
    OPEN = "open"
    LOST = "lost"  # link vanished (USB unplugged, no heartbeat); the driver is retrying
    FAULT = "fault"


@dataclass(frozen=True, slots=True)
class LinkStatus:
    """Health of one driver's link, for the console and the logs."""

    state: LinkState
    detail: str = ""
    frames_ok: int = 0
    frames_bad: int = 0
    reconnects: int = 0


@runtime_checkable
class Driver(Protocol):
    """Lifecycle shared by every driver."""

    def open(self) -> None: ...

    def close(self) -> None: ...

    def status(self) -> LinkStatus: ...


@runtime_checkable
class FeederDriver(Driver, Protocol):
    """The surface feeder: motor board with wheel (radius R) and encoder (N ticks/rev)."""

    def read(self) -> FeederFeedback | None: ...

    def write(self, command: FeederCommand) -> None: ...


@runtime_checkable
class FlexSensorDriver(Driver, Protocol):
    """The flex sensor at the ballast (raw ADC counts)."""

    def read(self) -> FlexSample | None: ...


@runtime_checkable
class VehicleDriver(Driver, Protocol):
    """The ROV: telemetry in, tether status published back. tetherctl never pilots a real ROV."""

    def read(self) -> VehicleTelemetry | None: ...

    def publish(self, status: TetherStatus) -> None: ...


@runtime_checkable
class UsvDriver(Driver, Protocol):
    """The surface vehicle that carries the feeder (issue 14): its position and speed, and
    position targets for it. Hardware: a second MAVLink vehicle (ArduRover, boat)."""

    def read(self) -> UsvTelemetry | None: ...

    def command(self, target: UsvTarget) -> None: ...


@runtime_checkable
class Rig(Protocol):
    """Everything the runtime ticks against: the three drivers plus the world's clock.

    For the simulated plant ``advance(t_s)`` steps the physics up to ``t_s`` (called by the
    runtime once per tick, before reading); for hardware it does nothing (the world advances
    by itself).
    """

    @property
    def kind(self) -> Literal["sim", "hardware"]: ...

    @property
    def feeder(self) -> FeederDriver: ...

    @property
    def flex(self) -> FlexSensorDriver: ...

    @property
    def vehicle(self) -> VehicleDriver: ...

    @property
    def usv(self) -> UsvDriver | None:
        """The USV carrying the feeder, or None when the feeder is fixed (the default)."""
        ...

    def advance(self, t_s: float) -> None: ...

    def open(self) -> None: ...

    def close(self) -> None: ...
