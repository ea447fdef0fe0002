"""A recorded run played back as dashboard frames: the replay's logic (the websocket route is
app/api/routes/replay.py, ``/api/v1/ws/replay/{run_id}``).

Read-only and per connection (one browser tab): the recorded ticks of the run are sent as
frames in the shape of the telemetry websocket (``app.api.ws``: ``{"type": "frame", "seq",
"ts", "state": StateOut, "lease": null}``), built from the store's tick rows; ``StateOut``
fields that the recording does not hold are ``null`` (alarm severities and messages, link
details, loop percentiles other than p99, the simulation's ROV command and current). Every
message carries ``"replay": true``, ``run_id``, the run's ``t`` range (``run_t0_s``,
``run_t1_s``), the replay position ``position_s`` (run time ``t_s``), ``speed``, ``playing``
and ``clock_s`` (the server's monotonic clock when the frame was built).

Pacing: while playing, the position advances by ``speed`` run seconds per wall second; at
``ws_rate_hz`` the newest recorded tick at or before the position is sent (ticks in between
are skipped at high speed, a tick is sent once at low speed). Client messages (JSON text):
``{"op": "play"}``, ``{"op": "pause"}``, ``{"op": "seek", "t_s": T}`` (T in the run's range),
``{"op": "speed", "factor": F}`` (0.25 <= F <= 8). A bad message is answered with
``{"type": "error", "replay": true, "detail": ...}``; the stream goes on. Tokens as for the
telemetry websocket (``?token=`` or bearer; the viewer role suffices). Close codes: 4401 bad
or missing token, 4404 no such run or a run without ticks, 1001 the console is stopping.
Nothing here touches the runtime or the control lease: a replay cannot command the feeder.
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from typing import Any

from app.recording import schema
from app.recording.store import RunInfo, RunStore

CLOSE_NOT_FOUND = 4404
MIN_SPEED = 0.25
MAX_SPEED = 8.0
MAX_MESSAGE_CHARS = 1000
KEEPALIVE_S = 1.0  # an unchanged frame at least this often (paused, ended)

_COL = {name: i for i, name in enumerate(schema.TICK_NAMES)}


def _num(row: tuple[Any, ...], name: str) -> float | None:
    v = row[_COL[name]]
    if v is None:
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def _int(row: tuple[Any, ...], name: str) -> int | None:
    v = row[_COL[name]]
    return None if v is None else int(v)


def state_from_row(row: tuple[Any, ...], run: RunInfo) -> dict[str, Any]:
    """The ``StateOut`` fields (as app.api.schemas.state_dict) of one recorded tick row (in
    :data:`app.recording.schema.TICK_NAMES` order); what the row does not hold is None."""
    c = _COL
    alarms = [a for a in str(row[c["alarms"]] or "").split(",") if a]
    links = {
        name: {
            "state": row[c[f"link_{name}"]],
            "detail": None,
            "frames_ok": None,
            "frames_bad": None,
            "reconnects": None,
        }
        for name in ("feeder", "flex", "vehicle")
        if row[c[f"link_{name}"]] is not None
    }
    sim = None
    if run.plant_kind == "sim":
        sim = {
            "trajectory": row[c["trajectory"]],
            "trajectory_t_s": _num(row, "trajectory_t_s"),
            "trajectory_duration_s": None,
            "rov_command": None,
            "current_m_s": [None, None, None],
        }
    return {
        "seq": int(row[c["seq"]]),
        "t_s": _num(row, "t_s") or 0.0,
        "wall_time_s": _num(row, "wall_time_s") or 0.0,
        "plant_kind": run.plant_kind,
        "mode": row[c["mode"]],
        "previous_mode": row[c["previous_mode"]],
        "failsafe": bool(row[c["failsafe"]]),
        "gap_m": _num(row, "gap_m"),
        "target_gap_m": _num(row, "target_gap_m"),
        "length_m": _num(row, "length_m"),
        "target_length_m": _num(row, "target_length_m"),
        "feeder_speed_m_s": _num(row, "line_speed_m_s"),
        "target_line_speed_m_s": _num(row, "target_line_speed_m_s"),
        "pwm_command": _num(row, "pwm_command"),
        "rov_speed_m_s": _num(row, "rov_speed_m_s"),
        "rov_speed_source": row[c["rov_speed_source"]],
        "depth_m": _num(row, "depth_m"),
        "flex_counts": _int(row, "flex_counts"),
        "flex_signal": _num(row, "flex_signal"),
        "release_remaining_m": _num(row, "release_remaining_m"),
        # schema 2 (issue 20); a schema-1 row: proven unless the alarm said otherwise
        "length_certain": bool(
            row[c["length_certain"]]
            if row[c["length_certain"]] is not None
            else "length_uncertain" not in alarms
        ),
        "rearm_required": bool(row[c["rearm_required"]] or 0),
        "feeder_state": "unknown",  # not recorded
        "usv_state": "none",  # not recorded (schema 1)
        "usv_offset_m": None,
        "plan": None,
        "ages": {
            "flex_s": _num(row, "age_flex_s"),
            "feeder_s": _num(row, "age_feeder_s"),
            "vehicle_s": _num(row, "age_vehicle_s"),
        },
        "alarms": [
            {
                "code": a,
                "severity": None,
                "message": None,
                "since_t_s": None,
                "acknowledged_by": None,
            }
            for a in alarms
        ],
        "loop": {
            "loop_hz": run.loop_hz or 0.0,
            "ticks": None,
            "overruns": _int(row, "loop_overruns"),
            "period_jitter_p50_ms": None,
            "period_jitter_p99_ms": _num(row, "loop_jitter_p99_ms"),
            "period_jitter_max_ms": None,
            "tick_compute_p50_ms": None,
            "tick_compute_p99_ms": _num(row, "loop_compute_p99_ms"),
            "tick_compute_max_ms": None,
        },
        "links": links,
        "sim": sim,
    }


class BadMessageError(ValueError):
    """A client message that is not a valid replay operation (answered with an error frame)."""


@dataclass(frozen=True, slots=True)
class Op:
    op: str
    value: float | None = None


def parse_op(text: str, t0_s: float, t1_s: float) -> Op:
    """Validate one client message: play, pause, seek (t_s in [t0_s, t1_s]) or speed
    (factor in [0.25, 8]); ``{"type": "ping"}`` is answered with a pong."""
    if len(text) > MAX_MESSAGE_CHARS:
        raise BadMessageError(f"message longer than {MAX_MESSAGE_CHARS} characters")
    try:
        msg = json.loads(text)
    except ValueError:
        raise BadMessageError("not JSON") from None
    if not isinstance(msg, dict):
        raise BadMessageError("expected a JSON object with an 'op'")
    if msg.get("type") == "ping" and "op" not in msg:
        return Op("ping")
    op = msg.get("op")
    if op in ("play", "pause"):
        extra = set(msg) - {"op"}
        if extra:
            raise BadMessageError(f"{op}: unexpected field(s) {', '.join(sorted(map(str, extra)))}")
        return Op(str(op))
    if op == "seek":
        return Op("seek", _number(msg, "seek", "t_s", t0_s, t1_s))
    if op == "speed":
        return Op("speed", _number(msg, "speed", "factor", MIN_SPEED, MAX_SPEED))
    raise BadMessageError(f"op: expected play, pause, seek or speed, got {op!r}"[:200])


def _number(msg: dict[str, Any], op: str, key: str, lo: float, hi: float) -> float:
    extra = set(msg) - {"op", key}
    if extra:
        raise BadMessageError(f"{op}: unexpected field(s) {', '.join(sorted(map(str, extra)))}")
    v = msg.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise BadMessageError(f"{op}.{key}: a number is required")
    f = float(v)
    if not math.isfinite(f):
        raise BadMessageError(f"{op}.{key}: must be finite")
    if not lo <= f <= hi:
        raise BadMessageError(f"{op}.{key}: must be in [{lo:g}, {hi:g}], got {f:g}")
    return f


class ReplayCursor:
    """The run's tick index (seq and t_s, in seq order) and the replay position on it.

    The position is run time; ``advance(clock_s)`` moves it by ``speed`` per clock second
    while playing and stops (``ended``) at the run's last tick."""

    def __init__(self, seqs: list[int], times_s: list[float], clock_s: float) -> None:
        if not seqs or len(seqs) != len(times_s):
            raise ValueError("a replay needs at least one tick")
        self.seqs = seqs
        self.times_s = times_s
        self.t0_s = times_s[0]
        self.t1_s = times_s[-1]
        self.position_s = self.t0_s
        self.speed = 1.0
        self.playing = True
        self._clock_s = clock_s

    @property
    def ended(self) -> bool:
        return self.position_s >= self.t1_s

    def advance(self, clock_s: float) -> None:
        if self.playing:
            step_s = self.speed * (clock_s - self._clock_s)
            self.position_s = min(self.t1_s, self.position_s + step_s)
            if self.ended:
                self.playing = False
        self._clock_s = clock_s

    def index(self) -> int:
        """Index of the newest tick at or before the position."""
        return max(0, bisect.bisect_right(self.times_s, self.position_s) - 1)

    def apply(self, op: Op, clock_s: float) -> None:
        self.advance(clock_s)
        if op.op == "play":
            if self.ended:
                self.position_s = self.t0_s  # play at the end starts again
            self.playing = True
        elif op.op == "pause":
            self.playing = False
        elif op.op == "seek" and op.value is not None:
            self.position_s = min(self.t1_s, max(self.t0_s, op.value))
        elif op.op == "speed" and op.value is not None:
            self.speed = op.value


def load_index(store: RunStore, run_id: int) -> tuple[RunInfo, list[int], list[float]]:
    """The run and its ticks' seq and t_s (a monotonic time axis; RunNotFound)."""
    run = store.get_run(run_id)
    seqs: list[int] = []
    times: list[float] = []
    for seq, t_s in store.iter_ticks(run_id, columns=("seq", "t_s")):
        if t_s is None or not math.isfinite(t_s) or (times and t_s < times[-1]):
            continue  # a replay needs a monotonic time axis
        seqs.append(int(seq))
        times.append(float(t_s))
    return run, seqs, times


def fetch_row(store: RunStore, run_id: int, seq: int) -> tuple[Any, ...] | None:
    """One tick row of the run (None: deleted meanwhile)."""
    conn = schema.connect(str(store.path))  # as RunStore: WAL, readers never block
    try:
        conn.execute("PRAGMA busy_timeout=5000")
        row: tuple[Any, ...] | None = conn.execute(
            f"SELECT {', '.join(schema.TICK_NAMES)} FROM ticks WHERE run_id = ? AND seq = ?",
            (run_id, seq),
        ).fetchone()
        return row
    finally:
        conn.close()
