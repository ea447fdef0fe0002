"""REST API through the app over the real simulated runtime: state, commands, every 4xx path,
auth, the control lease, the audit log and the versioned configuration."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from app.runtime.factory import build_sim_runtime
from tests.api.helpers import OP, OP_B, OPERATOR, VW, auth, state, wait_for

STATE_FIELDS = {
    "mode",
    "gap_m",
    "target_gap_m",
    "length_m",
    "feeder_speed_m_s",
    "rov_speed_m_s",
    "depth_m",
    "flex_counts",
    "alarms",
    "plant_kind",
    "loop",
    "ages",
}


def audit_lines(settings: Settings) -> list[dict[str, Any]]:
    path = settings.data_dir / "audit.jsonl"
    return [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []


def put_json(client: TestClient, path: str, text: str, headers: dict[str, str]) -> Any:
    return client.put(path, content=text, headers={**headers, "Content-Type": "application/json"})


def test_health_state_and_openapi(client: TestClient) -> None:
    h = client.get("/api/v1/health")
    assert h.status_code == 200
    assert h.json()["plant_kind"] == "sim" and h.json()["seq"] >= 0
    s = state(client, VW)
    assert set(s) >= STATE_FIELDS
    assert s["plant_kind"] == "sim"
    assert set(s["ages"]) == {"flex_s", "feeder_s", "vehicle_s"}
    assert s["loop"]["loop_hz"] == 25.0
    assert s["sim"] is not None and len(s["sim"]["current_m_s"]) == 3
    s = wait_for(lambda: (x := state(client, VW))["flex_counts"] is not None and x)
    assert isinstance(s["flex_counts"], int) and 0 <= s["flex_counts"] <= 4095
    paths = client.get("/openapi.json").json()["paths"]
    for p in (
        "/api/v1/health",
        "/api/v1/state",
        "/api/v1/mode",
        "/api/v1/targets",
        "/api/v1/release",
        "/api/v1/stop",
        "/api/v1/config",
        "/api/v1/sim/rov",
        "/api/v1/sim/current",
        "/api/v1/lease",
    ):
        assert p in paths, p
    assert client.get("/").status_code == 200 and "tetherctl" in client.get("/").text


def test_authentication_and_roles(client: TestClient) -> None:
    assert client.get("/api/v1/state").status_code == 401
    assert client.get("/api/v1/state", headers=auth("wrong-token-123")).status_code == 401
    assert client.get("/api/v1/state", headers={"Authorization": OPERATOR}).status_code == 401
    assert client.put("/api/v1/mode", json={"mode": "hold"}).status_code == 401
    r = client.put("/api/v1/mode", json={"mode": "hold"}, headers=VW)
    assert r.status_code == 403 and "viewer" in r.json()["detail"]
    for method, path, body in (
        ("POST", "/api/v1/release", {"length_m": 1, "speed_m_s": 0.2}),
        ("PUT", "/api/v1/targets", {"gap_override_m": 0.7}),
        ("PUT", "/api/v1/sim/current", {"current_m_s": [0, 0, 0]}),
        ("POST", "/api/v1/lease", {}),
    ):
        assert client.request(method, path, json=body, headers=VW).status_code == 403, path
    assert client.get("/api/v1/whoami", headers=VW).json()["role"] == "viewer"
    # STOP is always accepted from any authenticated role
    r = client.post("/api/v1/stop", headers=VW)
    assert r.status_code == 200 and r.json()["accepted"] is True
    assert wait_for(lambda: state(client)["mode"] == "hold")
    assert client.post("/api/v1/stop").status_code == 401
    bad_session = {**OP, "X-Tether-Session": "no spaces allowed"}
    assert client.get("/api/v1/state", headers=bad_session).status_code == 422


def test_length_mode_converges_and_release_grows_the_length(
    settings_factory: Callable[..., Settings],
) -> None:
    # lock-step clock: the real runtime as fast as the CPU allows (sim time runs ahead)
    app = create_app(settings_factory(record=False), lambda s: build_sim_runtime(lockstep=True))
    with TestClient(app) as client:
        _length_then_release(client)


def _length_then_release(client: TestClient) -> None:
    start = state(client)["length_m"]
    target = round(start - 1.5, 2)  # the scenario starts at the maximum length
    r = client.put("/api/v1/mode", json={"mode": "length", "target_length_m": target}, headers=OP)
    assert r.status_code == 200, r.text
    assert r.json()["accepted"] is True
    s = wait_for(lambda: (x := state(client)) and abs(x["length_m"] - target) < 0.03 and x, 20)
    assert s["mode"] == "length" and s["target_length_m"] == target
    assert client.post("/api/v1/stop", headers=OP).status_code == 200
    wait_for(lambda: (x := state(client))["mode"] == "hold" and abs(x["feeder_speed_m_s"]) < 0.01)
    before = state(client)["length_m"]
    r = client.post("/api/v1/release", json={"length_m": 1.0, "speed_m_s": 0.5}, headers=OP)
    assert r.status_code == 200, r.text
    # answered by the tick that started it; on the lock-step clock it may be over already
    s = wait_for(
        lambda: (
            (x := state(client))["mode"] == "hold"
            and x["length_m"] - before > 0.5
            and abs(x["feeder_speed_m_s"]) < 0.01
            and x
        ),
        20,
    )
    assert abs(s["length_m"] - before - 1.0) < 0.05, (before, s["length_m"])


def test_release_above_maximum_length_is_refused_with_the_core_reason(client: TestClient) -> None:
    cfg = client.get("/api/v1/config", headers=OP).json()["config"]
    length = state(client)["length_m"]
    too_much = min(50.0, cfg["limits"]["max_length_m"] - length + 1.0)
    r = client.post("/api/v1/release", json={"length_m": too_much, "speed_m_s": 0.3}, headers=OP)
    assert r.status_code == 409
    assert "above the maximum" in r.json()["detail"]
    entry = audit_lines(client.app.state.settings)[-1]  # type: ignore[attr-defined]
    assert entry["action"] == "release" and entry["accepted"] is False and entry["status"] == 409
    assert "above the maximum" in entry["reason"] and entry["name"] == "alice"


def test_length_target_outside_the_limits_is_409_with_reason(client: TestClient) -> None:
    r = client.put("/api/v1/mode", json={"mode": "length", "target_length_m": 900.0}, headers=OP)
    assert r.status_code == 409 and "outside the deployed-length limits" in r.json()["detail"]
    r = client.put("/api/v1/targets", json={"target_length_m": 12.0}, headers=OP)
    assert r.status_code == 409 and "length mode only" in r.json()["detail"]


def test_every_422_path_names_the_field(client: TestClient) -> None:
    cases: list[tuple[str, str, str, str]] = [
        ("PUT", "/api/v1/mode", '{"mode": "warp"}', "mode"),
        ("PUT", "/api/v1/mode", '{"mode": "release"}', "mode"),
        ("PUT", "/api/v1/mode", '{"mode": "gap", "target_length_m": 12}', "target_length_m"),
        ("PUT", "/api/v1/mode", '{"mode": "length", "target_length_m": NaN}', "target_length_m"),
        (
            "PUT",
            "/api/v1/mode",
            '{"mode": "length", "target_length_m": Infinity}',
            "target_length_m",
        ),
        ("PUT", "/api/v1/mode", '{"mode": "length", "target_length_m": -1}', "target_length_m"),
        ("PUT", "/api/v1/mode", '{"mode": "hold", "extra": 1}', "extra"),
        ("PUT", "/api/v1/mode", "not json", "body"),
        ("PUT", "/api/v1/targets", "{}", "body"),
        ("PUT", "/api/v1/targets", '{"gap_override_m": 5.0}', "gap_override_m"),
        (
            "PUT",
            "/api/v1/targets",
            '{"gap_override_m": 0.7, "clear_gap_override": true}',
            "gap_override_m",
        ),
        ("PUT", "/api/v1/targets", '{"max_line_speed_m_s": -0.1}', "max_line_speed_m_s"),
        ("POST", "/api/v1/release", '{"length_m": 0, "speed_m_s": 0.3}', "length_m"),
        ("POST", "/api/v1/release", '{"length_m": 1, "speed_m_s": 99}', "speed_m_s"),
        ("POST", "/api/v1/release", '{"length_m": "far", "speed_m_s": 0.3}', "length_m"),
        ("PUT", "/api/v1/sim/rov", '{"kind": "teleport"}', "kind"),
        ("PUT", "/api/v1/sim/rov", '{"kind": "setpoint", "surge_speed_m_s": 0.2}', "depth_m"),
        (
            "PUT",
            "/api/v1/sim/rov",
            '{"kind": "setpoint", "surge_speed_m_s": 9, "depth_m": 1, "yaw_rad": 0, '
            '"sway_speed_m_s": 0}',
            "surge_speed_m_s",
        ),
        ("PUT", "/api/v1/sim/rov", '{"kind": "trajectory", "name": "no_such_one"}', "name"),
        ("PUT", "/api/v1/sim/current", '{"current_m_s": [0, 0]}', "current_m_s"),
        ("PUT", "/api/v1/sim/current", '{"current_m_s": [5, 0, 0]}', "current_m_s"),
        ("POST", "/api/v1/lease", '{"force": "maybe"}', "force"),
    ]
    for method, path, body, field in cases:
        r = client.request(
            method, path, content=body, headers={**OP, "Content-Type": "application/json"}
        )
        assert r.status_code == 422, (path, body, r.status_code, r.text)
        locs = [".".join(map(str, e["loc"])) for e in r.json()["detail"]]
        assert any(
            field in loc or field in e["msg"]
            for loc, e in zip(locs, r.json()["detail"], strict=True)
        ), (body, locs)


def test_control_lease_between_two_operator_sessions(
    settings_factory: Callable[..., Settings],
) -> None:
    settings = settings_factory()
    with TestClient(create_app(settings)) as client:
        assert client.put("/api/v1/mode", json={"mode": "gap"}, headers=OP).status_code == 200
        lease = client.get("/api/v1/lease", headers=OP_B).json()
        assert lease["holder_name"] == "alice" and lease["you_hold_it"] is False
        r = client.put("/api/v1/mode", json={"mode": "hold"}, headers=OP_B)
        assert r.status_code == 409 and "alice" in r.json()["detail"]
        assert r.json()["lease_holder"] == "alice"
        assert client.post("/api/v1/lease", json={}, headers=OP_B).status_code == 409
        assert client.post("/api/v1/lease/request", headers=OP_B).json()["requested_by"] == "bob"
        assert client.get("/api/v1/lease", headers=OP).json()["requested_by"] == "bob"
        # STOP needs no lease
        assert client.post("/api/v1/stop", headers=OP_B).status_code == 200
        taken = client.post("/api/v1/lease", json={"force": True}, headers=OP_B).json()
        assert taken["holder_name"] == "bob" and taken["you_hold_it"] is True
        assert client.put("/api/v1/mode", json={"mode": "gap"}, headers=OP).status_code == 409
        assert client.delete("/api/v1/lease", headers=OP_B).json()["holder_tag"] is None
        assert client.put("/api/v1/mode", json={"mode": "gap"}, headers=OP).status_code == 200
        log = audit_lines(settings)
        actions = [(e["action"], e["name"], e["accepted"]) for e in log]
        assert ("mode", "bob", False) in actions and ("lease.take", "bob", True) in actions
        assert ("stop", "bob", True) in actions and ("lease.request", "bob", True) in actions


def test_a_silent_lease_is_released_and_the_feeder_holds(
    settings_factory: Callable[..., Settings],
) -> None:
    settings = settings_factory(lease_timeout_s=0.5)
    with TestClient(create_app(settings)) as client:
        r = client.put("/api/v1/mode", json={"mode": "gap"}, headers=OP)
        assert r.status_code == 200
        # nobody from session op-a speaks: the watchdog releases the lease and holds
        wait_for(lambda: client.get("/api/v1/lease", headers=VW).json()["holder_tag"] is None)
        assert wait_for(lambda: state(client, VW)["mode"] == "hold")
        expired = [e for e in audit_lines(settings) if e["action"] == "lease.expired+stop"]
        assert expired and expired[0]["session"] == "op-a" and expired[0]["accepted"] is True


def test_config_is_versioned_validated_and_persisted(
    settings_factory: Callable[..., Settings],
) -> None:
    settings = settings_factory()
    with TestClient(create_app(settings)) as client:
        got = client.get("/api/v1/config", headers=VW).json()
        assert got["version"] == 0
        cfg = got["config"]
        cfg["gains"]["gap_kp_1_s"] = 2.5
        r = client.put("/api/v1/config", json={"version": 0, "config": cfg}, headers=OP)
        assert r.status_code == 200, r.text
        assert r.json()["version"] == 1 and r.json()["config"]["gains"]["gap_kp_1_s"] == 2.5
        # somebody edits the old version: conflict
        r = client.put("/api/v1/config", json={"version": 0, "config": cfg}, headers=OP)
        assert r.status_code == 409 and r.json()["current_version"] == 1
        bad = json.loads(json.dumps(cfg))
        bad["gains"]["gap_kp_1_s"] = -1.0
        r = client.put("/api/v1/config", json={"version": 1, "config": bad}, headers=OP)
        assert r.status_code == 422 and "gap_kp_1_s" in r.text
        text = json.dumps({"version": 1, "config": cfg}).replace("2.5", "NaN", 1)
        r = put_json(client, "/api/v1/config", text, OP)
        assert r.status_code == 422 and "gap_kp_1_s" in r.text
        bad = json.loads(json.dumps(cfg))
        bad["limits"]["max_length_m"] = 0.5  # below min_length_m: the core refuses
        r = client.put("/api/v1/config", json={"version": 1, "config": bad}, headers=OP)
        assert r.status_code == 422 and "max_length_m" in r.text
        assert (
            client.put("/api/v1/config", json={"version": 1, "config": cfg}, headers=VW).status_code
            == 403
        )
        persisted = json.loads((settings.data_dir / "controller-config.json").read_text())
        assert persisted["version"] == 1 and persisted["config"]["gains"]["gap_kp_1_s"] == 2.5
    # a new process over the same data directory re-applies the persisted configuration
    with TestClient(create_app(settings)) as client:
        got = client.get("/api/v1/config", headers=OP).json()
        assert got["version"] == 1 and got["config"]["gains"]["gap_kp_1_s"] == 2.5


def test_sim_controls_drive_the_rov_and_the_current(client: TestClient) -> None:
    body = {
        "kind": "setpoint",
        "surge_speed_m_s": 0.3,
        "depth_m": 1.5,
        "yaw_rad": 0.0,
        "sway_speed_m_s": 0.0,
    }
    assert client.put("/api/v1/sim/rov", json=body, headers=OP).status_code == 200
    s = wait_for(lambda: (x := state(client)) and (x["rov_speed_m_s"] or 0) > 0.1 and x, 15)
    assert s["sim"]["rov_command"]["surge_speed_m_s"] == 0.3
    assert (
        client.put(
            "/api/v1/sim/current", json={"current_m_s": [0.1, -0.05, 0]}, headers=OP
        ).status_code
        == 200
    )
    s = wait_for(lambda: (x := state(client)) and x["sim"]["current_m_s"][0] == 0.1 and x)
    assert math.isclose(s["sim"]["current_m_s"][1], -0.05)
    names = client.get("/api/v1/info", headers=OP).json()["trajectories"]
    assert names, "the paper's trajectories are offered"
    r = client.put("/api/v1/sim/rov", json={"kind": "trajectory", "name": names[0]}, headers=OP)
    assert r.status_code == 200
    s = wait_for(lambda: (x := state(client)) and x["sim"]["trajectory"] == names[0] and x)
    assert s["sim"]["trajectory_duration_s"] > 0
    thrust = {"kind": "thrust", "surge": 0.25, "yaw": 0.0, "sway": 0.0, "depth_m": 1.5}
    assert client.put("/api/v1/sim/rov", json=thrust, headers=OP).status_code == 200
    wait_for(lambda: state(client)["sim"]["trajectory"] is None)


def test_alarms_are_acknowledged_for_everybody(client: TestClient) -> None:
    for _attempt in range(20):  # an alarm may clear between reading it and acknowledging it
        s = wait_for(lambda: (x := state(client, VW))["alarms"] and x)
        alarm = s["alarms"][0]
        assert alarm["acknowledged_by"] is None
        body = {"code": alarm["code"], "since_t_s": alarm["since_t_s"]}
        assert client.post("/api/v1/alarms/ack", json=body, headers=VW).status_code == 403
        r = client.post("/api/v1/alarms/ack", json=body, headers=OP)
        if r.status_code == 200:
            break
        assert r.status_code == 422, r.text  # then it must really be gone
        still = [(a["code"], a["since_t_s"]) for a in state(client, VW)["alarms"]]
        assert (alarm["code"], alarm["since_t_s"]) not in still, (r.text, still)
    assert r.status_code == 200, r.text
    seen = state(client, OP_B)["alarms"]
    assert [a["acknowledged_by"] for a in seen if a["code"] == alarm["code"]] == ["alice"]
    with client.websocket_connect(f"/api/v1/ws/telemetry?token={OPERATOR}") as ws:
        frame = ws.receive_json()
        assert any(a["acknowledged_by"] == "alice" for a in frame["state"]["alarms"])
    r = client.post(
        "/api/v1/alarms/ack", json={"code": "flex_stale", "since_t_s": -5.0}, headers=OP
    )
    assert r.status_code == 422
    r = client.post(
        "/api/v1/alarms/ack",
        content='{"code": "x", "since_t_s": NaN}',
        headers={**OP, "Content-Type": "application/json"},
    )
    assert r.status_code == 422
    entries = [e for e in audit_lines(client.app.state.settings) if e["action"] == "alarm.ack"]
    assert [(e["accepted"], e["name"]) for e in entries][:2] == [(True, "alice"), (False, "alice")]
