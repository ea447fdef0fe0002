"""The same console over a hardware rig (`tetherctl serve --config`): the real serial feeder
driver on a pseudo-terminal and the real ArduSub driver over UDP, talking to the device
emulators (`tetherctl emulate rig`) — plant kind `hardware`, sim controls refused (409), the
3D view's V estimated, STOP to hold."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.scene3d import scene_geometry
from tests.api.helpers import OP, VW, make_settings, state, wait_for

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def emulated_rig(tmp_path: Path) -> Iterator[Path]:
    link = tmp_path / "ttyFEEDER"
    port = free_udp_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli.main",
            "emulate",
            "rig",
            "--pty",
            "--link",
            str(link),
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
            "--trajectory",
            "linear",
            "--duration",
            "60",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.strip() == f"feeder board on {link}", first
        config = tmp_path / "rig.toml"
        config.write_text(
            f'[feeder]\nport = "{link}"\n\n'
            f'[vehicle]\nmavlink = "udpin:127.0.0.1:{port}"\n\n'
            '[flex]\nsource = "mavlink"\n\n'
            "[controller]\nloop_hz = 25\ninitial_length_m = 10.0\n"
        )
        yield config
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def test_console_over_the_emulated_hardware_rig(emulated_rig: Path, tmp_path: Path) -> None:
    settings = make_settings(tmp_path / "data", plant="hardware", rig_config=emulated_rig)
    app = create_app(settings)
    with TestClient(app) as client:
        s: dict[str, Any] = wait_for(
            lambda: (
                (x := state(client, VW))["links"].get("feeder", {}).get("state") == "open"
                and x["ages"]["feeder_s"] is not None
                and x
            ),
            20,
        )
        assert s["plant_kind"] == "hardware" and s["sim"] is None
        assert client.get("/api/v1/info", headers=VW).json()["trajectories"] == []
        wait_for(lambda: state(client, VW)["ages"]["vehicle_s"] is not None, 20)
        r = client.put("/api/v1/sim/current", json={"current_m_s": [0.1, 0, 0]}, headers=OP)
        assert r.status_code == 404  # a hardware console has no /sim routes
        body = {
            "kind": "setpoint",
            "surge_speed_m_s": 0.2,
            "depth_m": 1.0,
            "yaw_rad": 0.0,
            "sway_speed_m_s": 0.0,
        }
        assert client.put("/api/v1/sim/rov", json=body, headers=OP).status_code == 404
        assert client.post("/api/v1/stop", headers=VW).status_code == 200
        assert wait_for(lambda: state(client, VW)["mode"] == "hold")
        g = scene_geometry(app.state.console.runtime.latest())
        assert g.estimated and "ESTIMATED" in g.label


def test_the_length_is_proven_over_rest_and_survives_a_restart(
    emulated_rig: Path, tmp_path: Path
) -> None:
    """Issue 20 through the console: over a real rig the length starts unproven (no earlier run
    saved one), length mode is refused with the reason until an operator confirms it (a
    viewer may not), and a restart of the console carries the length over, doubted again."""
    data = tmp_path / "data"
    settings = make_settings(data, plant="hardware", rig_config=emulated_rig)
    with TestClient(create_app(settings)) as client:
        s = wait_for(lambda: (x := state(client, VW))["ages"]["feeder_s"] is not None and x, 20)
        assert s["length_certain"] is False
        doubt = [a["message"] for a in s["alarms"] if a["code"] == "length_uncertain"]
        assert doubt and "no length was saved by an earlier run" in doubt[0]
        r = client.put("/api/v1/mode", json={"mode": "length", "target_length_m": 10.5}, headers=OP)
        assert r.status_code == 409 and "not proven" in r.json()["detail"]
        bad = client.post("/api/v1/length/reference", json={}, headers=OP)
        assert bad.status_code == 422  # neither confirm nor a length
        bad = client.post("/api/v1/length/reference", json={"length_m": -1.0}, headers=OP)
        assert bad.status_code == 422
        r = client.post("/api/v1/length/reference", json={"confirm": True}, headers=VW)
        assert r.status_code == 403
        r = client.post("/api/v1/length/reference", json={"confirm": True}, headers=OP)
        assert r.status_code == 200 and r.json()["accepted"], r.text
        assert wait_for(lambda: state(client, VW)["length_certain"] is True)
        audit = [e["action"] for e in client.get("/api/v1/audit", headers=OP).json()]
        assert "length.reference" in audit
        r = client.put("/api/v1/mode", json={"mode": "length", "target_length_m": 10.5}, headers=OP)
        assert r.status_code == 200, r.text
        saved = wait_for(lambda: abs(state(client, VW)["length_m"] - 10.5) < 0.02 and True, 20)
        assert saved
    assert (data / "deployed-length.json").exists()  # written at the stop
    with TestClient(create_app(settings)) as client:
        s = wait_for(lambda: (x := state(client, VW))["ages"]["feeder_s"] is not None and x, 20)
        assert s["length_certain"] is False and abs(s["length_m"] - 10.5) < 0.05
        doubt = [a["message"] for a in s["alarms"] if a["code"] == "length_uncertain"]
        assert doubt and "the host restarted" in doubt[0], doubt
