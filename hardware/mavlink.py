"""The MAVLink link both vehicle drivers stand on (ArduSub, hardware/ardusub.py; ArduRover,
hardware/ardurover.py).

It owns, in one place:

- the URL (:func:`validate_url`, :func:`normalise_url`, :func:`serial_baud`) and pymavlink,
  imported lazily by :func:`load_mavutil` (MAVLink 2, the ardupilotmega dialect);
- MAVLink 2 signing: the key (:func:`check_signing_key`, :func:`parse_signing_key`) and the
  connection set up to sign everything sent and believe only packets signed with it;
- the link's lifecycle (:class:`MavlinkLink`): ``open`` starts the receive thread, which
  connects with back-off, receives, hands each message to the driver, lets the driver send,
  and reconnects on a dead link; ``close`` stops it;
- the UDP datagram parsing: every datagram parsed on its own and tagged with its source
  address (:data:`SINGLE_LINK` on serial and TCP);
- the link's state: open/connecting/lost, the vehicle's last heartbeat (alive while younger
  than ``heartbeat_timeout_s``), the source lock (the one link the vehicle is believed on) and
  the counters (messages believed, rejected by reason, reconnects, relocks);
- tetherctl's own identity: the *winch* component (``MAV_COMP_ID_WINCH``, HEARTBEAT type
  ``MAV_TYPE_WINCH``, autopilot ``MAV_AUTOPILOT_INVALID``), never a ground station.

A driver supplies only what differs: its message handlers and what it sends, through the
abstract methods of :class:`MavlinkLink`.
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
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

from hardware.interfaces import LinkState, LinkStatus

MAV_COMP_ID_WINCH = 169
MAV_TYPE_WINCH = 42
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
GCS_SYSTEM_ID = 255  # ArduPilot's SYSID_MYGCS default: never tetherctl's
OWN_HEARTBEAT_PERIOD_S = 1.0  # the winch component's HEARTBEAT, 1 Hz
SINGLE_LINK = "link"  # serial and TCP: one peer, one link
SIGNING_KEY_BYTES = 32  # MAVLink 2 signing secret (SETUP_SIGNING.secret_key)
URL_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "serial:", "/dev/")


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


def _reset_parser(mav: Any) -> None:
    """Empty pymavlink's parser buffer (its state as after construction)."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = 8  # HEADER_LEN_V1 + 2, pymavlink's initial value
    mav.have_prefix_error = False


