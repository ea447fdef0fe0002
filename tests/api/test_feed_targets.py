"""The consoles' feed shows the operator's targets the core holds, from the newest snapshot's
status (issue 19: no shadow copy at the edge): set through REST, set by a mission (which the
console's command path never sees), cleared by a simulation reset."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.api.helpers import OP, OPERATOR, wait_for


def _targets(client: TestClient) -> dict[str, Any]:
    with client.websocket_connect(f"/api/v1/ws/telemetry?token={OPERATOR}&session=op-a") as ws:
        snapshot = ws.receive_json()
        frame = ws.receive_json()
    assert snapshot["targets"].keys() == {"gap_override_m", "max_line_speed_m_s"}
    assert frame["type"] == "frame" and "events" in frame
    targets: dict[str, Any] = frame["targets"]
    return targets


def test_the_feed_shows_the_targets_the_core_holds(client: TestClient) -> None:
    assert _targets(client) == {"gap_override_m": None, "max_line_speed_m_s": None}
    assert client.post("/api/v1/lease", json={}, headers=OP).status_code == 200
    body = {"gap_override_m": 0.6, "max_line_speed_m_s": 0.4}
    assert client.put("/api/v1/targets", json=body, headers=OP).status_code == 200
    assert wait_for(lambda: _targets(client) == body)
    # a mission's targets reach the core without the console's command path: shown too
    step = {"action": "set_targets", "gap_override_m": 0.7}
    mission = {"name": "targets", "steps": [step], "hold_at_end": False}
    assert client.post("/api/v1/missions", json=mission, headers=OP).status_code == 201
    wait_for(lambda: _targets(client) == {"gap_override_m": 0.7, "max_line_speed_m_s": 0.4})
    # the reset builds a fresh core: no targets any more
    assert client.post("/api/v1/sim/reset", headers=OP).status_code == 200
    wait_for(lambda: _targets(client) == {"gap_override_m": None, "max_line_speed_m_s": None})
