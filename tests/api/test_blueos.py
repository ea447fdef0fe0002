"""BlueOS lists an extension's web page from its /register_service metadata."""

from __future__ import annotations

from fastapi.testclient import TestClient


def test_register_service_metadata(client: TestClient) -> None:
    r = client.get("/register_service")  # BlueOS polls it without a token
    assert r.status_code == 200
    meta = r.json()
    for key in ("name", "description", "icon", "company", "version", "webpage", "api"):
        assert isinstance(meta[key], str) and meta[key], key
    assert meta["name"] == "tetherctl"
    assert client.get(meta["api"]).status_code == 200


def test_register_service_works_under_blueos_proxy_path(client: TestClient) -> None:
    """BlueOS disables the menu entry of a service without works_in_relative_paths; webpage is
    the project's page (a link out of BlueOS), not the console's own root."""
    meta = client.get("/register_service").json()
    assert meta["works_in_relative_paths"] is True
    assert meta["webpage"].startswith(("https://", "http://"))


def test_no_hardware_configured_is_a_clear_state(settings_factory, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The image's default (hardware plant from /data/rig.toml) before the rig file exists:
    the console starts, says what is missing and where, and refuses commands but STOP."""
    from app.api.main import create_app
    from tests.api.helpers import OP, wait_for

    rig = tmp_path / "data" / "rig.toml"
    settings = settings_factory(plant="hardware", rig_config=rig, record=False)
    with TestClient(create_app(settings)) as c:
        health = c.get("/api/v1/health").json()
        assert "no hardware configured" in health["setup_required"]
        assert (
            str(rig) in health["setup_required"] and "TETHER_PLANT=sim" in health["setup_required"]
        )
        assert health["plant_kind"] == "hardware" and health["status"] == "degraded"
        info = c.get("/api/v1/info", headers=OP).json()
        assert info["setup_required"] == health["setup_required"]
        wait_for(lambda: c.get("/api/v1/state", headers=OP).status_code == 200)
        links = c.get("/api/v1/state", headers=OP).json()["links"]
        assert {"feeder", "flex", "vehicle"} <= set(links)
        assert all("no hardware configured" in link["detail"] for link in links.values())
        r = c.put("/api/v1/mode", json={"mode": "length", "target_length_m": 5.0}, headers=OP)
        assert r.status_code == 409 and "no hardware configured" in r.text
        assert c.post("/api/v1/stop", headers=OP).status_code == 200


def test_simulated_plant_is_an_explicit_choice(settings_factory) -> None:  # type: ignore[no-untyped-def]
    from app.api.main import create_app

    with TestClient(create_app(settings_factory(plant="sim", record=False))) as c:
        health = c.get("/api/v1/health").json()
        assert health["plant_kind"] == "sim" and health["setup_required"] is None
