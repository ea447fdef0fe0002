"""The companion-computer flex forwarder, run as a script, reaches the ArduSub driver as FLEX."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

from hardware.ardusub import ArduSubVehicle
from hardware.mavlink import load_mavutil
from tests.hardware.conftest import UdpRouter, free_udp_port, wait_until

SCRIPT = Path(__file__).resolve().parents[2] / "hardware" / "companion" / "flex_forwarder.py"


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_forwarder_sends_flex_counts(tmp_path: Path, signed: bool) -> None:
    port = free_udp_port()
    key = hashlib.sha256(b"rig passphrase").digest() if signed else None
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", signing_key=key)
    drv.open()
    raw = tmp_path / "in_voltage0_raw"
    raw.write_text("2345\n")
    router = UdpRouter(port)  # the ROV's mavlink-router: autopilot and companion on one link
    autopilot = load_mavutil().mavlink_connection(
        f"udpout:127.0.0.1:{router.port}", source_system=1, source_component=1
    )
    extra: list[str] = []
    if key is not None:
        autopilot.setup_signing(key, sign_outgoing=True)
        key_file = tmp_path / "mavlink.key"
        key_file.write_text(key.hex() + "\n")
        extra = ["--signing-key-file", str(key_file)]
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPT), "--adc", f"file:{raw}",
         "--mavlink", f"udpout:127.0.0.1:{router.port}", "--rate-hz", "50", "--count", "400",
         *extra],
    )  # fmt: skip
    try:

        def seen() -> bool:
            autopilot.mav.heartbeat_send(12, 3, 129, 2, 4)
            return drv.read_flex() is not None

        wait_until(seen, timeout_s=10.0, what="FLEX from the forwarder")
        sample = drv.read_flex()
        assert sample is not None and sample.counts == 2345
        raw.write_text("100\n")
        wait_until(lambda: drv.read_flex().counts == 100, what="new value")  # type: ignore[union-attr]
        assert drv.rejected.get("signature", 0) == 0
    finally:
        proc.kill()
        proc.wait(timeout=5)
        autopilot.close()
        router.close()
        drv.close()
