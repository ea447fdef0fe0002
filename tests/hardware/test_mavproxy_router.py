"""Through a real MAVLink router (issue 11): fake ArduSub -> MAVProxy (from PyPI, the test
extra) -> tetherctl's ArduSub driver on one of MAVProxy's outputs, with a second client (QGC's
place) on another output. tetherctl detects the vehicle through the router and adopts its
system id; its WINCH_STATUS reaches the vehicle from (that id, component 169) in MAVLink's
units; nothing it sends looks like a ground station. Real processes, real UDP on 127.0.0.1.

MAVProxy forwards an output's packets to its master only (mavproxy.py process_mavlink), never
to its other outputs: the second client sees the vehicle, not tetherctl. BlueOS's router
(mavlink-router / mavlink-server) routes endpoint to endpoint, so there QGC and Cockpit do see
WINCH_STATUS; the test asserts what MAVProxy really does, both ways."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from controller.signals import TetherStatus
from hardware.ardusub import WINCH_STATUS_HEALTHY, WINCH_STATUS_LOCKED, ArduSubVehicle
from hardware.emulators.fake_ardusub import FakeArduSub, KinematicRov
from hardware.mavlink import MAV_COMP_ID_WINCH, MAV_TYPE_GCS, MAV_TYPE_WINCH, load_mavutil
from tests.hardware.conftest import free_udp_port, wait_until

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is in the test extra (pip install)"),
]
SYSTEM = 3  # not 1: tetherctl must adopt the vehicle's id


class GroundClient:
    """A second client of the router (QGC / Cockpit's place): records what it receives."""

    def __init__(self, port: int) -> None:
        self.conn = load_mavutil().mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=250, source_component=190
        )
        self.seen: list[tuple[int, int, Any]] = []

    def pump(self) -> None:
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            if msg.get_type() != "BAD_DATA":
                self.seen.append((msg.get_srcSystem(), msg.get_srcComponent(), msg))

    def of(self, mtype: str, component: int | None = None) -> list[Any]:
        return [
            m
            for _, comp, m in self.seen
            if m.get_type() == mtype and (component is None or comp == component)
        ]


def test_winch_status_reaches_a_ground_client_through_mavproxy(tmp_path: Path) -> None:
    vehicle_port, tether_port, gcs_port = free_udp_port(), free_udp_port(), free_udp_port()
    gcs = GroundClient(gcs_port)
    router = subprocess.Popen(
        [
            str(MAVPROXY),
            f"--master=udpin:127.0.0.1:{vehicle_port}",
            f"--out=udpout:127.0.0.1:{tether_port}",
            f"--out=udpout:127.0.0.1:{gcs_port}",
            "--daemon",
            "--non-interactive",
            "--default-modules=",
            f"--state-basedir={tmp_path}",
        ],
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    fake = FakeArduSub(f"udpout:127.0.0.1:{vehicle_port}", KinematicRov(), system_id=SYSTEM).start()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{tether_port}", publish_hz=20.0)
    drv.open()
    try:
        wait_until(lambda: drv.vehicle_id == (SYSTEM, 1), timeout_s=30.0, what="detection")
        held = TetherStatus(
            0.0,
            8.0,
            0.0,
            0.6,
            9.80665,
            True,
            "hold",
            braked=True,
            supply_voltage_v=14.8,
            motor_current_a=0.4,
        )

        def at_the_vehicle() -> bool:
            drv.publish(held)
            return bool(fake.received_of("WINCH_STATUS"))

        wait_until(at_the_vehicle, timeout_s=30.0, what="WINCH_STATUS at the vehicle")
        time.sleep(1.5)  # a winch heartbeat or two, and the ground client's share
        ws = fake.received_of("WINCH_STATUS")[-1]
        assert (ws.src_system, ws.src_component) == (SYSTEM, MAV_COMP_ID_WINCH)
        assert ws.fields["tension"] == pytest.approx(1.0)  # kg
        assert ws.fields["line_length"] == pytest.approx(8.0)
        assert ws.fields["voltage"] == pytest.approx(14.8)
        assert ws.fields["current"] == pytest.approx(0.4)
        assert ws.fields["status"] == WINCH_STATUS_HEALTHY | WINCH_STATUS_LOCKED
        ours = [r for r in fake.received if r.src_component == MAV_COMP_ID_WINCH]
        assert all(r.src_system == SYSTEM for r in ours)  # never 255 (the pilot's GCS)
        beats = [r for r in ours if r.type == "HEARTBEAT"]
        assert beats and all(b.fields["type"] == MAV_TYPE_WINCH for b in beats)
        assert all(b.fields["type"] != MAV_TYPE_GCS for b in beats)
        # the ground client on MAVProxy's other output: it sees the vehicle (the router works)
        # and, MAVProxy forwarding outputs to the master only, nothing of tetherctl
        gcs.pump()
        assert any(s == SYSTEM and m.get_type() == "HEARTBEAT" for s, _, m in gcs.seen)
        assert not gcs.of("WINCH_STATUS", MAV_COMP_ID_WINCH)
    finally:
        drv.close()
        fake.stop()
        router.terminate()
        try:
            router.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            router.kill()
            router.communicate()
        gcs.conn.close()
