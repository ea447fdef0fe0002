"""ArduSub over MAVLink (pymavlink): vehicle telemetry in, tether status out (VehicleDriver).

tetherctl joins the vehicle's MAVLink network as the vehicle's *winch* component
(``MAV_COMP_ID_WINCH`` = 169, HEARTBEAT type ``MAV_TYPE_WINCH``, autopilot
``MAV_AUTOPILOT_INVALID``) and never as a ground station: system id 255 (ArduSub's
``SYSID_MYGCS``) is refused, because ArduSub's GCS failsafe listens to that heartbeat.

Read (validated; NaN/inf/out-of-range values are dropped and counted):
``HEARTBEAT`` (vehicle detection, link health, armed state, mode), ``ATTITUDE`` (yaw, NED: positive
turning right), ``VFR_HUD`` (depth = -alt, climb, groundspeed), ``SCALED_PRESSURE2`` (depth from the
external pressure sensor when VFR_HUD is absent), ``LOCAL_POSITION_NED`` (surge speed = horizontal
velocity projected on the heading), ``MANUAL_CONTROL`` / ``RC_CHANNELS`` / ``SERVO_OUTPUT_RAW``
(forward thrust command), ``GLOBAL_POSITION_INT`` (the ROV's north/east in the local frame of
``origin``, when one is given: the USV's frame, so ``usv_follow`` compares positions in one
frame; issue 14; believed only while ``EKF_STATUS_REPORT`` says the horizontal position is
absolute (``EKF_POS_HORIZ_ABS``): without a DVL/USBL fix ArduSub reports its origin or a
drifting dead reckoning, which is not where the ROV is), ``NAMED_VALUE_FLOAT "FLEX"`` (flex
sensor counts forwarded by the companion computer, hardware/companion/flex_forwarder.py).

Published, as a component of the detected vehicle (its system id, component 169):
``WINCH_STATUS`` (line length m, speed m/s payout positive, tension **kg**, the feeder board's
voltage and current, status flags from the feeder's state: :func:`winch_status_flags`) and
``NAMED_VALUE_FLOAT`` ``GAP`` and ``TLEN`` (:data:`NAMED_VALUES`), plus the winch HEARTBEAT at
1 Hz. The link itself (its thread, UDP datagrams, the source lock, signing) is
:class:`hardware.mavlink.MavlinkLink`'s; pymavlink is imported lazily when it opens.

The vehicle is believed only on the link (UDP source address) its heartbeat was detected on,
until it is lost; with a ``signing_key`` only MAVLink 2 packets signed with it are believed and
everything sent is signed (docs/feeder-protocol.md, "The vehicle link").
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from controller.signals import FlexSample, SpeedSource, TetherStatus, VehicleTelemetry
from hardware.geo import MAX_RANGE_M, local_from_global
from hardware.interfaces import LinkStatus
from hardware.mavlink import (
    MAV_AUTOPILOT_INVALID,
    MAV_COMP_ID_WINCH,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_TYPE_GCS,
    MAV_TYPE_WINCH,
    MavlinkLink,
    check_signing_key,
)
from hardware.mavlink import (
    validate_url as validate_url,  # re-exported: app/cli/emulate.py imports it from here
)

# EKF_STATUS_FLAGS: the estimator has an absolute horizontal position (a DVL/USBL/GPS fix)
EKF_POS_HORIZ_ABS = 16
# MAV_WINCH_STATUS_FLAG (MAVLink common.xml; pymavlink's dialect may stop at 8). There is no
# "paying out" flag: paying out is MOVING with a positive WINCH_STATUS.speed, haul-in is
# MOVING | RETRACTING with a negative one.
WINCH_STATUS_HEALTHY = 1
WINCH_STATUS_FULLY_RETRACTED = 2  # at the configured minimum length
WINCH_STATUS_MOVING = 4
WINCH_STATUS_CLUTCH_ENGAGED = 8  # "allowing motor to move freely": the driver disabled
WINCH_STATUS_LOCKED = 16  # the motor braked: the line is held
WINCH_STATUS_RETRACTING = 256  # hauling in
MOVING_SPEED_M_S = 0.01
STANDARD_GRAVITY_M_S2 = 9.80665  # WINCH_STATUS.tension is in kg (force / g)
# NAMED_VALUE_FLOAT sent by tetherctl's winch component (docs/feeder-protocol.md): the names
# Cockpit's generic indicators and QGC's MAVLink inspector show
NAMED_VALUES = {
    "GAP": "V-system gap measured by the flex sensor, m (not sent while unknown)",
    "TLEN": "deployed tether length, m",
}
SUB_MODES = {
    0: "STABILIZE",
    1: "ACRO",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    7: "CIRCLE",
    9: "SURFACE",
    16: "POSHOLD",
    19: "MANUAL",
}
FLEX_NAME = "FLEX"


def _is_autopilot(msg: Any) -> bool:
    return bool(
        msg.type not in (MAV_TYPE_GCS, MAV_TYPE_WINCH) and msg.autopilot != MAV_AUTOPILOT_INVALID
    )


@dataclass(frozen=True, slots=True)
class _Stamped:
    t_s: float
    value: float


class ArduSubVehicle(MavlinkLink):
    """The ROV as seen over MAVLink; implements :class:`hardware.interfaces.VehicleDriver`."""

    def __init__(
        self,
        url: str,
        *,
        target_system: int | None = None,
        target_component: int | None = None,
        source_system: int | None = None,
        source_component: int = MAV_COMP_ID_WINCH,
        heartbeat_timeout_s: float = 2.0,
        value_timeout_s: float = 1.0,
        full_thrust_speed_m_s: float = 1.0,
        surface_pressure_hpa: float = 1013.25,
        water_density_kg_m3: float = 1000.0,
        flex_adc_max: int = 4095,
        servo_surge_weights: Sequence[float] | None = None,
        publish_hz: float = 5.0,
        signing_key: bytes | None = None,
        origin: Callable[[], tuple[float, float] | None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        validate_url(url)
        check_signing_key(signing_key)
        if source_system is not None and not 1 <= source_system <= 254:
            raise ValueError(
                f"source_system={source_system}: must be 1..254 (255 is the pilot's GCS id, "
                "tetherctl never poses as the ground station)"
            )
        if not 1 <= source_component <= 255:
            raise ValueError(f"source_component={source_component}: must be 1..255")
        for name, value in (
            ("heartbeat_timeout_s", heartbeat_timeout_s),
            ("value_timeout_s", value_timeout_s),
            ("full_thrust_speed_m_s", full_thrust_speed_m_s),
            ("publish_hz", publish_hz),
            ("water_density_kg_m3", water_density_kg_m3),
            ("surface_pressure_hpa", surface_pressure_hpa),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}: must be a finite positive number")
        super().__init__(
            url,
            source_component=source_component,
            heartbeat_timeout_s=heartbeat_timeout_s,
            signing_key=signing_key,
            clock=clock,
            waiting_for="a vehicle heartbeat",
            thread_name="ardusub-io",
        )
        self.target_system = target_system
        self.target_component = target_component
        # None: the detected vehicle's system id (a component of that vehicle); nothing is
        # sent before the vehicle is detected
        self.source_system = source_system
        self.value_timeout_s = value_timeout_s
        self.full_thrust_speed_m_s = full_thrust_speed_m_s
        self.surface_pressure_hpa = surface_pressure_hpa
        self.water_density_kg_m3 = water_density_kg_m3
        self.flex_adc_max = flex_adc_max
        self.servo_surge_weights = tuple(servo_surge_weights) if servo_surge_weights else None
        self.publish_period_s = 1.0 / publish_hz
        # the (lat, lon) of the local frame's origin, or None while unknown (the USV driver's)
        self.origin = origin
        self._vehicle: tuple[int, int] | None = (
            (target_system, target_component)
            if target_system is not None and target_component is not None
            else None
        )
        self._values: dict[str, _Stamped] = {}
        self._flex: FlexSample | None = None
        self._flex_seq = 0
        self._seq = 0
        self._t_s: float | None = None  # stamp of the newest telemetry message
        self.mode = ""
        self._pending: TetherStatus | None = None
        self._last_publish_s = -math.inf
        self.published = 0

    # --- VehicleDriver (open, close and status are MavlinkLink's)

    def read(self) -> VehicleTelemetry | None:
        now = self.clock()
        with self._lock:
            if self._t_s is None:
                return None
            return self._telemetry(now)

    def read_flex(self) -> FlexSample | None:
        with self._lock:
            return self._flex

    def publish(self, status: TetherStatus) -> None:
        """Queue the tether status (newest wins); the I/O thread sends it at ``publish_hz``."""
        with self._lock:
            self._pending = status

    @property
    def vehicle_id(self) -> tuple[int, int] | None:
        with self._lock:
            return self._vehicle

    # --- telemetry assembly (under the lock)

    def _fresh(self, key: str, now: float) -> float | None:
        item = self._values.get(key)
        if item is None or now - item.t_s > self.value_timeout_s:
            return None
        return item.value

    def _surge_thrust(self, now: float) -> float | None:
        for key in ("thrust_manual", "thrust_rc", "thrust_servo"):
            value = self._fresh(key, now)
            if value is not None:
                return value
        return None

    def _telemetry(self, now: float) -> VehicleTelemetry:
        yaw = self._fresh("yaw", now)
        depth = self._fresh("depth_hud", now)
        if depth is None:
            depth = self._fresh("depth_pressure", now)
        if depth is None:
            depth = self._fresh("depth_local", now)
        thrust = self._surge_thrust(now)
        speed: float | None = None
        source = SpeedSource.NONE
        vx, vy = self._fresh("vx", now), self._fresh("vy", now)
        if vx is not None and vy is not None and yaw is not None:
            speed = vx * math.cos(yaw) + vy * math.sin(yaw)
            source = SpeedSource.MEASURED
        elif (ground := self._fresh("groundspeed", now)) is not None:
            # VFR_HUD.groundspeed is a magnitude: backwards when the thrust command says so
            speed = -ground if (thrust is not None and thrust < 0) else ground
            source = SpeedSource.GROUNDSPEED
        elif thrust is not None:
            # steady surge with quadratic drag: thrust ~ v|v|
            speed = math.copysign(self.full_thrust_speed_m_s * math.sqrt(abs(thrust)), thrust)
            source = SpeedSource.THRUST_ESTIMATE
        flex = self._flex
        north = east = None
        lat, lon = self._fresh("lat_deg", now), self._fresh("lon_deg", now)
        origin = self.origin() if self.origin is not None else None
        fix = self._fresh("position_absolute", now) == 1.0
        if fix and lat is not None and lon is not None and origin is not None:
            north, east = local_from_global(lat, lon, origin)
            if math.hypot(north, east) > MAX_RANGE_M:  # beyond the flat earth's validity
                north = east = None
        return VehicleTelemetry(
            t_s=self._t_s if self._t_s is not None else now,
            seq=self._seq,
            speed_m_s=speed,
            speed_source=source,
            depth_m=depth,
            yaw_rad=yaw,
            surge_thrust=thrust,
            armed=self.armed,
            link_ok=self._link_ok(now),
            flex_counts=(
                flex.counts if flex is not None and now - flex.t_s <= self.value_timeout_s else None
            ),
            north_m=north,
            east_m=east,
        )

    # --- MavlinkLink: the link's calls (the receive thread)

    def _source_system(self) -> int:
        return self.source_system or 1  # replaced at detection when None

    def _status_detail(self, detail: str) -> str:
        if self.mode:
            detail = f"{detail}; mode {self.mode}{' armed' if self.armed else ''}"
        return detail

    def _handle_message(
        self, mtype: str, msg: Any, src: tuple[int, int], link: object, now: float
    ) -> None:
        """A packet from another link than the vehicle's is counted and ignored, unless it is
        the vehicle's heartbeat after the vehicle was lost (the lock then follows it)."""
        if self._foreign_link(link):
            if not (mtype == "HEARTBEAT" and self._vehicle_lost_and_back(msg, src, now)):
                self._reject("foreign_link")
                return
            self._unlock()  # the vehicle is back on another link: follow it
            self._values.clear()
            self._flex = None
        if mtype == "HEARTBEAT":
            self._on_heartbeat(msg, src, link, now)
            return
        if self._locked_link is None:
            return  # nothing but heartbeats until the vehicle's link is known
        if mtype == "MANUAL_CONTROL":  # sent *to* the vehicle by the pilot's station
            self._on_manual_control(msg, now)
            return
        vehicle = self._vehicle
        if vehicle is None or src[0] != vehicle[0]:
            return  # not our vehicle's system
        if mtype == "NAMED_VALUE_FLOAT":  # from any component of the vehicle (companion)
            self._on_named_value(msg, now)
            return
        if src[1] != vehicle[1]:
            return
        self._on_autopilot(mtype, msg, now)

    def _on_manual_control(self, msg: Any, now: float) -> None:
        vehicle = self._vehicle
        if vehicle is None or msg.target != vehicle[0]:
            return
        x = self._check("manual_control.x", msg.x, -1000.0, 1000.0)
        if x is not None:
            self._set("thrust_manual", x / 1000.0, now)

    def _vehicle_lost_and_back(self, msg: Any, src: tuple[int, int], now: float) -> bool:
        """A heartbeat of our vehicle's autopilot after the vehicle was lost (under the lock)."""
        return _is_autopilot(msg) and src == self._vehicle and not self._link_ok(now)

    def _on_heartbeat(self, msg: Any, src: tuple[int, int], link: object, now: float) -> None:
        if not _is_autopilot(msg):
            return  # a ground station, ourselves, or a peripheral: not an autopilot
        if self._vehicle is None:
            if self.target_system is not None and src[0] != self.target_system:
                return
            if self.target_component is not None and src[1] != self.target_component:
                return
            self._vehicle = src  # the first autopilot seen (matching the configured target)
        if src != self._vehicle:
            return
        if self._locked_link is None:
            self._lock_to(link, f"vehicle {src[0]}/{src[1]}")
        self._vehicle_alive(msg, now)
        self.mode = SUB_MODES.get(msg.custom_mode, f"mode{msg.custom_mode}")

    def _set(self, key: str, value: float, now: float) -> None:
        self._values[key] = _Stamped(now, value)

    def _check(self, name: str, value: Any, lo: float, hi: float) -> float | None:
        try:
            x = float(value)
        except (TypeError, ValueError):
            self._reject(name)
            return None
        if not (math.isfinite(x) and lo <= x <= hi):
            self._reject(name)
            return None
        return x

    def _on_autopilot(self, mtype: str, msg: Any, now: float) -> None:
        accepted = False
        if mtype == "ATTITUDE":
            yaw = self._check("attitude.yaw", msg.yaw, -2 * math.pi, 2 * math.pi)
            if yaw is not None:
                self._set("yaw", math.remainder(yaw, 2 * math.pi), now)
                accepted = True
        elif mtype == "VFR_HUD":
            alt = self._check("vfr_hud.alt", msg.alt, -12000.0, 1000.0)
            climb = self._check("vfr_hud.climb", msg.climb, -20.0, 20.0)
            ground = self._check("vfr_hud.groundspeed", msg.groundspeed, 0.0, 20.0)
            if alt is not None:
                self._set("depth_hud", -alt, now)
            if climb is not None:
                self._set("climb", climb, now)
            if ground is not None:
                self._set("groundspeed", ground, now)
            accepted = alt is not None or ground is not None
        elif mtype == "SCALED_PRESSURE2":
            p = self._check("scaled_pressure2.press_abs", msg.press_abs, 0.0, 1.3e6)
            if p is not None:
                depth = (p - self.surface_pressure_hpa) * 100.0 / (self.water_density_kg_m3 * 9.81)
                self._set("depth_pressure", depth, now)
                accepted = True
        elif mtype == "LOCAL_POSITION_NED":
            vx = self._check("local_position_ned.vx", msg.vx, -20.0, 20.0)
            vy = self._check("local_position_ned.vy", msg.vy, -20.0, 20.0)
            z = self._check("local_position_ned.z", msg.z, -1000.0, 12000.0)
            if vx is not None and vy is not None:
                self._set("vx", vx, now)
                self._set("vy", vy, now)
                accepted = True
            if z is not None:
                self._set("depth_local", z, now)
        elif mtype == "EKF_STATUS_REPORT":
            flags = msg.flags
            if isinstance(flags, int) and 0 <= flags <= 0xFFFF:
                self._set("position_absolute", 1.0 if flags & EKF_POS_HORIZ_ABS else 0.0, now)
                accepted = True
            else:
                self._reject("ekf_status_report.flags")
        elif mtype == "GLOBAL_POSITION_INT":
            lat = self._check("global_position_int.lat", msg.lat / 1e7, -90.0, 90.0)
            lon = self._check("global_position_int.lon", msg.lon / 1e7, -180.0, 180.0)
            if lat is not None and lon is not None and (msg.lat, msg.lon) != (0, 0):
                self._set("lat_deg", lat, now)
                self._set("lon_deg", lon, now)
                accepted = True
            elif (msg.lat, msg.lon) == (0, 0):
                self._reject("global_position_int.no_fix")
        elif mtype == "RC_CHANNELS":
            ch5 = msg.chan5_raw  # ArduSub RC input 5 = forward (1100..1900 us, 1500 neutral)
            if msg.chancount >= 5 and 900 <= ch5 <= 2100:
                self._set("thrust_rc", max(-1.0, min(1.0, (ch5 - 1500) / 400.0)), now)
                accepted = True
            elif msg.chancount >= 5:
                self._reject("rc_channels.chan5_raw")
        elif mtype == "SERVO_OUTPUT_RAW" and self.servo_surge_weights:
            total = 0.0
            ok = True
            for i, weight in enumerate(self.servo_surge_weights):
                raw = getattr(msg, f"servo{i + 1}_raw", 0)
                if not 1000 <= raw <= 2000:
                    ok = False
                    break
                total += weight * (raw - 1500) / 400.0
            if ok:
                norm = sum(abs(w) for w in self.servo_surge_weights) or 1.0
                self._set("thrust_servo", max(-1.0, min(1.0, total / norm * 2.0)), now)
                accepted = True
            else:
                self._reject("servo_output_raw")
        if accepted:
            self.messages_ok += 1
            self._seq += 1
            self._t_s = now

    def _on_named_value(self, msg: Any, now: float) -> None:
        name = msg.name
        if isinstance(name, bytes):
            name = name.decode("ascii", "replace")
        name = name.rstrip("\x00")
        if name != FLEX_NAME:
            return
        counts = self._check("flex", msg.value, 0.0, float(self.flex_adc_max))
        if counts is None:
            return
        self._flex_seq += 1
        self._flex = FlexSample(
            t_s=now, seq=self._flex_seq, counts=round(counts), adc_max=self.flex_adc_max
        )
        self.messages_ok += 1

    def _send_periodic(self, conn: Any, now: float) -> None:
        mav = conn.mav
        with self._lock:
            vehicle = self._vehicle
        if self.source_system is None:  # adopt the vehicle's system id: a component of it
            if vehicle is not None:
                mav.srcSystem = vehicle[0]
            elif not self.url.startswith(("udpout:", "tcp:")):
                return  # listening and not detected yet: say nothing rather than guess an id
            # a link we open (udpout, TCP client): the peer learns our address from our
            # heartbeat, sent as system 1 (ArduSub's default) until the vehicle is detected
        with self._lock:
            pending = self._pending
            publish = pending is not None and now - self._last_publish_s >= self.publish_period_s
            if publish:
                self._pending = None
                self._last_publish_s = now
        healthy = pending is None or pending.healthy
        self._send_own_heartbeat(mav, now, MAV_STATE_ACTIVE if healthy else MAV_STATE_CRITICAL)
        if publish and pending is not None and (vehicle is not None or self.source_system):
            self._send_status(mav, pending, now)

    def _send_status(self, mav: Any, status: TetherStatus, now: float) -> None:
        length = status.length_m if math.isfinite(status.length_m) else math.nan
        speed = status.line_speed_m_s if math.isfinite(status.line_speed_m_s) else math.nan
        tension = status.tension_estimate_n
        tension_kg = (
            tension / STANDARD_GRAVITY_M_S2
            if tension is not None and math.isfinite(tension)
            else math.nan
        )
        mav.winch_status_send(
            int(now * 1e6) & 0xFFFFFFFFFFFFFFFF,
            length,
            speed,
            tension_kg,
            _finite_or_nan(status.supply_voltage_v),
            _finite_or_nan(status.motor_current_a),
            32767,  # temperature unknown (INT16_MAX)
            winch_status_flags(status),
        )
        boot_ms = self._boot_ms(now)
        if status.gap_m is not None and math.isfinite(status.gap_m):
            mav.named_value_float_send(boot_ms, b"GAP", status.gap_m)
        if math.isfinite(status.length_m):
            mav.named_value_float_send(boot_ms, b"TLEN", status.length_m)
        self.published += 1


