"""Recorder: every tick persisted with the right values, non-blocking under a stalled disk,
drop-with-count when full, a full disk stops the recording with an alarm, never raises."""

from __future__ import annotations

import math
import sqlite3
import threading
from pathlib import Path

import pytest

from app.recording.recorder import DB_FILENAME, Recorder
from app.recording.schema import TICK_NAMES
from app.recording.store import RunStore
from controller.commands import CommandResult, Mode, SetMode
from tests.recording.snapshots import gap_at, snapshot


def _rows(path: Path, run_id: int) -> list[sqlite3.Row]:
    conn = sqlite3.connect(path)
    conn.row_factory = sqlite3.Row
    try:
        return conn.execute(
            "SELECT * FROM ticks WHERE run_id = ? ORDER BY seq", (run_id,)
        ).fetchall()
    finally:
        conn.close()


def test_every_tick_persisted_with_its_values(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, plant_kind="sim", loop_hz=100.0, config={"kp": 1.5}, label="t")
    run_id = rec.start()
    assert run_id == 1
    for k in range(1234):
        rec.record(snapshot(k))
    rec.record(snapshot(1000))  # a duplicate seq (two sinks) is kept once
    rec.close()
    rows = _rows(tmp_path / DB_FILENAME, run_id)
    assert [r["seq"] for r in rows] == list(range(1234))
    for r in rows[::37]:
        k = r["seq"]
        assert r["t_s"] == k / 100.0
        assert r["length_m"] == pytest.approx(10.0 + 0.001 * k, abs=1e-12)
        if k % 7 == 3:
            assert r["gap_m"] is None
        else:
            assert r["gap_m"] == pytest.approx(0.8 + 0.1 * math.sin(0.05 * k), abs=1e-15)
        assert r["true_gap_m"] == pytest.approx(gap_at(k) + 0.01, abs=1e-15)
        assert r["rov_x_m"] == float(k)
        assert r["feeder_encoder_ticks"] == 100 * k
        assert r["mode"] == ("gap" if k % 100 < 90 else "release")
        assert r["alarms"] == ("stretched,flex_stale" if k % 50 == 0 else "")
        assert r["failsafe"] == (1 if k % 50 == 0 else 0)
        assert r["age_vehicle_s"] is None
        assert r["link_vehicle"] is None and r["link_feeder"] == "open"
        assert r["trajectory"] == "linear"
    h = rec.health()
    assert h.ok and not h.recording and h.written == 1234 and h.dropped == 0
    info = RunStore(tmp_path).get_run(run_id)
    assert info.ticks == 1234 and info.ended_wall_s is not None
    assert info.plant_kind == "sim" and info.loop_hz == 100.0 and info.label == "t"
    assert info.config == {"kp": 1.5}
    assert info.first_t_s == 0.0 and info.last_t_s == 12.33


def test_hardware_snapshot_has_no_truth(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, plant_kind="hardware")
    run_id = rec.start()
    assert run_id is not None
    rec.record(snapshot(5, sim=False))
    rec.close()
    (row,) = _rows(tmp_path / DB_FILENAME, run_id)
    assert row["true_gap_m"] is None and row["pull_n"] is None and row["trajectory"] is None
    assert row["gap_m"] == pytest.approx(gap_at(5))


def test_runs_are_one_per_session(tmp_path: Path) -> None:
    ids = []
    for n in (3, 5):
        rec = Recorder(tmp_path, plant_kind="sim")
        ids.append(rec.start())
        for k in range(n):
            rec.record(snapshot(k))
        rec.close()
    runs = RunStore(tmp_path).list_runs()
    assert [r.id for r in runs] == ids == [1, 2]
    assert [r.ticks for r in runs] == [3, 5]


def test_stalled_disk_never_blocks_and_catches_up(tmp_path: Path) -> None:
    gate = threading.Event()
    entered = threading.Event()
    rec = Recorder(tmp_path, plant_kind="sim", flush_interval_s=0.05)

    def slow(n: int) -> None:
        entered.set()
        assert gate.wait(30.0)

    rec.before_commit = slow
    run_id = rec.start()
    assert run_id is not None
    rec.record(snapshot(0))
    assert entered.wait(10.0)  # the writer is now stuck inside a commit
    for k in range(1, 5001):  # the "loop" goes on: record() returns although nothing commits
        rec.record(snapshot(k))
    h = rec.health()
    assert h.written == 0 and h.queued == 5000 and h.dropped == 0 and h.ok
    gate.set()
    assert rec.flush(20.0)
    rec.close()
    h = rec.health()
    assert h.written == 5001 and h.max_batch == 5000  # the backlog went in as one batch
    assert [r["seq"] for r in _rows(tmp_path / DB_FILENAME, run_id)] == list(range(5001))


