"""ArduRover (boat) MAVLink driver over real UDP on 127.0.0.1: detection by type and system id,
lat/lon to local metres, validation, guided targets reaching the fake boat, refusals, link
health (pymavlink on both ends, no mocks)."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from typing import Any

import pytest

from controller.signals import UsvTarget
from hardware.ardurover import (
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    POSITION_ONLY_TYPE_MASK,
    ArduRoverUsv,
)
from hardware.emulators.fake_ardurover import DEFAULT_HOME, FakeArduRover
from hardware.geo import EARTH_RADIUS_M, global_from_local, local_from_global
from hardware.interfaces import LinkState, UsvDriver
from hardware.mavlink import MAV_COMP_ID_WINCH, MAV_TYPE_GCS, MAV_TYPE_WINCH, load_mavutil
from tests.hardware.conftest import free_udp_port, wait_until

ORIGIN = (45.0, 10.0)
BOAT = 2
SUBMARINE, SURFACE_BOAT, GROUND_ROVER = 12, 11, 10
ARDUPILOT = 3


class ManualClock:
    def __init__(self) -> None:
        self.t_s = 100.0

    def __call__(self) -> float:
        return self.t_s


class Sender:
    """A scripted MAVLink peer sending exact values over UDP as (system, component)."""

    def __init__(self, port: int, system: int = BOAT, component: int = 1) -> None:
        self.conn = load_mavutil().mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system, source_component=component
        )
        self.mav = self.conn.mav

    def other(self, system: int, component: int = 1) -> Any:
        return load_mavutil().mavlink.MAVLink(self.conn, srcSystem=system, srcComponent=component)

    def heartbeat(self, mav: Any = None, mav_type: int = SURFACE_BOAT, mode: int = 15) -> None:
        (mav or self.mav).heartbeat_send(mav_type, ARDUPILOT, 1 | 8 | 16 | 128, mode, 4)

    def fix(
        self,
        lat_e7: int,
        lon_e7: int,
        vx_cm_s: int = 0,
        vy_cm_s: int = 0,
        hdg_cdeg: int = 0,
        mav: Any = None,
    ) -> None:
        (mav or self.mav).global_position_int_send(
            0, lat_e7, lon_e7, 0, 0, vx_cm_s, vy_cm_s, 0, hdg_cdeg
        )

    def close(self) -> None:
        self.conn.close()


def e7(deg: float) -> int:
    return round(deg * 1e7)


@pytest.fixture
def scripted() -> Iterator[tuple[ArduRoverUsv, Sender, ManualClock]]:
    port = free_udp_port()
    clock = ManualClock()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=BOAT, origin=ORIGIN, clock=clock)
    drv.open()
    sender = Sender(port)
    yield drv, sender, clock
    sender.close()
    drv.close()


def detect(drv: ArduRoverUsv, sender: Sender) -> None:
    def beat() -> bool:
        sender.heartbeat()
        return drv.status().state == LinkState.OPEN

    wait_until(beat, what="boat detected")


def first_fix(drv: ArduRoverUsv, sender: Sender, lat_e7: int, lon_e7: int, **kw: int) -> None:
    def send() -> bool:
        sender.fix(lat_e7, lon_e7, **kw)
        return drv.read() is not None

    wait_until(send, what="first fix")


def settle(drv: ArduRoverUsv, seq: int, what: str = "fix") -> None:
    wait_until(lambda: (t := drv.read()) is not None and t.seq > seq, what=what)


def test_is_a_usv_driver_and_refuses_bad_settings() -> None:
    drv: UsvDriver = ArduRoverUsv("udpin:127.0.0.1:14551", system_id=BOAT)  # mypy: the protocol
    assert drv.read() is None
    with pytest.raises(ValueError, match="ground station"):
        ArduRoverUsv("udpin:127.0.0.1:14551", system_id=255)
    with pytest.raises(ValueError, match=r"1\.\.254"):
        ArduRoverUsv("udpin:127.0.0.1:14551", system_id=0)
    with pytest.raises(ValueError, match="mavlink url"):
        ArduRoverUsv("http://boat", system_id=BOAT)
    with pytest.raises(ValueError, match="origin latitude"):
        ArduRoverUsv("udpin:127.0.0.1:14551", system_id=BOAT, origin=(math.nan, 8.0))
    with pytest.raises(ValueError, match="max_target_distance_m"):
        ArduRoverUsv("udpin:127.0.0.1:14551", system_id=BOAT, max_target_distance_m=math.inf)
    with pytest.raises(ValueError, match="source_component"):
        ArduRoverUsv("udpin:127.0.0.1:14551", system_id=BOAT, source_component=1)


def test_flat_earth_conversion_round_trips_and_matches_the_sphere() -> None:
    for north, east in ((0.0, 0.0), (123.4, -56.7), (-999.0, 999.0)):
        lat, lon = global_from_local(north, east, ORIGIN)
        n2, e2 = local_from_global(lat, lon, ORIGIN)
        assert (n2, e2) == pytest.approx((north, east), abs=1e-9)
    # across the antimeridian
    lat, lon = global_from_local(0.0, 100.0, (0.0, 179.9995))
    assert -180.0 <= lon < -179.999
    assert local_from_global(lat, lon, (0.0, 179.9995)) == pytest.approx((0.0, 100.0), abs=1e-6)


def test_detects_the_boat_by_type_and_system_id_never_another_vehicle() -> None:
    port = free_udp_port()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=BOAT, origin=ORIGIN)
    drv.open()
    sender = Sender(port, system=255, component=190)
    rov = sender.other(1)  # the ROV: ArduSub, system 1
    other_boat = sender.other(3)  # another ArduPilot boat
    impostor = sender.other(BOAT)  # our id, but a ground rover's heartbeat
    boat = sender.other(BOAT)
    lat, lon = e7(ORIGIN[0] + 1e-4), e7(ORIGIN[1])
    try:

        def noise() -> bool:
            sender.mav.heartbeat_send(MAV_TYPE_GCS, 8, 0, 0, 4)  # a ground station
            sender.heartbeat(rov, mav_type=SUBMARINE, mode=2)
            sender.heartbeat(other_boat)
            sender.heartbeat(impostor, mav_type=GROUND_ROVER)
            sender.fix(lat, lon, mav=rov)
            sender.fix(lat, lon, mav=other_boat)
            time.sleep(0.01)
            return drv.rejected.get("heartbeat_not_a_boat", 0) >= 20

        wait_until(noise, what="twenty impostor heartbeats")
        assert not drv.detected and drv.read() is None
        assert drv.status().state == LinkState.CONNECTING
        assert (1, 1, SUBMARINE) in drv.ignored_vehicles
        assert (3, 1, SURFACE_BOAT) in drv.ignored_vehicles

        def beat() -> bool:
            sender.heartbeat(boat)
            sender.fix(lat, lon, mav=boat)
            return drv.read() is not None

        wait_until(beat, what="the boat's first fix")
        assert drv.detected and drv.mode == "GUIDED"
        tel = drv.read()
        assert tel is not None and tel.link_ok and tel.guided and tel.armed
        assert tel.north_m == pytest.approx(11.132, abs=1e-3)
        # the ROV's and the other boat's positions never become the boat's
        seq = tel.seq
        far = e7(ORIGIN[0] + 2e-4)
        for _ in range(10):
            sender.fix(far, lon, mav=rov)
            sender.fix(far, lon, mav=other_boat)
        sender.fix(lat, e7(ORIGIN[1] + 1e-5), mav=boat)
        settle(drv, seq)
        tel = drv.read()
        assert tel is not None and tel.north_m == pytest.approx(11.132, abs=1e-3)
    finally:
        sender.close()
        drv.close()


def test_a_known_offset_gives_the_analytic_north_east(
    scripted: tuple[ArduRoverUsv, Sender, ManualClock],
) -> None:
    drv, s, _ = scripted
    detect(drv, s)
    # 1e-4 degree of latitude north and 2e-4 of longitude east of (45 N, 10 E)
    first_fix(drv, s, e7(45.0001), e7(10.0002), vx_cm_s=150, vy_cm_s=-50, hdg_cdeg=9000)
    tel = drv.read()
    assert tel is not None
    # ArduPilot's LOCATION_SCALING_FACTOR (AP_Math/location.h): 0.011131884502145034 m per
    # 1e-7 degree of latitude, times cos(latitude) for longitude: 1000 and 2000 units here
    assert tel.north_m == pytest.approx(1000 * 0.011131884502145034, abs=1e-6)
    assert tel.north_m == pytest.approx(11.131885, abs=1e-6)
    assert tel.east_m == pytest.approx(15.742862, abs=1e-6)
    # the same point's great-circle distance on the sphere (haversine) agrees to 1e-6
    p1, p2 = math.radians(45.0), math.radians(45.0001)
    dl = math.radians(0.0002)
    h = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    sphere = 2 * EARTH_RADIUS_M * math.asin(math.sqrt(h))
    assert math.hypot(tel.north_m, tel.east_m) == pytest.approx(sphere, rel=1e-5)
    assert (tel.velocity_north_m_s, tel.velocity_east_m_s) == (1.5, -0.5)
    assert tel.heading_rad == pytest.approx(math.pi / 2)
    seq = tel.seq
    s.fix(e7(45.0001), e7(10.0002), hdg_cdeg=27000)  # west: -pi/2 (0 = north, clockwise)
    settle(drv, seq)
    tel = drv.read()
    assert tel is not None and tel.heading_rad == pytest.approx(-math.pi / 2)


def test_implausible_values_are_faults_not_data(
    scripted: tuple[ArduRoverUsv, Sender, ManualClock],
) -> None:
    drv, s, clock = scripted
    detect(drv, s)
    lat, lon = e7(45.0001), e7(10.0)
    first_fix(drv, s, lat, lon)
    time.sleep(0.1)  # the fixes still in flight
    good = drv.read()
    assert good is not None
    cases = [
        ((e7(91.0), lon), {}, "global_position_int.lat"),
        ((lat, e7(-181.0)), {}, "global_position_int.lon"),
        ((0, 0), {}, "global_position_int.no_fix"),
        ((lat, lon), {"vx_cm_s": 3000, "vy_cm_s": 0}, "global_position_int.velocity"),
        ((lat, lon), {"hdg_cdeg": 40000}, "global_position_int.hdg"),
    ]
    for (la, lo), kw, key in cases:
        s.fix(la, lo, **kw)
        wait_until(lambda k=key: drv.rejected.get(k, 0) >= 1, what=key)  # type: ignore[misc]
    s.fix(e7(45.06), lon)  # 6.7 km from the origin: beyond the flat-earth frame
    wait_until(lambda: drv.rejected.get("global_position_int.range", 0) >= 1, what="range")
    s.mav.attitude_send(0, 0.0, 0.0, math.nan, 0.0, 0.0, 0.0)
    wait_until(lambda: drv.rejected.get("attitude.yaw", 0) >= 1, what="NaN yaw")
    assert drv.read() == good  # nothing of it became data
    # a jump of 100 m in 0.2 s (5 m/s allowed): a fault; five consistent fixes there: believed
    clock.t_s += 0.2
    jumped = e7(45.0001 + 100.0 / 111319.5)
    s.fix(jumped, lon)
    wait_until(lambda: drv.rejected.get("global_position_int.jump", 0) == 1, what="jump")
    assert drv.read() == good
    for i in range(2, 6):
        clock.t_s += 0.2
        s.fix(jumped, lon)
        if i < 5:
            wait_until(lambda i=i: drv.rejected["global_position_int.jump"] == i)  # type: ignore[misc]
            assert drv.read() == good
    settle(drv, good.seq, "the jump believed")
    assert drv.rejected["global_position_int.jump"] == 4 and drv.relocations == 1
    tel = drv.read()
    assert tel is not None and tel.north_m == pytest.approx(good.north_m + 100.0, abs=0.05)
    assert drv.status().frames_bad == sum(drv.rejected.values()) == 11


def test_origin_from_home_position_else_the_first_fix() -> None:
    port = free_udp_port()
    clock = ManualClock()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=BOAT, home_wait_s=1.0, clock=clock)
    drv.open()
    s = Sender(port)
    try:
        detect(drv, s)
        home = (e7(45.0), e7(10.0))
        s.mav.home_position_send(*home, 0, 0.0, 0.0, 0.0, [1.0, 0, 0, 0], 0, 0, 0)
        first_fix(drv, s, e7(45.0001), e7(10.0))
        assert drv.origin == (45.0, 10.0) and drv.origin_source == "HOME_POSITION"
        tel = drv.read()
        assert tel is not None and tel.north_m == pytest.approx(11.132, abs=1e-3)
        # the driver asked the boat for its home and its position stream
        assert drv.messages_ok > 0
    finally:
        s.close()
        drv.close()
    port = free_udp_port()
    drv = ArduRoverUsv(f"udpin:127.0.0.1:{port}", system_id=BOAT, home_wait_s=1.0, clock=clock)
    drv.open()
    s = Sender(port)
    try:
        detect(drv, s)
        s.fix(e7(45.0001), e7(10.0))
        time.sleep(0.2)
        assert drv.read() is None  # waiting for HOME_POSITION
        clock.t_s += 1.0
        first_fix(drv, s, e7(45.0002), e7(10.0))
        assert drv.origin == (45.0002, 10.0) and drv.origin_source == "first fix"
        tel = drv.read()
        assert tel is not None and (tel.north_m, tel.east_m) == (0.0, 0.0)
    finally:
        s.close()
        drv.close()


# --- against the fake boat -------------------------------------------------------------------


@pytest.fixture
def boat() -> Iterator[tuple[ArduRoverUsv, FakeArduRover]]:
    port = free_udp_port()
    drv = ArduRoverUsv(
        f"udpin:127.0.0.1:{port}",
        system_id=BOAT,
        max_target_distance_m=50.0,
        heartbeat_timeout_s=1.5,  # the boat beats at 1 Hz
        home_wait_s=0.5,
    )
    drv.open()
    fake = FakeArduRover(
        f"udpout:127.0.0.1:{port}", system_id=BOAT, start_m=(2.0, -3.0), speed_m_s=4.0
    ).start()
    wait_until(lambda: drv.read() is not None, timeout_s=10.0, what="the boat's position")
    yield drv, fake
    fake.stop()
    drv.close()


def command_until(drv: ArduRoverUsv, target: UsvTarget, done: Any, timeout_s: float) -> None:
    def step() -> bool:
        drv.command(target)
        time.sleep(0.04)  # a 25 Hz control tick
        return bool(done())

    wait_until(step, timeout_s=timeout_s, what=f"boat at {target}")


def test_a_guided_target_reaches_the_fake_which_goes_there(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    assert drv.origin == fake.home and drv.origin_source == "HOME_POSITION"
    start = drv.read()
    assert start is not None
    assert (start.north_m, start.east_m) == pytest.approx((2.0, -3.0), abs=0.02)
    target = UsvTarget(north_m=20.0, east_m=-10.0)
    t0 = time.monotonic()

    def arrived() -> bool:
        tel = drv.read()
        return tel is not None and math.hypot(tel.north_m - 20.0, tel.east_m + 10.0) < 0.1

    command_until(drv, target, arrived, timeout_s=15.0)
    elapsed = time.monotonic() - t0
    # 19.3 m at 4 m/s: 4.8 s, plus the link's latency
    assert 4.0 < elapsed < 12.0, elapsed
    assert fake.accepted[-1] == pytest.approx((20.0, -10.0), abs=0.02)  # 1e-7 deg ~ 1.1 cm
    sent = fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")
    assert sent and all(
        (r.src_system, r.src_component) == (BOAT, MAV_COMP_ID_WINCH)
        and r.fields["target_system"] == BOAT
        and r.fields["target_component"] == 1
        and r.fields["type_mask"] == POSITION_ONLY_TYPE_MASK == 3580
        and r.fields["coordinate_frame"] == MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        for r in sent
    )
    # one target commanded ~120 times at 25 Hz: sent once, then repeated at 1 Hz
    span = sent[-1].t_s - sent[0].t_s
    assert len(sent) <= span * 1.0 + 2, (len(sent), span)
    tel = drv.read()
    assert tel is not None and tel.heading_rad == pytest.approx(math.atan2(-7.0, 18.0), abs=0.01)


def test_a_changing_target_is_sent_at_most_at_10_hz(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    n0 = len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT"))
    t0 = time.monotonic()
    i = 0
    while time.monotonic() - t0 < 2.0:
        i += 1
        drv.command(UsvTarget(2.0 + 0.01 * i, -3.0))
        time.sleep(0.01)
    time.sleep(0.2)
    sent = len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")) - n0
    assert i > 100 and 10 <= sent <= 22, (i, sent)


def test_hold_is_a_target_at_the_boat_s_position_when_the_hold_began(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat

    def halfway() -> bool:
        tel = drv.read()
        return tel is not None and tel.north_m > 10.0

    command_until(drv, UsvTarget(30.0, -3.0), halfway, timeout_s=10.0)
    here = drv.read()
    assert here is not None
    hold = UsvTarget(math.nan, math.nan, hold=True)  # a hold ignores its position fields
    n0 = len(fake.accepted)
    command_until(drv, hold, lambda: len(fake.accepted) > n0, timeout_s=3.0)
    for _ in range(30):  # held: more hold commands do not move the hold point
        drv.command(hold)
        time.sleep(0.04)
    held = fake.accepted[-1]
    # latched within a fix or two of travel (4 m/s x 0.1 s each) of where the hold began
    assert math.hypot(held[0] - here.north_m, held[1] - here.east_m) < 1.0
    assert all(a == held for a in fake.accepted[n0:])
    wait_until(lambda: fake.velocity_m_s == (0.0, 0.0), what="the boat stopped")
    assert fake.position() == pytest.approx(held, abs=1e-6)
    # a gust pushes the boat 3 m east: the hold point stays where the hold began
    fake.push(0.0, 3.0)
    command_until(
        drv,
        hold,
        lambda: (t := drv.read()) is not None and t.east_m > held[1] + 2.5,
        timeout_s=3.0,
    )
    for _ in range(40):
        drv.command(hold)
        time.sleep(0.04)
    assert all(a == held for a in fake.accepted[n0:])
    assert fake.position() == pytest.approx(held, abs=1e-6)


def test_nan_and_too_far_targets_are_refused_and_nothing_is_sent(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    for bad in (UsvTarget(math.nan, 0.0), UsvTarget(0.0, math.inf), UsvTarget(-math.inf, 1.0)):
        with pytest.raises(ValueError, match="must be finite numbers"):
            drv.command(bad)
    with pytest.raises(ValueError, match=r"more than max_target_distance_m = 50 m"):
        drv.command(UsvTarget(60.0, 0.0))  # 58 m from the boat at (2, -3)
    with pytest.raises(ValueError, match="from the origin"):
        drv.command(UsvTarget(1e7, 0.0))
    with pytest.raises(TypeError):
        drv.command((1.0, 2.0))  # type: ignore[arg-type]
    time.sleep(1.2)
    assert not fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")
    assert fake.accepted == []


def test_a_target_grown_too_far_before_it_is_sent_is_not_sent() -> None:
    """Commanded before the boat's position is known: checked again when it is."""
    port = free_udp_port()
    drv = ArduRoverUsv(
        f"udpin:127.0.0.1:{port}",
        system_id=BOAT,
        origin=DEFAULT_HOME,
        max_target_distance_m=50,
    )
    drv.open()
    # commanded before the boat exists, so its position is surely unknown (a boat started
    # first could report its position before the command under load: CI saw it)
    drv.command(UsvTarget(80.0, 0.0))  # position unknown yet: stored
    fake = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=BOAT).start()
    try:

        def refused() -> bool:
            if drv.read() is None:
                # keep it active until the position comes; once it has come, command() itself
                # refuses the target (ValueError), and the stored one is checked at send time
                with contextlib.suppress(ValueError):
                    drv.command(UsvTarget(80.0, 0.0))
            return drv.refused.get("too_far", 0) > 0

        wait_until(refused, timeout_s=10.0, what="refused at send time")
        assert "more than 50 m: not sending" in drv.status().detail
        time.sleep(0.5)
        assert not fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")
    finally:
        fake.stop()
        drv.close()


