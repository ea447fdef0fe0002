"""A lock-step REAL runtime (app.runtime.Runtime + the real FeederController) over a tiny rig:
a first-order feeder wheel with an integer encoder, a gap that the test sets, a vehicle at a
set speed and depth. Fast and exact enough to check missions by hand."""

from __future__ import annotations

import math
from dataclasses import dataclass

from app.runtime.clock import Clock, LockstepClock
from app.runtime.runtime import Runtime
from controller.commands import Mode
from controller.config import ControllerConfig
from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    RovCommand,
    SpeedSource,
    TetherStatus,
    VehicleTelemetry,
)
from controller.step import FeederController
from hardware.interfaces import LinkState, LinkStatus
from tests.doubles import SettableGap

LOOP_HZ = 25.0


class World:
    """What the test controls: the gap the flex 'measures', the ROV's speed and depth."""

    def __init__(self) -> None:
        self.gap_m: float | None = 0.8
        self.speed_m_s = 0.2
        self.depth_m = 1.5
        self.rov_commands: list[RovCommand] = []
        self.currents: list[tuple[float, float, float]] = []


class _Link:
    def open(self) -> None: ...

    def close(self) -> None: ...

    def status(self) -> LinkStatus:
        return LinkStatus(LinkState.OPEN)


class Wheel(_Link):
    def __init__(self, cfg: ControllerConfig) -> None:
        self.mpt = cfg.feeder.metres_per_tick
        self.R = cfg.feeder.wheel_radius_m
        self.vmax = cfg.feeder.max_line_speed_m_s
        self.v = 0.0
        self.x = 0.5 * self.mpt
        self.cmd = FeederCommand.hold()
        self.t = 0.0
        self.seq = 0
        self.writes: list[FeederCommand] = []

    def step(self, dt: float, n: int = 4) -> None:
        h = dt / n
        for _ in range(n):
            if self.cmd.brake:
                self.v = 0.0
            elif self.cmd.enable:
                self.v += (self.cmd.pwm * self.vmax - self.v) * h / 0.08
            self.x += self.v * h

    def read(self) -> FeederFeedback:
        self.seq += 1
        applied = 0.0 if self.cmd.brake else self.cmd.pwm
        return FeederFeedback(
            self.t, self.seq, math.floor(self.x / self.mpt), self.v / self.R, applied, 1.0, 12.0,
            brake_engaged=self.cmd.brake,
        )  # fmt: skip

    def write(self, command: FeederCommand) -> None:
        self.cmd = command
        self.writes.append(command)


class Flex(_Link):
    def __init__(self, rig: WheelRig) -> None:
        self.rig = rig
        self.seq = 0

    def read(self) -> FlexSample:
        self.seq += 1
        return FlexSample(self.rig.t_s, self.seq, 2000)


class Vehicle(_Link):
    def __init__(self, rig: WheelRig) -> None:
        self.rig = rig
        self.seq = 0

    def read(self) -> VehicleTelemetry:
        self.seq += 1
        w = self.rig.world
        return VehicleTelemetry(
            self.rig.t_s, self.seq, w.speed_m_s, SpeedSource.MEASURED, w.depth_m, 0.0
        )

    def publish(self, status: TetherStatus) -> None: ...


class LinearModel:
    def target_gap_m(self, speed_m_s: float) -> float:
        return 0.5 + 0.5 * abs(speed_m_s)


class WheelRig:
    kind = "sim"

    def __init__(self, cfg: ControllerConfig, world: World) -> None:
        self.world = world
        self.t_s = 0.0
        self.feeder = Wheel(cfg)
        self.flex = Flex(self)
        self.vehicle = Vehicle(self)
        self.usv = None  # a fixed feeder

    def advance(self, t_s: float) -> None:
        dt = t_s - self.t_s
        if dt > 0:
            self.feeder.step(dt)
        self.t_s = t_s
        self.feeder.t = t_s

    def open(self) -> None: ...

    def close(self) -> None: ...

    def drive(self, command: RovCommand) -> None:
        self.world.rov_commands.append(command)

    def set_current(self, current: tuple[float, float, float]) -> None:
        self.world.currents.append(current)


@dataclass(frozen=True)
class ShortTrajectory:
    duration_s: float = 2.0

    def command_at(self, t_s: float) -> RovCommand:
        from controller.signals import RovThrust

        return RovThrust(surge=0.25 if t_s < self.duration_s else 0.0, depth_m=1.5)


def build(
    world: World | None = None,
    mode: Mode = Mode.GAP,
    clock: Clock | None = None,
    loop_hz: float = LOOP_HZ,
) -> tuple[Runtime, World]:
    w = world if world is not None else World()
    cfg = ControllerConfig(loop_hz=loop_hz, initial_length_m=10.0)
    rig = WheelRig(cfg, w)
    gap = SettableGap(source=lambda: w.gap_m, invalid_reason="")  # invalid when None
    controller = FeederController(cfg, LinearModel(), gap, mode)
    runtime = Runtime(
        rig,  # type: ignore[arg-type]
        controller,  # type: ignore[arg-type]
        loop_hz,
        clock if clock is not None else LockstepClock(),
        trajectories={"linear": ShortTrajectory()},
    )
    return runtime, w