def _finite_or_nan(x: float | None) -> float:
    return x if x is not None and math.isfinite(x) else math.nan


def winch_status_flags(status: TetherStatus) -> int:
    """WINCH_STATUS.status from the feeder's real state (MAV_WINCH_STATUS_FLAG)."""
    flags = 0
    if status.healthy:
        flags |= WINCH_STATUS_HEALTHY
    if status.at_min_length:
        flags |= WINCH_STATUS_FULLY_RETRACTED
    speed = status.line_speed_m_s
    if math.isfinite(speed) and abs(speed) > MOVING_SPEED_M_S:
        flags |= WINCH_STATUS_MOVING
        if speed < 0.0:
            flags |= WINCH_STATUS_RETRACTING
    if status.free_wheeling:
        flags |= WINCH_STATUS_CLUTCH_ENGAGED
    elif status.braked:
        flags |= WINCH_STATUS_LOCKED
    return flags


class MavlinkFlexSensor:
    """The flex sensor forwarded by the ROV (NAMED_VALUE_FLOAT FLEX) as a FlexSensorDriver.

    Shares the vehicle driver's link; open/close are the vehicle's (the rig opens it)."""

    def __init__(self, vehicle: ArduSubVehicle) -> None:
        self.vehicle = vehicle

    def open(self) -> None:
        return None

    def close(self) -> None:
        return None

    def read(self) -> FlexSample | None:
        return self.vehicle.read_flex()

    def status(self) -> LinkStatus:
        base = self.vehicle.status()
        flex = self.vehicle.read_flex()
        detail = "no FLEX value received" if flex is None else f"FLEX via {self.vehicle.url}"
        return LinkStatus(
            state=base.state,
            detail=detail,
            frames_ok=flex.seq if flex else 0,
            frames_bad=self.vehicle.rejected.get("flex", 0),
            reconnects=base.reconnects,
        )
