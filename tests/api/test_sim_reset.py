"""POST /api/v1/sim/reset is a true plant reset: the plant rebuilt from the scenario, the
controller fresh in hold, the trajectory stopped; operator-only, with the lease. After driving
the ROV away and paying out, a reset gives the length, gap and ROV position of a fresh start
(within the sensors' noise). Real simulated runtime, real time, in its own process (the
console's default)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from tests.api.helpers import OP, OP_B, VW, state, wait_for


def settled(client: TestClient, t_after_s: float) -> dict[str, Any]:
    """The state ``t_after_s`` of run time after the newest one, with the simulated ROV's
    position (the plant's truth, from the runtime's snapshot: not in the API's state)."""
    t0 = state(client)["t_s"]
    s: dict[str, Any] = wait_for(
        lambda: (s := state(client))["t_s"] >= t0 + t_after_s and s, timeout_s=20
    )
    plant = client.app.state.console.runtime.latest().plant  # type: ignore[attr-defined]
    s["rov_position_m"] = [float(v) for v in plant.rov_position_m]
    return s


def rov_position(s: dict[str, Any]) -> list[float]:
    return list(s["rov_position_m"])


@pytest.mark.parametrize("isolation", ["process", "thread"])
def test_reset_restores_the_start_state(
    settings_factory: Callable[..., Settings], isolation: str
) -> None:
    settings = settings_factory(loop_isolation=isolation)
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        fresh = settled(client, 1.0)
        assert fresh["mode"] == "hold", fresh
        # drive away and pay out: the ROV 0.5+ m away, 2 m more cable, a trajectory running
        r = client.put(
            "/api/v1/sim/rov",
            json={
                "kind": "setpoint",
                "surge_speed_m_s": 0.5,
                "depth_m": 1.5,
                "yaw_rad": 0.0,
                "sway_speed_m_s": 0.0,
            },
            headers=OP,
        )
        assert r.status_code == 200, r.text
        target = fresh["length_m"] + 2.0
        r = client.put(
            "/api/v1/mode", json={"mode": "length", "target_length_m": target}, headers=OP
        )
        assert r.status_code == 200, r.text
        wait_for(lambda: state(client)["length_m"] > fresh["length_m"] + 1.5, timeout_s=30)
        moved = settled(client, 0.0)
        assert math.dist(rov_position(moved), rov_position(fresh)) > 0.5
        r = client.put("/api/v1/sim/rov", json={"kind": "trajectory", "name": "linear"}, headers=OP)
        assert r.status_code == 200, r.text

        # the reset: operator-only, with the lease
        assert client.post("/api/v1/sim/reset", headers=VW).status_code == 403
        assert client.post("/api/v1/sim/reset", headers=OP_B).status_code == 409  # alice's lease
        r = client.post("/api/v1/sim/reset", headers=OP)
        assert r.status_code == 200 and r.json()["accepted"], r.text
        after = settled(client, 1.0)
        assert (
            after["t_s"] > moved["t_s"]
        )  # the runtime's time goes on: a new plant, not a new clock
        assert after["mode"] == "hold"
        assert after["sim"]["trajectory"] is None
        assert after["sim"]["current_m_s"] == [0.0, 0.0, 0.0]
        assert after["length_m"] == pytest.approx(fresh["length_m"], abs=0.02)
        assert after["gap_m"] == pytest.approx(fresh["gap_m"], abs=0.03)
        assert math.dist(rov_position(after), rov_position(fresh)) < 0.05
        assert not after["failsafe"], after["alarms"]
        # and it runs on: the loop ticks, the inputs are fresh, commands are taken
        r = client.put("/api/v1/mode", json={"mode": "gap"}, headers=OP)
        assert r.status_code == 200, r.text
        later = settled(client, 1.0)
        assert later["mode"] == "gap" and not later["failsafe"], later["alarms"]


def test_reset_and_fault_are_refused_on_hardware(
    settings_factory: Callable[..., Settings], tmp_path: Any
) -> None:
    """A hardware console (here: its rig file not written yet) has no /sim routes at all
    (issue 19): 404, and nothing reached a handler (no hold, nothing audited)."""
    settings = settings_factory(plant="hardware", rig_config=tmp_path / "missing-rig.toml")
    with TestClient(create_app(settings), base_url="http://127.0.0.1") as client:
        wait_for(lambda: state(client)["t_s"] > 0.2)
        r = client.post("/api/v1/sim/reset", headers=OP)
        assert r.status_code == 404, r.text
        r = client.put("/api/v1/sim/fault", json={"input": "flex", "duration_s": 1.0}, headers=OP)
        assert r.status_code == 404, r.text
        audit = settings.data_dir / "audit.jsonl"
        lines = [json.loads(x) for x in audit.read_text().splitlines()] if audit.exists() else []
        assert [x for x in lines if str(x.get("action")).startswith("sim.")] == []
