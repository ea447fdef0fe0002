"""`SimControls`: the simulation-only controls of a runtime, composed in, not discovered.

A runtime over the simulated plant gets one (``app.runtime.factory.build_sim_runtime`` builds
it for the :class:`hardware.sim.rig.SimRig`); a hardware runtime gets none, and its
``drive_rov``/``start_trajectory``/``set_current`` raise
:class:`~app.runtime.api.NotSimulated`.

It holds the latest-value slots the edges write (ROV command or trajectory start, water
current; thread-safe, :class:`~app.runtime.mailbox.Latest`), applies them in the tick after
the writes (:meth:`SimControls.apply`), and gives the snapshot its :class:`SimState` and the
plant's state (:meth:`SimControls.plant_view`, a :class:`~app.runtime.api.PlantView`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Protocol, runtime_checkable

from app.runtime.api import PlantView, SimState
from app.runtime.mailbox import Latest
from controller.signals import RovCommand, RovSetpoint, RovThrust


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
