"""A fake ArduSub vehicle that sends real MAVLink 2 bytes (pymavlink) and records what it hears.

It announces itself as ArduSub does (HEARTBEAT type MAV_TYPE_SUBMARINE, autopilot
MAV_AUTOPILOT_ARDUPILOTMEGA, system 1 / component 1) and streams ATTITUDE, VFR_HUD,
LOCAL_POSITION_NED, GLOBAL_POSITION_INT (``home`` + the ROV's north/east), SCALED_PRESSURE2,
RC_CHANNELS and the companion computer's
NAMED_VALUE_FLOAT "FLEX" (component 191, MAV_COMP_ID_ONBOARD_COMPUTER). Behind it sits a vehicle
backend: the simulated plant's ROV and flex sensor (:class:`PlantVehicleBackend`) or a small
kinematic model of its own driven by a paper trajectory (:class:`KinematicRov`).

With ``signing_key`` (32 bytes) it signs every packet and accepts only packets signed with it
(``rejected`` counts the others), as ArduSub does once a key is set.

Test hooks: ``heartbeat_paused``, ``silent``, ``flex_paused``, ``nan_messages`` (send NaN in
those messages), ``send_local_position`` (no DVL), ``send_global_position`` (no positioning),
and ``received`` (every message tetherctl sent, with its source system/component).

The connection, the loop and the receiving are
:class:`hardware.emulators.fake_vehicle.FakeVehicle`'s; this module supplies what ArduSub sends.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, Protocol

from controller.signals import FlexSample, RovSetpoint, RovThrust, SpeedSource, VehicleTelemetry
from hardware.emulators.fake_vehicle import FakeVehicle
from hardware.geo import DEFAULT_HOME, global_from_local
from hardware.mavlink import MAV_AUTOPILOT_ARDUPILOTMEGA

MAV_TYPE_SUBMARINE = 12
MAV_COMP_ID_ONBOARD_COMPUTER = 191
ALT_HOLD_MODE = 2


class VehicleBackend(Protocol):
    """What the fake autopilot reports: the vehicle's state and the flex sensor."""

    def advance(self, t_s: float, dt_s: float) -> None:
        """Move the vehicle to time ``t_s`` (no-op when a world thread steps the plant)."""
        ...

    def telemetry(self) -> VehicleTelemetry: ...

    def flex(self) -> FlexSample | None: ...


class KinematicRov:
    """Stand-alone vehicle: surge speed tends to ``v_max sqrt(|thrust|)`` (quadratic drag) with
    time constant ``tau_s``; heading follows the yaw thrust; depth is held. Commands come from a
    schedule ``t_s -> RovThrust`` (e.g. the paper's ``linear`` trajectory) or :meth:`set_thrust`.
    """

    def __init__(
        self,
        schedule: Callable[[float], Any] | None = None,
        *,
        full_thrust_speed_m_s: float = 1.0,
        tau_s: float = 1.5,
        depth_m: float = 1.5,
    ) -> None:
        self.schedule = schedule
        self.v_max = full_thrust_speed_m_s
        self.tau_s = tau_s
        self.depth_m = depth_m
        self.speed_m_s = 0.0
        self.yaw_rad = 0.0
        self.thrust = RovThrust(surge=0.0)
        self.t_s = 0.0
        self._seq = 0

    def set_thrust(self, thrust: RovThrust) -> None:
        self.thrust = thrust

    def start_schedule(self, schedule: Callable[[float], Any] | None) -> None:
        """Run ``schedule`` from the current time on (its time 0 = now)."""
        t0 = self.t_s
        self.schedule = None if schedule is None else (lambda t: schedule(t - t0))

    def advance(self, t_s: float, dt_s: float) -> None:
        setpoint: RovSetpoint | None = None
        if self.schedule is not None:
            cmd = self.schedule(t_s)
            if isinstance(cmd, RovThrust):
                self.thrust = cmd
                if cmd.depth_m is not None:
                    self.depth_m = cmd.depth_m
            elif isinstance(cmd, RovSetpoint):
                setpoint = cmd
        if setpoint is not None:  # speed-controlled: the vehicle's own loops track it
            target = setpoint.surge_speed_m_s
            self.depth_m = setpoint.depth_m
            self.yaw_rad = setpoint.yaw_rad
            surge = target / self.v_max
            self.thrust = RovThrust(surge=math.copysign(surge * surge, surge))
        else:
            s = self.thrust.surge
            target = math.copysign(self.v_max * math.sqrt(abs(s)), s)
            self.yaw_rad = math.remainder(self.yaw_rad + self.thrust.yaw * dt_s, 2 * math.pi)
        self.speed_m_s += (target - self.speed_m_s) * (1.0 - math.exp(-dt_s / self.tau_s))
        self.t_s = t_s

    def telemetry(self) -> VehicleTelemetry:
        self._seq += 1
        return VehicleTelemetry(
            t_s=self.t_s,
            seq=self._seq,
            speed_m_s=self.speed_m_s,
            speed_source=SpeedSource.MEASURED,
            depth_m=self.depth_m,
            yaw_rad=self.yaw_rad,
            surge_thrust=self.thrust.surge,
        )

    def flex(self) -> FlexSample | None:
        return None


