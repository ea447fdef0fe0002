"""The console's lifecycle and `tetherctl demo`: leaving the app puts the feeder in hold and
stops the loop; the demo command prints Jupyter-style login URLs, answers /api/v1/health and
exits cleanly on Ctrl-C; bad flags are one-line usage errors."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import httpx
from fastapi.testclient import TestClient

from app.api.main import create_app
from app.api.settings import Settings
from app.cli.main import main as cli_main
from controller.signals import FeederCommand
from tests.api.helpers import OP, state, wait_for
from tests.api.live_server import free_port

ROOT = Path(__file__).resolve().parents[2]


def test_exit_leaves_the_feeder_in_hold(settings_factory: Callable[..., Settings]) -> None:
    """The loop in a thread, so that the plant it leaves can be inspected here (the process
    variant: test_exit_stops_the_loop_process_cleanly)."""
    app = create_app(settings_factory(loop_isolation="thread"))
    with TestClient(app) as client:
        start = state(client)["length_m"]
        r = client.put(
            "/api/v1/mode", json={"mode": "length", "target_length_m": start - 2.0}, headers=OP
        )
        assert r.status_code == 200
        wait_for(lambda: state(client)["feeder_speed_m_s"] < -0.05)  # hauling in
        runtime = app.state.console.runtime
        plant = runtime.rig.plant
    assert runtime.running is False
    assert plant.feeder.command == FeederCommand.hold()
    assert app.state.console is None


def test_exit_stops_the_loop_process_cleanly(settings_factory: Callable[..., Settings]) -> None:
    """The console's default: on exit the loop's process ran Runtime.stop() (feeder to hold,
    drivers closed), confirmed it and ended with exit code 0 (not SIGTERM, not killed)."""
    app = create_app(settings_factory())
    with TestClient(app) as client:
        start = state(client)["length_m"]
        r = client.put(
            "/api/v1/mode", json={"mode": "length", "target_length_m": start - 2.0}, headers=OP
        )
        assert r.status_code == 200
        wait_for(lambda: state(client)["feeder_speed_m_s"] < -0.05)  # hauling in
        runtime = app.state.console.runtime.inner  # under the recorder
        assert runtime.pid != os.getpid()
    assert runtime.running is False
    assert runtime._proc.exitcode == 0


def test_demo_prints_login_urls_serves_health_and_stops_on_ctrl_c(tmp_path: Path) -> None:
    port, vport = free_port(), free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli.main",
            "demo",
            "--port",
            str(port),
            "--viewer-port",
            str(vport),
            "--data-dir",
            str(tmp_path),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        deadline = time.monotonic() + 60
        healthy = False
        while time.monotonic() < deadline and not healthy:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            try:
                healthy = (
                    httpx.get(f"http://127.0.0.1:{port}/api/v1/health", timeout=1).status_code
                    == 200
                )
            except httpx.HTTPError:
                time.sleep(0.05)
        assert healthy
        assert (
            httpx.get(f"http://127.0.0.1:{vport}/", timeout=5).status_code == 200
        )  # viser, loopback
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    lines = out.splitlines()
    op_line = next(x for x in lines if "Console (operator)" in x)
    vw_line = next(x for x in lines if "Console (viewer)" in x)
    op_token = op_line.split("token=")[1].strip()
    vw_token = vw_line.split("token=")[1].strip()
    assert len(op_token) >= 20 and op_token != vw_token
    assert f"http://127.0.0.1:{port}/?token=" in op_line
    assert any(f"http://127.0.0.1:{port}/viewer/" in x for x in lines)  # through the console


def test_demo_usage_errors_are_one_line(capsys: object) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        assert cli_main(["demo", "--port", str(taken)]) == 2
    assert cli_main(["demo", "--port", "70000"]) == 2
    assert cli_main(["demo", "--port", "8123", "--viewer-port", "8123"]) == 2
    assert cli_main(["serve"]) == 2
    assert cli_main(["serve", "--sim", "--config", "rig.toml"]) == 2
    err = capsys.readouterr().err  # type: ignore[attr-defined]
    lines = [x for x in err.splitlines() if x]
    assert len(lines) == 5 and all(x.startswith("tetherctl ") for x in lines)
    assert "already in use" in lines[0] and "--viewer-port" in lines[2]