class MavlinkLink(ABC):
    """One MAVLink link to one vehicle, on its own receive thread.

    Owns the lifecycle (:meth:`open`, :meth:`close`, the thread: connect with back-off, signing
    when a key is set, receive, dispatch, send, reconnect on a dead link), the datagram parsing,
    the link's state and counters, and :meth:`status`. The driver subclassing it supplies:

    - :meth:`_source_system`: the system id tetherctl's packets carry;
    - :meth:`_handle_message`: one received message (called under ``_lock``);
    - :meth:`_send_periodic`: what it sends, called after each receive pass;
    - :meth:`_status_detail`: its own facts appended to the status line (under ``_lock``).

    For its handlers it uses :meth:`_reject`, :meth:`_link_ok`, the source lock
    (:meth:`_foreign_link`, :meth:`_lock_to`, :meth:`_unlock`), :meth:`_vehicle_alive` on its
    vehicle's heartbeat, :meth:`_send_own_heartbeat` and :meth:`_boot_ms`.

    The driver checks its arguments (:func:`validate_url`, :func:`check_signing_key` and its
    own) before calling ``__init__``.
    """

    def __init__(
        self,
        url: str,
        *,
        source_component: int,
        heartbeat_timeout_s: float,
        signing_key: bytes | None,
        clock: Callable[[], float],
        waiting_for: str,
        thread_name: str,
    ) -> None:
        self.url = url
        self.source_component = source_component
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self._signing_key = signing_key  # never logged, never in a status or repr
        self.clock = clock
        self._waiting_for = waiting_for  # the status detail until the vehicle is detected
        self._thread_name = thread_name
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn: Any = None
        self._mavutil: Any = None
        self._state = LinkState.CLOSED
        self._detail = ""
        # the link (UDP source address; SINGLE_LINK on serial/TCP) the vehicle's heartbeat was
        # detected on: the driver believes the vehicle only there until the vehicle is lost
        self._locked_link: object | None = None
        self._last_heartbeat_s: float | None = None
        self.armed = False
        self._last_own_heartbeat_s = -math.inf
        self._boot_s = clock()
        self.messages_ok = 0
        self.rejected: dict[str, int] = {}
        self.reconnects = 0
        self.relocks = 0

    # --- what the driver supplies

    @abstractmethod
    def _source_system(self) -> int:
        """The system id tetherctl's packets carry (a component of the vehicle's system)."""

    @abstractmethod
    def _handle_message(
        self, mtype: str, msg: Any, src: tuple[int, int], link: object, now: float
    ) -> None:
        """One message (not BAD_DATA) from ``src`` (system, component) on ``link``; called
        under ``_lock``."""

    @abstractmethod
    def _send_periodic(self, conn: Any, now: float) -> None:
        """Send what is due on ``conn`` (called after each receive pass, not under the lock)."""

    @abstractmethod
    def _status_detail(self, detail: str) -> str:
        """The link's ``detail`` with the driver's own facts appended (under ``_lock``)."""

    # --- lifecycle

    def open(self) -> None:
        if self._thread is not None:
            return
        self._mavutil = load_mavutil()
        self._stop.clear()
        with self._lock:
            self._state = LinkState.CONNECTING
            signed = " (signed with the rig's key)" if self._signing_key is not None else ""
            self._detail = f"waiting for {self._waiting_for} on {self.url}{signed}"
        self._thread = threading.Thread(target=self._run, name=self._thread_name, daemon=True)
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

    def status(self) -> LinkStatus:
        now = self.clock()
        with self._lock:
            state = self._state
            if state == LinkState.OPEN and not self._link_ok(now):
                state = LinkState.LOST
            return LinkStatus(
                state=state,
                detail=self._status_detail(self._detail),
                frames_ok=self.messages_ok,
                frames_bad=sum(self.rejected.values()),
                reconnects=self.reconnects,
            )

    # --- link state (under the lock)

    def _link_ok(self, now: float) -> bool:
        """The vehicle's heartbeat is at most ``heartbeat_timeout_s`` old."""
        hb = self._last_heartbeat_s
        return hb is not None and now - hb <= self.heartbeat_timeout_s

    def _reject(self, what: str) -> None:
        """Count one packet or value refused, by reason."""
        self.rejected[what] = self.rejected.get(what, 0) + 1

    def _foreign_link(self, link: object) -> bool:
        """``link`` is not the one the vehicle is locked to (False while none is)."""
        return self._locked_link is not None and link != self._locked_link

    def _lock_to(self, link: object, vehicle: str) -> None:
        """Believe the vehicle (``vehicle`` names it in the status) on ``link`` only."""
        self._locked_link = link
        where = f" from {link[0]}:{link[1]}" if isinstance(link, tuple) else ""
        signed = "; MAVLink 2 signed" if self._signing_key is not None else ""
        self._detail = f"{vehicle} on {self.url}{where}{signed}"
        conn = self._conn
        if isinstance(link, tuple) and conn is not None and getattr(conn, "udp_server", False):
            # pymavlink's UDP server sends to every address it ever heard from: only the vehicle
            conn.clients = {link}
            conn.clients_last_alive = {link: time.time()}

    def _unlock(self) -> None:
        """The vehicle was lost and is back on another link: the lock will follow it."""
        self.relocks += 1
        self._locked_link = None

    def _vehicle_alive(self, msg: Any, now: float) -> None:
        """The vehicle's own HEARTBEAT ``msg``, on its link: the link is open, armed as it says."""
        self._last_heartbeat_s = now
        self._state = LinkState.OPEN
        self.messages_ok += 1
        self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    # --- sending (the receive thread)

    def _send_own_heartbeat(self, mav: Any, now: float, state: int = MAV_STATE_ACTIVE) -> None:
        """The winch component's HEARTBEAT with system status ``state``, once a second."""
        if now - self._last_own_heartbeat_s >= OWN_HEARTBEAT_PERIOD_S:
            self._last_own_heartbeat_s = now
            mav.heartbeat_send(MAV_TYPE_WINCH, MAV_AUTOPILOT_INVALID, 0, 0, state)

    def _boot_ms(self, now: float) -> int:
        """Milliseconds since the driver was built (time_boot_ms fields, wrapping at 2**32)."""
        return int((now - self._boot_s) * 1000.0) & 0xFFFFFFFF

    # --- the receive thread

    def _connect(self) -> bool:
        mavutil = self._mavutil
        device = normalise_url(self.url)
        try:
            conn = mavutil.mavlink_connection(
                device,
                baud=serial_baud(self.url),
                source_system=self._source_system(),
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

    def _on_message(self, msg: Any, link: object, now: float) -> None:
        """Count BAD_DATA (a bad signature or a corrupt packet); hand the rest to the driver."""
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            reason = str(getattr(msg, "reason", ""))
            with self._lock:
                self._reject("signature" if "signature" in reason.lower() else "bad_data")
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        with self._lock:
            self._handle_message(mtype, msg, src, link, now)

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