class FakeArduSub(FakeVehicle):
    """The fake vehicle on its own thread; ``url`` as pymavlink's (``udpout:127.0.0.1:14550``)."""

    def __init__(
        self,
        url: str,
        backend: VehicleBackend | None = None,
        *,
        system_id: int = 1,
        rate_hz: float = 25.0,
        clock: Callable[[], float] = time.monotonic,
        surface_pressure_hpa: float = 1013.25,
        water_density_kg_m3: float = 1000.0,
        signing_key: bytes | None = None,
        home: tuple[float, float] = DEFAULT_HOME,
    ) -> None:
        super().__init__(
            url,
            system_id=system_id,
            rate_hz=rate_hz,
            signing_key=signing_key,
            clock=clock,
            thread_name="fake-ardusub",
        )
        self.home = home  # GLOBAL_POSITION_INT = home + the ROV's local north/east
        self.backend: VehicleBackend = backend or KinematicRov()
        self.surface_pressure_hpa = surface_pressure_hpa
        self.water_density_kg_m3 = water_density_kg_m3
        self.send_local_position = True
        self.send_global_position = True
        self.flex_paused = False  # the companion computer stops forwarding FLEX
        self.nan_messages: set[str] = set()
        self.armed = True
        self._x = self._y = 0.0
        self._companion: Any = None

    # --- FakeVehicle: what ArduSub is

    def _connected(self, mavutil: Any) -> None:
        # the companion computer shares the autopilot's link (as through mavlink-router) and
        # signs as the autopilot does
        self._companion = mavutil.mavlink.MAVLink(
            self._conn, srcSystem=self.system_id, srcComponent=MAV_COMP_ID_ONBOARD_COMPUTER
        )
        if self._signing_key is not None:
            signing, own = self._companion.signing, self._conn.mav.signing
            signing.secret_key, signing.sign_outgoing = own.secret_key, True
            signing.link_id, signing.timestamp = own.link_id, own.timestamp

    def _advance(self, t_s: float, dt_s: float) -> None:
        self.backend.advance(t_s, dt_s)

    def _on_received(self, msg: Any) -> None:
        return None  # ArduSub's fake answers nothing: it records what it hears

    def _heartbeat(self) -> None:
        base_mode = 1 | (128 if self.armed else 0)  # CUSTOM_MODE_ENABLED | SAFETY_ARMED
        self._conn.mav.heartbeat_send(
            MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, ALT_HOLD_MODE, 4
        )

    def _v(self, mtype: str, value: float) -> float:
        return math.nan if mtype in self.nan_messages else value

    def _stream(self, now: float) -> None:
        tel = self.backend.telemetry()
        mav = self._conn.mav
        boot_ms = self._boot_ms(now)
        yaw = tel.yaw_rad or 0.0
        speed = tel.speed_m_s or 0.0
        depth = tel.depth_m or 0.0
        dt = 1.0 / self.rate_hz
        vx, vy = speed * math.cos(yaw), speed * math.sin(yaw)
        self._x += vx * dt
        self._y += vy * dt
        mav.attitude_send(boot_ms, 0.0, 0.0, self._v("ATTITUDE", yaw), 0.0, 0.0, 0.0)
        heading = round(math.degrees(yaw)) % 360
        mav.vfr_hud_send(
            0.0, self._v("VFR_HUD", abs(speed)), heading, 0, self._v("VFR_HUD", -depth), 0.0
        )
        if self.send_local_position:
            mav.local_position_ned_send(
                boot_ms,
                self._x,
                self._y,
                self._v("LOCAL_POSITION_NED", depth),
                self._v("LOCAL_POSITION_NED", vx),
                self._v("LOCAL_POSITION_NED", vy),
                0.0,
            )
        if self.send_global_position:
            # the estimator has an absolute horizontal position (EKF_POS_HORIZ_ABS = 16, with
            # attitude 1, velocity 2|4, vertical 8|32): the position below is a fix
            mav.ekf_status_report_send(1 | 2 | 4 | 8 | 16 | 32, 0.1, 0.1, 0.1, 0.1, 0.0)
            # the backend's position when it knows one (the plant), else dead reckoning
            north = tel.north_m if tel.north_m is not None else self._x
            east = tel.east_m if tel.east_m is not None else self._y
            lat, lon = global_from_local(north, east, self.home)
            # integers on the wire: a broken fix is 0/0 ("no fix"), never NaN
            broken = "GLOBAL_POSITION_INT" in self.nan_messages
            mav.global_position_int_send(
                boot_ms,
                0 if broken else round(lat * 1e7),
                0 if broken else round(lon * 1e7),
                round(-depth * 1000.0),
                round(-depth * 1000.0),
                round(vx * 100.0),
                round(vy * 100.0),
                0,
                heading * 100,
            )
        press = self.surface_pressure_hpa + depth * self.water_density_kg_m3 * 9.81 / 100.0
        mav.scaled_pressure2_send(boot_ms, self._v("SCALED_PRESSURE2", press), 0.0, 1500)
        surge = tel.surge_thrust or 0.0
        ch = [1500] * 18
        ch[4] = round(1500 + 400 * max(-1.0, min(1.0, surge)))  # RC 5 = forward
        mav.rc_channels_send(boot_ms, 18, *ch, 255)
        flex = None if self.flex_paused else self.backend.flex()
        if flex is not None:
            value = math.nan if "FLEX" in self.nan_messages else float(flex.counts)
            self._companion.named_value_float_send(boot_ms, b"FLEX", value)
        self.sent += 1
