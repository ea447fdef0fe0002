"""`SimControls`: the simulation-only controls of a runtime, composed in, not discovered.

A runtime over the simulated plant gets one (``app.runtime.factory.build_sim_runtime`` builds
it for the :class:`hardware.sim.rig.SimRig`) and offers it to the edges as ``runtime.sim``
(:class:`~app.runtime.api.SimControlsAPI`); a hardware runtime gets none (``runtime.sim`` is
None).

It holds the latest-value slots the edges write (ROV command or trajectory start, water
current; thread-safe, :class:`~app.runtime.mailbox.Latest`), applies them in the tick after
the writes (:meth:`SimControls.apply`), and gives the snapshot its :class:`SimState` and the
plant's state (:meth:`SimControls.plant_view`, a :class:`~app.runtime.api.PlantView`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, Literal, Protocol, runtime_checkable

from app.runtime.api import PlantView, SimState
from app.runtime.mailbox import Latest
from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    RovCommand,
    RovSetpoint,
    RovThrust,
    TetherStatus,
    VehicleTelemetry,
)
from hardware.interfaces import LinkStatus


class Trajectory(Protocol):
    """A scripted ROV command schedule (controller.trajectories)."""

    @property
    def duration_s(self) -> float: ...

    def command_at(self, t_s: float) -> RovCommand: ...


@runtime_checkable
class SimulatedWorld(Protocol):
    """What the controls act on: the simulated ROV and water (``hardware.sim.rig.SimRig``)."""

    def drive(self, command: RovCommand) -> None: ...

    def set_current(self, current_m_s: tuple[float, float, float]) -> None: ...


@runtime_checkable
class FaultableWorld(SimulatedWorld, Protocol):
    """A world whose inputs can be silenced (:class:`ShiftedRig`)."""

    def silence(self, name: str, until_s: float) -> None: ...


def _default_trajectories() -> Mapping[str, Trajectory]:
    from controller.trajectories import TRAJECTORIES

    return TRAJECTORIES


def check_rov_command(command: RovCommand) -> None:
    """Refuse what the simulated ROV cannot take: other types, NaN/inf, thrust beyond [-1, 1]."""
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


INPUTS = ("feeder", "flex", "vehicle")  # the inputs a fault can silence
MAX_SILENCE_S = 60.0


@dataclasses.dataclass(frozen=True, slots=True)
class _TrajectoryStart:
    name: str
    trajectory: Trajectory


class SimControls:
    """``SimControls(world, trajectories=None, plant_view=None)``.

    ``world`` receives the ROV commands and the current; ``trajectories`` is the table
    ``start_trajectory`` picks from (default ``controller.trajectories.TRAJECTORIES``);
    ``plant_view`` returns the plant's state for the snapshot (``Plant.snapshot``), or None.

    Edge side (any thread): :meth:`drive_rov`, :meth:`start_trajectory`, :meth:`set_current`
    validate and fill a slot. Loop side (the tick): :meth:`apply`, :meth:`state`,
    :meth:`plant_view`.
    """

    def __init__(
        self,
        world: SimulatedWorld,
        trajectories: Mapping[str, Trajectory] | None = None,
        plant_view: Callable[[], PlantView] | None = None,
    ) -> None:
        self._world = world
        self._trajectories = trajectories
        self._plant_view = plant_view
        self._rov_slot: Latest[RovCommand | _TrajectoryStart] = Latest()
        self._current_slot: Latest[tuple[float, float, float]] = Latest()
        self._fault_slot: Latest[tuple[str, float]] = Latest()
        # loop-side state (touched by the tick only)
        self._trajectory_name: str | None = None
        self._trajectory: Trajectory | None = None
        self._trajectory_start_s = 0.0
        self._rov_command: RovCommand | None = None
        self._current_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)

    # -- the edges ----------------------------------------------------------------------------

    def drive_rov(self, command: RovCommand) -> None:
        """Latest-value ROV command from the next tick on (stops a running trajectory)."""
        check_rov_command(command)
        self._rov_slot.put(command)

    def start_trajectory(self, name: str) -> None:
        """Start one of the paper's trajectories at the next tick."""
        table = self._trajectories if self._trajectories is not None else _default_trajectories()
        if name not in table:
            raise ValueError(f"unknown trajectory {name!r}; known: {', '.join(sorted(table))}")
        self._rov_slot.put(_TrajectoryStart(name, table[name]))

    def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        """Latest-value uniform water current (m/s, plant frame) from the next tick on."""
        vec = tuple(float(v) for v in current_m_s)
        if len(vec) != 3 or not all(math.isfinite(v) for v in vec):
            raise ValueError(f"current must be three finite numbers, got {current_m_s!r}")
        self._current_slot.put((vec[0], vec[1], vec[2]))

    def silence_input(self, name: str, duration_s: float) -> None:
        """Fault injection: input ``name`` (feeder, flex, vehicle) reads nothing for
        ``duration_s`` (0 < d <= 60 s) from the next tick on, as a link that died."""
        if not isinstance(self._world, FaultableWorld):
            raise TypeError("this simulated world cannot silence its inputs")
        if name not in INPUTS:
            raise ValueError(f"input must be one of {', '.join(INPUTS)}, got {name!r}")
        if not math.isfinite(duration_s) or not 0.0 < duration_s <= MAX_SILENCE_S:
            raise ValueError(f"duration_s must be in (0, {MAX_SILENCE_S:g}], got {duration_s!r}")
        self._fault_slot.put((name, float(duration_s)))

    # -- the tick -----------------------------------------------------------------------------

    def apply(self, t_s: float) -> None:
        """Called by the tick after its writes: the ROV command for the next period."""
        has, item = self._rov_slot.take()
        if has and item is not None:
            if isinstance(item, _TrajectoryStart):
                self._trajectory_name, self._trajectory = item.name, item.trajectory
                self._trajectory_start_s = t_s
            else:
                self._trajectory_name, self._trajectory = None, None
                self._rov_command = item
                self._world.drive(item)
        if self._trajectory is not None:
            command = self._trajectory.command_at(t_s - self._trajectory_start_s)
            self._rov_command = command
            self._world.drive(command)
        has_f, fault = self._fault_slot.take()
        if has_f and fault is not None and isinstance(self._world, FaultableWorld):
            self._world.silence(fault[0], t_s + fault[1])
        has_c, current = self._current_slot.take()
        if has_c and current is not None:
            self._current_m_s = current
            self._world.set_current(current)

    def state(self, t_s: float) -> SimState:
        traj = self._trajectory
        return SimState(
            trajectory=self._trajectory_name,
            trajectory_t_s=(t_s - self._trajectory_start_s) if traj is not None else None,
            trajectory_duration_s=traj.duration_s if traj is not None else None,
            rov_command=self._rov_command,
            current_m_s=self._current_m_s,
        )

    def plant_view(self) -> PlantView | None:
        """The plant's state now (a copy), or None when no view was given."""
        return self._plant_view() if self._plant_view is not None else None


