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
1 Hz. pymavlink is imported lazily in open().

The vehicle is believed only on the link (UDP source address) its heartbeat was detected on,
until it is lost; with a ``signing_key`` only MAVLink 2 packets signed with it are believed and
everything sent is signed (docs/feeder-protocol.md, "The vehicle link").
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import select
import string
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from controller.signals import FlexSample, SpeedSource, TetherStatus, VehicleTelemetry
from hardware.geo import MAX_RANGE_M, local_from_global
from hardware.interfaces import LinkState, LinkStatus

MAV_COMP_ID_WINCH = 169
MAV_TYPE_WINCH = 42
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
GCS_SYSTEM_ID = 255  # ArduSub SYSID_MYGCS default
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


def load_mavutil() -> Any:
    """Import pymavlink's mavutil with MAVLink 2 and the ardupilotmega dialect (WINCH_STATUS is
    a MAVLink-2-only message id)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0" or not hasattr(
        mavutil.mavlink, "MAVLink_winch_status_message"
    ):
        os.environ["MAVLINK20"] = "1"
        mavutil.set_dialect("ardupilotmega")
    return mavutil


def normalise_url(url: str) -> str:
    """``serial:/dev/ttyACM0:115200`` -> ``/dev/ttyACM0`` (baud returned separately by
    :func:`serial_baud`); every other pymavlink URL passes unchanged."""
    if url.startswith("serial:"):
        rest = url[len("serial:") :]
        head, _, tail = rest.rpartition(":")
        return head if head and tail.isdigit() else rest
    return url


def serial_baud(url: str, default: int = 115200) -> int:
    if url.startswith("serial:"):
        _, _, tail = url.rpartition(":")
        if tail.isdigit():
            return int(tail)
    return default


URL_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "serial:", "/dev/")


def validate_url(url: str) -> str:
    if not url.startswith(URL_PREFIXES):
        raise ValueError(
            f"mavlink url {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
            "serial:/dev/ttyX:BAUD or /dev/ttyX"
        )
    if url.startswith(("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")):
        host_port = url.split(":", 1)[1]
        host, _, port = host_port.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"mavlink url {url!r}: needs HOST:PORT with a port in 1..65535")
    return url


SINGLE_LINK = "link"  # serial and TCP: one peer, one link
SIGNING_KEY_BYTES = 32  # MAVLink 2 signing secret (SETUP_SIGNING.secret_key)


def check_signing_key(key: bytes | None) -> None:
    """A MAVLink 2 signing key is 32 bytes (the message never echoes the key)."""
    if key is not None and (not isinstance(key, bytes) or len(key) != SIGNING_KEY_BYTES):
        n = len(key) if isinstance(key, bytes) else type(key).__name__
        raise ValueError(f"signing key: must be {SIGNING_KEY_BYTES} bytes, got {n}")


def parse_signing_key(text: str) -> bytes:
    """64 hexadecimal digits (surrounding whitespace ignored) -> the 32-byte key; the error
    never repeats the text (it may be a secret with a typo)."""
    digits = text.strip()
    all_hex = set(digits) <= set(string.hexdigits)
    if len(digits) != 2 * SIGNING_KEY_BYTES or not all_hex:
        raise ValueError(
            f"must be {2 * SIGNING_KEY_BYTES} hexadecimal digits ({SIGNING_KEY_BYTES} bytes), "
            f"got {len(digits)} characters{'' if all_hex else ', not all hexadecimal'}"
        )
    return bytes.fromhex(digits)


def _is_autopilot(msg: Any) -> bool:
    return bool(
        msg.type not in (MAV_TYPE_GCS, MAV_TYPE_WINCH) and msg.autopilot != MAV_AUTOPILOT_INVALID
    )


def _reset_parser(mav: Any) -> None:
    """Empty pymavlink's parser buffer (its state as after construction)."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = 8  # HEADER_LEN_V1 + 2, pymavlink's initial value
    mav.have_prefix_error = False


@dataclass(frozen=True, slots=True)
class _Stamped:
    t_s: float
    value: float


