"""PUT /api/v1/sim/fault: an input of the simulated plant falls silent (fault injection); the
core sees its age grow, fails safe (feeder held, the stale input named in its alarm) and
recovers when the input speaks again. Operator-only, with the lease; bounded."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from tests.api.helpers import OP, OP_B, VW, state, wait_for


def test_a_silent_input_fails_safe_and_recovers(settings_factory: Callable[..., Settings]) -> None:
    with TestClient(create_app(settings_factory()), base_url="http://127.0.0.1") as client:
        wait_for(lambda: state(client)["t_s"] > 0.5)
        r = client.put("/api/v1/mode", json={"mode": "gap"}, headers=OP)
        assert r.status_code == 200, r.text
        body = {"input": "flex", "duration_s": 2.0}
        assert client.put("/api/v1/sim/fault", json=body, headers=VW).status_code == 403
        assert client.put("/api/v1/sim/fault", json=body, headers=OP_B).status_code == 409
        for bad in ({"input": "gps", "duration_s": 1.0}, {"input": "flex", "duration_s": 0},
                    {"input": "flex", "duration_s": 61}, {"input": "flex"}):  # fmt: skip
            assert client.put("/api/v1/sim/fault", json=bad, headers=OP).status_code == 422, bad
        r = client.put("/api/v1/sim/fault", json=body, headers=OP)
        assert r.status_code == 200, r.text
        s = wait_for(lambda: (s := state(client))["failsafe"] and s, timeout_s=5)
        # a dead link: the last sample ages (never "no sample has been received")
        assert s["ages"]["flex_s"] is not None and s["ages"]["flex_s"] > 0.3, s["ages"]
        stale = [a for a in s["alarms"] if a["code"] == "flex_stale"]
        assert stale and "s old (limit 0.50 s)" in stale[0]["message"], s["alarms"]
        assert s["pwm_command"] == 0.0
        wait_for(lambda: not state(client)["failsafe"], timeout_s=10)
        assert state(client)["ages"]["flex_s"] < 0.3
