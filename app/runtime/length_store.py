"""The deployed length across host restarts (issue 20; docs/control.md "A length that survives
restarts"). :class:`LengthStore` keeps the core's length estimate in a small JSON file of the
data directory: atomically, at most once a second while it changes, and at every stop. At the
next start :meth:`LengthStore.carried` gives the length the core starts from, marked
uncertain with what was carried over from when; a missing or unreadable file gives the rig's
initial length, uncertain too. Never on the loop's path: the tick only hands the newest value
over (the writer thread writes it).
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

from app.fileio import atomic_write_text
from app.runtime.api import RuntimeSnapshot
from controller.length import CarriedLength

log = logging.getLogger(__name__)

FILE_NAME = "deployed-length.json"
VERSION = 1


def _number(x: object) -> float | None:
    """A finite number from JSON, else None (true/false are not numbers)."""
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        return None
    return float(x)


def _when(wall_s: float) -> str:
    return datetime.fromtimestamp(wall_s, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


class LengthStore:
    """The length file and its writer thread (started by :meth:`start`)."""

    def __init__(
        self,
        path: Path,
        *,
        wall_clock: Callable[[], float] = time.time,
        min_interval_s: float = 1.0,
    ) -> None:
        self.path = path
        self.wall_clock = wall_clock
        self.min_interval_s = min_interval_s
        self.writes = 0
        self.errors = 0
        self._wake = threading.Condition()
        self._pending: dict[str, object] | None = None
        self._last: tuple[float, bool] | None = None  # what was handed over last
        self._stop = False
        self._thread: threading.Thread | None = None

    # --- at start

    def carried(self, initial_length_m: float, tether_length_m: float) -> CarriedLength:
        """The length to start from: the last run's, or the rig's initial length; doubted."""
        saved = self._read(tether_length_m)
        if saved is None:
            return CarriedLength(
                initial_length_m,
                f"no length was saved by an earlier run: the rig file's initial_length_m "
                f"{initial_length_m:.2f} m is assumed",
            )
        length, wall_s, doubt = saved
        ago = max(self.wall_clock() - wall_s, 0.0)
        before = (
            "" if doubt is None else "; it was already unproven" + (f" ({doubt})" * bool(doubt))
        )
        return CarriedLength(
            length,
            f"the host restarted: {length:.2f} m carried over from the last run (saved "
            f"{_when(wall_s)}, {ago:.0f} s before this start){before}",
        )

    def _read(self, tether_length_m: float) -> tuple[float, float, str | None] | None:
        """(length, saved wall time, why it was unproven or None when it was proven)."""
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            log.warning("%s unreadable (%s): the rig's initial length is assumed", self.path, exc)
            return None
        if not isinstance(data, dict) or data.get("version") != VERSION:
            log.warning("%s is not a length file of this version: ignored", self.path)
            return None
        length, wall_s = _number(data.get("length_m")), _number(data.get("saved_wall_s"))
        doubt, certain = data.get("doubt", ""), data.get("certain", False)
        if length is None or wall_s is None or not isinstance(doubt, str):
            log.warning("%s holds no valid length: the rig's initial length is assumed", self.path)
            return None
        if not 0.0 <= length <= tether_length_m:
            log.warning("%s: %.2f m is beyond the tether on the feeder: ignored", self.path, length)
            return None
        return length, wall_s, None if certain is True else doubt[:500]

    # --- while running

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="length-store", daemon=True)
        self._thread.start()

    def observe(self, snap: RuntimeSnapshot) -> None:
        """A runtime observer (in the loop's thread, every tick): hand a changed length over.
        Must not block."""
        s = snap.status
        now = (round(s.length_m, 3), s.length_certain)
        if now == self._last or not math.isfinite(s.length_m):
            return
        self._last = now
        doubt = next((a.message for a in s.alarms if a.code == "length_uncertain"), "")
        record: dict[str, object] = {
            "version": VERSION,
            "length_m": s.length_m,
            "certain": s.length_certain,
            "doubt": doubt,
        }
        with self._wake:
            self._pending = record
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while self._pending is None and not self._stop:
                    self._wake.wait()
                if self._pending is None:
                    return
                record, self._pending = self._pending, None
            self._write(record)
            with self._wake:
                if self._stop:
                    continue
                self._wake.wait(self.min_interval_s)  # at most once a second

    def _write(self, record: dict[str, object]) -> None:
        record = {**record, "saved_wall_s": self.wall_clock()}
        try:
            atomic_write_text(self.path, json.dumps(record, allow_nan=False) + "\n")
            self.writes += 1
        except (OSError, ValueError) as exc:
            self.errors += 1
            log.error("the deployed length could not be saved to %s: %s", self.path, exc)

    def close(self, last: RuntimeSnapshot | None = None) -> None:
        """At every stop: the newest length written now, the writer stopped."""
        if last is not None:
            self._last = None
            self.observe(last)
        with self._wake:
            self._stop = True
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with self._wake:
            record, self._pending = self._pending, None
        if record is not None:
            self._write(record)
