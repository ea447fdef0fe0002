"""usv_follow end to end over real links (issue 14): the runtime ticking the core at 25 Hz over
the serial feeder driver (pty), the ArduSub driver and the ArduRover driver (MAVLink over UDP
on 127.0.0.1), against the plant's emulators in their own process (the ROV at the tank's
start, 4 m north of the origin) and the fake ArduRover boat 10 m south of the origin.

The boat is 14 m from the ROV, beyond the band's 8 m: with usv_follow on it is sent towards the
ROV, stops 3 m short of it (at 1 m north) and holds there; when its telemetry stops, the core
holds it (USV_HELD) and says why. The plant's feeder does not ride this fake boat (the two
emulators are separate worlds): this is the chain of links and decisions, not the physics
(tests/evaluation/test_usv_survey.py runs the coupled plant)."""

from __future__ import annotations

import asyncio
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from app.runtime.clock import RealTimeClock
from app.runtime.factory import build_hardware_parts
from app.runtime.runtime import Runtime
from controller.commands import AlarmCode, SetUsvFollow
from hardware.config import parse_config
from hardware.emulators.fake_ardurover import FakeArduRover
from hardware.geo import DEFAULT_HOME
from tests.hardware.conftest import free_udp_port
from tests.hardware.test_e2e_links import LOOP_HZ, all_inputs, rig_config, until

pytestmark = pytest.mark.slow


def test_usv_follow_over_real_links(tmp_path: Path) -> None:
    link = str(tmp_path / "ttyFEEDER")
    udp_rov, udp_boat = free_udp_port(), free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli.main", "emulate", "rig", "--pty", "--link", link,
         "--mavlink", f"udpout:127.0.0.1:{udp_rov}", "--duration", "120"],
        stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    boat = FakeArduRover(f"udpout:127.0.0.1:{udp_boat}", start_m=(-10.0, 0.0), speed_m_s=2.0)
    try:
        assert proc.stdout is not None
        plant: dict[str, float] = {}
        for _ in range(10):
            line = proc.stdout.readline()
            if line.startswith("plant:"):
                plant = {k: float(v) for k, v in (kv.split("=") for kv in line.split()[1:])}
                break
        assert plant, "the emulator did not describe its plant"
        base = rig_config(tmp_path, link, udp_rov, plant)
        raw = {
            "feeder": {
                "port": link,
                "wheel_radius_m": plant["wheel_radius_m"],
                "ticks_per_rev": int(plant["ticks_per_rev"]),
                "max_line_speed_m_s": plant["max_line_speed_m_s"],
            },
            "vehicle": {"mavlink": f"udpin:127.0.0.1:{udp_rov}", "target_system": 1},
            "flex": {"source": "mavlink", "calibration": str(base.flex.calibration)},
            "controller": {"initial_length_m": plant["deployed_length_m"]},
            "usv": {
                "mavlink": f"udpin:127.0.0.1:{udp_boat}",
                "system_id": 2,
                "origin_lat_deg": DEFAULT_HOME[0],
                "origin_lon_deg": DEFAULT_HOME[1],
            },
        }
        rig, core, _ = build_hardware_parts(parse_config(raw))
        boat.start()

        async def main() -> None:
            rt = Runtime(rig, core, LOOP_HZ, RealTimeClock())
            await rt.start()
            try:
                s = await until(
                    rt,
                    lambda s: all_inputs(s) and s.status.usv_state == "off",
                    20.0,
                    "samples from the emulators and the boat",
                )
                assert s.links["usv"].state == "open", s.links["usv"]
                answer = await rt.submit(SetUsvFollow(True, source="test"))
                assert answer.accepted, answer.reason
                s = await until(rt, lambda s: s.status.usv_state == "following", 5.0, "following")
                assert s.status.usv_offset_m == pytest.approx(14.0, abs=0.5)
                s = await until(
                    rt, lambda s: s.status.usv_state == "holding", 20.0, "holding again"
                )
                # it stays where it stopped: another 25 ticks of the loop, still holding
                held_from = rt.latest().seq
                await until(rt, lambda s: s.seq >= held_from + 25, 5.0, "25 more ticks")
                n, e = boat.position()
                assert n == pytest.approx(1.0, abs=0.6) and abs(e) < 0.3, (n, e)
                assert rt.latest().status.usv_state == "holding"
                assert rt.latest().status.usv_offset_m == pytest.approx(3.0, abs=0.6)
                # the boat falls silent: the core holds it and says why
                boat.silent = True
                s = await until(rt, lambda s: s.status.usv_state == "held", 5.0, "held")
                why = {a.code: a.message for a in s.status.alarms}[AlarmCode.USV_HELD]
                assert "USV holds position" in why and "older" in why, why
                assert math.isfinite(s.status.length_m)
            finally:
                await rt.stop()

        asyncio.run(main())
    finally:
        boat.stop()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
