"""Store queries (time ranges, delete) and exports that read back equal to the database."""

from __future__ import annotations

import io
import math
import sqlite3
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from app.recording import export
from app.recording.recorder import DB_FILENAME, Recorder
from app.recording.schema import TICK_NAMES
from app.recording.store import RunActive, RunNotFound, RunStore
from tests.recording.snapshots import snapshot


@pytest.fixture
def store(tmp_path: Path) -> RunStore:
    for n in (500, 40):
        rec = Recorder(tmp_path, plant_kind="sim", loop_hz=100.0)
        rec.start()
        for k in range(n):
            rec.record(snapshot(k))
        rec.close()
    return RunStore(tmp_path)


def _db_columns(tmp_path: Path, run_id: int, t0: float, t1: float) -> dict[str, list[object]]:
    conn = sqlite3.connect(tmp_path / DB_FILENAME)
    try:
        rows = conn.execute(
            f"SELECT {', '.join(TICK_NAMES)} FROM ticks WHERE run_id = ? AND t_s >= ? "
            "AND t_s <= ? ORDER BY seq",
            (run_id, t0, t1),
        ).fetchall()
    finally:
        conn.close()
    return {c: [r[i] for r in rows] for i, c in enumerate(TICK_NAMES)}


def _same(a: list[object], b: list[object]) -> bool:
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if isinstance(x, float) and isinstance(y, float):
            if not (x == y or (math.isnan(x) and math.isnan(y))):
                return False
        elif x != y:
            return False
    return True


def test_time_range_is_inclusive(store: RunStore) -> None:
    data = store.ticks(1, t0=1.0, t1=2.0, columns=("seq", "t_s"))
    assert data["seq"] == list(range(100, 201))  # t = k / 100, both ends inclusive
    assert store.ticks(1, t1=0.05, columns=("seq",))["seq"] == list(range(6))
    with pytest.raises(ValueError, match="t1"):
        store.ticks(1, t0=2.0, t1=1.0)
    with pytest.raises(ValueError, match="unknown columns"):
        store.ticks(1, columns=("seq", "nope"))
    with pytest.raises(RunNotFound):
        store.ticks(99)


def test_csv_round_trip_equals_database(store: RunStore, tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    n = export.write_csv(store, 1, out, t0=0.5, t1=3.0)
    assert n == 251
    back = export.read_csv(out)
    assert list(back) == list(TICK_NAMES)
    db = _db_columns(tmp_path, 1, 0.5, 3.0)
    for c in TICK_NAMES:
        assert _same(back[c], db[c]), c
    assert db["gap_m"].count(None) > 0 and back["alarms"].count("") > 0  # nulls and empties kept


def test_parquet_round_trip_equals_database(store: RunStore, tmp_path: Path) -> None:
    data = export.parquet_bytes(store, 1, t0=0.5, t1=3.0)
    table = pq.read_table(io.BytesIO(data))
    assert table.column_names == list(TICK_NAMES)
    assert str(table.schema.field("seq").type) == "int64"
    assert str(table.schema.field("gap_m").type) == "double"
    db = _db_columns(tmp_path, 1, 0.5, 3.0)
    for c in TICK_NAMES:
        assert _same(table.column(c).to_pylist(), db[c]), c
    meta = table.schema.metadata[b"tetherctl.run"]
    assert b'"plant_kind": "sim"' in meta


def test_list_get_delete(store: RunStore, tmp_path: Path) -> None:
    runs = store.list_runs()
    assert [(r.id, r.ticks) for r in runs] == [(1, 500), (2, 40)]
    assert runs[0].duration_s == pytest.approx(4.99)
    with pytest.raises(RunActive):
        store.delete_run(2, active_run_id=2)
    store.delete_run(1)
    assert [r.id for r in store.list_runs()] == [2]
    with pytest.raises(RunNotFound):
        store.get_run(1)
    with pytest.raises(RunNotFound):
        store.delete_run(1)
    conn = sqlite3.connect(tmp_path / DB_FILENAME)
    assert conn.execute("SELECT count(*) FROM ticks WHERE run_id = 1").fetchone() == (0,)
    conn.close()


def test_missing_database_lists_nothing(tmp_path: Path) -> None:
    s = RunStore(tmp_path / "empty")
    assert s.list_runs() == []
    with pytest.raises(RunNotFound):
        s.get_run(1)


def test_factory_records_through_add_observer(tmp_path: Path) -> None:
    """add_observer is part of RuntimeAPI: the factory wraps every runtime (no probing)."""
    from types import SimpleNamespace

    from app.recording.wiring import RecordedRuntime, recording_runtime_factory

    seen: list[object] = []
    observed = SimpleNamespace(
        plant_kind="sim", add_observer=seen.append, config=lambda: {"kp": 2.0}, loop_hz=50.0
    )
    wrapped = recording_runtime_factory(lambda s: observed)(SimpleNamespace(data_dir=tmp_path))
    assert isinstance(wrapped, RecordedRuntime)
    assert seen == [wrapped.recorder.record]
    wrapped.recorder.close()
    (run,) = RunStore(tmp_path).list_runs()
    assert run.config == {"kp": 2.0} and run.loop_hz == 50.0 and run.ended_wall_s is not None
