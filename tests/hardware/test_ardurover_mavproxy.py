"""Both vehicles through one real MAVLink router (MAVProxy from the test extra): the fake ROV
(ArduSub, system 1) and the fake boat (ArduRover, system 2) are MAVProxy's two masters; the
ArduSub driver and the ArduRover driver each sit on their own output. Each driver takes its own
vehicle only; the boat's guided targets go through the router (MAVProxy routes a message to the
master of its target_system, mavproxy.py process_mavlink) and reach the boat, never the ROV.
Untargeted messages (tetherctl's heartbeat) go to MAVProxy's first master only. Real processes,
real UDP on 127.0.0.1."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controller.signals import UsvTarget
from hardware.ardurover import ArduRoverUsv
from hardware.ardusub import ArduSubVehicle
from hardware.emulators.fake_ardurover import FakeArduRover
from hardware.emulators.fake_ardusub import FakeArduSub, KinematicRov
from hardware.mavlink import MAV_COMP_ID_WINCH
from tests.hardware.conftest import free_udp_port, wait_until

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is in the test extra (pip install)"),
]
ROV, BOAT = 1, 2


def test_rov_and_boat_through_one_router(tmp_path: Path) -> None:
    rov_in, boat_in = free_udp_port(), free_udp_port()
    rov_out, boat_out = free_udp_port(), free_udp_port()
    router = subprocess.Popen(
        [
            str(MAVPROXY),
            f"--master=udpin:127.0.0.1:{rov_in}",
            f"--master=udpin:127.0.0.1:{boat_in}",
            f"--out=udpout:127.0.0.1:{rov_out}",
            f"--out=udpout:127.0.0.1:{boat_out}",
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
    rov = FakeArduSub(f"udpout:127.0.0.1:{rov_in}", KinematicRov(), system_id=ROV).start()
    boat = FakeArduRover(f"udpout:127.0.0.1:{boat_in}", system_id=BOAT, speed_m_s=3.0).start()
    vehicle = ArduSubVehicle(f"udpin:127.0.0.1:{rov_out}", target_system=ROV)
    usv = ArduRoverUsv(f"udpin:127.0.0.1:{boat_out}", system_id=BOAT, home_wait_s=1.0)
    vehicle.open()
    usv.open()
    try:
        wait_until(lambda: usv.read() is not None, timeout_s=30.0, what="the boat via MAVProxy")
        wait_until(lambda: vehicle.vehicle_id == (ROV, 1), timeout_s=30.0, what="the ROV")
        assert usv.origin == boat.home and usv.origin_source == "HOME_POSITION"
        wait_until(lambda: (ROV, 1, 12) in usv.ignored_vehicles, what="the ROV seen, ignored")
        target = UsvTarget(north_m=8.0, east_m=6.0)

        def arrived() -> bool:
            usv.command(target)
            time.sleep(0.04)
            tel = usv.read()
            return tel is not None and math.hypot(tel.north_m - 8.0, tel.east_m - 6.0) < 0.1

        wait_until(arrived, timeout_s=30.0, what="the boat at the target, via MAVProxy")
        assert boat.accepted[-1] == pytest.approx((8.0, 6.0), abs=0.02)
        targets = boat.received_of("SET_POSITION_TARGET_GLOBAL_INT")
        assert targets and all(
            (r.src_system, r.src_component) == (BOAT, MAV_COMP_ID_WINCH) for r in targets
        )
        assert not rov.received_of("SET_POSITION_TARGET_GLOBAL_INT")  # the ROV never gets them
        # what the boat heard: tetherctl as its winch component (2, 169), and MAVProxy's own
        # ground-station heartbeat (255, 230: MAVProxy is a GCS); tetherctl's heartbeat carries
        # no target_system, so MAVProxy sends it to its first master (the ROV) only
        heard = {(r.src_system, r.src_component) for r in boat.received}
        assert heard <= {(BOAT, MAV_COMP_ID_WINCH), (255, 230)}, heard
        assert all(r.type == "HEARTBEAT" for r in boat.received if r.src_system == 255)
    finally:
        usv.close()
        vehicle.close()
        boat.stop()
        rov.stop()
        router.terminate()
        try:
            router.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            router.kill()
            router.communicate()
