"""Test fakes for the runtime: a scripted rig and controller, and a manual monotonic clock."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from controller.commands import (
    CommandResult,
    ControllerStatus,
    InputAges,
    Mode,
    SetMode,
)
from controller.signals import (
    FeederCommand,
    FeederFeedback,
    FlexSample,
    RovCommand,
    RovSetpoint,
    SpeedSource,
    TetherStatus,
    VehicleTelemetry,
)
from controller.step import TickInputs, TickOutput
from hardware.interfaces import LinkState, LinkStatus


class ManualTime:
    """A monotonic clock that only moves when told; ``sleep`` jumps it (plus a wake-up delay)."""

    def __init__(self, start_s: float = 100.0, wake_delay_s: float = 0.0) -> None:
        self.now_s = start_s
        self.wake_delay_s = wake_delay_s
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.now_s

    async def sleep(self, delay_s: float) -> None:
        self.sleeps.append(delay_s)
        self.now_s += delay_s + self.wake_delay_s
        await asyncio.sleep(0)


class _Driver:
    def __init__(self, rig: FakeRig, name: str) -> None:
        self.rig = rig
        self.name = name
        self.opened = False
        self.closed = False

    def open(self) -> None:
        self.opened = True

    def close(self) -> None:
        self.closed = True

    def status(self) -> LinkStatus:
        return LinkStatus(LinkState.OPEN if self.opened and not self.closed else LinkState.CLOSED)


class FakeFeeder(_Driver):
    def __init__(self, rig: FakeRig) -> None:
        super().__init__(rig, "feeder")
        self.writes: list[FeederCommand] = []
        self.seq = 0

    def read(self) -> FeederFeedback | None:
        self.rig.events.append("read feeder")
        self.seq += 1
        return FeederFeedback(self.rig.t_s, self.seq, 10 * self.seq, 0.0, 0.0, 0.0, 12.0)

    def write(self, command: FeederCommand) -> None:
        self.rig.events.append("write feeder")
        self.writes.append(command)


class FakeFlex(_Driver):
    def __init__(self, rig: FakeRig) -> None:
        super().__init__(rig, "flex")
        self.seq = 0

    def read(self) -> FlexSample | None:
        self.rig.events.append("read flex")
        self.seq += 1
        return FlexSample(self.rig.t_s, self.seq, 2000)


class FakeVehicle(_Driver):
    def __init__(self, rig: FakeRig) -> None:
        super().__init__(rig, "vehicle")
        self.published: list[TetherStatus] = []
        self.seq = 0

    def read(self) -> VehicleTelemetry | None:
        self.rig.events.append("read vehicle")
        self.seq += 1
        return VehicleTelemetry(self.rig.t_s, self.seq, 0.1, SpeedSource.MEASURED, 1.5, 0.0)

    def publish(self, status: TetherStatus) -> None:
        self.rig.events.append("publish vehicle")
        self.published.append(status)


class FakeRig:
    def __init__(self, kind: Literal["sim", "hardware"] = "sim") -> None:
        self.kind: Literal["sim", "hardware"] = kind
        self.events: list[str] = []
        self.t_s = 0.0
        self.advanced: list[float] = []
        self.driven: list[tuple[float, RovCommand]] = []
        self.currents: list[tuple[float, float, float]] = []
        self.feeder = FakeFeeder(self)
        self.flex = FakeFlex(self)
        self.vehicle = FakeVehicle(self)
        self.usv = None  # a fixed feeder
        self.opened = 0
        self.closed = 0

    def advance(self, t_s: float) -> None:
        self.events.append("advance")
        self.advanced.append(t_s)
        self.t_s = t_s

    def open(self) -> None:
        self.opened += 1
        for d in (self.feeder, self.flex, self.vehicle):
            d.open()

    def close(self) -> None:
        self.closed += 1
        for d in (self.feeder, self.flex, self.vehicle):
            d.close()

    def drive(self, command: RovCommand) -> None:
        self.events.append("drive")
        self.driven.append((self.t_s, command))

    def set_current(self, current_m_s: tuple[float, float, float]) -> None:
        self.currents.append(current_m_s)


def status_at(t_s: float, pwm: float = 0.0, mode: Mode = Mode.GAP) -> ControllerStatus:
    return ControllerStatus(
        t_s=t_s,
        mode=mode,
        previous_mode=None,
        failsafe=False,
        gap_m=0.8,
        target_gap_m=0.8,
        length_m=10.0,
        target_length_m=None,
        line_speed_m_s=0.0,
        target_line_speed_m_s=0.0,
        pwm_command=pwm,
        rov_speed_m_s=0.1,
        rov_speed_source=SpeedSource.MEASURED,
        depth_m=1.5,
        flex_counts=2000,
        flex_signal=0.0,
        release_remaining_m=None,
        ages=InputAges(0.0, 0.0, 0.0),
    )


@dataclass
class FakeController:
    """Answers each tick with pwm = 0.01 * tick index; refuses LENGTH without a target; raises
    on the tick indices in ``fail_at``; ``on_tick`` lets a test spend (manual) time."""

    fail_at: set[int] = field(default_factory=set)
    on_tick: Callable[[int], None] | None = None
    inputs: list[TickInputs] = field(default_factory=list)
    config: Any = "config-v1"
    rig: FakeRig | None = None

    def tick(self, inputs: TickInputs) -> TickOutput:
        k = len(self.inputs)
        self.inputs.append(inputs)
        if self.rig is not None:
            self.rig.events.append("tick")
        if self.on_tick is not None:
            self.on_tick(k)
        if k in self.fail_at:
            raise ZeroDivisionError("scripted failure")
        results = []
        for cmd in inputs.commands:
            if isinstance(cmd, SetMode) and cmd.mode is Mode.LENGTH and cmd.target_length_m is None:
                results.append(CommandResult(cmd, False, "length mode needs a target", inputs.t_s))
            else:
                results.append(CommandResult(cmd, True, "", inputs.t_s))
        pwm = 0.01 * k
        return TickOutput(
            feeder_command=FeederCommand(pwm=pwm),
            status=status_at(inputs.t_s, pwm),
            results=tuple(results),
            tether_status=TetherStatus(inputs.t_s, 10.0, 0.0, 0.8, None, True, "gap"),
        )

    def apply_config(self, config: Any) -> CommandResult:
        if config == "bad":
            return CommandResult(SetMode(Mode.GAP, source="config"), False, "bad config")
        self.config = config
        return CommandResult(SetMode(Mode.GAP, source="config"), True, "")


@dataclass(frozen=True)
class LineTrajectory:
    """Surge speed ramps with time: command_at(t) = 0.1 * t m/s."""

    duration_s: float = 1.0

    def command_at(self, t_s: float) -> RovCommand:
        return RovSetpoint(surge_speed_m_s=0.1 * t_s, depth_m=1.5, yaw_rad=0.0)