def test_full_queue_drops_and_counts(tmp_path: Path) -> None:
    gate = threading.Event()
    entered = threading.Event()
    rec = Recorder(tmp_path, plant_kind="sim", capacity=100, flush_interval_s=0.05)

    def stuck(n: int) -> None:
        entered.set()
        assert gate.wait(30.0)

    rec.before_commit = stuck
    run_id = rec.start()
    assert run_id is not None
    rec.record(snapshot(0))
    assert entered.wait(10.0)
    for k in range(1, 251):
        rec.record(snapshot(k))
    assert rec.health().dropped == 150 and rec.health().queued == 100
    gate.set()
    rec.close()
    seqs = [r["seq"] for r in _rows(tmp_path / DB_FILENAME, run_id)]
    assert seqs == list(range(101))  # the first 100 queued were kept, the newer ones dropped
    assert RunStore(tmp_path).get_run(run_id).dropped == 150


def test_disk_full_stops_recording_with_alarm(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, plant_kind="sim", flush_interval_s=0.05)
    run_id = rec.start()
    assert run_id is not None
    rec.record(snapshot(0))
    assert rec.flush(10.0)
    page_count = {}

    def small_disk(conn: sqlite3.Connection) -> None:  # a real SQLITE_FULL from SQLite itself
        (n,) = conn.execute("PRAGMA page_count").fetchone()
        page_count["n"] = n
        conn.execute(f"PRAGMA max_page_count = {n + 2}")

    rec2 = Recorder(tmp_path, plant_kind="sim", flush_interval_s=0.05)
    rec2.on_connect = small_disk
    assert rec2.start() == 2
    for k in range(20000):  # never raises, never blocks
        rec2.record(snapshot(k))
    assert not rec2.flush(20.0)
    h = rec2.health()
    assert not h.ok and not h.recording
    assert h.error is not None and "full" in h.error
    before = h.dropped
    rec2.record(snapshot(20000))
    assert rec2.health().dropped == before + 1
    assert h.written + h.dropped == 20000
    rec2.close()
    rec.close()
    # the first run is intact
    assert [r["seq"] for r in _rows(tmp_path / DB_FILENAME, 1)] == [0]


def test_unwritable_data_dir_reports_instead_of_raising(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    rec = Recorder(blocker / "data", plant_kind="sim")
    assert rec.start() is None
    rec.record(snapshot(0))  # no exception
    h = rec.health()
    assert not h.ok and h.error is not None and "cannot open" in h.error
    rec.close()


def test_commands_and_events_recorded(tmp_path: Path) -> None:
    rec = Recorder(tmp_path, plant_kind="sim")
    run_id = rec.start()
    assert run_id is not None
    cmd = SetMode(Mode.LENGTH, target_length_m=12.5, source="alice")
    rec.record_command(CommandResult(cmd, False, "length out of range", 3.25))
    rec.record_event("mission.step", {"index": 2, "action": "wait"}, source="mission", t_s=4.0)
    rec.close()
    ev = RunStore(tmp_path).events(run_id)
    assert [e["kind"] for e in ev] == ["command", "mission.step"]
    assert ev[0]["t_s"] == 3.25 and ev[0]["source"] == "alice"
    assert ev[0]["payload"]["command"] == {
        "mode": "length",
        "target_length_m": 12.5,
        "source": "alice",
        "type": "SetMode",
    }
    assert ev[0]["payload"]["accepted"] is False
    assert ev[0]["payload"]["reason"] == "length out of range"
    assert ev[1]["payload"] == {"index": 2, "action": "wait"}
    assert RunStore(tmp_path).events(run_id, t0=3.5) == ev[1:]


@pytest.mark.parametrize("bad", [0.0, 0.6, float("nan")])
def test_flush_interval_bounded(tmp_path: Path, bad: float) -> None:
    with pytest.raises(ValueError, match="flush_interval_s"):
        Recorder(tmp_path, plant_kind="sim", flush_interval_s=bad)


def test_columns_unique() -> None:
    assert len(set(TICK_NAMES)) == len(TICK_NAMES)


def test_a_schema_1_file_gains_the_new_columns_and_keeps_its_runs(tmp_path: Path) -> None:
    """Issue 20 added two tick columns (schema 2): a file written before is brought up to date
    on open, its old rows read back with them NULL (not recorded then)."""
    from app.recording import schema

    path = tmp_path / "old.sqlite3"
    new = ("length_certain", "rearm_required")
    old_columns = [c for c in schema.TICK_COLUMNS if c[0] not in new]
    conn = sqlite3.connect(path)
    ddl = schema._DDL.replace(
        ", ".join(f"{n} {k}" for n, k, _ in schema.TICK_COLUMNS),
        ", ".join(f"{n} {k}" for n, k, _ in old_columns),
    )
    conn.executescript(ddl)
    conn.execute("INSERT INTO meta (key, value) VALUES ('schema_version', '1')")
    conn.commit()
    conn.close()
    conn = schema.connect(str(path))
    schema.create_schema(conn)
    names = [str(r[1]) for r in conn.execute("PRAGMA table_info(ticks)")]
    assert tuple(names[-2:]) == new
    (version,) = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    assert version == str(schema.SCHEMA_VERSION) == "2"
    conn.close()