# -- the simulated rig as the runtime holds it: a plant that can be rebuilt, inputs that can
#    be silenced (fault injection) ----------------------------------------------------------


class _ShiftedDriver:
    """One driver of a rebuilt plant: its samples re-stamped by the plant's start time on the
    runtime's clock; silent until ``silent_until_s``: it keeps answering the last sample it
    had, which ages, as a real driver does when its link dies (the driver contract: ``read()``
    is None only when no sample ever arrived)."""

    def __init__(self, inner: Any, rig: ShiftedRig) -> None:
        self.inner = inner
        self._rig = rig
        self.silent_until_s = -math.inf
        self._last: Any = None

    def open(self) -> None:
        self.inner.open()

    def close(self) -> None:
        self.inner.close()

    def status(self) -> LinkStatus:
        status: LinkStatus = self.inner.status()
        return status

    def _shift(self, sample: Any) -> Any:
        if self._rig.now_s < self.silent_until_s:
            return self._last  # silent: the newest sample before the silence, aging
        if sample is not None and self._rig.offset_s != 0.0:
            sample = dataclasses.replace(sample, t_s=sample.t_s + self._rig.offset_s)
        self._last = sample
        return sample


class _Feeder(_ShiftedDriver):
    def read(self) -> FeederFeedback | None:
        out: FeederFeedback | None = self._shift(self.inner.read())
        return out

    def write(self, command: FeederCommand) -> None:
        self.inner.write(command)


class _Flex(_ShiftedDriver):
    def read(self) -> FlexSample | None:
        out: FlexSample | None = self._shift(self.inner.read())
        return out


class _Vehicle(_ShiftedDriver):
    def read(self) -> VehicleTelemetry | None:
        out: VehicleTelemetry | None = self._shift(self.inner.read())
        return out

    def publish(self, status: TetherStatus) -> None:
        self.inner.publish(status)


class ShiftedRig:
    """The simulated rig as the runtime holds it: ``ShiftedRig(rig, offset_s=0.0)``.

    A plant rebuilt by a reset (:meth:`Runtime.restart_plant`) starts at its own t = 0 while the
    runtime's clock goes on: ``offset_s`` is the runtime time of the plant's start; the physics
    is advanced to ``t - offset_s`` and the samples are stamped ``t_s + offset_s`` (offset 0,
    the first plant: the rig's own samples, unchanged). :meth:`silence` is the fault injection
    of ``PUT /sim/fault``: one input reads nothing for a while, as a link that died."""

    kind: Literal["sim", "hardware"] = "sim"

    def __init__(self, rig: Any, offset_s: float = 0.0) -> None:
        self.inner = rig
        self.offset_s = float(offset_s)
        self.now_s = -math.inf  # the runtime time of the current tick
        self.feeder: Any = _Feeder(rig.feeder, self)
        self.flex: Any = _Flex(rig.flex, self)
        self.vehicle: Any = _Vehicle(rig.vehicle, self)
        self.usv = rig.usv

    @property
    def plant(self) -> Any:
        return self.inner.plant

    def advance(self, t_s: float) -> None:
        self.now_s = t_s
        self.inner.advance(t_s - self.offset_s)

    def open(self) -> None:
        self.inner.open()

    def close(self) -> None:
        self.inner.close()

    def drive(self, command: RovCommand) -> None:
        self.inner.drive(command)

    def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        self.inner.set_current(current_m_s)

    def silence(self, name: str, until_s: float) -> None:
        """Input ``name`` (feeder, flex, vehicle) reads nothing until runtime time ``until_s``."""
        if name not in INPUTS:
            raise ValueError(f"input must be one of {', '.join(INPUTS)}, got {name!r}")
        driver: _ShiftedDriver = getattr(self, name)
        driver.silent_until_s = until_s
