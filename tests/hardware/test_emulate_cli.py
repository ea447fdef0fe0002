"""`tetherctl emulate` as a user runs it: a subprocess printing the pty path, real drivers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from app.cli.main import main
from controller.signals import FeederCommand
from hardware.ardusub import ArduSubVehicle
from hardware.feeder_board import SerialFeederBoard
from hardware.interfaces import LinkState
from tests.hardware.conftest import free_udp_port, wait_until


def test_emulate_feeder_and_rov_subprocess(tmp_path: Path) -> None:
    link = tmp_path / "ttyFEEDER"
    port = free_udp_port()
    vehicle = ArduSubVehicle(f"udpin:127.0.0.1:{port}")
    vehicle.open()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", "emulate", "rig", "--pty", "--link", str(link),
         "--mavlink", f"udpout:127.0.0.1:{port}", "--trajectory", "linear", "--duration", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.strip() == f"feeder board on {link}"
        drv = SerialFeederBoard(str(link))
        drv.open()
        try:
            wait_until(lambda: drv.read() is not None, timeout_s=10.0, what="board sample")
            drv.write(FeederCommand(pwm=0.0, brake=True))
            wait_until(lambda: drv.status().state == LinkState.OPEN)
            assert drv.firmware == "tc-emu-1.1"
        finally:
            drv.close()
        wait_until(lambda: vehicle.read() is not None, timeout_s=10.0, what="vehicle telemetry")
        assert vehicle.vehicle_id == (1, 1)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        vehicle.close()
    assert proc.returncode == 0


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["emulate", "feeder"], "--pty"),
        (["emulate", "rov"], "--mavlink"),
        (["emulate", "rov", "--mavlink", "http://x"], "--mavlink"),
        (["emulate", "feeder", "--pty", "--watchdog-ms", "5"], "--watchdog-ms"),
        (
            ["emulate", "rov", "--mavlink", "udpout:127.0.0.1:14550", "--trajectory", "x"],
            "--trajectory",
        ),
    ],
)
def test_usage_errors(argv: list[str], flag: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tetherctl emulate: error: {flag}:")
    assert "Traceback" not in err
