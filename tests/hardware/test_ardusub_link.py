"""ArduSub MAVLink driver over real UDP on 127.0.0.1: detection, conversion, validation,
link health and what tetherctl publishes (pymavlink on both ends, no mocks)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

from controller.signals import RovThrust, SpeedSource, TetherStatus
from hardware.ardusub import ArduSubVehicle, MavlinkFlexSensor
from hardware.emulators.fake_ardusub import FakeArduSub, KinematicRov
from hardware.interfaces import FlexSensorDriver, LinkState, VehicleDriver
from hardware.mavlink import MAV_COMP_ID_WINCH, MAV_TYPE_WINCH, load_mavutil
from tests.hardware.conftest import free_tcp_port, free_udp_port, wait_until


class ManualClock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


class Sender:
    """A scripted MAVLink peer (one system/component) sending exact values over UDP."""

    def __init__(self, port: int, system: int = 1, component: int = 1) -> None:
        mavutil = load_mavutil()
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system, source_component=component
        )
        self.mav = self.conn.mav

    def other(self, system: int, component: int) -> Any:
        mavutil = load_mavutil()
        return mavutil.mavlink.MAVLink(self.conn, srcSystem=system, srcComponent=component)

    def heartbeat(self, mav_type: int = 12, autopilot: int = 3, armed: bool = True) -> None:
        self.mav.heartbeat_send(mav_type, autopilot, 129 if armed else 1, 2, 4)

    def close(self) -> None:
        self.conn.close()


@pytest.fixture
def link() -> Iterator[tuple[ArduSubVehicle, Sender, ManualClock]]:
    port = free_udp_port()
    clock = ManualClock()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", clock=clock, publish_hz=50.0)
    drv.open()
    sender = Sender(port)
    yield drv, sender, clock
    sender.close()
    drv.close()


def detected(drv: ArduSubVehicle, sender: Sender) -> None:
    def beat() -> bool:
        sender.heartbeat()
        return drv.status().state == LinkState.OPEN

    wait_until(beat, what="vehicle detected")


def test_protocols(link: tuple[ArduSubVehicle, Sender, ManualClock]) -> None:
    drv, _, _ = link
    assert isinstance(drv, VehicleDriver)
    assert isinstance(MavlinkFlexSensor(drv), FlexSensorDriver)


def test_refuses_the_gcs_system_id_and_bad_urls() -> None:
    with pytest.raises(ValueError, match="255 is the pilot's GCS"):
        ArduSubVehicle("udpin:0.0.0.0:14550", source_system=255)
    with pytest.raises(ValueError, match="mavlink url"):
        ArduSubVehicle("http://vehicle")
    with pytest.raises(ValueError, match="port"):
        ArduSubVehicle("udpin:0.0.0.0:99999")


def test_detects_the_autopilot_not_a_gcs_or_another_system() -> None:
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", target_system=2)
    drv.open()
    sender = Sender(port, system=255, component=190)
    try:
        other = sender.other(1, 1)
        target = sender.other(2, 1)

        def beat() -> bool:
            sender.heartbeat(mav_type=6, autopilot=8)  # a ground station
            other.heartbeat_send(12, 3, 129, 2, 4)  # another vehicle
            target.heartbeat_send(12, 3, 1, 19, 4)  # our vehicle, disarmed, MANUAL
            return drv.vehicle_id is not None

        wait_until(beat, what="detection")
        assert drv.vehicle_id == (2, 1)
        wait_until(lambda: drv.mode == "MANUAL")
        assert drv.armed is False
    finally:
        sender.close()
        drv.close()


def test_telemetry_conversion(link: tuple[ArduSubVehicle, Sender, ManualClock]) -> None:
    drv, s, clock = link
    detected(drv, s)
    yaw = math.atan2(0.4, 0.3)
    s.mav.attitude_send(0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
    s.mav.vfr_hud_send(0.0, 0.45, 53, 0, -2.0, -0.1)
    s.mav.local_position_ned_send(0, 1.0, 2.0, 2.1, 0.3, 0.4, 0.0)
    wait_until(lambda: (t := drv.read()) is not None and t.speed_source == SpeedSource.MEASURED)
    tel = drv.read()
    assert tel is not None
    assert tel.yaw_rad == pytest.approx(yaw, abs=1e-6)
    assert tel.depth_m == pytest.approx(2.0, abs=1e-6)  # -VFR_HUD.alt, positive down
    # surge = velocity projected on the heading: (0.3, 0.4) along atan2(0.4, 0.3) -> 0.5 m/s
    assert tel.speed_m_s == pytest.approx(0.5, abs=1e-6)
    assert tel.link_ok and tel.armed
    assert tel.t_s == clock.t_s

    # no position estimate any more: VFR_HUD groundspeed, signed by the thrust command
    clock.t_s += 1.5
    s.heartbeat()
    s.mav.attitude_send(0, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)
    s.mav.vfr_hud_send(0.0, 0.45, 53, 0, -2.0, -0.1)
    pilot = s.other(255, 190)
    pilot.manual_control_send(1, -250, 0, 500, 0, 0)
    wait_until(lambda: (t := drv.read()) is not None and t.speed_source == SpeedSource.GROUNDSPEED)
    wait_until(lambda: drv.read().surge_thrust is not None)  # type: ignore[union-attr]
    tel = drv.read()
    assert tel is not None
    assert tel.surge_thrust == pytest.approx(-0.25)
    assert tel.speed_m_s == pytest.approx(-0.45, abs=1e-6)

    # no speed at all: estimate from the thrust command, v = v_full sqrt(|s|) -> -0.5 m/s
    clock.t_s += 1.5
    s.heartbeat()
    pilot.manual_control_send(1, -250, 0, 500, 0, 0)
    s.mav.scaled_pressure2_send(0, 1013.25 + 3.0 * 1000.0 * 9.81 / 100.0, 0.0, 1500)
    wait_until(
        lambda: (
            (t := drv.read()) is not None
            and t.speed_source == SpeedSource.THRUST_ESTIMATE
            and t.depth_m is not None
        )
    )
    tel = drv.read()
    assert tel is not None
    assert tel.speed_m_s == pytest.approx(-0.5)
    assert tel.depth_m == pytest.approx(3.0, abs=1e-4)  # from SCALED_PRESSURE2
    assert tel.yaw_rad is None  # ATTITUDE older than value_timeout_s

    # RC input 5 (forward) at 1600 us -> +0.25
    clock.t_s += 1.5
    s.heartbeat()
    ch = [1500] * 18
    ch[4] = 1600
    s.mav.rc_channels_send(0, 18, *ch, 255)
    wait_until(lambda: drv.read().surge_thrust == pytest.approx(0.25))  # type: ignore[union-attr]
    assert drv.read().speed_m_s == pytest.approx(0.5)  # type: ignore[union-attr]


def test_nan_inf_and_out_of_range_values_are_dropped_and_counted(
    link: tuple[ArduSubVehicle, Sender, ManualClock],
) -> None:
    drv, s, _ = link
    detected(drv, s)
    companion = s.other(1, 191)
    s.mav.attitude_send(0, 0.0, 0.0, 0.25, 0.0, 0.0, 0.0)
    companion.named_value_float_send(0, b"FLEX", 2047.0)
    wait_until(lambda: drv.read_flex() is not None and drv.read() is not None)
    s.mav.attitude_send(0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)
    s.mav.vfr_hud_send(0.0, math.inf, 0, 0, -math.inf, 0.0)
    s.mav.local_position_ned_send(0, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0)
    companion.named_value_float_send(0, b"FLEX", math.nan)
    companion.named_value_float_send(0, b"FLEX", math.inf)
    companion.named_value_float_send(0, b"FLEX", 5000.0)  # above adc_max 4095
    companion.named_value_float_send(0, b"FLEX", -1.0)
    wait_until(lambda: drv.rejected.get("flex", 0) >= 4, what="flex rejections")
    assert drv.rejected["attitude.yaw"] == 1
    assert drv.rejected["vfr_hud.alt"] == 1
    assert drv.rejected["vfr_hud.groundspeed"] == 1
    assert drv.rejected["local_position_ned.vx"] == 1
    assert drv.rejected["flex"] == 4
    tel = drv.read()
    flex = MavlinkFlexSensor(drv).read()
    assert tel is not None and flex is not None
    assert tel.yaw_rad == pytest.approx(0.25)  # last good value kept
    assert tel.speed_m_s is None  # no finite speed of any kind arrived
    assert flex.counts == 2047 and flex.seq == 1
    assert drv.status().frames_bad >= 8


def test_heartbeat_loss_clears_link_ok(link: tuple[ArduSubVehicle, Sender, ManualClock]) -> None:
    drv, s, clock = link
    detected(drv, s)
    s.mav.attitude_send(0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0)
    wait_until(lambda: drv.read() is not None)
    assert drv.read().link_ok  # type: ignore[union-attr]
    clock.t_s += 1.9  # within heartbeat_timeout_s = 2 s
    assert drv.read().link_ok  # type: ignore[union-attr]
    clock.t_s += 1.1  # 3 s without a heartbeat
    tel = drv.read()
    assert tel is not None and tel.link_ok is False
    assert drv.status().state == LinkState.LOST
    s.heartbeat()
    wait_until(lambda: drv.read().link_ok, what="heartbeat back")  # type: ignore[union-attr]
    assert drv.status().state == LinkState.OPEN


def test_publishes_winch_status_from_the_winch_component() -> None:
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", publish_hz=50.0)
    drv.open()
    fake = FakeArduSub(f"udpout:127.0.0.1:{port}", KinematicRov()).start()
    try:
        wait_until(lambda: drv.vehicle_id == (1, 1), what="detection")

        def sent() -> bool:
            drv.publish(TetherStatus(0.0, 12.5, -0.2, 0.8, 3.5, True, "gap"))
            return len(fake.received_of("NAMED_VALUE_FLOAT")) >= 2

        wait_until(sent, what="status at the vehicle")
        ws = fake.received_of("WINCH_STATUS")[0]
        assert (ws.src_system, ws.src_component) == (1, MAV_COMP_ID_WINCH)
        assert ws.fields["line_length"] == pytest.approx(12.5)
        assert ws.fields["speed"] == pytest.approx(-0.2)  # haul-in negative
        assert ws.fields["tension"] == pytest.approx(3.5 / 9.80665)  # kg, as MAVLink defines
        assert ws.fields["status"] == 1 | 4 | 256  # HEALTHY | MOVING | RETRACTING (haul-in)
        named = {r.fields["name"]: r for r in fake.received_of("NAMED_VALUE_FLOAT")}
        assert named["GAP"].fields["value"] == pytest.approx(0.8)
        assert named["TLEN"].fields["value"] == pytest.approx(12.5)
        assert named["GAP"].src_component == MAV_COMP_ID_WINCH
        wait_until(lambda: fake.received_of("HEARTBEAT"), what="winch heartbeat")
        for hb in fake.received_of("HEARTBEAT"):
            assert hb.fields["type"] == MAV_TYPE_WINCH  # never MAV_TYPE_GCS (6)
            assert hb.fields["autopilot"] == 8  # MAV_AUTOPILOT_INVALID
            assert (hb.src_system, hb.src_component) == (1, MAV_COMP_ID_WINCH)
        assert all(r.src_system != 255 for r in fake.received)
        # unknown gap: GAP is not sent, TLEN still is
        n_gap = sum(1 for r in fake.received_of("NAMED_VALUE_FLOAT") if r.fields["name"] == "GAP")
        n_tlen = len(fake.received_of("NAMED_VALUE_FLOAT")) - n_gap

        def sent_without_gap() -> bool:
            drv.publish(TetherStatus(0.0, 12.5, 0.0, None, None, False, "hold"))
            names = [r.fields["name"] for r in fake.received_of("NAMED_VALUE_FLOAT")]
            return names.count("TLEN") > n_tlen + 1

        wait_until(sent_without_gap)
        names = [r.fields["name"] for r in fake.received_of("NAMED_VALUE_FLOAT")]
        assert names.count("GAP") == n_gap
        last = fake.received_of("WINCH_STATUS")[-1]
        assert last.fields["status"] == 0 and math.isnan(last.fields["tension"])
    finally:
        fake.stop()
        drv.close()


def test_fake_vehicle_stream_and_fallbacks() -> None:
    port = free_udp_port()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}")
    drv.open()
    rov = KinematicRov(full_thrust_speed_m_s=1.0, tau_s=0.01)
    rov.set_thrust(RovThrust(surge=0.25))
    fake = FakeArduSub(f"udpout:127.0.0.1:{port}", rov).start()
    try:
        wait_until(
            lambda: (
                (t := drv.read()) is not None
                and t.speed_source == SpeedSource.MEASURED
                and abs((t.speed_m_s or 0) - 0.5) < 1e-3
            ),
            what="0.5 m/s measured",
        )
        tel = drv.read()
        assert tel is not None and tel.depth_m == pytest.approx(1.5) and tel.armed
        assert tel.surge_thrust == pytest.approx(0.25, abs=0.003)  # RC 5, 1 us resolution
        fake.send_local_position = False  # no DVL
        wait_until(
            lambda: drv.read().speed_source == SpeedSource.GROUNDSPEED,  # type: ignore[union-attr]
            what="groundspeed fallback",
        )
        assert drv.read().speed_m_s == pytest.approx(0.5, abs=1e-3)  # type: ignore[union-attr]
    finally:
        fake.stop()
        drv.close()


@pytest.mark.parametrize("layout", ["udpout", "tcp"])
def test_other_url_kinds(layout: str) -> None:
    """The driver sending first (udpout to a listening vehicle) and over TCP (BlueOS 5777-style)."""
    if layout == "udpout":
        port = free_udp_port()
        vehicle_url, driver_url = f"udpin:127.0.0.1:{port}", f"udpout:127.0.0.1:{port}"
    else:
        port = free_tcp_port()
        vehicle_url, driver_url = f"tcpin:127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    rov = KinematicRov()
    fake = FakeArduSub(vehicle_url, rov).start()
    drv = ArduSubVehicle(driver_url, publish_hz=20.0)
    drv.open()
    try:
        wait_until(lambda: drv.vehicle_id == (1, 1), timeout_s=8.0, what="detection")
        # telemetry assembles from several messages: wait for the depth's (VFR_HUD) to arrive
        wait_until(
            lambda: (t := drv.read()) is not None and t.depth_m is not None, what="telemetry"
        )
        assert drv.read().depth_m == pytest.approx(1.5)  # type: ignore[union-attr]

        def published() -> bool:
            drv.publish(TetherStatus(0.0, 7.0, 0.1, 0.5, None, True, "gap"))
            return bool(fake.received_of("WINCH_STATUS"))

        wait_until(published, timeout_s=5.0, what="WINCH_STATUS at the vehicle")
        assert fake.received_of("WINCH_STATUS")[0].src_component == MAV_COMP_ID_WINCH
    finally:
        drv.close()
        fake.stop()


# --- the vehicle's link: packets claiming its ids from another UDP source are ignored ---------


def _received(sender: Sender, mtype: str) -> int:
    """How many ``mtype`` messages ``sender``'s socket has received (drained, non-blocking)."""
    n = 0
    while (msg := sender.conn.recv_match(blocking=False)) is not None:
        n += msg.get_type() == mtype
    return n


