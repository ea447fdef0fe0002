"""REST: missions (validation 422 naming step and field, roles, lease, one at a time, cancel
to hold) and recordings (list, export, delete rules) through the real console app."""

from __future__ import annotations

import io
from pathlib import Path

import pyarrow.parquet as pq
from fastapi.testclient import TestClient

from app.recording import export
from app.recording.store import RunStore
from tests.missions.console_app import OP, OP_B, VW, make_app, poll

WAIT = {"name": "wait", "steps": [{"action": "set_mode", "mode": "length",
        "target_length_m": 10.0}, {"action": "wait", "duration_s": 60}]}  # fmt: skip


def test_missions_over_rest(tmp_path: Path) -> None:
    with TestClient(make_app(tmp_path)) as c:
        schema = c.get("/api/v1/missions/schema", headers=VW)
        assert schema.status_code == 200 and schema.json()["title"] == "tetherctl mission"
        bad = {"name": "x", "steps": [{"action": "hold"},
               {"action": "wait", "until": {"signal": "gap_m", "above": 1}}]}  # fmt: skip
        r = c.post("/api/v1/missions", json=bad, headers=OP)
        assert r.status_code == 422
        assert r.json()["detail"] == ["steps[1] (wait).timeout_s: required with until"]
        assert c.post("/api/v1/missions", json=WAIT, headers=VW).status_code == 403
        assert c.post("/api/v1/lease", json={"force": False}, headers=OP_B).status_code == 200
        r = c.post("/api/v1/missions", json=WAIT, headers=OP)
        assert r.status_code == 409 and "lease" in r.text  # bob holds the lease
        assert c.delete("/api/v1/lease", headers=OP_B).status_code == 200
        r = c.post("/api/v1/missions", json=WAIT, headers=OP)
        assert r.status_code == 201, r.text
        mid = r.json()["id"]
        assert c.post("/api/v1/missions", json=WAIT, headers=OP).status_code == 409

        def at_wait() -> dict[str, object] | None:
            x: dict[str, object] = c.get(f"/api/v1/missions/{mid}", headers=VW).json()
            return x if x["step_index"] == 1 else None

        st = poll(at_wait)
        assert st["state"] == "running" and st["step_action"] == "wait"
        assert 0.5 <= st["progress"] < 0.6
        r = c.delete(f"/api/v1/missions/{mid}", headers=OP_B)  # any operator may cancel
        assert r.status_code == 200 and r.json()["state"] == "cancelled"
        assert r.json()["reason"] == "cancelled by bob"
        runtime = c.app.state.console.runtime  # type: ignore[attr-defined]
        # the cancel's hold was applied by a tick; its snapshot is published right after
        assert poll(lambda: runtime.latest().status.mode.value == "hold" or None)
        assert c.get("/api/v1/missions/m99", headers=VW).status_code == 404
        # the recording holds the mission's events and its commands
        run_id = c.get("/api/v1/runs", headers=VW).json()[-1]["id"]
        rec = c.app.state.console.runtime.recorder  # type: ignore[attr-defined]
        assert rec.flush(10.0)
        kinds = [e["kind"] for e in c.get(f"/api/v1/runs/{run_id}/events", headers=VW).json()]
        assert "mission.started" in kinds and "mission.cancelled" in kinds
        assert "command" in kinds


def test_recordings_over_rest(tmp_path: Path) -> None:
    with TestClient(make_app(tmp_path)) as c:
        poll(lambda: c.app.state.console.runtime.latest().seq >= 20)  # type: ignore[attr-defined]
        runs = c.get("/api/v1/runs", headers=VW).json()
        assert len(runs) == 1 and runs[0]["recording"] and runs[0]["plant_kind"] == "sim"
        assert c.get("/api/v1/recording", headers=VW).json()["ok"] is True
        r = c.delete(f"/api/v1/runs/{runs[0]['id']}", headers=OP)
        assert r.status_code == 409  # the active run
    with TestClient(make_app(tmp_path)) as c:  # a second session: a second run
        runs = c.get("/api/v1/runs", headers=VW).json()
        assert [x["id"] for x in runs] == [1, 2]
        first = c.get("/api/v1/runs/1", headers=VW).json()
        assert not first["recording"] and first["ended_wall_s"] is not None
        assert first["ticks"] >= 20
        t0, t1 = first["first_t_s"] + 0.2, first["first_t_s"] + 0.6
        csv_r = c.get(f"/api/v1/runs/1/export?format=csv&t0={t0}&t1={t1}", headers=VW)
        assert csv_r.status_code == 200 and csv_r.headers["content-type"].startswith("text/csv")
        back = export.read_csv(csv_r.text)
        db = RunStore(tmp_path).ticks(1, t0, t1)
        assert back == db and len(db["seq"]) >= 9  # 25 Hz over 0.4 s, both ends inclusive
        pq_r = c.get(f"/api/v1/runs/1/export?format=parquet&t0={t0}&t1={t1}", headers=VW)
        table = pq.read_table(io.BytesIO(pq_r.content))
        assert table.to_pydict() == db
        assert c.get("/api/v1/runs/1/export?format=xlsx", headers=VW).status_code == 422
        assert c.get("/api/v1/runs/1/export?t0=2&t1=1", headers=VW).status_code == 422
        assert c.delete("/api/v1/runs/1", headers=VW).status_code == 403
        assert c.delete("/api/v1/runs/1", headers=OP).status_code == 204
        assert c.get("/api/v1/runs/1", headers=VW).status_code == 404
        assert c.delete("/api/v1/runs/1", headers=OP).status_code == 404
        assert c.get("/api/v1/runs", headers={}).status_code == 401
