"""The runtime's face toward the edges (web console, 3D view, CLI, missions).

The web layer depends on this module only: `RuntimeAPI` (implemented by
:class:`app.runtime.runtime.Runtime`) and the snapshot it publishes every tick.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
import numpy.typing as npt

from controller.commands import CommandResult, ControllerStatus, OperatorCommand
from controller.signals import FeederFeedback, RovCommand, UsvTelemetry, VehicleTelemetry
from hardware.interfaces import LinkStatus

if TYPE_CHECKING:  # pragma: no cover - typing only
    from controller.config import ControllerConfig


class NotSimulated(Exception):  # noqa: N818 - the name is the contract
    """A simulation control this runtime cannot perform: no simulation controls at all
    (:func:`sim_of`), a plant that cannot be rebuilt, a world that cannot silence its inputs
    (the API answers 409)."""


class SubscriptionClosed(Exception):  # noqa: N818
    """``Subscription.next()`` after the subscription or the runtime was closed (added;
    backward compatible: a subscription is also an async iterator that simply ends)."""


@dataclass(frozen=True, slots=True)
class LoopStats:
    """Timing of the fixed-rate loop over a sliding window (milliseconds)."""

    loop_hz: float
    ticks: int
    overruns: int  # whole periods skipped after a late tick
    period_jitter_p50_ms: float
    period_jitter_p99_ms: float
    period_jitter_max_ms: float
    tick_compute_p50_ms: float
    tick_compute_p99_ms: float
    tick_compute_max_ms: float
    tick_errors: int = 0  # ticks that raised (caught, feeder held); added, backward compatible
    # this tick's own figures (added, backward compatible): its start after its deadline, and
    # its compute up to this snapshot
    tick_lateness_ms: float = 0.0
    tick_compute_ms: float = 0.0


@dataclass(frozen=True, slots=True)
class SimState:
    """What the simulated world is doing (sim rigs only)."""

    trajectory: str | None  # name of the running paper trajectory, if any
    trajectory_t_s: float | None
    trajectory_duration_s: float | None
    rov_command: RovCommand | None
    current_m_s: tuple[float, float, float]


FloatArray = npt.NDArray[np.float64]


class PlantView(Protocol):
    """What the edges (3D view, recordings) read of the simulated plant's state at one tick
    (``hardware.sim.plant.PlantSnapshot`` implements it). Plant frame: x away from the feeder,
    y right, z DOWN; metres."""

    @property
    def nodes_m(self) -> FloatArray:
        """(N, 3) tether nodes, node 0 at the feeder."""
        ...

    @property
    def buoys_m(self) -> FloatArray | None:
        """(2, 3): B1 (station side), B2 (ROV side); None without a V-system."""
        ...

    @property
    def ballast_m(self) -> FloatArray | None: ...

    @property
    def rov_position_m(self) -> FloatArray: ...

    @property
    def rov_yaw_rad(self) -> float: ...

    @property
    def feeder_position_m(self) -> FloatArray: ...

    @property
    def usv_position_m(self) -> FloatArray | None:
        """The USV carrying the feeder (issue 14): its centre; None with a fixed feeder."""
        ...

    @property
    def usv_yaw_rad(self) -> float | None: ...

    @property
    def true_gap_m(self) -> float | None: ...

    @property
    def pull_n(self) -> float:
        """Magnitude of the tether's force on the ROV."""
        ...

    @property
    def current_m_s(self) -> FloatArray: ...


@dataclass(frozen=True, slots=True)
class RuntimeSnapshot:
    """Everything published after one tick. Immutable; newest value wins everywhere."""

    seq: int
    t_s: float  # runtime clock (monotonic on a dive, sim time in simulation)
    wall_time_s: float  # Unix time of the tick, for display and recordings
    plant_kind: Literal["sim", "hardware"]
    status: ControllerStatus
    loop: LoopStats
    links: dict[str, LinkStatus] = field(default_factory=dict)  # "feeder", "flex", "vehicle"
    feeder: FeederFeedback | None = None
    vehicle: VehicleTelemetry | None = None
    plant: PlantView | None = None  # the simulated plant's state (3D view), else None
    sim: SimState | None = None
    usv: UsvTelemetry | None = None  # the USV carrying the feeder (issue 14), as read


class Subscription(Protocol):
    """A conflated stream of snapshots: a slow reader gets fewer, never older ones."""

    async def next(self) -> RuntimeSnapshot:
        """Wait for a snapshot newer than the last one returned."""
        ...

    def close(self) -> None: ...


class SimControlsAPI(Protocol):
    """The simulated world's controls: ``RuntimeAPI.sim``, present on a simulated plant only.
    Each takes effect from the next tick; a value the plant cannot take raises ValueError."""

    async def drive_rov(self, command: RovCommand) -> None:
        """Latest-value ROV command (set-point or thrust); stops a running trajectory."""
        ...

    async def start_trajectory(self, name: str) -> None:
        """Start one of the paper's trajectories (controller.trajectories)."""
        ...

    async def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        """Latest-value uniform water current, m/s in the plant frame."""
        ...

    async def reset(self) -> None:
        """The simulated plant rebuilt from its scenario, the core fresh in hold."""
        ...

    async def inject_fault(self, name: str, duration_s: float) -> None:
        """Input ``name`` (feeder, flex, vehicle) silent for ``duration_s``."""
        ...


class RuntimeAPI(Protocol):
    plant_kind: Literal["sim", "hardware"]

    @property
    def sim(self) -> SimControlsAPI | None:
        """The simulation's controls; None on a hardware rig (a console then has no /sim
        routes)."""
        ...

    async def start(self) -> None: ...

    async def stop(self) -> None:
        """Feeder to hold, loop stopped, drivers closed. Idempotent."""
        ...

    def latest(self) -> RuntimeSnapshot: ...

    async def submit(self, command: OperatorCommand, timeout_s: float = 1.0) -> CommandResult:
        """Queue an operator command for the next tick and return the core's answer."""
        ...

    def subscribe(self) -> Subscription: ...

    def add_observer(self, observer: Callable[[RuntimeSnapshot], None]) -> None:
        """Call ``observer(snapshot)`` after every tick (recorders); it must not block."""
        ...

    def config(self) -> ControllerConfig: ...

    async def update_config(self, config: ControllerConfig) -> CommandResult:
        """Apply new gains/limits between two ticks (validated by the core)."""
        ...


def sim_of(runtime: RuntimeAPI) -> SimControlsAPI:
    """``runtime.sim``, or NotSimulated for a runtime without simulation controls."""
    sim = runtime.sim
    if sim is None:
        raise NotSimulated(f"this needs a simulated plant; this runtime is {runtime.plant_kind}")
    return sim
