"""The loop both fake vehicles share (hardware/emulators/fake_ardusub.py, fake_ardurover.py).

:class:`FakeVehicle` owns the fake autopilot's MAVLink connection (real MAVLink 2 bytes from
pymavlink, as component 1 of ``system_id``; signed, and believing only signed packets, with a
``signing_key``), its thread, and the tick loop: drain everything received into ``received``
(counting packets refused for their signature in ``rejected``), move the vehicle, send the
heartbeat once a second and the telemetry stream at ``rate_hz``. The test hooks ``silent`` and
``heartbeat_paused`` are its. A fake vehicle supplies only what it is: the abstract methods.
"""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Self

from hardware.emulators.worker import Worker
from hardware.mavlink import check_signing_key, load_mavutil

MAV_COMP_ID_AUTOPILOT1 = 1
HEARTBEAT_PERIOD_S = 1.0
RECEIVED_MAX = 5000  # ``received`` keeps the newest messages: above this, the oldest 1000 go
RECEIVED_DROP = 1000


@dataclass(frozen=True, slots=True)
class Received:
    """One message tetherctl sent to the vehicle."""

    t_s: float
    type: str
    src_system: int
    src_component: int
    fields: dict[str, Any]
    signed: bool = False  # carried a valid MAVLink 2 signature


class FakeVehicle(ABC):
    """A fake autopilot on its own thread; ``url`` as pymavlink's (``udpout:127.0.0.1:14550``).

    The vehicle supplies :meth:`_connected` (anything it adds to the connection),
    :meth:`_advance` (move to a time), :meth:`_heartbeat` and :meth:`_stream` (what it sends),
    and :meth:`_on_received` (its answer to what it hears).
    """

    def __init__(
        self,
        url: str,
        *,
        system_id: int,
        rate_hz: float,
        signing_key: bytes | None,
        clock: Callable[[], float],
        thread_name: str,
    ) -> None:
        check_signing_key(signing_key)
        self.url = url
        self.system_id = system_id
        self.rate_hz = rate_hz
        self.clock = clock
        self._signing_key = signing_key
        self.silent = False  # sends nothing (still receives)
        self.heartbeat_paused = False
        self.received: list[Received] = []
        self.rejected = 0  # packets refused: unsigned or wrongly signed (with a signing key)
        self.sent = 0
        self.last_heartbeat_t: float | None = None  # clock time of the newest HEARTBEAT sent
        self._lock = threading.Lock()
        self._worker = Worker(thread_name, self._run)
        self._stop = self._worker.stop_event
        self._t0 = clock()
        self._conn: Any = None

    # --- what the vehicle supplies

    @abstractmethod
    def _advance(self, t_s: float, dt_s: float) -> None:
        """Move the vehicle to ``t_s`` (since start), ``dt_s`` after the previous tick."""

    @abstractmethod
    def _heartbeat(self) -> None:
        """Send the autopilot's HEARTBEAT."""

    @abstractmethod
    def _stream(self, now: float) -> None:
        """Send one tick's telemetry."""

    @abstractmethod
    def _connected(self, mavutil: Any) -> None:
        """The connection is up (``self._conn``); the loop starts next."""

    @abstractmethod
    def _on_received(self, msg: Any) -> None:
        """Answer one message heard (already in ``received``)."""

    # --- lifecycle

    def start(self) -> Self:
        mavutil = load_mavutil()
        self._conn = mavutil.mavlink_connection(
            self.url, source_system=self.system_id, source_component=MAV_COMP_ID_AUTOPILOT1
        )
        self._conn.mav.robust_parsing = True
        if self._signing_key is not None:
            # as ArduPilot with a key (libraries/GCS_MAVLink/GCS_Signing.cpp): signs everything
            # it sends, accepts only packets signed with the key (its USB-channel exception
            # does not apply to a network link)
            self._conn.setup_signing(self._signing_key, sign_outgoing=True)
        self._connected(mavutil)
        self._worker.start()
        return self

    def stop(self) -> None:
        self._worker.stop()
        if self._conn is not None:
            self._conn.close()

    def received_of(self, mtype: str) -> list[Received]:
        with self._lock:
            return [r for r in self.received if r.type == mtype]

    def _boot_ms(self, now: float) -> int:
        """Milliseconds since the vehicle was built (time_boot_ms fields, wrapping at 2**32)."""
        return int((now - self._t0) * 1000.0) & 0xFFFFFFFF

    # --- the loop

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = self.clock()
        last = next_t
        last_hb = -math.inf
        while not self._stop.is_set():
            self._drain()
            now = self.clock()
            if now < next_t:
                self._stop.wait(min(0.005, next_t - now))
                continue
            next_t += period
            if next_t < now:
                next_t = now + period
            self._advance(now - self._t0, now - last)
            last = now
            if self.silent:
                continue
            if not self.heartbeat_paused and now - last_hb >= HEARTBEAT_PERIOD_S:
                last_hb = now
                self._heartbeat()
                self.last_heartbeat_t = now
            self._stream(now)

    def _drain(self) -> None:
        """Everything received so far: recorded, then answered by :meth:`_on_received`."""
        conn = self._conn
        while True:
            try:
                msg = conn.recv_match(blocking=False)
            except Exception:
                return
            if msg is None:
                return
            if msg.get_type() == "BAD_DATA":
                if "signature" in str(getattr(msg, "reason", "")).lower():
                    self.rejected += 1
                continue
            rec = Received(
                t_s=self.clock(),
                type=msg.get_type(),
                src_system=msg.get_srcSystem(),
                src_component=msg.get_srcComponent(),
                fields=msg.to_dict(),
                signed=bool(msg.get_signed()),
            )
            with self._lock:
                self.received.append(rec)
                if len(self.received) > RECEIVED_MAX:
                    del self.received[:RECEIVED_DROP]
            self._on_received(msg)