class MavlinkLinkThread:
    """The link thread both MAVLink drivers share (this one for the ROV, hardware/ardurover.py
    for the USV): connect with back-off, signing when a key is set, receive each UDP datagram
    on its own tagged with its source, dispatch to ``_on_message``, call ``_send_periodic``,
    reconnect on a dead link. The driver supplies the attributes used here and those hooks."""

    url: str
    source_component: int
    reconnects: int
    clock: Callable[[], float]
    _mavutil: Any
    _lock: threading.Lock
    _stop: threading.Event
    _conn: Any
    _state: LinkState
    _detail: str
    _signing_key: bytes | None

    def _link_source_system(self) -> int:
        """The system id tetherctl's packets carry (a component of the vehicle's system)."""
        raise NotImplementedError

    def _on_message(self, msg: Any, link: object, now: float) -> None:
        raise NotImplementedError

    def _send_periodic(self, conn: Any, now: float) -> None:
        raise NotImplementedError

    def _reject(self, what: str) -> None:
        raise NotImplementedError

    def _connect(self) -> bool:
        mavutil = self._mavutil
        device = normalise_url(self.url)
        try:
            conn = mavutil.mavlink_connection(
                device,
                baud=serial_baud(self.url),
                source_system=self._link_source_system(),
                source_component=self.source_component,
                dialect="ardupilotmega",
                autoreconnect=True,
            )
        except Exception as exc:
            with self._lock:
                self._detail = f"cannot open {self.url}: {exc}"
                if self._state == LinkState.OPEN:
                    self._state = LinkState.LOST
            return False
        conn.mav.robust_parsing = True
        if self._signing_key is not None:
            # MAVLink 2 signing: every packet sent is signed, every packet received must be
            # signed with the key (no unsigned callback: nothing unsigned is accepted); the
            # timestamp starts at the wall clock, as the MAVLink spec and MAVProxy do
            conn.setup_signing(self._signing_key, sign_outgoing=True, allow_unsigned_callback=None)
        self._conn = conn
        return True

    def _run(self) -> None:
        backoff = 0.1
        while not self._stop.is_set():
            if self._conn is None:
                if not self._connect():
                    self._stop.wait(backoff)
                    backoff = min(2.0, backoff * 2)
                    continue
                backoff = 0.1
            conn = self._conn
            try:
                for msg, link in self._receive(conn):
                    self._on_message(msg, link, self.clock())
                self._send_periodic(conn, self.clock())
            except Exception as exc:  # the link died under us (serial unplugged, TCP reset)
                with self._lock:
                    self._state = LinkState.LOST
                    self._detail = f"link error: {exc}"
                    self.reconnects += 1
                with contextlib.suppress(Exception):
                    conn.close()
                self._conn = None
                self._stop.wait(backoff)

    def _receive(self, conn: Any) -> list[tuple[Any, object]]:
        """The messages that arrived within about 20 ms, each with the link it came on."""
        if isinstance(conn, self._mavutil.mavudp):
            return self._receive_udp(conn)
        out: list[tuple[Any, object]] = []
        msg = conn.recv_match(blocking=True, timeout=0.02)
        while msg is not None:
            out.append((msg, SINGLE_LINK))
            msg = conn.recv_match(blocking=False)
        return out

    def _receive_udp(self, conn: Any) -> list[tuple[Any, object]]:
        """Every datagram parsed on its own and tagged with its source address.

        pymavlink's ``recv_match`` keeps one parser buffer across datagrams and forgets
        where each came from, so a message could not be told from its source; here the parser
        starts empty for each datagram (a partial message is never completed by another
        sender's bytes)."""
        out: list[tuple[Any, object]] = []
        sock = conn.port
        ready, _, _ = select.select([sock], [], [], 0.02)
        if not ready:
            return out
        mav = conn.mav
        for _ in range(256):  # bounded: the periodic sends must not starve
            try:
                data, addr = sock.recvfrom(65535)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                    break
                raise
            _reset_parser(mav)
            for msg in mav.parse_buffer(data) or ():
                out.append((msg, addr))
            if mav.buf_len():
                with self._lock:
                    self._reject("partial_datagram")
                _reset_parser(mav)
        return out


