"""The recordings database layout (SQLite) and the flattening of a tick snapshot into one row.

One file ``recordings.sqlite3`` in the data directory holds every run: ``runs`` (one row per
session of the loop), ``ticks`` (one row per published :class:`RuntimeSnapshot`, keyed by run
and the snapshot's ``seq``) and ``events`` (operator commands with the core's answer, mission
events, recorder notes). Values are SI units named as in the core (``gap_m``, ...); NULL means
"unknown" (no flex sample yet, hardware rig without a simulated truth, ...).
"""

from __future__ import annotations

import math
import sqlite3
from typing import Any

from app.runtime.api import RuntimeSnapshot

SCHEMA_VERSION = 2  # 2: length_certain, rearm_required (issue 20); 1's files gain them on open

# (column, SQLite type, description) of the ticks table, in row order (after run_id).
TICK_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("seq", "INTEGER", "snapshot sequence number (monotonic within a run)"),
    ("t_s", "REAL", "runtime clock: sim time, or time.monotonic on hardware"),
    ("wall_time_s", "REAL", "Unix time of the tick"),
    ("mode", "TEXT", "feeder mode (controller.commands.Mode)"),
    ("previous_mode", "TEXT", "mode RELEASE returns to"),
    ("failsafe", "INTEGER", "1: an input is stale, feeder held"),
    ("gap_m", "REAL", "measured buoy gap from the flex chain (Section 4.1)"),
    ("target_gap_m", "REAL", "gap target (steady-state model, Section 2)"),
    ("length_m", "REAL", "deployed length from the encoder"),
    ("target_length_m", "REAL", "length target (LENGTH mode)"),
    ("line_speed_m_s", "REAL", "measured line speed, payout positive"),
    ("target_line_speed_m_s", "REAL", "commanded line speed (Figure 14 outer loop)"),
    ("pwm_command", "REAL", "PWM duty sent to the feeder, [-1, 1]"),
    ("rov_speed_m_s", "REAL", "ROV forward speed used by the controller"),
    ("rov_speed_source", "TEXT", "where rov_speed_m_s came from"),
    ("depth_m", "REAL", "ROV depth, positive down"),
    ("flex_counts", "INTEGER", "raw flex ADC counts"),
    ("flex_signal", "REAL", "centred, filtered flex signal"),
    ("release_remaining_m", "REAL", "cable still to pay out in RELEASE"),
    ("age_flex_s", "REAL", "age of the newest flex sample"),
    ("age_feeder_s", "REAL", "age of the newest feeder sample"),
    ("age_vehicle_s", "REAL", "age of the newest vehicle sample"),
    ("alarms", "TEXT", "active alarm codes, comma separated ('' when none)"),
    ("feeder_encoder_ticks", "INTEGER", "feeder board encoder count"),
    ("feeder_wheel_speed_rad_s", "REAL", "feeder wheel speed from the board"),
    ("feeder_pwm_applied", "REAL", "duty the board applied"),
    ("feeder_current_a", "REAL", "motor current"),
    ("feeder_voltage_v", "REAL", "supply voltage"),
    ("feeder_faults", "INTEGER", "board fault bits (FeederFault)"),
    ("feeder_brake", "INTEGER", "1: brake engaged"),
    ("vehicle_speed_m_s", "REAL", "vehicle telemetry forward speed"),
    ("vehicle_depth_m", "REAL", "vehicle telemetry depth"),
    ("vehicle_yaw_rad", "REAL", "vehicle telemetry yaw"),
    ("vehicle_surge_thrust", "REAL", "forward thrust command when known"),
    ("vehicle_speed_command_m_s", "REAL", "forward speed command when known"),
    ("link_feeder", "TEXT", "feeder link state"),
    ("link_flex", "TEXT", "flex link state"),
    ("link_vehicle", "TEXT", "vehicle link state"),
    ("loop_overruns", "INTEGER", "periods skipped so far"),
    ("loop_jitter_p99_ms", "REAL", "period jitter p99 over the loop's window"),
    ("loop_compute_p99_ms", "REAL", "tick compute p99 over the loop's window"),
    ("loop_tick_errors", "INTEGER", "ticks that raised so far"),
    ("true_gap_m", "REAL", "sim only: true buoy gap"),
    ("pull_n", "REAL", "sim only: tether pull on the ROV"),
    ("feeder_tension_n", "REAL", "sim only: tension at the feeder"),
    ("true_length_m", "REAL", "sim only: true deployed length"),
    ("rov_x_m", "REAL", "sim only: ROV position x"),
    ("rov_y_m", "REAL", "sim only: ROV position y"),
    ("rov_z_m", "REAL", "sim only: ROV position z"),
    ("rov_yaw_rad", "REAL", "sim only: ROV yaw"),
    ("trajectory", "TEXT", "sim only: running paper trajectory"),
    ("trajectory_t_s", "REAL", "sim only: time into the trajectory"),
    ("length_certain", "INTEGER", "1: the deployed length is proven (issue 20)"),
    ("rearm_required", "INTEGER", "1: a hardware fault is latched until a mode is selected"),
)
TICK_NAMES: tuple[str, ...] = tuple(c[0] for c in TICK_COLUMNS)
NCOL = len(TICK_COLUMNS)

EVENT_COLUMNS: tuple[str, ...] = ("id", "t_s", "wall_time_s", "kind", "source", "payload_json")

