"""A fake ArduRover boat that sends real MAVLink 2 bytes (pymavlink) and records what it hears.

It announces itself as ArduRover with ``FRAME_CLASS`` = boat does: HEARTBEAT type
``MAV_TYPE_SURFACE_BOAT`` (11), autopilot ``MAV_AUTOPILOT_ARDUPILOTMEGA``, from (system_id,
component 1), in GUIDED (``custom_mode`` 15) and armed unless told otherwise; it never sends
a ground station's heartbeat (nor any other type). It streams ``GLOBAL_POSITION_INT`` and
``ATTITUDE`` at ``rate_hz`` (5..10 Hz), answers ``MAV_CMD_REQUEST_MESSAGE`` for
``HOME_POSITION``, and takes ``SET_POSITION_TARGET_GLOBAL_INT`` as ArduRover does
(Rover/GCS_Mavlink.cpp, handle_set_position_target_global_int): only in GUIDED, only addressed
to its system id (component 1 or 0), only with the position used (type_mask bits 0 and 1
clear), in a global frame, with a valid lat/lon. It then moves towards the target in a
straight line at ``speed_m_s`` and stops there (a kinematic boat: no drag, no turning radius).

Positions are on the same local flat earth as the driver (hardware.ardurover), from
``home`` (lat, lon).

Test hooks: ``silent`` (sends nothing), ``heartbeat_paused``, ``mode`` (custom_mode),
``armed``, ``push`` (a gust moves the boat), ``glitch`` (the next fix offset by (north, east)
metres, once), ``hdg_unknown``, ``send_home_on_request``, ``received`` (every message heard,
with its source ids) and ``accepted`` (the targets it took, as (north, east) metres from home).

The connection, the loop and the receiving are
:class:`hardware.emulators.fake_vehicle.FakeVehicle`'s; this module supplies what the boat sends
and how it answers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from hardware.ardurover import (
    MAV_CMD_REQUEST_MESSAGE,
    MAV_TYPE_SURFACE_BOAT,
    MSG_ID_HOME_POSITION,
    ROVER_GUIDED,
)
from hardware.emulators.fake_vehicle import MAV_COMP_ID_AUTOPILOT1, FakeVehicle
from hardware.geo import DEFAULT_HOME, check_origin, global_from_local, local_from_global
from hardware.mavlink import MAV_AUTOPILOT_ARDUPILOTMEGA

POS_IGNORE = 0b111  # POSITION_TARGET_TYPEMASK x, y, z ignore bits
GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)  # MAV_FRAME_GLOBAL*, as ArduRover accepts


class FakeArduRover(FakeVehicle):
    """The fake boat on its own thread; ``url`` as pymavlink's (``udpout:127.0.0.1:14551``)."""

    def __init__(
        self,
        url: str,
        *,
        system_id: int = 2,
        home: tuple[float, float] = DEFAULT_HOME,
        start_m: tuple[float, float] = (0.0, 0.0),
        speed_m_s: float = 1.5,
        rate_hz: float = 10.0,
        signing_key: bytes | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(
            url,
            system_id=system_id,
            rate_hz=rate_hz,
            signing_key=signing_key,
            clock=clock,
            thread_name="fake-ardurover",
        )
        check_origin(home)
        if not 1 <= system_id <= 254:
            raise ValueError(f"system_id={system_id}: must be 1..254 (255 is a ground station)")
        if not 5.0 <= rate_hz <= 10.0:
            raise ValueError(f"rate_hz={rate_hz}: the boat streams at 5..10 Hz")
        if not (math.isfinite(speed_m_s) and 0 < speed_m_s <= 10.0):
            raise ValueError(f"speed_m_s={speed_m_s}: must be in (0, 10] m/s")
        self.home = home
        self.speed_m_s = speed_m_s
        self.mode = ROVER_GUIDED
        self.armed = True
        self.hdg_unknown = False
        self.send_home_on_request = True
        self.glitch: tuple[float, float] | None = None
        self.accepted: list[tuple[float, float]] = []
        self.ignored_targets = 0
        self.heartbeats_sent: list[tuple[int, int]] = []  # (type, autopilot) of each heartbeat
        self.north_m, self.east_m = start_m
        self.velocity_m_s = (0.0, 0.0)
        self.heading_rad = 0.0
        self._goal: tuple[float, float] | None = None

    def position(self) -> tuple[float, float]:
        with self._lock:
            return self.north_m, self.east_m

    def push(self, north_m: float, east_m: float) -> None:
        """Displace the boat (a gust, a wake): it goes back to its target by itself."""
        with self._lock:
            self.north_m += north_m
            self.east_m += east_m

    # --- FakeVehicle: what the boat is

    def _connected(self, mavutil: Any) -> None:
        return None  # the autopilot alone: nothing to add

    def _advance(self, t_s: float, dt_s: float) -> None:
        """Move towards the goal at ``speed_m_s`` for ``dt_s`` (stop there)."""
        with self._lock:
            goal = self._goal
            if goal is None or dt_s <= 0:
                self.velocity_m_s = (0.0, 0.0)
                return
            dn, de = goal[0] - self.north_m, goal[1] - self.east_m
            distance = math.hypot(dn, de)
            step = min(distance, self.speed_m_s * dt_s)
            if distance <= 1e-9:
                self.velocity_m_s = (0.0, 0.0)
                return
            self.north_m += dn / distance * step
            self.east_m += de / distance * step
            self.velocity_m_s = (dn / distance * step / dt_s, de / distance * step / dt_s)
            self.heading_rad = math.atan2(de, dn)

    def _heartbeat(self) -> None:
        guided = 8 | 16 if self.mode == ROVER_GUIDED else 0  # GUIDED_ENABLED | STABILIZE_ENABLED
        base_mode = 1 | guided | (128 if self.armed else 0)  # CUSTOM_MODE_ENABLED | ARMED
        self._conn.mav.heartbeat_send(
            MAV_TYPE_SURFACE_BOAT, MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, self.mode, 4
        )
        self.heartbeats_sent.append((MAV_TYPE_SURFACE_BOAT, MAV_AUTOPILOT_ARDUPILOTMEGA))

    def _stream(self, now: float) -> None:
        mav = self._conn.mav
        boot_ms = self._boot_ms(now)
        with self._lock:
            north, east = self.north_m, self.east_m
            vn, ve = self.velocity_m_s
            heading = self.heading_rad
            glitch, self.glitch = self.glitch, None
        if glitch is not None:
            north, east = north + glitch[0], east + glitch[1]
        lat, lon = global_from_local(north, east, self.home)
        hdg = 65535 if self.hdg_unknown else round(math.degrees(heading) * 100.0) % 36000
        mav.global_position_int_send(
            boot_ms,
            round(lat * 1e7),
            round(lon * 1e7),
            0,  # alt, mm above sea level
            0,  # relative_alt, mm
            round(vn * 100.0),
            round(ve * 100.0),
            0,
            hdg,
        )
        mav.attitude_send(boot_ms, 0.0, 0.0, math.remainder(heading, 2 * math.pi), 0.0, 0.0, 0.0)
        self.sent += 1

    def _on_received(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "SET_POSITION_TARGET_GLOBAL_INT":
            self._on_target(msg)
        elif mtype == "COMMAND_LONG":
            self._on_command(msg)

    def _on_target(self, msg: Any) -> None:
        """As ArduRover: GUIDED only, addressed to us, position used, a global frame."""
        ok = (
            msg.target_system == self.system_id
            and msg.target_component in (0, MAV_COMP_ID_AUTOPILOT1)
            and self.mode == ROVER_GUIDED
            and not msg.type_mask & 0b11
            and msg.coordinate_frame in GLOBAL_FRAMES
            and -90e7 <= msg.lat_int <= 90e7
            and -180e7 <= msg.lon_int <= 180e7
            and not (msg.lat_int == 0 and msg.lon_int == 0)
        )
        if not ok:
            self.ignored_targets += 1
            return
        goal = local_from_global(msg.lat_int / 1e7, msg.lon_int / 1e7, self.home)
        with self._lock:
            self._goal = goal
            self.accepted.append(goal)

    def _on_command(self, msg: Any) -> None:
        home_requested = (
            msg.target_system == self.system_id
            and msg.command == MAV_CMD_REQUEST_MESSAGE
            and round(msg.param1) == MSG_ID_HOME_POSITION
        )
        if home_requested and self.send_home_on_request:
            lat, lon = self.home
            self._conn.mav.home_position_send(
                round(lat * 1e7), round(lon * 1e7), 0, 0.0, 0.0, 0.0, [1.0, 0, 0, 0], 0, 0, 0
            )
