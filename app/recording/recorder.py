"""`Recorder`: persists every tick snapshot, operator command and mission event off the tick.

``record(snapshot)`` is the tick sink (``runtime.add_observer(recorder.record)``): O(1), never
blocks, never raises — it appends the immutable snapshot to a bounded deque (when the deque is
full the snapshot is dropped and counted). A writer thread drains the deque, flattens the
snapshots (:func:`app.recording.schema.tick_row`) and commits one transaction per batch at
least every ``flush_interval_s`` (0.25 s by default), so a ``kill -9`` of the process loses at
most the ticks of the last interval (WAL mode, synchronous=NORMAL: committed transactions
survive a process crash). A slow disk only makes the batches bigger. A full disk or any other
SQLite error stops the recording (the queue is discarded, later snapshots are counted as
dropped) and :meth:`Recorder.health` reports it (``ok=False``, ``error``): the loop goes on.
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import math
import sqlite3
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.jsonable import to_jsonable
from app.recording import schema
from app.runtime.api import RuntimeSnapshot
from controller.commands import CommandResult

log = logging.getLogger(__name__)

DB_FILENAME = "recordings.sqlite3"
DEFAULT_CAPACITY = 30_000  # snapshots buffered before dropping (5 min at 100 Hz)
DEFAULT_EVENT_CAPACITY = 10_000
MAX_BATCH = 20_000  # rows per transaction (a long backlog is committed in several)


def tetherctl_version() -> str:
    try:
        from importlib.metadata import version

        return version("tetherctl")
    except Exception:  # pragma: no cover - not installed
        return "unknown"


def dumps(value: Any) -> str:
    """Event payloads and configurations as stored: dataclasses tagged by ``type``."""
    return json.dumps(to_jsonable(value, tag="type"), allow_nan=False, sort_keys=True)


@dataclass(frozen=True, slots=True)
class RecorderHealth:
    """What the console shows about the recording (``ok=False``: alarm, recording stopped)."""

    ok: bool
    recording: bool  # accepting snapshots right now
    run_id: int | None
    path: str
    received: int  # snapshots accepted into the queue
    written: int  # tick rows committed
    dropped: int  # snapshots lost (queue full, or after a failure)
    queued: int  # snapshots waiting for the writer
    events_written: int
    batches: int
    max_batch: int  # largest batch committed (a slow disk makes them grow)
    last_commit_wall_s: float | None
    error: str | None


@dataclass(frozen=True, slots=True)
class _Event:
    t_s: float | None
    wall_time_s: float
    kind: str
    source: str
    payload_json: str


class Recorder:
    """One run (session) of the loop in ``data_dir/recordings.sqlite3``. See the module doc.

    ``Recorder(data_dir, plant_kind=..., loop_hz=..., config=...)`` then ``start()``; feed it
    with ``record`` every tick; ``close()`` flushes and stamps the run's end.
    """

    def __init__(
        self,
        data_dir: Path | str,
        *,
        plant_kind: str,
        loop_hz: float | None = None,
        config: Any = None,
        label: str = "",
        capacity: int = DEFAULT_CAPACITY,
        event_capacity: int = DEFAULT_EVENT_CAPACITY,
        flush_interval_s: float = 0.25,
        filename: str = DB_FILENAME,
    ) -> None:
        if plant_kind not in ("sim", "hardware"):
            raise ValueError(f"plant_kind must be 'sim' or 'hardware', got {plant_kind!r}")
        if capacity < 1 or event_capacity < 1:
            raise ValueError("capacity and event_capacity must be >= 1")
        if not math.isfinite(flush_interval_s) or not 0.0 < flush_interval_s <= 0.5:
            raise ValueError(f"flush_interval_s must be in (0, 0.5], got {flush_interval_s!r}")
        if loop_hz is not None and (not math.isfinite(loop_hz) or loop_hz <= 0.0):
            raise ValueError(f"loop_hz must be a finite number > 0, got {loop_hz!r}")
        self.data_dir = Path(data_dir)
        self.path = self.data_dir / filename
        self.plant_kind = plant_kind
        self.loop_hz = loop_hz
        self.config_json = dumps(config if config is not None else {})
        self.label = label
        self.capacity = capacity
        self.event_capacity = event_capacity
        self.flush_interval_s = flush_interval_s
        self.run_id: int | None = None
        self._q: collections.deque[RuntimeSnapshot] = collections.deque()
        self._events: collections.deque[_Event] = collections.deque()
        self._wake = threading.Event()
        self._closing = False
        self._accepting = False
        self._thread: threading.Thread | None = None
        self._last_seq = -1
        self._received = 0
        self._dropped = 0
        self._written = 0
        self._events_written = 0
        self._batches = 0
        self._max_batch = 0
        self._last_commit: float | None = None
        self._first_t_s: float | None = None
        self._last_t_s: float | None = None
        self._error: str | None = None
        # seams: called by the writer before each commit (a slow disk, a gate) and on the
        # writer's connection when it opens (e.g. PRAGMA max_page_count: a small disk)
        self.before_commit: Callable[[int], None] | None = None
        self.on_connect: Callable[[sqlite3.Connection], None] | None = None

    # -- lifecycle ----------------------------------------------------------------------------

    def start(self) -> int | None:
        """Create the database (if needed) and this run's row, start the writer thread.
        Returns the run id, or None when the database cannot be opened (see health())."""
        if self._thread is not None:
            return self.run_id
        try:
            self.data_dir.mkdir(parents=True, exist_ok=True)
            conn = schema.connect(str(self.path))
            try:
                schema.create_schema(conn)
                cur = conn.execute(
                    "INSERT INTO runs (started_wall_s, plant_kind, loop_hz, label, version, "
                    "config_json) VALUES (?, ?, ?, ?, ?, ?)",
                    (
                        time.time(),
                        self.plant_kind,
                        self.loop_hz,
                        self.label,
                        tetherctl_version(),
                        self.config_json,
                    ),
                )
                self.run_id = int(cur.lastrowid or 0)
            finally:
                conn.close()
        except (sqlite3.Error, OSError) as exc:
            self._fail(f"cannot open {self.path}: {exc}")
            return None
        self._accepting = True
        self._thread = threading.Thread(target=self._writer, name="tetherctl-recorder", daemon=True)
        self._thread.start()
        return self.run_id

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop accepting, commit what is queued, stamp the run's end. Idempotent."""
        self._accepting = False
        self._closing = True
        self._wake.set()
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)

    # -- the tick sink and the event sinks (called from the loop; never block) ----------------

    def record(self, snapshot: RuntimeSnapshot) -> None:
        """Queue one tick snapshot (O(1), non-blocking; dropped and counted when full)."""
        if not self._accepting:
            if self._error is not None:
                self._dropped += 1
            return
        seq = snapshot.seq
        if seq <= self._last_seq:  # the same snapshot twice (two sinks): keep one
            return
        self._last_seq = seq
        if len(self._q) >= self.capacity:
            self._dropped += 1
            return
        self._q.append(snapshot)
        self._received += 1

    __call__ = record

    def record_event(
        self,
        kind: str,
        payload: Any = None,
        *,
        source: str = "",
        t_s: float | None = None,
    ) -> None:
        """Queue an event (mission step, note, ...); ``payload`` is stored as JSON."""
        if not self._accepting or len(self._events) >= self.event_capacity:
            return
        try:
            text = dumps(payload if payload is not None else {})
        except (TypeError, ValueError) as exc:
            text = json.dumps({"unserialisable": repr(exc)})
        self._events.append(_Event(t_s, time.time(), kind, source, text))

    def record_command(self, result: CommandResult, *, who: str = "") -> None:
        """An operator command and the core's answer (kind 'command')."""
        cmd = result.command
        payload = {
            "command": to_jsonable(cmd, tag="type"),
            "accepted": result.accepted,
            "reason": result.reason,
        }
        self.record_event(
            "command",
            payload,
            source=who or getattr(cmd, "source", ""),
            t_s=result.t_s,
        )

    # -- health ---------------------------------------------------------------------------------

    def health(self) -> RecorderHealth:
        return RecorderHealth(
            ok=self._error is None,
            recording=self._accepting,
            run_id=self.run_id,
            path=str(self.path),
            received=self._received,
            written=self._written,
            dropped=self._dropped,
            queued=len(self._q),
            events_written=self._events_written,
            batches=self._batches,
            max_batch=self._max_batch,
            last_commit_wall_s=self._last_commit,
            error=self._error,
        )

    def flush(self, timeout_s: float = 5.0) -> bool:
        """Wait (off the loop) until everything queued so far is committed; True if it was."""
        target = self._received
        deadline = time.monotonic() + timeout_s
        self._wake.set()
        while time.monotonic() < deadline:
            if self._error is not None:
                return False
            if self._written >= target and not self._events:
                return True
            self._wake.set()
            time.sleep(0.005)
        return False

    # -- the writer thread -------------------------------------------------------------------------

    def _fail(self, message: str) -> None:
        if self._error is None:
            log.error("recording stopped: %s", message)
        self._error = message
        self._accepting = False
        dropped = len(self._q)
        self._q.clear()
        self._events.clear()
        self._dropped += dropped

    def _writer(self) -> None:
        conn: sqlite3.Connection | None = None
        try:
            conn = schema.connect(str(self.path))
            conn.execute("PRAGMA busy_timeout=5000")
            if self.on_connect is not None:
                self.on_connect(conn)
            while self._error is None:
                self._wake.wait(self.flush_interval_s)
                self._wake.clear()
                closing = self._closing
                while self._error is None and (self._q or self._events):
                    self._commit_batch(conn)
                if closing:
                    break
            if self._error is None:
                conn.execute(
                    "UPDATE runs SET ended_wall_s = ? WHERE id = ?", (time.time(), self.run_id)
                )
        except (sqlite3.Error, OSError) as exc:
            self._fail(f"{type(exc).__name__}: {exc}")
            self._note_error(conn)
        except Exception as exc:  # a bug must not take the process down either
            log.exception("recorder writer failed")
            self._fail(f"{type(exc).__name__}: {exc}")
            self._note_error(conn)
        finally:
            if conn is not None:
                with contextlib.suppress(sqlite3.Error):
                    conn.close()

    def _note_error(self, conn: sqlite3.Connection | None) -> None:
        """Best effort: store the reason in the run's row (may fail too when the disk is full)."""
        if conn is None:
            return
        try:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            conn.execute("UPDATE runs SET error = ? WHERE id = ?", (self._error, self.run_id))
        except sqlite3.Error:
            pass

    def _commit_batch(self, conn: sqlite3.Connection) -> None:
        q, ev = self._q, self._events
        run_id = self.run_id
        n = min(len(q), MAX_BATCH)
        rows = []
        pop = q.popleft
        row = schema.tick_row
        for _ in range(n):
            rows.append((run_id, *row(pop())))
        events = []
        for _ in range(min(len(ev), MAX_BATCH)):
            e = ev.popleft()
            events.append((run_id, e.t_s, e.wall_time_s, e.kind, e.source, e.payload_json))
        if self.before_commit is not None:
            self.before_commit(len(rows))
        if rows:
            first = rows[0][2]
            last = rows[-1][2]
            if self._first_t_s is None:
                self._first_t_s = first
            self._last_t_s = last
        try:
            conn.execute("BEGIN")
            if rows:
                conn.executemany(schema.INSERT_TICK, rows)
            if events:
                conn.executemany(schema.INSERT_EVENT, events)
            conn.execute(
                "UPDATE runs SET ticks = ?, dropped = ?, first_t_s = ?, last_t_s = ? WHERE id = ?",
                (
                    self._written + len(rows),
                    self._dropped,
                    self._first_t_s,
                    self._last_t_s,
                    run_id,
                ),
            )
            conn.execute("COMMIT")
        except BaseException:
            self._dropped += len(rows)  # the batch in flight is lost too
            if conn.in_transaction:
                with contextlib.suppress(sqlite3.Error):
                    conn.execute("ROLLBACK")
            raise
        self._written += len(rows)
        self._events_written += len(events)
        self._batches += 1
        self._max_batch = max(self._max_batch, len(rows))
        self._last_commit = time.time()


def recorder_for(runtime: Any, data_dir: Path | str, **kwargs: Any) -> Recorder:
    """A started Recorder for ``runtime`` (plant kind, loop rate and config taken from it)."""
    config: Any = None
    try:
        config = runtime.config()
    except Exception:
        config = None
    rec = Recorder(
        data_dir,
        plant_kind=runtime.plant_kind,
        loop_hz=getattr(runtime, "loop_hz", None),
        config=config,
        **kwargs,
    )
    rec.start()
    return rec