_DDL = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started_wall_s REAL NOT NULL,
    ended_wall_s REAL,
    plant_kind TEXT NOT NULL,
    loop_hz REAL,
    label TEXT NOT NULL DEFAULT '',
    version TEXT NOT NULL,
    config_json TEXT NOT NULL,
    ticks INTEGER NOT NULL DEFAULT 0,
    dropped INTEGER NOT NULL DEFAULT 0,
    first_t_s REAL,
    last_t_s REAL,
    error TEXT
);
CREATE TABLE IF NOT EXISTS ticks (
    run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    {", ".join(f"{name} {kind}" for name, kind, _ in TICK_COLUMNS)},
    PRIMARY KEY (run_id, seq)
) WITHOUT ROWID;
CREATE INDEX IF NOT EXISTS ticks_time ON ticks (run_id, t_s);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    t_s REAL,
    wall_time_s REAL NOT NULL,
    kind TEXT NOT NULL,
    source TEXT NOT NULL DEFAULT '',
    payload_json TEXT NOT NULL DEFAULT '{{}}'
);
CREATE INDEX IF NOT EXISTS events_run ON events (run_id, t_s);
"""

INSERT_TICK = (
    f"INSERT OR IGNORE INTO ticks (run_id, {', '.join(TICK_NAMES)}) "
    f"VALUES (?, {', '.join('?' * NCOL)})"
)
INSERT_EVENT = (
    "INSERT INTO events (run_id, t_s, wall_time_s, kind, source, payload_json) "
    "VALUES (?, ?, ?, ?, ?, ?)"
)


def connect(path: str, *, readonly: bool = False) -> sqlite3.Connection:
    """A connection in WAL mode, synchronous=NORMAL (a crash of the process loses nothing
    committed; a power cut at most the last transactions), foreign keys on."""
    if readonly:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5.0)
    else:
        conn = sqlite3.connect(path, timeout=5.0, isolation_level=None)
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA synchronous=NORMAL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


def create_schema(conn: sqlite3.Connection) -> None:
    """The tables, or an older file brought up to date: the tick columns it lacks are added
    (NULL in its old rows: not recorded then)."""
    conn.executescript(_DDL)
    have = {str(row[1]) for row in conn.execute("PRAGMA table_info(ticks)")}
    for name, kind, _ in TICK_COLUMNS:
        if name not in have:  # names and types are this module's constants
            conn.execute(f"ALTER TABLE ticks ADD COLUMN {name} {kind}")
    conn.execute(
        "INSERT INTO meta (key, value) VALUES ('schema_version', ?) "
        "ON CONFLICT(key) DO UPDATE SET value = excluded.value",
        (str(SCHEMA_VERSION),),
    )


def _f(value: Any) -> float | None:
    """A finite float or None (NaN/inf are stored as NULL: 'unknown')."""
    if value is None:
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def tick_row(snap: RuntimeSnapshot) -> tuple[Any, ...]:
    """The ticks-table row of one snapshot (without run_id), in :data:`TICK_NAMES` order."""
    s = snap.status
    ages = s.ages
    fb = snap.feeder
    vt = snap.vehicle
    loop = snap.loop
    links = snap.links
    lf, lx, lv = links.get("feeder"), links.get("flex"), links.get("vehicle")
    p = snap.plant
    sim = snap.sim
    if p is not None:
        rov = getattr(p, "rov_position_m", None)
        truth: tuple[Any, ...] = (
            _f(getattr(p, "true_gap_m", None)),
            _f(getattr(p, "pull_n", None)),
            _f(getattr(p, "feeder_tension_n", None)),
            _f(getattr(p, "deployed_length_m", None)),
            _f(rov[0]) if rov is not None else None,
            _f(rov[1]) if rov is not None else None,
            _f(rov[2]) if rov is not None else None,
            _f(getattr(p, "rov_yaw_rad", None)),
        )
    else:
        truth = (None,) * 8
    return (
        snap.seq,
        snap.t_s,
        snap.wall_time_s,
        s.mode.value,
        s.previous_mode.value if s.previous_mode is not None else None,
        int(s.failsafe),
        _f(s.gap_m),
        _f(s.target_gap_m),
        _f(s.length_m),
        _f(s.target_length_m),
        _f(s.line_speed_m_s),
        _f(s.target_line_speed_m_s),
        _f(s.pwm_command),
        _f(s.rov_speed_m_s),
        s.rov_speed_source.value,
        _f(s.depth_m),
        s.flex_counts,
        _f(s.flex_signal),
        _f(s.release_remaining_m),
        _f(ages.flex_s),
        _f(ages.feeder_s),
        _f(ages.vehicle_s),
        ",".join(a.code.value for a in s.alarms),
        fb.encoder_ticks if fb is not None else None,
        _f(fb.wheel_speed_rad_s) if fb is not None else None,
        _f(fb.pwm_applied) if fb is not None else None,
        _f(fb.motor_current_a) if fb is not None else None,
        _f(fb.supply_voltage_v) if fb is not None else None,
        int(fb.faults) if fb is not None else None,
        int(fb.brake_engaged) if fb is not None else None,
        _f(vt.speed_m_s) if vt is not None else None,
        _f(vt.depth_m) if vt is not None else None,
        _f(vt.yaw_rad) if vt is not None else None,
        _f(vt.surge_thrust) if vt is not None else None,
        _f(vt.speed_command_m_s) if vt is not None else None,
        lf.state.value if lf is not None else None,
        lx.state.value if lx is not None else None,
        lv.state.value if lv is not None else None,
        loop.overruns,
        _f(loop.period_jitter_p99_ms),
        _f(loop.tick_compute_p99_ms),
        loop.tick_errors,
        *truth,
        sim.trajectory if sim is not None else None,
        _f(sim.trajectory_t_s) if sim is not None else None,
        int(s.length_certain),
        int(s.rearm_required),
    )