def test_vehicle_packets_only_from_the_link_it_was_detected_on() -> None:
    port = free_udp_port()
    clock = ManualClock()  # values never age: only the source decides what is believed
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", clock=clock, publish_hz=50.0)
    drv.open()
    vehicle = Sender(port)  # the vehicle's link (e.g. mavlink-router's endpoint)
    spoof = Sender(port)  # another UDP source on the network, claiming system 1 / comp 1
    try:
        detected(drv, vehicle)
        vehicle.mav.attitude_send(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        vehicle.mav.vfr_hud_send(0.0, 0.5, 0, 0, -2.0, 0.0)
        vehicle.mav.local_position_ned_send(0, 0.0, 0.0, 2.0, 0.5, 0.0, 0.0)
        wait_until(
            lambda: (t := drv.read()) is not None and t.speed_m_s == pytest.approx(0.5),
            what="the vehicle's own telemetry",
        )
        companion, pilot = spoof.other(1, 191), spoof.other(255, 190)

        def spoof_round() -> bool:
            spoof.heartbeat(armed=False)
            spoof.mav.attitude_send(0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
            spoof.mav.vfr_hud_send(0.0, 3.0, 0, 0, -50.0, 0.0)
            spoof.mav.local_position_ned_send(0, 0.0, 0.0, 50.0, 3.0, 0.0, 0.0)
            companion.named_value_float_send(0, b"FLEX", 4000.0)
            pilot.manual_control_send(1, 1000, 0, 500, 0, 0)
            tel = drv.read()
            assert tel is not None
            assert tel.speed_m_s == pytest.approx(0.5) and tel.depth_m == pytest.approx(2.0)
            assert tel.yaw_rad == pytest.approx(0.0) and tel.surge_thrust is None
            assert tel.armed and drv.read_flex() is None
            return drv.rejected.get("foreign_link", 0) >= 6 * 20

        wait_until(spoof_round, what="120 spoofed packets counted and ignored")
        assert drv.vehicle_id == (1, 1) and drv.status().state == LinkState.OPEN
        # the vehicle's own link still flows
        vehicle.mav.local_position_ned_send(0, 0.0, 0.0, 2.0, 0.25, 0.0, 0.0)
        wait_until(lambda: drv.read().speed_m_s == pytest.approx(0.25))  # type: ignore[union-attr]
        # and what tetherctl publishes goes to the vehicle's link only
        at_spoof = _received(spoof, "WINCH_STATUS")  # what the spoofer may have had so far
        at_vehicle = [0]

        def published() -> bool:
            clock.t_s += 0.03  # past the 50 Hz publish period
            drv.publish(TetherStatus(0.0, 7.0, 0.1, 0.5, None, True, "gap"))
            at_vehicle[0] += _received(vehicle, "WINCH_STATUS")
            return at_vehicle[0] >= 3

        wait_until(published, what="WINCH_STATUS at the vehicle")
        assert at_spoof + _received(spoof, "WINCH_STATUS") == 0
    finally:
        spoof.close()
        vehicle.close()
        drv.close()


def test_the_vehicle_is_re_detected_on_another_link_only_after_it_was_lost() -> None:
    port = free_udp_port()
    clock = ManualClock()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", clock=clock)
    drv.open()
    old, new = Sender(port), Sender(port)
    try:
        detected(drv, old)
        old.mav.local_position_ned_send(0, 0.0, 0.0, 2.0, 0.5, 0.0, 0.0)
        old.mav.attitude_send(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        wait_until(lambda: (t := drv.read()) is not None and t.speed_m_s is not None)
        # while the vehicle is alive, a heartbeat from elsewhere does not move the lock
        new.heartbeat()
        wait_until(lambda: drv.rejected.get("foreign_link", 0) >= 1, what="refused")
        clock.t_s += 1.0
        assert drv.status().state == LinkState.OPEN
        # the vehicle goes silent past the heartbeat timeout: lost
        clock.t_s += 1.5
        assert drv.status().state == LinkState.LOST
        # ... and comes back on another link (router restarted): re-detected there
        new.heartbeat()
        wait_until(lambda: drv.status().state == LinkState.OPEN, what="re-detected")
        assert drv.relocks == 1 and drv.vehicle_id == (1, 1)
        new.mav.local_position_ned_send(0, 0.0, 0.0, 2.0, 0.7, 0.0, 0.0)
        new.mav.attitude_send(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        wait_until(lambda: drv.read().speed_m_s == pytest.approx(0.7))  # type: ignore[union-attr]
        refused = drv.rejected["foreign_link"]
        old.heartbeat()
        old.mav.local_position_ned_send(0, 0.0, 0.0, 2.0, 0.1, 0.0, 0.0)
        wait_until(lambda: drv.rejected["foreign_link"] >= refused + 2, what="old link refused")
        assert drv.read().speed_m_s == pytest.approx(0.7)  # type: ignore[union-attr]
    finally:
        old.close()
        new.close()
        drv.close()


def test_each_datagram_is_parsed_on_its_own() -> None:
    """Several messages in one datagram are all read; a partial message from another sender
    is dropped with its datagram and never swallows the vehicle's next one."""
    port = free_udp_port()
    clock = ManualClock()
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", clock=clock)
    drv.open()
    vehicle, other = Sender(port), Sender(port)
    ml = load_mavutil().mavlink
    try:
        detected(drv, vehicle)
        two = ml.MAVLink_attitude_message(0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0).pack(vehicle.mav)
        two += ml.MAVLink_local_position_ned_message(0, 0.0, 0.0, 2.0, 0.4, 0.0, 0.0).pack(
            vehicle.mav
        )
        vehicle.conn.write(two)
        wait_until(lambda: (t := drv.read()) is not None and t.speed_source == SpeedSource.MEASURED)
        tel = drv.read()
        assert tel is not None and tel.yaw_rad == pytest.approx(0.3)
        # half a message from elsewhere, then the vehicle's next datagram
        half = ml.MAVLink_local_position_ned_message(0, 0.0, 0.0, 9.0, 3.0, 0.0, 0.0).pack(
            other.mav
        )[:14]
        other.conn.write(half)
        wait_until(lambda: drv.rejected.get("partial_datagram", 0) >= 1, what="partial dropped")
        vehicle.mav.local_position_ned_send(0, 0.0, 0.0, 2.0, 0.6, 0.0, 0.0)
        wait_until(lambda: drv.read().speed_m_s == pytest.approx(0.6 * math.cos(0.3)))  # type: ignore[union-attr]
        assert drv.rejected.get("bad_data", 0) == 0
    finally:
        other.close()
        vehicle.close()
        drv.close()


def test_the_rov_position_is_in_the_usv_frame() -> None:
    """GLOBAL_POSITION_INT -> north/east of the origin the USV driver gives (one frame for
    usv_follow, issue 14): an offset of (1e-4, 2e-4) degrees at (45, 10) is the analytic
    (11.131885, 15.742862) m; no EKF_STATUS_REPORT with an absolute horizontal position, no
    origin yet or a 0/0 fix -> no position."""
    port = free_udp_port()
    clock = ManualClock()
    origin: list[tuple[float, float] | None] = [None]
    drv = ArduSubVehicle(f"udpin:127.0.0.1:{port}", clock=clock, origin=lambda: origin[0])
    drv.open()
    s = Sender(port)
    try:
        detected(drv, s)
        s.mav.global_position_int_send(0, 450001000, 100002000, 0, -2000, 0, 0, 0, 0)
        s.mav.attitude_send(0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0)
        wait_until(lambda: (t := drv.read()) is not None and t.yaw_rad is not None)
        origin[0] = (45.0, 10.0)
        tel = drv.read()
        # no EKF report yet: the estimator has not said it has a fix, so no position
        assert tel is not None and tel.north_m is None and tel.east_m is None
        n0 = drv.messages_ok
        s.mav.ekf_status_report_send(1 | 2 | 4 | 8, 0.1, 0.1, 0.1, 0.1, 0.0)  # no horiz_abs
        wait_until(lambda: drv.messages_ok > n0)
        assert drv.read().north_m is None  # type: ignore[union-attr]  # dead reckoning only
        n0 = drv.messages_ok
        s.mav.ekf_status_report_send(1 | 2 | 4 | 8 | 16, 0.1, 0.1, 0.1, 0.1, 0.0)
        wait_until(lambda: drv.messages_ok > n0)
        origin[0] = None
        assert drv.read().north_m is None  # type: ignore[union-attr]  # no origin yet
        origin[0] = (45.0, 10.0)
        tel = drv.read()
        assert tel is not None
        assert tel.north_m == pytest.approx(11.131885, abs=1e-5)
        assert tel.east_m == pytest.approx(15.742862, abs=1e-5)
        # "no fix" (0, 0) is refused, counted, and the old fix ages out
        clock.t_s += 1.5
        s.heartbeat()
        s.mav.ekf_status_report_send(1 | 2 | 4 | 8 | 16, 0.1, 0.1, 0.1, 0.1, 0.0)
        s.mav.global_position_int_send(0, 0, 0, 0, 0, 0, 0, 0, 0)
        wait_until(lambda: drv.rejected.get("global_position_int.no_fix", 0) > 0)
        tel = drv.read()
        assert tel is not None and tel.north_m is None
        # 6 km from the origin: beyond the flat earth's 5 km, no position
        n0 = drv.messages_ok
        s.mav.global_position_int_send(0, 450540000, 100000000, 0, 0, 0, 0, 0, 0)
        wait_until(lambda: drv.messages_ok > n0)  # this fix was accepted as data ...
        assert drv.read().north_m is None  # type: ignore[union-attr]  # ... but not as a position
        n0 = drv.messages_ok
        s.mav.global_position_int_send(0, 450000000, 100000000, 0, 0, 0, 0, 0, 0)
        wait_until(lambda: drv.messages_ok > n0)
        assert drv.read().north_m == pytest.approx(0.0, abs=1e-6)  # type: ignore[union-attr]
    finally:
        s.close()
        drv.close()