class ArduSubVehicle(MavlinkLinkThread):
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
        self.url = url
        self.target_system = target_system
        self.target_component = target_component
        # None: the detected vehicle's system id (a component of that vehicle); nothing is
        # sent before the vehicle is detected
        self.source_system = source_system
        self.source_component = source_component
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.value_timeout_s = value_timeout_s
        self.full_thrust_speed_m_s = full_thrust_speed_m_s
        self.surface_pressure_hpa = surface_pressure_hpa
        self.water_density_kg_m3 = water_density_kg_m3
        self.flex_adc_max = flex_adc_max
        self.servo_surge_weights = tuple(servo_surge_weights) if servo_surge_weights else None
        self.publish_period_s = 1.0 / publish_hz
        self._signing_key = signing_key  # never logged, never in a status or repr
        # the (lat, lon) of the local frame's origin, or None while unknown (the USV driver's)
        self.origin = origin
        self.clock = clock
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn: Any = None
        self._state = LinkState.CLOSED
        self._detail = ""
        self._vehicle: tuple[int, int] | None = (
            (target_system, target_component)
            if target_system is not None and target_component is not None
            else None
        )
        self._last_heartbeat_s: float | None = None
        # the link (UDP source address; SINGLE_LINK on serial/TCP) the vehicle's heartbeat was
        # detected on: every packet from another link is counted and ignored, and the lock
        # moves only once the vehicle has been lost (no heartbeat for heartbeat_timeout_s)
        self._vehicle_link: object | None = None
        self.relocks = 0
        self._values: dict[str, _Stamped] = {}
        self._flex: FlexSample | None = None
        self._flex_seq = 0
        self._seq = 0
        self._t_s: float | None = None  # stamp of the newest telemetry message
        self.armed = False
        self.mode = ""
        self.messages_ok = 0
        self.rejected: dict[str, int] = {}
        self.reconnects = 0
        self._pending: TetherStatus | None = None
        self._last_publish_s = -math.inf
        self._last_own_heartbeat_s = -math.inf
        self._boot_s = clock()
        self.published = 0

    # --- VehicleDriver

    def open(self) -> None:
        if self._thread is not None:
            return
        mavutil = load_mavutil()
        self._mavutil = mavutil
        self._stop.clear()
        with self._lock:
            self._state = LinkState.CONNECTING
            signed = " (signed with the rig's key)" if self._signing_key is not None else ""
            self._detail = f"waiting for a vehicle heartbeat on {self.url}{signed}"
        self._thread = threading.Thread(target=self._run, name="ardusub-io", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        conn, self._conn = self._conn, None
        if conn is not None:
            with contextlib.suppress(Exception):
                conn.close()
        with self._lock:
            self._state = LinkState.CLOSED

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

    def status(self) -> LinkStatus:
        now = self.clock()
        with self._lock:
            state = self._state
            if state == LinkState.OPEN and not self._link_ok(now):
                state = LinkState.LOST
            detail = self._detail
            if self.mode:
                detail = f"{detail}; mode {self.mode}{' armed' if self.armed else ''}"
            return LinkStatus(
                state=state,
                detail=detail,
                frames_ok=self.messages_ok,
                frames_bad=sum(self.rejected.values()),
                reconnects=self.reconnects,
            )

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

    def _link_ok(self, now: float) -> bool:
        hb = self._last_heartbeat_s
        return hb is not None and now - hb <= self.heartbeat_timeout_s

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

    # --- I/O thread

    def _link_source_system(self) -> int:
        return self.source_system or 1  # replaced at detection when None

    def _lock_link(self, link: object) -> None:
        """Accept the vehicle's packets from ``link`` only (call under the lock)."""
        self._vehicle_link = link
        where = f" from {link[0]}:{link[1]}" if isinstance(link, tuple) else ""
        assert self._vehicle is not None
        signed = "; MAVLink 2 signed" if self._signing_key is not None else ""
        self._detail = f"vehicle {self._vehicle[0]}/{self._vehicle[1]} on {self.url}{where}{signed}"
        conn = self._conn
        if isinstance(link, tuple) and conn is not None and getattr(conn, "udp_server", False):
            # pymavlink's UDP server sends to every address it ever heard from: only the vehicle
            conn.clients = {link}
            conn.clients_last_alive = {link: time.time()}

    def _reject(self, what: str) -> None:
        self.rejected[what] = self.rejected.get(what, 0) + 1

    def _on_message(self, msg: Any, link: object, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            with self._lock:
                self._reject("signature" if "signature" in reason.lower() else "bad_data")
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        with self._lock:
            if self._vehicle_link is not None and link != self._vehicle_link:
                if not (mtype == "HEARTBEAT" and self._vehicle_lost_and_back(msg, src, now)):
                    self._reject("foreign_link")
                    return
                self.relocks += 1  # the vehicle is back on another link: follow it
                self._values.clear()
                self._flex = None
                self._vehicle_link = None
            if mtype == "HEARTBEAT":
                self._on_heartbeat(msg, src, link, now)
                return
            if self._vehicle_link is None:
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
        if self._vehicle_link is None:
            self._lock_link(link)
        self._last_heartbeat_s = now
        self._state = LinkState.OPEN
        self.messages_ok += 1
        self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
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
        if now - self._last_own_heartbeat_s >= 1.0:
            self._last_own_heartbeat_s = now
            healthy = pending is None or pending.healthy
            mav.heartbeat_send(
                MAV_TYPE_WINCH,
                MAV_AUTOPILOT_INVALID,
                0,
                0,
                MAV_STATE_ACTIVE if healthy else MAV_STATE_CRITICAL,
            )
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
        boot_ms = int((now - self._boot_s) * 1000.0) & 0xFFFFFFFF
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