def test_silence_means_link_not_ok_and_nothing_sent(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    target = UsvTarget(5.0, -3.0)
    command_until(drv, target, lambda: len(fake.accepted) > 0, timeout_s=3.0)
    fake.silent = True  # the boat's radio drops: it still hears, it sends nothing
    command_until(drv, target, lambda: drv.status().state == LinkState.LOST, timeout_s=3.0)
    tel = drv.read()
    assert tel is not None and not tel.link_ok and not tel.guided
    n = len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT"))
    for _ in range(50):  # 2 s of commands into a stale link
        drv.command(target)
        time.sleep(0.04)
    assert len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")) == n
    assert "heartbeat stale: not sending" in drv.status().detail
    fake.silent = False  # back: sending resumes
    n = len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT"))
    command_until(
        drv,
        target,
        lambda: len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")) > n,
        timeout_s=5.0,
    )


def test_nothing_is_sent_outside_guided_nor_after_commands_stop(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    fake.mode = 4  # HOLD: the pilot took the boat out of GUIDED
    wait_until(lambda: drv.mode == "HOLD", timeout_s=3.0, what="HOLD seen")
    tel = drv.read()
    assert tel is not None and tel.link_ok and not tel.guided
    for _ in range(40):
        drv.command(UsvTarget(5.0, -3.0))
        time.sleep(0.04)
    assert not fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")
    assert "boat in HOLD, not GUIDED: not sending" in drv.status().detail
    fake.mode = 15
    wait_until(lambda: drv.mode == "GUIDED", timeout_s=3.0, what="GUIDED seen")
    drv.command(UsvTarget(5.0, -3.0))
    wait_until(lambda: fake.received_of("SET_POSITION_TARGET_GLOBAL_INT"), what="sent in GUIDED")
    # the runtime stops commanding: the driver stops resending after command_timeout_s (2 s)
    time.sleep(2.1)
    n = len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT"))
    time.sleep(1.5)
    assert len(fake.received_of("SET_POSITION_TARGET_GLOBAL_INT")) == n
    assert "no command for 2 s" in drv.status().detail


def test_the_fake_takes_only_targets_addressed_to_its_system(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    lat, lon = global_from_local(10.0, 0.0, fake.home)
    fake_port = fake._conn.port.getsockname()[1]  # the boat's own (udpout) socket
    other = load_mavutil().mavlink_connection(
        f"udpout:127.0.0.1:{fake_port}", source_system=BOAT, source_component=191
    )
    try:
        for target_system in (3, 1):  # another boat, the ROV
            other.mav.set_position_target_global_int_send(
                0, target_system, 1, 6, POSITION_ONLY_TYPE_MASK, e7(lat), e7(lon), *[0.0] * 10
            )
        other.mav.set_position_target_global_int_send(
            0, BOAT, 1, 6, 0x0DFF, e7(lat), e7(lon), *[0.0] * 10
        )  # position ignored: not a position target
        wait_until(lambda: fake.ignored_targets >= 3, what="targets ignored")
    finally:
        other.close()
    assert fake.accepted == []
    assert drv.read() is not None


def test_heartbeats_the_fake_never_a_gcs_nor_tetherctl() -> None:
    """Everything on the wire: the boat's heartbeats are SURFACE_BOAT from (2, 1); tetherctl's
    are WINCH from (2, 169); nobody is a ground station or system 255."""
    port = free_udp_port()
    listener = load_mavutil().mavlink_connection(f"udpin:127.0.0.1:{port}")
    fake = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=BOAT).start()
    seen: list[tuple[int, int, int, int]] = []
    try:
        deadline = time.monotonic() + 2.5
        while time.monotonic() < deadline:
            msg = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
            if msg is not None:
                seen.append((msg.get_srcSystem(), msg.get_srcComponent(), msg.type, msg.autopilot))
    finally:
        fake.stop()
        listener.close()
    assert len(seen) >= 2
    assert set(seen) == {(BOAT, 1, SURFACE_BOAT, ARDUPILOT)}
    assert all(t != MAV_TYPE_GCS for t, _ in fake.heartbeats_sent)


def test_tetherctl_speaks_as_the_boat_s_winch_component(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    _, fake = boat
    wait_until(lambda: fake.received_of("HEARTBEAT"), what="tetherctl's heartbeat")
    time.sleep(1.1)
    ours = fake.received
    assert ours and all((r.src_system, r.src_component) == (BOAT, MAV_COMP_ID_WINCH) for r in ours)
    beats = fake.received_of("HEARTBEAT")
    assert all(b.fields["type"] == MAV_TYPE_WINCH and b.fields["autopilot"] == 8 for b in beats)
    # at detection it asked for the boat's position stream and home
    commands = {round(r.fields["param1"]) for r in fake.received_of("COMMAND_LONG")}
    assert {33, 242} <= commands


def test_a_single_gnss_glitch_never_becomes_the_boat_s_position(
    boat: tuple[ArduRoverUsv, FakeArduRover],
) -> None:
    drv, fake = boat
    seen: list[float] = []
    fake.glitch = (40.0, 0.0)  # one fix 40 m north of the boat, at 10 Hz: 400 m/s
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        tel = drv.read()
        assert tel is not None
        seen.append(tel.north_m)
        time.sleep(0.005)
    assert drv.rejected.get("global_position_int.jump", 0) == 1
    assert max(seen) == pytest.approx(2.0, abs=0.02)


def test_the_boat_lost_and_back_on_another_link_is_followed() -> None:
    port = free_udp_port()
    drv = ArduRoverUsv(
        f"udpin:127.0.0.1:{port}", system_id=BOAT, heartbeat_timeout_s=1.5, home_wait_s=0.5
    )
    drv.open()
    first = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=BOAT).start()
    try:
        wait_until(lambda: drv.read() is not None, timeout_s=10.0, what="first link")
        second = FakeArduRover(f"udpout:127.0.0.1:{port}", system_id=BOAT, start_m=(1.0, 0.0))
        second.start()  # the same boat on a second address (another radio): not believed
        try:
            time.sleep(1.2)
            assert drv.rejected.get("foreign_link", 0) > 0 and drv.relocks == 0
            tel = drv.read()
            assert tel is not None and tel.north_m == pytest.approx(0.0, abs=0.02)
            first.silent = True  # the first radio dies: after the timeout, the second is followed
            wait_until(lambda: drv.relocks == 1, timeout_s=5.0, what="relock")

            def at_second() -> bool:
                t = drv.read()
                return t is not None and t.link_ok and abs(t.north_m - 1.0) < 0.02

            wait_until(at_second, timeout_s=5.0, what="the second link's position")
        finally:
            second.stop()
    finally:
        first.stop()
        drv.close()
