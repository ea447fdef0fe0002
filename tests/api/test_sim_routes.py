"""The simulation's routes exist only on a console whose runtime has simulation controls
(``runtime.sim``): a hardware console answers 404 on /sim and its OpenAPI lists none; the
routes go with the lifespan that mounted them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from tests.api.helpers import OP, VW

SIM_PATHS = {"/api/v1/sim/rov", "/api/v1/sim/current", "/api/v1/sim/reset", "/api/v1/sim/fault"}
CURRENT = {"current_m_s": [0.1, 0.0, 0.0]}


def _sim_paths(spec: dict[str, Any]) -> set[str]:
    return {p for p in spec["paths"] if p.startswith("/api/v1/sim")}


def test_a_simulated_console_serves_and_documents_the_sim_routes(client: TestClient) -> None:
    assert _sim_paths(client.get("/openapi.json").json()) == SIM_PATHS
    assert client.get("/api/v1/info", headers=VW).json()["trajectories"]
    assert client.post("/api/v1/lease", json={}, headers=OP).status_code == 200
    assert client.put("/api/v1/sim/current", json=CURRENT, headers=OP).status_code == 200


def test_a_hardware_console_has_no_sim_routes(
    settings_factory: Callable[..., Settings], tmp_path: Path
) -> None:
    # the hardware plant before its rig file exists: a real hardware runtime, no drivers
    settings = settings_factory(plant="hardware", rig_config=tmp_path / "rig.toml", record=False)
    app = create_app(settings)
    with TestClient(app) as c:
        assert _sim_paths(c.get("/openapi.json").json()) == set()
        assert c.post("/api/v1/lease", json={}, headers=OP).status_code == 200
        assert c.put("/api/v1/sim/current", json=CURRENT, headers=OP).status_code == 404
        assert c.post("/api/v1/sim/reset", headers=OP).status_code == 404
        assert c.get("/api/v1/info", headers=VW).json()["trajectories"] == []


def test_the_sim_routes_go_with_their_lifespan(settings_factory: Callable[..., Settings]) -> None:
    app = create_app(settings_factory(record=False))
    assert _sim_paths(app.openapi()) == set()  # no runtime yet: nothing to simulate
    with TestClient(app) as c:
        assert _sim_paths(c.get("/openapi.json").json()) == SIM_PATHS
    assert _sim_paths(app.openapi()) == set()
    with TestClient(app) as c:  # a second lifespan mounts them once again
        assert _sim_paths(c.get("/openapi.json").json()) == SIM_PATHS
        assert c.post("/api/v1/lease", json={}, headers=OP).status_code == 200
        assert c.put("/api/v1/sim/current", json=CURRENT, headers=OP).status_code == 200
    idle = TestClient(app)  # no lifespan: no console (503), and no /sim routes (404)
    assert idle.put("/api/v1/mode", json={"mode": "hold"}, headers=OP).status_code == 503
    assert idle.put("/api/v1/sim/current", json=CURRENT, headers=OP).status_code == 404
