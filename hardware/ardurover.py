"""ArduRover in boat mode over MAVLink (pymavlink): the USV that carries the feeder (issue 14;
the paper's future work, Section 6). Implements :class:`hardware.interfaces.UsvDriver`.

The boat is a second MAVLink vehicle with its own system id (``SYSID_THISMAV``, configured:
never the ROV's). It is detected by its autopilot's HEARTBEAT: type ``MAV_TYPE_SURFACE_BOAT``
(11), autopilot ``MAV_AUTOPILOT_ARDUPILOTMEGA`` (3), from (system_id, component_id); any other
vehicle (the ROV, another boat, a ground station) is ignored. tetherctl joins the boat's
system as its *winch* component (``MAV_COMP_ID_WINCH`` 169, HEARTBEAT type ``MAV_TYPE_WINCH``,
autopilot ``MAV_AUTOPILOT_INVALID``), never as a ground station: it never sends from system
255, so ArduRover's GCS failsafe never hears tetherctl as the pilot.

Read (validated; NaN, out-of-range values and position jumps are faults, counted in
``rejected``, never data):

- ``HEARTBEAT``: link health (age <= ``heartbeat_timeout_s``), armed flag, mode
  (``custom_mode`` 15 = GUIDED, the only mode that takes position targets);
- ``GLOBAL_POSITION_INT``: lat/lon (degE7) to local north/east metres from the origin
  (:func:`local_from_global`), vx/vy (cm/s, north/east over ground), hdg (cdeg, 0 = north,
  clockwise; 65535 = unknown, then ``ATTITUDE.yaw``);
- ``HOME_POSITION``: the origin when none is configured (requested at detection).

The origin of the local frame is, in order: the configured ``origin`` (lat, lon), which is the
one to use on the water and must also be the origin of the ROV's local position; else
``HOME_POSITION`` if it arrives within ``home_wait_s`` of the first fix; else the boat's
position ``home_wait_s`` after its first fix. Once set it never moves while the driver lives.

Commanded: ``SET_POSITION_TARGET_GLOBAL_INT`` addressed to (system_id, component_id), frame
``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``, type_mask ``POSITION_ONLY_TYPE_MASK`` (0x0DFC: x and y
used, everything else ignored; ArduPilot's "Use Position"). ``command()`` validates and stores
the target; the I/O thread sends a changed target at once (at most every
``MIN_SEND_INTERVAL_S``) and repeats the same target at ``resend_hz`` while it is active
(renewed by ``command()`` within ``command_timeout_s``). Nothing is sent while the boat is not
in GUIDED, its heartbeat or position is stale, or the target has grown farther than
``max_target_distance_m`` from it. A ``hold`` target is the boat's position when the hold began.

The link (its thread, UDP datagrams, the source lock, signing) is
:class:`hardware.mavlink.MavlinkLink`'s; this driver supplies the boat's message handlers and
what it sends.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from controller.signals import UsvTarget, UsvTelemetry
from hardware.geo import (
    MAX_RANGE_M,
    check_origin,
    global_from_local,
    local_from_global,
)
from hardware.mavlink import (
    GCS_SYSTEM_ID,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_INVALID,
    MAV_COMP_ID_WINCH,
    MavlinkLink,
    check_signing_key,
    validate_url,
)

MAV_TYPE_SURFACE_BOAT = 11
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
# POSITION_TARGET_TYPEMASK: bits set = ignored. x, y used; z, velocity, acceleration, yaw and
# yaw rate ignored (ArduPilot's Rover guided-mode docs, "Use Position": 3580)
POSITION_ONLY_TYPE_MASK = 0x0DFC
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MSG_ID_GLOBAL_POSITION_INT = 33
MSG_ID_HOME_POSITION = 242
ROVER_GUIDED = 15
ROVER_MODES = {
    0: "MANUAL",
    1: "ACRO",
    3: "STEERING",
    4: "HOLD",
    5: "LOITER",
    6: "FOLLOW",
    7: "SIMPLE",
    8: "DOCK",
    9: "CIRCLE",
    10: "AUTO",
    11: "RTL",
    12: "SMART_RTL",
    15: "GUIDED",
    16: "INITIALISING",
}
HDG_UNKNOWN = 65535
MIN_SEND_INTERVAL_S = 0.1  # a changed target goes out at most at 10 Hz
JUMP_MARGIN_M = 5.0  # GNSS noise allowed on top of max_speed_m_s * dt
JUMP_CONFIRM = 5  # consecutive mutually consistent fixes that make a jump believed
STREAM_REQUEST_PERIOD_S = 5.0
POSITION_STREAM_INTERVAL_US = 200_000  # ask for GLOBAL_POSITION_INT at 5 Hz


@dataclass(frozen=True, slots=True)
class _Fix:
    t_s: float
    north_m: float
    east_m: float
    velocity_north_m_s: float
    velocity_east_m_s: float
    heading_rad: float


class ArduRoverUsv(MavlinkLink):
    """The USV as seen over MAVLink; implements :class:`hardware.interfaces.UsvDriver`."""

    def __init__(
        self,
        url: str,
        *,
        system_id: int,
        component_id: int = 1,
        source_component: int = MAV_COMP_ID_WINCH,
        origin: tuple[float, float] | None = None,
        max_target_distance_m: float = 200.0,
        heartbeat_timeout_s: float = 2.0,
        position_timeout_s: float = 1.0,
        max_speed_m_s: float = 5.0,
        resend_hz: float = 1.0,
        command_timeout_s: float = 2.0,
        home_wait_s: float = 2.0,
        signing_key: bytes | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        validate_url(url)
        check_signing_key(signing_key)
        check_origin(origin)
        if isinstance(system_id, bool) or not isinstance(system_id, int):
            raise ValueError(f"system_id={system_id!r}: must be an integer")
        if system_id == GCS_SYSTEM_ID:
            raise ValueError(
                "system_id=255: that is the ground station's id, not a boat's "
                "(tetherctl never poses as the GCS)"
            )
        if not 1 <= system_id <= 254:
            raise ValueError(f"system_id={system_id}: must be 1..254 (the boat's SYSID_THISMAV)")
        for name, cid in (("component_id", component_id), ("source_component", source_component)):
            if isinstance(cid, bool) or not isinstance(cid, int) or not 1 <= cid <= 255:
                raise ValueError(f"{name}={cid!r}: must be an integer in 1..255")
        if source_component == component_id:
            raise ValueError(
                f"source_component={source_component}: must differ from the autopilot's "
                "component id (tetherctl is another component of the boat)"
            )
        for name, value in (
            ("max_target_distance_m", max_target_distance_m),
            ("heartbeat_timeout_s", heartbeat_timeout_s),
            ("position_timeout_s", position_timeout_s),
            ("max_speed_m_s", max_speed_m_s),
            ("resend_hz", resend_hz),
            ("command_timeout_s", command_timeout_s),
            ("home_wait_s", home_wait_s),
        ):
            if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}: must be a finite positive number")
        if max_target_distance_m > MAX_RANGE_M:
            raise ValueError(
                f"max_target_distance_m={max_target_distance_m:g}: at most {MAX_RANGE_M:g} m "
                "(the local flat-earth frame)"
            )
        super().__init__(
            url,
            source_component=source_component,
            heartbeat_timeout_s=float(heartbeat_timeout_s),
            signing_key=signing_key,
            clock=clock,
            waiting_for=f"the boat's heartbeat (system {system_id}, SURFACE_BOAT, ArduPilot)",
            thread_name="ardurover-io",
        )
        self.system_id = system_id
        self.component_id = component_id
        self.max_target_distance_m = float(max_target_distance_m)
        self.position_timeout_s = float(position_timeout_s)
        self.max_speed_m_s = float(max_speed_m_s)
        self.resend_period_s = 1.0 / resend_hz
        self.command_timeout_s = float(command_timeout_s)
        self.home_wait_s = float(home_wait_s)
        self.custom_mode: int | None = None
        # the local frame
        self._origin: tuple[float, float] | None = origin
        self.origin_source = "config" if origin is not None else ""
        self._home: tuple[float, float] | None = None
        self._first_fix_s: float | None = None
        # position
        self._fix: _Fix | None = None
        self._jump_run: list[_Fix] = []
        self._yaw: tuple[float, float] | None = None  # (t_s, rad) from ATTITUDE
        self._seq = 0
        # commanding
        self._target: UsvTarget | None = None
        self._target_t_s = -math.inf
        self._hold_point: tuple[float, float] | None = None
        self._last_sent: tuple[float, float] | None = None
        self._last_sent_s = -math.inf
        self.blocked = "no target"  # why no target is being sent (status detail)
        self._last_stream_request_s = -math.inf
        self.targets_sent = 0
        self.refused: dict[str, int] = {}  # targets not sent (too far when the time came)
        self.ignored_vehicles: set[tuple[int, int, int]] = set()  # (system, component, type)
        self.relocations = 0  # position jumps believed after JUMP_CONFIRM agreeing fixes

    # --- UsvDriver (open and status are MavlinkLink's)

    def close(self) -> None:
        """Close the link and forget the target (a reopened link commands nothing)."""
        super().close()
        with self._lock:
            self._target = None

    def read(self) -> UsvTelemetry | None:
        """The newest accepted position (its own time stamp: staleness is the core's call),
        with the link, mode and armed state as of now. ``guided`` is true only while the
        heartbeat is fresh and says GUIDED."""
        now = self.clock()
        with self._lock:
            fix = self._fix
            if fix is None:
                return None
            link_ok = self._link_ok(now)
            return UsvTelemetry(
                t_s=fix.t_s,
                seq=self._seq,
                north_m=fix.north_m,
                east_m=fix.east_m,
                velocity_north_m_s=fix.velocity_north_m_s,
                velocity_east_m_s=fix.velocity_east_m_s,
                heading_rad=fix.heading_rad,
                link_ok=link_ok,
                guided=link_ok and self.custom_mode == ROVER_GUIDED,
                armed=self.armed,
            )

    def command(self, target: UsvTarget) -> None:
        """Store ``target`` (newest wins); the I/O thread sends it. Never blocks.

        Raises ValueError for a non-finite position or one farther than
        ``max_target_distance_m`` from the boat's newest position (or :data:`MAX_RANGE_M` from
        the origin). A ``hold`` target ignores its position fields: the boat's position when the
        hold began is held."""
        if not isinstance(target, UsvTarget):
            raise TypeError(f"USV target: expected UsvTarget, got {type(target).__name__}")
        now = self.clock()
        with self._lock:
            if target.hold:
                expired = now - self._target_t_s > self.command_timeout_s
                if self._target is None or not self._target.hold or expired:
                    self._hold_point = self._fresh_position(now)  # None: latched when known
                self._target = target
                self._target_t_s = now
                return
            north, east = target.north_m, target.east_m
            if not (
                isinstance(north, int | float)
                and isinstance(east, int | float)
                and math.isfinite(north)
                and math.isfinite(east)
            ):
                raise ValueError(
                    f"USV target refused: north_m={north!r}, east_m={east!r} must be finite numbers"
                )
            if math.hypot(north, east) > MAX_RANGE_M:
                raise ValueError(
                    f"USV target refused: ({north:.1f}, {east:.1f}) m is more than "
                    f"{MAX_RANGE_M:g} m from the origin of the local frame"
                )
            fix = self._fix
            if fix is not None:
                distance = math.hypot(north - fix.north_m, east - fix.east_m)
                if distance > self.max_target_distance_m:
                    raise ValueError(
                        f"USV target refused: ({north:.1f}, {east:.1f}) m is {distance:.1f} m "
                        f"from the boat, more than max_target_distance_m = "
                        f"{self.max_target_distance_m:g} m"
                    )
            self._target = target
            self._target_t_s = now
            self._hold_point = None

    # --- extra views (tests, console)

    @property
    def detected(self) -> bool:
        with self._lock:
            return self._locked_link is not None

    def origin_now(self) -> tuple[float, float] | None:
        """:attr:`origin` as a callable, for the ROV's driver (the same local frame)."""
        return self.origin

    @property
    def origin(self) -> tuple[float, float] | None:
        with self._lock:
            return self._origin

    @property
    def mode(self) -> str:
        with self._lock:
            m = self.custom_mode
        return "" if m is None else ROVER_MODES.get(m, f"mode{m}")

    # --- state (under the lock)

    def _fresh_position(self, now: float) -> tuple[float, float] | None:
        fix = self._fix
        if fix is None or now - fix.t_s > self.position_timeout_s:
            return None
        return fix.north_m, fix.east_m

    # --- MavlinkLink: the link's calls (the receive thread)

    def _source_system(self) -> int:
        return self.system_id  # a component of the boat's own system

    def _status_detail(self, detail: str) -> str:
        if self.custom_mode is not None:
            mode = ROVER_MODES.get(self.custom_mode, f"mode{self.custom_mode}")
            detail = f"{detail}; mode {mode}{' armed' if self.armed else ''}"
        if self._origin is not None:
            lat0, lon0 = self._origin
            detail = f"{detail}; origin {lat0:.7f},{lon0:.7f} ({self.origin_source})"
        if self._target is not None:
            detail = f"{detail}; target: {self.blocked}"
        return detail

    def _handle_message(
        self, mtype: str, msg: Any, src: tuple[int, int], link: object, now: float
    ) -> None:
        """Only the boat's autopilot is heard, and only on its link once its heartbeat was
        detected (a packet from it on another link is counted and ignored)."""
        if mtype == "HEARTBEAT":
            self._on_heartbeat(msg, src, link, now)
            return
        if src != (self.system_id, self.component_id):
            return  # another vehicle, a GCS, or another component of the boat
        if self._locked_link is None:
            return  # nothing from the boat is believed before its heartbeat
        if self._foreign_link(link):
            self._reject("foreign_link")
            return
        if mtype == "GLOBAL_POSITION_INT":
            self._on_global_position(msg, now)
        elif mtype == "HOME_POSITION":
            self._on_home(msg)
        elif mtype == "ATTITUDE":
            yaw = _finite(msg.yaw)
            if yaw is None or abs(yaw) > 2 * math.pi:
                self._reject("attitude.yaw")
            else:
                self._yaw = (now, math.remainder(yaw, 2 * math.pi))

    def _on_heartbeat(self, msg: Any, src: tuple[int, int], link: object, now: float) -> None:
        is_boat = (
            src == (self.system_id, self.component_id)
            and msg.type == MAV_TYPE_SURFACE_BOAT
            and msg.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
        )
        if not is_boat:
            if src == (self.system_id, self.component_id):
                self._reject("heartbeat_not_a_boat")  # our id, but not an ArduPilot boat
            elif msg.autopilot != MAV_AUTOPILOT_INVALID and len(self.ignored_vehicles) < 64:
                self.ignored_vehicles.add((src[0], src[1], int(msg.type)))
            return
        if self._foreign_link(link):
            if self._link_ok(now):
                self._reject("foreign_link")
                return
            self._unlock()  # the boat is back on another link after being lost: follow it
        if self._locked_link is None:
            self._lock_to(link, f"boat {self.system_id}/{self.component_id}")
            self._last_stream_request_s = -math.inf  # ask for its streams at once
        self._vehicle_alive(msg, now)
        self.custom_mode = int(msg.custom_mode)

    def _on_home(self, msg: Any) -> None:
        lat, lon = msg.latitude / 1e7, msg.longitude / 1e7
        if not (-89.0 <= lat <= 89.0 and -180.0 <= lon <= 180.0) or (lat == 0 and lon == 0):
            self._reject("home_position")
            return
        self._home = (lat, lon)
        self.messages_ok += 1

    def _on_global_position(self, msg: Any, now: float) -> None:
        lat, lon = msg.lat / 1e7, msg.lon / 1e7
        if not -90.0 <= lat <= 90.0:
            self._reject("global_position_int.lat")
            return
        if not -180.0 <= lon <= 180.0:
            self._reject("global_position_int.lon")
            return
        if msg.lat == 0 and msg.lon == 0:
            self._reject("global_position_int.no_fix")
            return
        vn, ve = msg.vx / 100.0, msg.vy / 100.0
        if math.hypot(vn, ve) > self.max_speed_m_s:
            self._reject("global_position_int.velocity")
            return
        if msg.hdg == HDG_UNKNOWN:
            heading = self._fallback_heading(now)
        elif 0 <= msg.hdg < 36000:
            heading = math.remainder(math.radians(msg.hdg / 100.0), 2 * math.pi)
        else:
            self._reject("global_position_int.hdg")
            return
        if self._origin is None:
            if self._home is not None:
                self._origin, self.origin_source = self._home, "HOME_POSITION"
            elif self._first_fix_s is None:
                self._first_fix_s = now
                return
            elif now - self._first_fix_s >= self.home_wait_s:
                self._origin, self.origin_source = (lat, lon), "first fix"
            else:
                return  # waiting a little for HOME_POSITION
        north, east = local_from_global(lat, lon, self._origin)
        if math.hypot(north, east) > MAX_RANGE_M:
            self._reject("global_position_int.range")
            return
        fix = _Fix(now, north, east, vn, ve, heading)
        if not self._plausible(fix):
            return
        self._fix = fix
        self._seq += 1
        self.messages_ok += 1

    def _fallback_heading(self, now: float) -> float:
        if self._yaw is not None and now - self._yaw[0] <= self.position_timeout_s:
            return self._yaw[1]
        return self._fix.heading_rad if self._fix is not None else 0.0

    def _consistent(self, a: _Fix, b: _Fix) -> bool:
        dt = max(0.0, b.t_s - a.t_s)
        allowed = self.max_speed_m_s * dt + JUMP_MARGIN_M
        return math.hypot(b.north_m - a.north_m, b.east_m - a.east_m) <= allowed

    def _plausible(self, fix: _Fix) -> bool:
        """A fix that jumps farther from the last accepted one than the boat can move is a
        fault; a jump is believed after :data:`JUMP_CONFIRM` consecutive fixes that agree
        with each other (a GNSS re-acquisition)."""
        last = self._fix
        if last is None or self._consistent(last, fix):
            self._jump_run.clear()
            return True
        if self._jump_run and self._consistent(self._jump_run[-1], fix):
            self._jump_run.append(fix)
        else:
            self._jump_run = [fix]
        if len(self._jump_run) >= JUMP_CONFIRM:
            self._jump_run.clear()
            self.relocations += 1
            return True
        self._reject("global_position_int.jump")
        return False

    def _send_periodic(self, conn: Any, now: float) -> None:
        mav = conn.mav
        self._send_own_heartbeat(mav, now)
        with self._lock:
            request = self._stream_request_due(now)
            goal = self._due_target(now)
        boot_ms = self._boot_ms(now)
        if request is not None:
            want_position, want_home = request
            if want_position:
                mav.command_long_send(
                    self.system_id,
                    self.component_id,
                    MAV_CMD_SET_MESSAGE_INTERVAL,
                    0,
                    MSG_ID_GLOBAL_POSITION_INT,
                    POSITION_STREAM_INTERVAL_US,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            if want_home:
                mav.command_long_send(
                    self.system_id,
                    self.component_id,
                    MAV_CMD_REQUEST_MESSAGE,
                    0,
                    MSG_ID_HOME_POSITION,
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
        if goal is not None:
            with self._lock:
                origin = self._origin
            assert origin is not None  # checked by _due_target
            lat, lon = global_from_local(goal[0], goal[1], origin)
            mav.set_position_target_global_int_send(
                boot_ms,
                self.system_id,
                self.component_id,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                POSITION_ONLY_TYPE_MASK,
                round(lat * 1e7),
                round(lon * 1e7),
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
            with self._lock:
                self.targets_sent += 1

    def _stream_request_due(self, now: float) -> tuple[bool, bool] | None:
        """Ask the detected boat for GLOBAL_POSITION_INT (and HOME_POSITION while no origin)
        every few seconds while its position is missing or stale (under the lock)."""
        if self._locked_link is None or not self._link_ok(now):
            return None
        if now - self._last_stream_request_s < STREAM_REQUEST_PERIOD_S:
            return None
        want_position = self._fresh_position(now) is None
        want_home = self._origin is None and self._home is None
        if not (want_position or want_home):
            return None
        self._last_stream_request_s = now
        return want_position, want_home

    def _due_target(self, now: float) -> tuple[float, float] | None:
        """The (north, east) to send now, or None with the reason in ``blocked`` (under the
        lock)."""
        target = self._target
        if target is None:
            self.blocked = "no target"
            return None
        if now - self._target_t_s > self.command_timeout_s:
            self.blocked = f"no command for {self.command_timeout_s:g} s: not sending"
            return None
        if not self._link_ok(now):
            self.blocked = "boat heartbeat stale: not sending"
            return None
        if self.custom_mode != ROVER_GUIDED:
            mode = ROVER_MODES.get(self.custom_mode or 0, f"mode{self.custom_mode}")
            self.blocked = f"boat in {mode}, not GUIDED: not sending"
            return None
        here = self._fresh_position(now)
        if here is None or self._origin is None:
            self.blocked = "boat position stale or unknown: not sending"
            return None
        if target.hold:
            if self._hold_point is None:
                self._hold_point = here
            goal = self._hold_point
        else:
            goal = (target.north_m, target.east_m)
        distance = math.hypot(goal[0] - here[0], goal[1] - here[1])
        if distance > self.max_target_distance_m:
            self.refused["too_far"] = self.refused.get("too_far", 0) + 1
            self.blocked = (
                f"target {distance:.1f} m from the boat, more than "
                f"{self.max_target_distance_m:g} m: not sending"
            )
            return None
        since = now - self._last_sent_s
        changed = goal != self._last_sent
        if not ((changed and since >= MIN_SEND_INTERVAL_S) or since >= self.resend_period_s):
            return None
        self._last_sent, self._last_sent_s = goal, now
        self.blocked = f"sending ({goal[0]:.1f}, {goal[1]:.1f}) m"
        return goal


def _finite(value: Any) -> float | None:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None
