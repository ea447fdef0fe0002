"""`tetherctl emulate usv` as a user runs it: a subprocess with the fake boat on UDP, the real
ArduRover driver on the other end."""

from __future__ import annotations

import subprocess
import sys

import pytest

from app.cli.main import main
from hardware.ardurover import ArduRoverUsv
from tests.hardware.conftest import free_udp_port, wait_until


def test_emulate_usv_subprocess() -> None:
    port = free_udp_port()
    usv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=7)
    usv.open()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", "emulate", "usv",
         "--mavlink", f"udpout:127.0.0.1:{port}", "--usv-system-id", "7", "--duration", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.strip() == f"fake ArduRover boat (system 7, GUIDED) on udpout:127.0.0.1:{port}"
        wait_until(lambda: usv.read() is not None, timeout_s=15.0, what="the boat's position")
        tel = usv.read()
        assert tel is not None and tel.guided and tel.link_ok
        assert usv.origin_source == "HOME_POSITION"
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        usv.close()
    assert proc.returncode == 0


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["emulate", "usv"], "--mavlink"),
        (["emulate", "usv", "--mavlink", "http://x"], "--mavlink"),
        (["emulate", "usv", "--mavlink", "udpout:127.0.0.1:14551", "--usv-system-id", "255"],
         "--usv-system-id"),
    ],
)  # fmt: skip
def test_emulate_usv_usage_errors(
    argv: list[str], flag: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tetherctl emulate: error: {flag}:"), err
    assert "Traceback" not in err
