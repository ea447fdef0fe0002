"""HardwareRig: the real drivers (serial feeder board, ArduSub over MAVLink, flex from either
source, and with a ``[usv]`` table the USV as ArduRover over MAVLink) behind
:class:`hardware.interfaces.Rig`, built from a rig configuration file.

``build_hardware_rig(config)`` returns the rig. The pure core matched to it (feeder R and N,
loop rate, initial length, flex calibration) is built by the runtime's factory
(``app.runtime.factory.build_hardware_parts``): hardware never constructs control, and never
imports app. pyserial and pymavlink are imported only when the rig opens.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

from controller.params import FeederParams
from hardware.ardurover import ArduRoverUsv
from hardware.ardusub import ArduSubVehicle, MavlinkFlexSensor
from hardware.config import HardwareConfig, load_config, load_flex_calibration
from hardware.feeder_board import SerialFeederBoard
from hardware.flex_serial import SerialFlexSensor
from hardware.interfaces import (
    Driver,
    FeederDriver,
    FlexSensorDriver,
    LinkStatus,
    UsvDriver,
    VehicleDriver,
)

__all__ = ["HardwareRig", "build_hardware_rig", "feeder_params", "load_flex_calibration"]


class HardwareRig:
    """Three drivers (four with a USV) and no physics: ``advance()`` does nothing, the world
    moves by itself."""

    kind: Literal["sim", "hardware"] = "hardware"

    def __init__(
        self,
        feeder: FeederDriver,
        flex: FlexSensorDriver,
        vehicle: VehicleDriver,
        usv: UsvDriver | None = None,
    ) -> None:
        self.feeder = feeder
        self.flex = flex
        self.vehicle = vehicle
        self.usv = usv  # the feeder's USV (issue 14); None: a fixed feeder
        self._open = False

    def advance(self, t_s: float) -> None:
        del t_s

    def open(self) -> None:
        """Open the vehicle link first (the MAVLink flex source rides on it), then the rest."""
        if self._open:
            return
        self.vehicle.open()
        if self.usv is not None:
            self.usv.open()
        self.flex.open()
        self.feeder.open()
        self._open = True

    def close(self) -> None:
        """Feeder first: its driver sends a final hold command before releasing the port. The
        USV's driver stops sending targets: the boat keeps (loiters at) the last one it took."""
        drivers: list[Driver] = [self.feeder, self.flex, self.vehicle]
        if self.usv is not None:
            drivers.append(self.usv)
        for driver in drivers:
            try:
                driver.close()
            except Exception:  # closing must go on for the others
                continue
        self._open = False

    def links(self) -> dict[str, LinkStatus]:
        links = {
            "feeder": self.feeder.status(),
            "flex": self.flex.status(),
            "vehicle": self.vehicle.status(),
        }
        if self.usv is not None:
            links["usv"] = self.usv.status()
        return links


def feeder_params(config: HardwareConfig) -> FeederParams:
    f = config.feeder
    return FeederParams(
        wheel_radius_m=f.wheel_radius_m,
        ticks_per_rev=f.ticks_per_rev,
        max_line_speed_m_s=f.max_line_speed_m_s,
        max_current_a=f.max_current_a,
        min_supply_v=f.min_supply_v,
        watchdog_s=f.watchdog_ms / 1000.0,
    )


def build_hardware_rig(
    config: HardwareConfig | str | Path, clock: Callable[[], float] = time.monotonic
) -> HardwareRig:
    """The drivers described by ``config`` (not opened yet)."""
    cfg = config if isinstance(config, HardwareConfig) else load_config(config)
    f, v, x = cfg.feeder, cfg.vehicle, cfg.flex
    feeder = SerialFeederBoard(
        f.port,
        baudrate=f.baudrate,
        ticks_per_rev=f.ticks_per_rev,
        watchdog_ms=f.watchdog_ms,
        rate_hz=f.report_hz,
        clock=clock,
    )
    usv: ArduRoverUsv | None = None
    if cfg.usv is not None:
        u = cfg.usv
        usv = ArduRoverUsv(
            u.mavlink,
            system_id=u.system_id,
            component_id=u.component_id,
            origin=u.origin,
            max_target_distance_m=u.max_target_distance_m,
            heartbeat_timeout_s=u.heartbeat_timeout_s,
            position_timeout_s=u.position_timeout_s,
            max_speed_m_s=u.max_speed_m_s,
            signing_key=u.signing_key,
            clock=clock,
        )
    vehicle = ArduSubVehicle(
        v.mavlink,
        target_system=v.target_system,
        target_component=v.target_component,
        source_system=v.source_system,
        heartbeat_timeout_s=v.heartbeat_timeout_s,
        full_thrust_speed_m_s=v.full_thrust_speed_m_s,
        flex_adc_max=x.adc_max,
        servo_surge_weights=v.servo_surge_weights,
        signing_key=v.signing_key,
        # the ROV's position in the USV's local frame (one origin for both; issue 14)
        origin=usv.origin_now if usv is not None else None,
        clock=clock,
    )
    flex: FlexSensorDriver
    if x.source == "serial":
        assert x.port is not None  # checked by the config
        flex = SerialFlexSensor(x.port, baudrate=x.baudrate, adc_max=x.adc_max, clock=clock)
    else:
        flex = MavlinkFlexSensor(vehicle)
    return HardwareRig(feeder, flex, vehicle, usv)
